// The scene parser: defaults of the smallest scene, every class of bad input (file,
// line and key in the message), warnings, transforms, repeat and mesh files (docs/outputs.md).
#include "cezanne/scene/parse.h"

#include <gtest/gtest.h>

#include <cctype>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <set>
#include <string>
#include <tuple>
#include <unistd.h>

namespace cz {
namespace {

namespace fs = std::filesystem;

const std::string kFile = "scenes/t.toml";

Scene parse(const std::string& text, const fs::path& base = ".") {
    return parseScene(text, kFile, base);
}

// A temporary folder, removed with its files at the end of the test.
struct TempDir {
    fs::path path;
    TempDir() {
        path = fs::temp_directory_path() /
               ("cz_parse_test_" + std::to_string(::getpid()) + "_" +
                ::testing::UnitTest::GetInstance()->current_test_info()->name());
        fs::remove_all(path);
        fs::create_directories(path);
    }
    ~TempDir() { fs::remove_all(path); }
    fs::path write(const std::string& name, const std::string& text) const {
        std::ofstream(path / name, std::ios::binary) << text;
        return path / name;
    }
};

const TriangleMesh& meshOf(const Object& o) { return std::get<TriangleMesh>(o.geometry); }

// ---------------------------------------------------------------------------------

TEST(ParseScene, SmallestSceneGetsTheDefaults) {
    const Scene s = parse("[camera]\n\n[[object]]\nshape = \"sphere\"\n");
    EXPECT_EQ(s.file, kFile);
    EXPECT_EQ(s.image.width, 640);
    EXPECT_EQ(s.image.height, 480);
    EXPECT_EQ(s.image.spp, 1);
    EXPECT_EQ(s.image.background, Vec3(0.0));
    EXPECT_EQ(s.image.seed, 0u);
    EXPECT_EQ(s.camera.eye, Vec3(0.0));
    EXPECT_EQ(s.camera.lookAt, Vec3(0.0, 0.0, -1.0));
    EXPECT_EQ(s.camera.up, Vec3(0.0, 1.0, 0.0));
    EXPECT_EQ(s.camera.fov, 90.0);
    EXPECT_FALSE(s.camera.nearClip.has_value());
    EXPECT_FALSE(s.camera.depthRange.has_value());
    EXPECT_EQ(s.camera.loc.line, 1);
    EXPECT_TRUE(s.materials.empty());
    EXPECT_TRUE(s.lights.empty());  // the headlight of docs/scene-format.md is the renderer's
    ASSERT_EQ(s.projections.size(), 1u);
    EXPECT_EQ(s.projections[0].name, "default");
    EXPECT_EQ(s.projections[0].preset, std::optional<std::string>("perspective"));
    EXPECT_FALSE(s.projections[0].n.has_value());
    EXPECT_FALSE(s.projections[0].surface.has_value());
    EXPECT_TRUE(s.projections[0].fit);
    EXPECT_EQ(s.projections[0].layer, 0);
    ASSERT_EQ(s.objects.size(), 1u);
    const Object& o = s.objects[0];
    EXPECT_EQ(o.name, "object0");
    EXPECT_EQ(o.shape, "sphere");
    EXPECT_EQ(o.material, -1);
    EXPECT_EQ(o.projection, 0);
    EXPECT_EQ(o.loc.line, 3);
    EXPECT_EQ(o.instances(), 1);
    ASSERT_TRUE(std::holds_alternative<Sphere>(o.geometry));
    EXPECT_EQ(std::get<Sphere>(o.geometry).center, Vec3(0.0));
    EXPECT_EQ(std::get<Sphere>(o.geometry).radius, 1.0);
    EXPECT_TRUE(s.warnings.empty());
}

TEST(ParseScene, FullSceneReadsEveryTable) {
    const Scene s = parse(R"([image]
width = 64
height = 48
spp = 4
background = [0.92, 0.9, 0.85]
seed = 7
[camera]
eye = [0, 1.6, 6]
look_at = [0, 1, 0]
up = [0, 1, 0]
fov = 60
near_clip = 0.01
depth_range = [2.0, 30]
[[material]]
name = "red"
color = [0.8, 0.1, 0.1]
specular = 0.2
shininess = 16
mirror = 0.5
[[light]]
type = "directional"
direction = [0, -2, 0]
intensity = 2
shadows = false
[[light]]
type = "ambient"
color = [0.1, 0.1, 0.1]
[[object]]
name = "ball"
shape = "sphere"
center = [0, 1, 0]
radius = 1
material = "red"
projection = "right"
[[object]]
shape = "plane"
projection = "left"
[[projection]]
name = "left"
preset = "oblique"
n = [-1, -1, -0.5, 0]
center = [[0, 0], [0, 0], [0.2, 0], [0.4, 0]]
skew = [0, 0, 1]
skew_pivot = 3.5
surface = { kind = "bezier", depths = [[1,1,1,1],[1,0.8,0.8,1],[1,0.8,0.8,1],[1,1,1,1]] }
window = [-1, 1, -0.75, 0.75]
fit = false
layer = 2
[[projection]]
name = "right"
n = 0.5
center = [0.1, -0.2]
surface = { kind = "sphere", radius = 4 }
)");
    EXPECT_EQ(s.image.width, 64);
    EXPECT_EQ(s.image.height, 48);
    EXPECT_EQ(s.image.spp, 4);
    EXPECT_EQ(s.image.background, Vec3(0.92, 0.9, 0.85));
    EXPECT_EQ(s.image.seed, 7u);
    EXPECT_EQ(s.camera.eye, Vec3(0, 1.6, 6));
    EXPECT_EQ(s.camera.fov, 60.0);
    EXPECT_EQ(s.camera.nearClip, std::optional<double>(0.01));
    EXPECT_EQ(s.camera.depthRange, (std::optional<std::array<double, 2>>({2.0, 30.0})));
    EXPECT_EQ(s.camera.loc.line, 7);
    ASSERT_EQ(s.materials.size(), 1u);
    EXPECT_EQ(s.materials[0].name, "red");
    EXPECT_EQ(s.materials[0].color, Vec3(0.8, 0.1, 0.1));
    EXPECT_EQ(s.materials[0].specular, 0.2);
    EXPECT_EQ(s.materials[0].shininess, 16.0);
    EXPECT_EQ(s.materials[0].mirror, 0.5);
    ASSERT_EQ(s.lights.size(), 2u);
    EXPECT_EQ(s.lights[0].type, LightType::Directional);
    EXPECT_EQ(s.lights[0].direction, Vec3(0, -1, 0));
    EXPECT_EQ(s.lights[0].intensity, 2.0);
    EXPECT_FALSE(s.lights[0].shadows);
    EXPECT_EQ(s.lights[1].type, LightType::Ambient);
    EXPECT_EQ(s.lights[1].color, Vec3(0.1));
    ASSERT_EQ(s.objects.size(), 2u);
    EXPECT_EQ(s.objects[0].name, "ball");
    EXPECT_EQ(s.objects[0].material, 0);
    EXPECT_EQ(s.objects[0].projection, 1);
    EXPECT_EQ(s.objects[1].name, "object1");
    EXPECT_EQ(s.objects[1].projection, 0);
    ASSERT_EQ(s.projections.size(), 2u);
    const ProjectionDesc& l = s.projections[0];
    EXPECT_EQ(l.name, "left");
    EXPECT_EQ(l.preset, std::optional<std::string>("oblique"));
    EXPECT_EQ(l.n, (std::optional<std::array<double, 4>>({-1, -1, -0.5, 0})));
    ASSERT_TRUE(l.center.has_value());
    EXPECT_EQ((*l.center)[2], Vec2(0.2, 0));
    EXPECT_EQ((*l.center)[3], Vec2(0.4, 0));
    EXPECT_EQ(l.skew, std::optional<Vec3>(Vec3(0, 0, 1)));
    EXPECT_EQ(l.skewPivot, std::optional<double>(3.5));
    ASSERT_TRUE(l.surface.has_value());
    EXPECT_EQ(l.surface->kind, "bezier");
    ASSERT_TRUE(l.surface->depths.has_value());
    EXPECT_EQ((*l.surface->depths)[1][2], 0.8);
    EXPECT_EQ(l.window, (std::optional<std::array<double, 4>>({-1, 1, -0.75, 0.75})));
    EXPECT_FALSE(l.fit);
    EXPECT_EQ(l.layer, 2);
    EXPECT_EQ(l.loc.line, 38);
    const ProjectionDesc& r = s.projections[1];
    EXPECT_FALSE(r.preset.has_value());
    EXPECT_EQ(r.n, (std::optional<std::array<double, 4>>({0.5, 0.5, 0.5, 0.5})));
    EXPECT_EQ((*r.center)[0], Vec2(0.1, -0.2));
    EXPECT_EQ((*r.center)[3], Vec2(0.1, -0.2));
    EXPECT_EQ(r.surface->kind, "sphere");
    EXPECT_EQ(r.surface->radius, std::optional<double>(4.0));
    EXPECT_FALSE(r.surface->distance.has_value());
    EXPECT_TRUE(s.warnings.empty()) << s.warnings.front();
}

// ---------------------------------------------------------------------------------
// Bad input: each case is a scene, the line the message must name and the key.

struct BadCase {
    const char* what;
    std::string text;
    int line;
    std::string key;
};

std::ostream& operator<<(std::ostream& os, const BadCase& c) { return os << c.what; }

class ParseSceneBadInput : public ::testing::TestWithParam<BadCase> {};

TEST_P(ParseSceneBadInput, NamesFileLineAndKey) {
    const BadCase& c = GetParam();
    try {
        parse(c.text);
        FAIL() << "no InputError for: " << c.what;
    } catch (const InputError& e) {
        const std::string msg = e.what();
        EXPECT_NE(msg.find(kFile + ":" + std::to_string(c.line) + ":"), std::string::npos)
            << msg;
        if (!c.key.empty()) {
            EXPECT_NE(msg.find("key '" + c.key + "'"), std::string::npos) << msg;
            EXPECT_NE(msg.find("expected"), std::string::npos) << msg;
        }
    }
}

const std::string kCam = "[camera]\n";  // one line; defaults are a valid camera

INSTANTIATE_TEST_SUITE_P(
    Cases, ParseSceneBadInput,
    ::testing::Values(
        BadCase{"syntax error", "[camera]\nfov = = 3\n", 2, ""},
        BadCase{"width 0", "[image]\nwidth = 0\n" + kCam, 2, "image.width"},
        BadCase{"width float", "[image]\n\nwidth = 64.5\n" + kCam, 3, "image.width"},
        BadCase{"height negative", "[image]\nheight = -3\n" + kCam, 2, "image.height"},
        BadCase{"spp 0", kCam + "[image]\nspp = 0\n", 3, "image.spp"},
        BadCase{"seed negative", "[image]\nseed = -1\n" + kCam, 2, "image.seed"},
        BadCase{"background string", "[image]\nbackground = \"red\"\n" + kCam, 2,
                "image.background"},
        BadCase{"image too big", "[image]\nwidth = 1000000\nheight = 1000000\n" + kCam, 2,
                "image.width"},
        BadCase{"fov 200", "[camera]\neye = [0, 0, 5]\nfov = 200\n", 3, "camera.fov"},
        BadCase{"fov 0", "[camera]\nfov = 0\n", 2, "camera.fov"},
        BadCase{"fov nan", "[camera]\nfov = nan\n", 2, "camera.fov"},
        BadCase{"fov inf", "[camera]\nfov = inf\n", 2, "camera.fov"},
        BadCase{"fov string", "[camera]\nfov = \"wide\"\n", 2, "camera.fov"},
        BadCase{"eye nan", "[camera]\neye = [nan, 0, 0]\n", 2, "camera.eye"},
        BadCase{"eye too short", "[camera]\neye = [0, 0]\n", 2, "camera.eye"},
        BadCase{"near_clip 0", "[camera]\nnear_clip = 0\n", 2, "camera.near_clip"},
        BadCase{"depth_range reversed", "[camera]\ndepth_range = [5, 2]\n", 2,
                "camera.depth_range"},
        BadCase{"depth_range negative", "[camera]\ndepth_range = [-1, 2]\n", 2,
                "camera.depth_range"},
        BadCase{"up parallel", "[camera]\nlook_at = [0, 0, -3]\nup = [0, 0, 2]\n", 3,
                "camera.up"},
        BadCase{"eye is look_at", "[camera]\neye = [1, 2, 3]\nlook_at = [1, 2, 3]\n", 3,
                "camera.look_at"},
        BadCase{"material as a table", kCam + "[material]\nname = \"a\"\n", 2, "material"},
        BadCase{"material without name", kCam + "[[material]]\ncolor = [1, 0, 0]\n", 2,
                "material[0].name"},
        BadCase{"duplicate material",
                kCam + "[[material]]\nname = \"a\"\n[[material]]\nname = \"a\"\n", 5,
                "material[1].name"},
        BadCase{"mirror 1.5", kCam + "[[material]]\nname = \"a\"\nmirror = 1.5\n", 4,
                "material[0].mirror"},
        BadCase{"negative color", kCam + "[[material]]\nname = \"a\"\ncolor = [1, -1, 0]\n", 4,
                "material[0].color"},
        BadCase{"light type", kCam + "[[light]]\ntype = \"spot\"\n", 3, "light[0].type"},
        BadCase{"light intensity", kCam + "[[light]]\nintensity = -1\n", 3,
                "light[0].intensity"},
        BadCase{"shadows not bool", kCam + "[[light]]\nshadows = 1\n", 3, "light[0].shadows"},
        BadCase{"object without shape", kCam + "[[object]]\nname = \"x\"\n", 2,
                "object[0].shape"},
        BadCase{"unknown shape", kCam + "[[object]]\nshape = \"torus\"\n", 3, "object[0].shape"},
        BadCase{"unknown material", kCam + "[[object]]\nshape = \"box\"\nmaterial = \"gold\"\n",
                4, "object[0].material"},
        BadCase{"unknown projection",
                kCam + "[[object]]\nshape = \"box\"\nprojection = \"left\"\n", 4,
                "object[0].projection"},
        BadCase{"sphere radius 0",
                kCam + "[[object]]\nshape = \"box\"\n[[object]]\nshape = \"sphere\"\nradius = 0\n",
                6, "object[1].radius"},
        BadCase{"cylinder height negative",
                kCam + "[[object]]\nshape = \"cylinder\"\nheight = -1\n", 4, "object[0].height"},
        BadCase{"cone radius nan", kCam + "[[object]]\nshape = \"cone\"\nradius = nan\n", 4,
                "object[0].radius"},
        BadCase{"disk radius -2", kCam + "[[object]]\nshape = \"disk\"\nradius = -2\n", 4,
                "object[0].radius"},
        BadCase{"plane size 0", kCam + "[[object]]\nshape = \"plane\"\nsize = [0, 1]\n", 4,
                "object[0].size"},
        BadCase{"box min >= max",
                kCam + "[[object]]\nshape = \"box\"\nmin = [0, 0, 0]\nmax = [1, 0, 1]\n", 5,
                "object[0].max"},
        BadCase{"segments 2", kCam + "[[object]]\nshape = \"disk\"\nsegments = 2\n", 4,
                "object[0].segments"},
        BadCase{"rotate zero axis",
                kCam + "[[object]]\nshape = \"box\"\nrotate = [0, 0, 0, 45]\n", 4,
                "object[0].rotate"},
        BadCase{"scale 0", kCam + "[[object]]\nshape = \"box\"\nscale = 0\n", 4,
                "object[0].scale"},
        BadCase{"scale component 0",
                kCam + "[[object]]\nshape = \"box\"\nscale = [1, 0, 1]\n", 4, "object[0].scale"},
        BadCase{"translate inf", kCam + "[[object]]\nshape = \"box\"\ntranslate = [inf, 0, 0]\n",
                4, "object[0].translate"},
        BadCase{"repeat count 0",
                kCam + "[[object]]\nshape = \"box\"\nrepeat = { count = [0, 1, 1] }\n", 4,
                "object[0].repeat.count"},
        BadCase{"repeat count float",
                kCam + "[[object]]\nshape = \"box\"\nrepeat = { count = [2, 1.5, 1] }\n", 4,
                "object[0].repeat.count"},
        BadCase{"mesh without file", kCam + "[[object]]\nshape = \"mesh\"\n", 2,
                "object[0].file"},
        BadCase{"mesh file missing",
                kCam + "[[object]]\nshape = \"mesh\"\nfile = \"no/such/file.obj\"\n", 4,
                "object[0].file"},
        BadCase{"duplicate projection",
                kCam + "[[projection]]\nname = \"p\"\n[[projection]]\nname = \"p\"\n", 5,
                "projection[1].name"},
        BadCase{"unknown preset", kCam + "[[projection]]\npreset = \"fisheye\"\n", 3,
                "projection[0].preset"},
        BadCase{"n of 3", kCam + "[[projection]]\nn = [1, 2, 3]\n", 3, "projection[0].n"},
        BadCase{"center of 3", kCam + "[[projection]]\ncenter = [[0, 0], [0, 0], [0, 0]]\n", 3,
                "projection[0].center"},
        BadCase{"Kz 0", kCam + "[[projection]]\nskew = [0.3, 0.3, 0]\n", 3,
                "projection[0].skew"},
        BadCase{"Kz negative", kCam + "[[projection]]\nskew = [0, 0, -1]\n", 3,
                "projection[0].skew"},
        BadCase{"surface depth 0",
                kCam + "[[projection]]\n\nsurface = { kind = \"bezier\", depths = "
                       "[[1,1,1,1],[1,0,1,1],[1,1,1,1],[1,1,1,1]] }\n",
                4, "projection[0].surface.depths"},
        BadCase{"surface depths 3 rows",
                kCam + "[[projection]]\nsurface = { kind = \"bezier\", depths = "
                       "[[1,1,1,1],[1,1,1,1],[1,1,1,1]] }\n",
                3, "projection[0].surface.depths"},
        BadCase{"surface distance negative",
                kCam + "[[projection]]\nsurface = { kind = \"plane\", distance = -1 }\n", 3,
                "projection[0].surface.distance"},
        BadCase{"surface radius 0",
                kCam + "[[projection]]\nsurface = { kind = \"cylinder\", radius = 0 }\n", 3,
                "projection[0].surface.radius"},
        BadCase{"surface kind", kCam + "[[projection]]\nsurface = { kind = \"torus\" }\n", 3,
                "projection[0].surface.kind"},
        BadCase{"surface without kind",
                kCam + "[[projection]]\n[projection.surface]\nradius = 2\n", 3,
                "projection[0].surface.kind"},
        BadCase{"window empty", kCam + "[[projection]]\nwindow = [1, 1, -1, 1]\n", 3,
                "projection[0].window"},
        BadCase{"layer float", kCam + "[[projection]]\nlayer = 1.5\n", 3, "projection[0].layer"},
        BadCase{"fit string", kCam + "[[projection]]\nfit = \"yes\"\n", 3, "projection[0].fit"}),
    [](const ::testing::TestParamInfo<BadCase>& info) {
        std::string name;
        for (const char* p = info.param.what; *p; ++p) {
            name += std::isalnum(static_cast<unsigned char>(*p)) ? *p : '_';
        }
        return name;
    });

TEST(ParseScene, MissingCameraIsAnError) {
    try {
        parse("[[object]]\nshape = \"sphere\"\n");
        FAIL() << "no InputError";
    } catch (const InputError& e) {
        const std::string msg = e.what();
        EXPECT_EQ(msg.rfind(kFile + ": ", 0), 0u) << msg;
        EXPECT_NE(msg.find("key 'camera'"), std::string::npos) << msg;
    }
}

TEST(ParseScene, MessageHasTheDocumentedShape) {
    try {
        parse("[camera]\neye = [0, 0, 5]\nfov = 200\n");
        FAIL() << "no InputError";
    } catch (const InputError& e) {
        EXPECT_STREQ(e.what(),
                     "scenes/t.toml:3: key 'camera.fov': expected a number in (0, 180), got 200");
    }
}

TEST(ParseScene, MissingSceneFileIsAnError) {
    EXPECT_THROW(loadScene("no/such/scene.toml"), InputError);
}

// ---------------------------------------------------------------------------------

TEST(ParseScene, UnknownKeysWarnEverywhere) {
    const Scene s = parse(R"([camera]
fovv = 3
[[object]]
shape = "sphere"
radus = 2
repeat = { count = [1, 1, 1], stepp = 1 }
[[projection]]
surface = { kind = "plane", radius = 3 }
[lights]
x = 1
)");
    const std::set<std::string> w(s.warnings.begin(), s.warnings.end());
    EXPECT_TRUE(w.count("scenes/t.toml:2: unknown key 'camera.fovv' (ignored)"));
    EXPECT_TRUE(w.count("scenes/t.toml:5: unknown key 'object[0].radus' (ignored)"));
    EXPECT_TRUE(w.count("scenes/t.toml:6: unknown key 'object[0].repeat.stepp' (ignored)"));
    EXPECT_TRUE(w.count("scenes/t.toml:9: unknown key 'lights' (ignored)"));
    bool radiusWarned = false;
    for (const auto& s2 : s.warnings) {
        radiusWarned |= s2.rfind("scenes/t.toml:8: key 'projection[0].surface.radius' does "
                                 "not apply", 0) == 0;
    }
    EXPECT_TRUE(radiusWarned);
    EXPECT_EQ(s.warnings.size(), 5u);
    // The unknown key did not change the radius.
    EXPECT_EQ(std::get<Sphere>(s.objects[0].geometry).radius, 1.0);
}

TEST(ParseScene, ShapeKeysOfOtherShapesWarn) {
    const Scene s = parse("[camera]\n[[object]]\nshape = \"box\"\nradius = 2\ncenter = [1, 1, 1]\n");
    const std::set<std::string> w(s.warnings.begin(), s.warnings.end());
    EXPECT_EQ(w, (std::set<std::string>{
                     "scenes/t.toml:4: unknown key 'object[0].radius' (ignored)",
                     "scenes/t.toml:5: unknown key 'object[0].center' (ignored)"}));
}

TEST(ParseScene, KeysThatDoNotApplyWarn) {
    const Scene s = parse(R"([camera]
[[light]]
type = "directional"
position = [1, 2, 3]
[[light]]
type = "ambient"
shadows = true
[[object]]
shape = "box"
[[object]]
shape = "box"
name = "object0"
)");
    ASSERT_EQ(s.warnings.size(), 3u);
    EXPECT_EQ(s.warnings[0].rfind("scenes/t.toml:4: key 'light[0].position' applies to point", 0),
              0u) << s.warnings[0];
    EXPECT_EQ(s.warnings[1].rfind("scenes/t.toml:7: key 'light[1].shadows'", 0), 0u)
        << s.warnings[1];
    EXPECT_EQ(s.warnings[2].rfind("scenes/t.toml:12: duplicate object name", 0), 0u)
        << s.warnings[2];
    EXPECT_EQ(s.lights[0].position, Vec3(0.0));  // ignored, not taken
}

TEST(ParseScene, UnusedProjectionWarns) {
    const Scene s = parse(R"([camera]
[[projection]]
name = "a"
[[projection]]
name = "b"
[[object]]
shape = "sphere"
projection = "b"
)");
    ASSERT_EQ(s.warnings.size(), 1u);
    EXPECT_NE(s.warnings[0].find("scenes/t.toml:2:"), std::string::npos) << s.warnings[0];
    EXPECT_NE(s.warnings[0].find("\"a\""), std::string::npos) << s.warnings[0];
    // The only projection, unused, is no warning.
    EXPECT_TRUE(parse("[camera]\n[[projection]]\nname = \"a\"\n").warnings.empty());
}

// ---------------------------------------------------------------------------------
// Geometry

TEST(ParseScene, BoxScaledRotatedTranslated) {
    // Scale 2, then 90 degrees about +y ((x, y, z) -> (z, y, -x)), then translate.
    const Scene s = parse(R"([camera]
[[object]]
shape = "box"
min = [0, 0, 0]
max = [1, 2, 3]
scale = 2
rotate = [0, 1, 0, 90]
translate = [10, 0, 0]
)");
    const TriangleMesh& m = meshOf(s.objects[0]);
    ASSERT_EQ(m.positions.size(), 24u);
    ASSERT_EQ(m.normals.size(), 24u);
    ASSERT_EQ(m.triangles.size(), 12u);
    auto near = [](double a, double b) { return std::abs(a - b) < 1e-9; };
    std::set<std::tuple<int, int, int>> corners;
    for (const Vec3& p : m.positions) {
        ASSERT_TRUE(near(p.x, 10) || near(p.x, 16)) << p.x;
        ASSERT_TRUE(near(p.y, 0) || near(p.y, 4)) << p.y;
        ASSERT_TRUE(near(p.z, -2) || near(p.z, 0)) << p.z;
        corners.insert({int(std::lround(p.x)), int(std::lround(p.y)), int(std::lround(p.z))});
    }
    EXPECT_EQ(corners.size(), 8u);
    // The face that faced +x now faces -z and lies at z = -2 (x = 1 scaled, rotated).
    int facing = 0;
    for (size_t i = 0; i < m.positions.size(); ++i) {
        EXPECT_NEAR(glm::length(m.normals[i]), 1.0, 1e-12);
        if (glm::length(m.normals[i] - Vec3(0, 0, -1)) < 1e-9) {
            ++facing;
            EXPECT_NEAR(m.positions[i].z, -2.0, 1e-9);
        }
    }
    EXPECT_EQ(facing, 4);
}

TEST(ParseScene, SphereStaysExactUnderUniformScale) {
    const Scene s = parse(R"([camera]
[[object]]
shape = "sphere"
center = [1, 2, 3]
radius = 2
scale = -3
rotate = [0, 0, 1, 90]
translate = [1, 0, 0]
)");
    ASSERT_TRUE(std::holds_alternative<Sphere>(s.objects[0].geometry));
    const Sphere& sp = std::get<Sphere>(s.objects[0].geometry);
    // (1, 2, 3) * -3 = (-3, -6, -9); 90 degrees about z: (x, y) -> (-y, x); + (1, 0, 0).
    EXPECT_NEAR(sp.center.x, 7.0, 1e-9);
    EXPECT_NEAR(sp.center.y, -3.0, 1e-9);
    EXPECT_NEAR(sp.center.z, -9.0, 1e-9);
    EXPECT_DOUBLE_EQ(sp.radius, 6.0);
}

TEST(ParseScene, SphereBecomesEllipsoidUnderNonUniformScale) {
    const Scene s = parse(R"([camera]
[[object]]
shape = "sphere"
radius = 1
scale = [1, 2, 1]
translate = [0, 5, 0]
segments = 16
)");
    ASSERT_TRUE(std::holds_alternative<TriangleMesh>(s.objects[0].geometry));
    const TriangleMesh& m = meshOf(s.objects[0]);
    ASSERT_EQ(m.normals.size(), m.positions.size());
    EXPECT_GT(m.triangles.size(), 100u);
    double maxY = -1e9;
    for (size_t i = 0; i < m.positions.size(); ++i) {
        const Vec3 p = m.positions[i] - Vec3(0, 5, 0);
        maxY = std::max(maxY, p.y);
        // On x^2 + (y/2)^2 + z^2 = 1, normal along the gradient (x, y/4, z).
        EXPECT_NEAR(p.x * p.x + p.y * p.y / 4 + p.z * p.z, 1.0, 1e-9);
        const Vec3 g = glm::normalize(Vec3(p.x, p.y / 4, p.z));
        EXPECT_NEAR(glm::dot(g, m.normals[i]), 1.0, 1e-9);
    }
    EXPECT_NEAR(maxY, 2.0, 1e-9);
}

TEST(ParseScene, RepeatFillsCountAndStep) {
    const Scene s = parse(R"([camera]
[[object]]
shape = "box"
repeat = { count = [2, 3, 4], step = [1.5, 0, 2] }
)");
    const Object& o = s.objects[0];
    EXPECT_EQ(o.repeatCount, (std::array<int, 3>{2, 3, 4}));
    EXPECT_EQ(o.repeatStep, Vec3(1.5, 0, 2));
    EXPECT_EQ(o.instances(), 24);
    EXPECT_EQ(o.instanceOffset(23), Vec3(1.5, 0, 6));
}

TEST(ParseScene, PlaneDiskCylinderConeDefaultsAndKeys) {
    const Scene s = parse(R"([camera]
[[object]]
shape = "plane"
center = [0, -1, 0]
size = [4, 6]
[[object]]
shape = "disk"
segments = 8
[[object]]
shape = "cylinder"
center = [0, 1, 0]
height = 3
radius = 0.5
segments = 12
[[object]]
shape = "cone"
)");
    const TriangleMesh& plane = meshOf(s.objects[0]);
    EXPECT_EQ(plane.triangles.size(), 2u);
    for (const Vec3& p : plane.positions) {
        EXPECT_EQ(p.y, -1.0);
        EXPECT_EQ(std::abs(p.x), 2.0);
        EXPECT_EQ(std::abs(p.z), 3.0);
    }
    EXPECT_EQ(meshOf(s.objects[1]).triangles.size(), 8u);
    const TriangleMesh& cyl = meshOf(s.objects[2]);
    EXPECT_EQ(cyl.triangles.size(), 12u * 4);  // two per side segment, one per cap segment
    for (const Vec3& p : cyl.positions) {
        EXPECT_TRUE(std::abs(p.y - 1.0) < 1e-12 || std::abs(p.y - 4.0) < 1e-12) << p.y;
        EXPECT_LE(std::hypot(p.x, p.z), 0.5 + 1e-12);
    }
    EXPECT_EQ(meshOf(s.objects[3]).triangles.size(), 64u * 2);  // default segments
}

// ---------------------------------------------------------------------------------
// Mesh files

TEST(ParseSceneMesh, LoadsObjAndPlyRelativeToTheSceneFile) {
    TempDir dir;
    fs::create_directories(dir.path / "models");
    dir.write("models/quad.obj", "v 0 0 0\nv 1 0 0\nv 1 0 -1\nv 0 0 -1\nf 1 2 3 4\n");
    dir.write("models/tet.ply", R"(ply
format ascii 1.0
element vertex 4
property float x
property float y
property float z
element face 4
property list uchar int vertex_indices
end_header
0 0 0
1 0 0
0 1 0
0 0 1
3 0 2 1
3 0 1 3
3 0 3 2
3 1 2 3
)");
    const fs::path scene = dir.write("s.toml", R"([camera]
[[object]]
shape = "mesh"
file = "models/quad.obj"
translate = [0, 2, 0]
[[object]]
shape = "mesh"
file = "models/tet.ply"
scale = 2
)");
    const Scene s = loadScene(scene);
    EXPECT_EQ(s.file, scene);
    const TriangleMesh& quad = meshOf(s.objects[0]);
    EXPECT_EQ(quad.triangles.size(), 2u);
    EXPECT_EQ(quad.positions.size(), 4u);
    ASSERT_EQ(quad.normals.size(), quad.positions.size());
    for (size_t i = 0; i < quad.positions.size(); ++i) {
        EXPECT_DOUBLE_EQ(quad.positions[i].y, 2.0);
        EXPECT_NEAR(std::abs(quad.normals[i].y), 1.0, 1e-6);
    }
    const TriangleMesh& tet = meshOf(s.objects[1]);
    EXPECT_EQ(tet.triangles.size(), 4u);
    double maxCoord = 0.0;
    for (const Vec3& p : tet.positions) maxCoord = std::max({maxCoord, p.x, p.y, p.z});
    EXPECT_DOUBLE_EQ(maxCoord, 2.0);
    ASSERT_EQ(tet.normals.size(), tet.positions.size());
    for (const Vec3& n : tet.normals) EXPECT_NEAR(glm::length(n), 1.0, 1e-6);
}

TEST(ParseSceneMesh, GltfNodeTransformsAreApplied) {
    TempDir dir;
    // One triangle (0,0,0) (1,0,0) (0,1,0) under a node moved by (0, 3, 0) and scaled 2.
    dir.write("tri.gltf", R"({
  "asset": {"version": "2.0"},
  "scene": 0,
  "scenes": [{"nodes": [0]}],
  "nodes": [{"mesh": 0, "translation": [0, 3, 0], "scale": [2, 2, 2]}],
  "meshes": [{"primitives": [{"attributes": {"POSITION": 0}, "indices": 1}]}],
  "buffers": [{"byteLength": 44, "uri":
    "data:application/octet-stream;base64,AAAAAAAAAAAAAAAAAACAPwAAAAAAAAAAAAAAAAAAgD8AAAAAAAABAAIAAAA="}],
  "bufferViews": [{"buffer": 0, "byteOffset": 0, "byteLength": 36},
                  {"buffer": 0, "byteOffset": 36, "byteLength": 6}],
  "accessors": [
    {"bufferView": 0, "componentType": 5126, "count": 3, "type": "VEC3",
     "min": [0, 0, 0], "max": [1, 1, 0]},
    {"bufferView": 1, "componentType": 5123, "count": 3, "type": "SCALAR"}]
})");
    const Scene s = parse("[camera]\n[[object]]\nshape = \"mesh\"\nfile = \"tri.gltf\"\n", dir.path);
    const TriangleMesh& m = meshOf(s.objects[0]);
    ASSERT_EQ(m.triangles.size(), 1u);
    ASSERT_EQ(m.positions.size(), 3u);
    std::set<std::tuple<double, double, double>> got;
    for (const Vec3& p : m.positions) got.insert({p.x, p.y, p.z});
    EXPECT_EQ(got, (std::set<std::tuple<double, double, double>>{
                       {0, 3, 0}, {2, 3, 0}, {0, 5, 0}}));
    for (const Vec3& n : m.normals) EXPECT_NEAR(std::abs(n.z), 1.0, 1e-6);
}

TEST(ParseSceneMesh, BadMeshFilesAreInputErrors) {
    TempDir dir;
    dir.write("nan.obj", "v nan 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n");
    dir.write("empty.obj", "# nothing here\n");
    dir.write("garbage.ply", "ply\nformat nonsense\n\x01\x02\x03");
    fs::create_directories(dir.path / "folder.obj");
    for (const char* name : {"nan.obj", "empty.obj", "garbage.ply", "folder.obj", "gone.obj"}) {
        const std::string text =
            std::string("[camera]\n[[object]]\nshape = \"mesh\"\nfile = \"") + name + "\"\n";
        try {
            parse(text, dir.path);
            ADD_FAILURE() << "no InputError for " << name;
        } catch (const InputError& e) {
            const std::string msg = e.what();
            EXPECT_NE(msg.find("scenes/t.toml:4: key 'object[0].file'"), std::string::npos)
                << msg;
            EXPECT_NE(msg.find(name), std::string::npos) << msg;
        }
    }
}

TEST(ParseSceneMesh, SharedModelsLoadWithTheirTriangleCounts) {
    const fs::path models = fs::path(CZ_SOURCE_DIR) / ".." / "shared" / "models";
    const std::pair<const char*, size_t> expected[] = {
        {"teapot.obj", 6320}, {"spot.obj", 5856}, {"stanford-bunny.obj", 69451}};
    int found = 0;
    for (const auto& [name, triangles] : expected) {
        if (!fs::exists(models / name)) continue;
        ++found;
        const Scene s = parse(std::string("[camera]\n[[object]]\nshape = \"mesh\"\nfile = \"") +
                                  name + "\"\n",
                              models);
        const TriangleMesh& m = meshOf(s.objects[0]);
        EXPECT_EQ(m.triangles.size(), triangles) << name;
        ASSERT_EQ(m.normals.size(), m.positions.size()) << name;
        for (const Vec3& n : m.normals) ASSERT_NEAR(glm::length(n), 1.0, 1e-5) << name;
    }
    if (found == 0) GTEST_SKIP() << "no shared models in " << models;
}

}  // namespace
}  // namespace cz
