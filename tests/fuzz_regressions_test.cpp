// The inputs the fuzzers found crashing (fuzz/regressions/<harness>/), run through
// the same entry points as the harnesses in the normal suite: each must end in an
// InputError or a result, never a crash.
#include "cezanne/common/error.h"
#include "cezanne/common/limits.h"
#include "cezanne/image/render_input.h"
#include "cezanne/scene/mesh_file.h"
#include "cezanne/scene/parse.h"
#include "cezanne/scene/resolve.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <sstream>

namespace fs = std::filesystem;

namespace {

std::vector<fs::path> regressions(const std::string& harness) {
    std::vector<fs::path> out;
    const fs::path dir = fs::path(CZ_SOURCE_DIR) / "fuzz" / "regressions" / harness;
    if (fs::is_directory(dir))
        for (const auto& e : fs::directory_iterator(dir)) out.push_back(e.path());
    std::sort(out.begin(), out.end());
    return out;
}

std::string bytesOf(const fs::path& p) {
    std::ifstream in(p, std::ios::binary);
    std::ostringstream s;
    s << in.rdbuf();
    return s.str();
}

}  // namespace

TEST(FuzzRegressions, MeshInputsEndInAnInputErrorOrAMesh) {
    size_t n = 0;
    for (const char* h : {"obj", "ply"}) {
        for (const fs::path& p : regressions(h)) {
            const std::string bytes = bytesOf(p);
            ++n;
            try {
                const cz::TriangleMesh m = cz::loadMeshMemory(bytes.data(), bytes.size(), h,
                                                              p.string(), cz::SourceLoc{}, "file");
                for (const auto& t : m.triangles)
                    for (uint32_t v : t) EXPECT_LT(v, m.positions.size()) << p;
            } catch (const cz::InputError& e) {
                EXPECT_NE(std::string(e.what()).find(p.string()), std::string::npos) << e.what();
            }
        }
    }
    EXPECT_GE(n, 4u);  // the assimp crashes and hangs fuzz_ply found
}

TEST(FuzzRegressions, ScenesEndInAnInputErrorOrAResolvedScene) {
    for (const fs::path& p : regressions("scene")) {
        try {
            const cz::Scene s = cz::parseScene(bytesOf(p), p.string(), "/nonexistent-cezanne-fuzz");
            (void)cz::resolveScene(s);
        } catch (const cz::InputError&) {
        }
    }
}

TEST(FuzzRegressions, RendersEndInAnInputErrorOrAnImage) {
    for (const fs::path& p : regressions("exr")) {
        try {
            const cz::LoadedRender r = cz::readRenderInput(p);
            EXPECT_GT(r.image.width, 0);
        } catch (const cz::InputError&) {
        }
    }
}

namespace {
// An EXR regression input is refused with a message that holds `text`.
void expectExrRefused(const std::string& name, const std::string& text, const cz::Limits& limits = {}) {
    const fs::path p = fs::path(CZ_SOURCE_DIR) / "fuzz" / "regressions" / "exr" / name;
    try {
        (void)cz::readRenderInput(p, limits);
        ADD_FAILURE() << "accepted " << p;
    } catch (const cz::InputError& e) {
        EXPECT_NE(std::string(e.what()).find(text), std::string::npos) << e.what();
    }
}
}  // namespace

// fuzz_exr: 274 bytes declaring a 1 x 1 image in tiles of 1 x 134259713 pixels. OpenEXR
// allocates a whole tile's buffer when it opens the file (over 10 s under ASan); the
// tile is now held to the memory limit before OpenEXR sees the file.
TEST(FuzzRegressions, AHugeTileIsRefusedBeforeOpenExrAllocatesIt) {
    cz::Limits limits;
    limits.maxMemoryBytes = 256.0 * (1 << 20);
    expectExrRefused("openexr_slow_huge_tile.exr", "tiles of 1 x 134259713 pixels need about 1.5 GiB each, more than",
                     limits);
}

// fuzz_exr: a 79 KB EXR whose header runs past its first 64 KiB, where an attribute
// declares 1.7 GB. The hand-read check had stopped at 64 KiB; it now reads on.
TEST(FuzzRegressions, AnAttributePastTheFirst64KiBIsChecked) {
    expectExrRefused("openexr_slow_attribute_past_64k.exr", "declares 1768712291 bytes, more than the file's 79107");
}

// fuzz_exr: a 726-byte multi-part EXR whose second header declares a 1.7 GB
// attribute (2.4 s and 265 MB under ASan, OpenEXR allocating it). The hand-read
// check had read the first header only; it now reads every part's.
TEST(FuzzRegressions, EveryPartsHeaderIsChecked) {
    expectExrRefused("openexr_slow_multipart_second_header.exr",
                     "of part 2 declares 1769108595 bytes, more than the file's 726");
}
