// cezanne sweep: every cell is the render of the scene with its values set,
// pixel for pixel; the sheet's layout and labels; bad keys and values.
#include "cezanne/cli/scene_setup.h"
#include "cezanne/cli/sweep.h"

#include <algorithm>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <unistd.h>

#include <gtest/gtest.h>

using namespace cz;

namespace {

const char* kScene = R"([image]
width = 48
height = 36
spp = 2
seed = 7
[camera]
eye = [0, 0, 0]
look_at = [0, 0, -6]
fov = FOV
[[object]]
shape = "box"
min = [-2, -1.5, -9]
max = [0.5, -0.5, -7]
[[object]]
shape = "sphere"
center = [0.8, 0.3, -5]
radius = 0.8
projection = "b"
[[projection]]
name = "main"
[[projection]]
name = "b"
preset = "spherical"
N
)";

std::string sceneText(const std::string& fov, const std::string& n) {
    std::string s = kScene;
    s.replace(s.find("FOV"), 3, fov);
    s.replace(s.find("\nN\n"), 3, "\n" + n + "\n");
    return s;
}

struct TempDir {
    std::filesystem::path path;
    TempDir() {
        path = std::filesystem::temp_directory_path() / ("cz_sweep_" + std::to_string(::getpid()));
        std::filesystem::create_directories(path);
    }
    ~TempDir() { std::filesystem::remove_all(path); }
    std::filesystem::path write(const std::string& name, const std::string& text) const {
        std::ofstream(path / name) << text;
        return path / name;
    }
};

Image directRender(const std::filesystem::path& file) {
    auto loaded = loadAndResolve(file, SceneOverrides{});
    RenderSettings set;
    set.quiet = true;
    set.seed = loaded->scene.image.seed;
    return renderImage(loaded->resolved, *loaded->embree, set, nullptr);
}

}  // namespace

// A 2 x 2 sweep of the fitted projection's n near (given in the file as one
// value, so the sweep spreads it to four) and the field of view: each cell is
// byte for byte the render of a file with those values written in.
TEST(Sweep, EachCellIsTheDirectRender) {
    TempDir dir;
    const auto base = dir.write("base.toml", sceneText("50", "n = -1"));
    Sweep sweep(base, {parseSweepParam("projection.b.n[0]=-1,-0.5"), parseSweepParam("camera.fov=40,55")}, {});
    ASSERT_EQ(sweep.size(), 4u);
    EXPECT_EQ(sweep.columns(), 2);
    EXPECT_EQ(sweep.rows(), 2);
    const char* ns[2] = {"n = [-1, -1, -1, -1]", "n = [-0.5, -1, -1, -1]"};
    const char* fovs[2] = {"40", "55"};
    std::vector<Image> cells;
    for (size_t i = 0; i < 4; ++i) {
        const auto ch = sweep.choice(i);
        EXPECT_EQ(ch[0], i % 2);
        EXPECT_EQ(ch[1], i / 2);
        RenderSettings set;
        set.quiet = true;
        cells.push_back(sweep.render(i, set, true));
        const Image direct = directRender(dir.write("direct.toml", sceneText(fovs[ch[1]], ns[ch[0]])));
        ASSERT_EQ(cells[i].width, direct.width);
        ASSERT_EQ(cells[i].height, direct.height);
        EXPECT_EQ(std::memcmp(cells[i].pixels.data(), direct.pixels.data(), direct.pixels.size() * sizeof(Pixel)), 0)
            << "cell " << i;
    }
    // The cells differ from one another (the values took effect).
    EXPECT_NE(std::memcmp(cells[0].pixels.data(), cells[1].pixels.data(), cells[0].pixels.size() * sizeof(Pixel)), 0);
    EXPECT_NE(std::memcmp(cells[0].pixels.data(), cells[2].pixels.data(), cells[0].pixels.size() * sizeof(Pixel)), 0);
    EXPECT_EQ(sweep.label(3), (std::vector<std::string>{"projection.b.n[0]=-0.5", "camera.fov=55"}));

    // The sheet: two columns and two rows of cells under their label bands.
    const Image sheet = contactSheet(sweep, cells);
    const int band = 4 + 10 * 2, gap = 6;
    EXPECT_EQ(sheet.width, gap + 2 * (48 + gap));
    EXPECT_EQ(sheet.height, gap + 2 * (band + 36 + gap));
    // Cell 3's colour sits in the bottom-right slot, and its band has ink.
    const int x0 = gap + 48 + gap, y0 = gap + band + 36 + gap;
    for (int j = 0; j < 36; j += 5)
        for (int i = 0; i < 48; i += 5) EXPECT_EQ(sheet.at(x0 + i, y0 + band + j).r, cells[3].at(i, j).r);
    long ink = 0;
    for (int j = y0; j < y0 + band; ++j)
        for (int i = x0; i < x0 + 48; ++i) ink += sheet.at(i, j).r == 0.0f;
    EXPECT_GT(ink, 50);
}

TEST(Sweep, BadKeysAndValuesAreInputErrors) {
    TempDir dir;
    const auto base = dir.write("base.toml", sceneText("50", "n = -1"));
    for (const char* p : {"camera.fovv=1,2", "camera.fov=200", "projection.nope.n[0]=1", "projection.b.n[4]=1",
                          "projection.b.n=1,x", "image.width=a", "projection.b=1", "camera.eye[0][1]=2"}) {
        try {
            Sweep sweep(base, {parseSweepParam(p)}, {});
            ADD_FAILURE() << "accepted: " << p;
        } catch (const InputError& e) {
            const std::string what = e.what();
            EXPECT_NE(what.find("base.toml"), std::string::npos) << what;
            EXPECT_EQ(what.find('\n'), std::string::npos) << what;
        }
    }
    for (const char* p : {"fov", "=1", "camera.fov=", "camera.fov=1,,2"}) EXPECT_THROW(parseSweepParam(p), InputError) << p;

    // On the command line: exit 2 and no sheet; a good sweep writes the sheet and, with --keep, the EXRs.
    const auto sheet = dir.path / "sheet.png";
    const std::string cmd = std::string(CZ_BINARY) + " sweep " + base.string() + " -o " + sheet.string();
    EXPECT_EQ(WEXITSTATUS(std::system((cmd + " --param camera.fov=200 --quiet 2>/dev/null").c_str())), 2);
    EXPECT_FALSE(std::filesystem::exists(sheet));
    EXPECT_EQ(std::system((cmd + " --param camera.fov=40,50 --keep --quiet").c_str()), 0);
    EXPECT_TRUE(std::filesystem::exists(sheet));
    EXPECT_TRUE(std::filesystem::exists(dir.path / "sheet-0.exr"));
    EXPECT_TRUE(std::filesystem::exists(dir.path / "sheet-1.exr"));
}

// KEY1,KEY2=... sets every key to each value; LABEL: names it on the sheet.
TEST(Sweep, SeveralKeysOneParameter) {
    TempDir dir;
    const auto base = dir.write("base.toml", sceneText("50", "n = -1"));
    Sweep sweep(base, {parseSweepParam("near n:projection.b.n[0],projection.b.n[1]=-1,-0.5")}, {});
    ASSERT_EQ(sweep.size(), 2u);
    EXPECT_EQ(sweep.label(1), (std::vector<std::string>{"near n=-0.5"}));
    RenderSettings set;
    set.quiet = true;
    const Image cell = sweep.render(1, set, true);
    const Image direct = directRender(dir.write("direct.toml", sceneText("50", "n = [-0.5, -0.5, -1, -1]")));
    ASSERT_EQ(cell.pixels.size(), direct.pixels.size());
    EXPECT_EQ(std::memcmp(cell.pixels.data(), direct.pixels.data(), direct.pixels.size() * sizeof(Pixel)), 0);
    // Setting only n[0] is another picture: both keys took effect.
    const Image one = directRender(dir.write("one.toml", sceneText("50", "n = [-0.5, -1, -1, -1]")));
    EXPECT_NE(std::memcmp(cell.pixels.data(), one.pixels.data(), one.pixels.size() * sizeof(Pixel)), 0);
    EXPECT_EQ(parseSweepParam("a,b=1").keys, (std::vector<std::string>{"a", "b"}));
    for (const char* p : {"a,,b=1", ",a=1", "a,=1", ":a=1", "x:=1"}) EXPECT_THROW(parseSweepParam(p), InputError) << p;
    // A bad key among several is named.
    try {
        Sweep bad(base, {parseSweepParam("projection.b.n[0],projection.b.n[9]=1")}, {});
        ADD_FAILURE() << "accepted n[9]";
    } catch (const InputError& e) {
        EXPECT_NE(std::string(e.what()).find("n[9]"), std::string::npos) << e.what();
    }
    // The unknown one of two keys is named, not the good key its name starts with.
    try {
        Sweep bad(base, {parseSweepParam("camera.fov,camera.fovv=40")}, {});
        ADD_FAILURE() << "accepted camera.fovv";
    } catch (const InputError& e) {
        EXPECT_NE(std::string(e.what()).find("'--param camera.fovv'"), std::string::npos) << e.what();
    }
}

namespace {

std::string fileBytes(const std::filesystem::path& p) {
    std::ifstream in(p, std::ios::binary);
    return std::string(std::istreambuf_iterator<char>(in), {});
}

}  // namespace

// The sheet and the kept EXRs are one set: when one of them cannot be written
// (here sheet-1.exr is a folder), every earlier file keeps its bytes and no
// temporary is left; then a good run replaces them all.
TEST(Sweep, OutputsAreOneSet) {
    TempDir dir;
    const auto base = dir.write("base.toml", sceneText("50", "n = -1"));
    const auto sheet = dir.path / "sheet.png";
    const std::string cmd = std::string(CZ_BINARY) + " sweep " + base.string() + " -o " + sheet.string() + " --keep --quiet";
    ASSERT_EQ(std::system((cmd + " --param camera.fov=40,50").c_str()), 0);
    const std::string sheetBefore = fileBytes(sheet), exr0 = fileBytes(dir.path / "sheet-0.exr"),
                      png0 = fileBytes(dir.path / "sheet-0.png");
    ASSERT_FALSE(sheetBefore.empty());
    ASSERT_FALSE(exr0.empty());
    std::filesystem::remove(dir.path / "sheet-1.exr");
    std::filesystem::create_directory(dir.path / "sheet-1.exr");
    auto listing = [&] {
        std::vector<std::string> names;
        for (const auto& e : std::filesystem::directory_iterator(dir.path)) names.push_back(e.path().filename().string());
        std::sort(names.begin(), names.end());
        return names;
    };
    const auto namesBefore = listing();
    // Other values, so that every file would change.
    const int rc = std::system((cmd + " --param camera.fov=30,60 2>/dev/null").c_str());
    EXPECT_NE(rc, 0);
    EXPECT_EQ(fileBytes(sheet), sheetBefore);
    EXPECT_EQ(fileBytes(dir.path / "sheet-0.exr"), exr0);
    EXPECT_EQ(fileBytes(dir.path / "sheet-0.png"), png0);
    EXPECT_EQ(listing(), namesBefore);  // no temporary left behind
    std::filesystem::remove(dir.path / "sheet-1.exr");
    ASSERT_EQ(std::system((cmd + " --param camera.fov=30,60").c_str()), 0);
    EXPECT_NE(fileBytes(sheet), sheetBefore);
    EXPECT_NE(fileBytes(dir.path / "sheet-0.exr"), exr0);
    EXPECT_TRUE(std::filesystem::is_regular_file(dir.path / "sheet-1.exr"));
}
