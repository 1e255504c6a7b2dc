// Cryptomatte, checked from outside the writer: a MurmurHash3 and float conversion
// of the test's own (held to the specification's examples), the EXR read with
// OpenEXR directly, the manifest parsed as JSON, and objectId/instanceId recovered
// from the CryptoObject layers of `render` and `raster` outputs.
#include "cezanne/image/cryptomatte.h"
#include "cezanne/scene/parse.h"

#include <OpenEXR/ImfChannelList.h>
#include <OpenEXR/ImfFrameBuffer.h>
#include <OpenEXR/ImfHeader.h>
#include <OpenEXR/ImfInputFile.h>
#include <OpenEXR/ImfStringAttribute.h>
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <map>
#include <string>
#include <vector>

#include <unistd.h>

namespace fs = std::filesystem;

namespace {

// MurmurHash3_x86_32, seed 0, written again here byte by byte (not the library's
// block loop), so a slip in either shows.
uint32_t mm3(const std::string& s) {
    uint32_t h = 0;
    const size_t n = s.size();
    auto mix = [](uint32_t k) {
        k *= 0xcc9e2d51u;
        k = (k << 15) | (k >> 17);
        return k * 0x1b873593u;
    };
    size_t i = 0;
    for (; i + 4 <= n; i += 4) {
        uint32_t k = 0;
        for (int b = 3; b >= 0; --b) k = (k << 8) | static_cast<unsigned char>(s[i + size_t(b)]);
        h ^= mix(k);
        h = (h << 13) | (h >> 19);
        h = h * 5 + 0xe6546b64u;
    }
    uint32_t k = 0;
    for (size_t b = n - i; b-- > 0;) k = (k << 8) | static_cast<unsigned char>(s[i + b]);
    if (n - i) h ^= mix(k);
    h ^= uint32_t(n);
    h ^= h >> 16;
    h *= 0x85ebca6bu;
    h ^= h >> 13;
    h *= 0xc2b2ae35u;
    h ^= h >> 16;
    return h;
}

// The specification's conversion: exponent clamped to [1, 254], sign and mantissa kept.
uint32_t floatBits(uint32_t hash) {
    uint32_t e = (hash >> 23) & 0xffu;
    e = e < 1 ? 1 : (e > 254 ? 254 : e);
    return (hash & 0x807fffffu) | (e << 23);
}

std::string hex(uint32_t v) {
    char b[9];
    std::snprintf(b, sizeof b, "%08x", v);
    return b;
}

}  // namespace

TEST(Cryptomatte, HashMatchesKnownVectors) {
    // MurmurHash3_x86_32 reference values (seed 0).
    EXPECT_EQ(mm3(""), 0u);
    EXPECT_EQ(mm3("hello"), 0x248bfa47u);
    EXPECT_EQ(mm3("Hello, world!"), 0xc0363e43u);
    EXPECT_EQ(mm3("The quick brown fox jumps over the lazy dog"), 0x2e4ff723u);
    // The specification's manifest examples (hex of the float ids).
    EXPECT_EQ(hex(floatBits(mm3("bunny"))), "13851a76");
    EXPECT_EQ(hex(floatBits(mm3("default"))), "42c9679f");
    EXPECT_EQ(hex(floatBits(mm3("bunny_porcelain_mat"))), "b24b26d4");
    // The library agrees, on these and on names of every length mod 4.
    for (const std::string s : {"", "a", "ab", "abc", "abcd", "spheres.17", "ground", "hello",
                                "The quick brown fox jumps over the lazy dog"}) {
        EXPECT_EQ(cz::murmurHash3_32(s), mm3(s)) << s;
        const float f = cz::cryptoFloat(cz::murmurHash3_32(s));
        uint32_t bits;
        std::memcpy(&bits, &f, 4);
        EXPECT_EQ(bits, floatBits(mm3(s))) << s;
    }
    // Exponents 0 and 255 are clamped: no denormal, inf or NaN id.
    for (const uint32_t h : {0x00000000u, 0x007fffffu, 0x7f800000u, 0xffffffffu, 0x80000001u}) {
        const float f = cz::cryptoFloat(h);
        EXPECT_TRUE(std::isnormal(f)) << std::hex << h;
    }
    EXPECT_EQ(cz::cryptoKey("CryptoObject"), hex(mm3("CryptoObject")).substr(0, 7));
}

TEST(Cryptomatte, RankerSortsByCoverage) {
    cz::CoverageRanker r;
    r.clear();
    for (int k = 0; k < 3; ++k) r.add(2, 0);
    r.add(1, 5);
    r.add(1, 4);
    for (int k = 0; k < 2; ++k) r.add(0, 0);
    cz::CryptoRank out[cz::kCryptoRanks];
    r.rank(8, out);  // one background sample
    EXPECT_EQ(out[0].objectId, 2);
    EXPECT_FLOAT_EQ(out[0].coverage, 3.0f / 8);
    EXPECT_EQ(out[1].objectId, 0);
    EXPECT_FLOAT_EQ(out[1].coverage, 2.0f / 8);
    EXPECT_EQ(out[2].instanceId, 4);  // tie: the smaller (objectId, instanceId) first
    EXPECT_EQ(out[3].instanceId, 5);
    EXPECT_EQ(out[4].objectId, -1);
    EXPECT_EQ(out[4].coverage, 0.0f);
}

namespace {

struct Decoded {
    int width = 0, height = 0, edge = 0, solid = 0, background = 0;
    int mismatched = 0;  // solid pixels whose decoded name disagrees with the id channels
};

// Reads `exr` with OpenEXR, decodes the CryptoObject layers through the manifest
// and the test's own hash, and checks every pixel.
Decoded decode(const fs::path& exr, const std::vector<std::string>& objectNames) {
    Decoded d;
    Imf::InputFile in(exr.c_str());
    const Imf::Header& h = in.header();
    const std::string key = "cryptomatte/" + hex(mm3("CryptoObject")).substr(0, 7) + "/";
    auto attr = [&](const std::string& name) {
        const auto* a = h.findTypedAttribute<Imf::StringAttribute>(key + name);
        EXPECT_NE(a, nullptr) << key + name;
        return a ? a->value() : std::string();
    };
    EXPECT_EQ(attr("name"), "CryptoObject");
    EXPECT_EQ(attr("hash"), "MurmurHash3_32");
    EXPECT_EQ(attr("conversion"), "uint32_to_float32");
    const nlohmann::json manifest = nlohmann::json::parse(attr("manifest"));

    // float id -> (objectId, instanceId), each manifest entry checked against our hash.
    std::map<uint32_t, std::pair<int, int>> byId;
    for (const auto& [name, value] : manifest.items()) {
        const std::string hx = value.get<std::string>();
        EXPECT_EQ(hx, hex(floatBits(mm3(name)))) << name;
        const size_t dot = name.rfind('.');
        std::string base = name;
        int copy = 0;
        if (dot != std::string::npos &&
            std::find(objectNames.begin(), objectNames.end(), name) == objectNames.end()) {
            base = name.substr(0, dot);
            copy = std::atoi(name.c_str() + dot + 1);
        }
        const auto it = std::find(objectNames.begin(), objectNames.end(), base);
        EXPECT_NE(it, objectNames.end()) << name;
        byId[uint32_t(std::stoul(hx, nullptr, 16))] = {int(it - objectNames.begin()), copy};
    }

    const Imath::Box2i dw = h.dataWindow();
    d.width = dw.max.x - dw.min.x + 1;
    d.height = dw.max.y - dw.min.y + 1;
    const size_t n = size_t(d.width) * size_t(d.height);
    std::vector<std::string> names = {"A", "objectId", "instanceId"};
    for (int l = 0; l < 3; ++l)
        for (const char* c : {"R", "G", "B", "A"}) names.push_back("CryptoObject0" + std::to_string(l) + "." + c);
    std::vector<std::vector<float>> ch(names.size(), std::vector<float>(n));
    Imf::FrameBuffer fb;
    for (size_t k = 0; k < names.size(); ++k) {
        EXPECT_NE(h.channels().findChannel(names[k]), nullptr) << names[k];
        fb.insert(names[k], Imf::Slice::Make(Imf::FLOAT, ch[k].data(), dw));
    }
    in.setFrameBuffer(fb);
    in.readPixels(dw.min.y, dw.max.y);

    for (size_t p = 0; p < n; ++p) {
        const float alpha = ch[0][p];
        float coverageSum = 0, last = 2;
        for (int r = 0; r < cz::kCryptoRanks; ++r) {
            const float id = ch[3 + 2 * size_t(r)][p], cov = ch[4 + 2 * size_t(r)][p];
            EXPECT_LE(cov, last) << "pixel " << p << " rank " << r;  // sorted by coverage
            last = cov;
            coverageSum += cov;
            if (cov > 0) {
                uint32_t bits;
                std::memcpy(&bits, &id, 4);
                EXPECT_TRUE(byId.count(bits)) << "pixel " << p << ": id not in the manifest";
            }
        }
        // Every sample that hit something is some name's (at most 6 names a pixel here).
        EXPECT_NEAR(coverageSum, alpha, 1e-6) << "pixel " << p;
        const float cov0 = ch[4][p];
        if (cov0 == 0.0f) {
            ++d.background;
            EXPECT_EQ(ch[1][p], -1.0f) << "pixel " << p;
            continue;
        }
        if (cov0 < 1.0f) {  // an anti-aliased edge: several names or background share it
            ++d.edge;
            continue;
        }
        ++d.solid;
        uint32_t bits;
        std::memcpy(&bits, &ch[3][p], 4);
        const auto it = byId.find(bits);
        if (it == byId.end() || it->second.first != int(ch[1][p]) ||
            it->second.second != int(ch[2][p]))
            ++d.mismatched;
    }
    return d;
}

int run(const std::string& args) {
    const std::string cmd = std::string(CZ_BINARY) + " " + args + " --quiet >/dev/null 2>&1";
    const int status = std::system(cmd.c_str());
    return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
}

}  // namespace

// The default scene: ground, pillar, and 49 copies of "spheres" (spheres.0 ..).
TEST(Cryptomatte, RenderAndRasterDecodeToTheirIds) {
    const fs::path dir = fs::temp_directory_path() / ("cz_crypto_" + std::to_string(::getpid()));
    fs::create_directories(dir);
    const std::string scene = std::string(CZ_SOURCE_DIR) + "/scenes/default.toml";
    std::vector<std::string> objectNames;
    for (const auto& o : cz::loadScene(scene).objects) objectNames.push_back(o.name);

    for (const std::string cmd : {"render", "raster"}) {
        for (const int spp : {4, 1}) {
            const fs::path out = dir / (cmd + std::to_string(spp) + ".exr");
            ASSERT_EQ(run(cmd + " " + scene + " --width 160 --height 120 --spp " +
                          std::to_string(spp) + " -o " + out.string()),
                      0);
            const Decoded d = decode(out, objectNames);
            SCOPED_TRACE(cmd + " spp " + std::to_string(spp));
            EXPECT_EQ(d.width * d.height, 160 * 120);
            EXPECT_EQ(d.mismatched, 0);
            EXPECT_GT(d.solid, 160 * 120 / 4);  // a third of the picture is one object a pixel
            EXPECT_EQ(d.solid + d.edge + d.background, 160 * 120);
            if (spp == 1) EXPECT_EQ(d.edge, 0);  // one sample: no shared pixel
            else {
                EXPECT_GT(d.edge, 0);
                EXPECT_LT(d.edge, 160 * 120 / 5);
            }
            std::printf("%s spp %d: %d solid pixels decode to their ids, %d edge, %d background\n",
                        cmd.c_str(), spp, d.solid, d.edge, d.background);
        }
    }

    // --no-cryptomatte leaves the layers out.
    const fs::path bare = dir / "bare.exr";
    ASSERT_EQ(run("render " + scene + " --width 32 --height 24 --no-cryptomatte -o " + bare.string()), 0);
    Imf::InputFile in(bare.c_str());
    EXPECT_EQ(in.header().channels().findChannel("CryptoObject00.R"), nullptr);
    EXPECT_NE(in.header().channels().findChannel("objectId"), nullptr);
    fs::remove_all(dir);
}
