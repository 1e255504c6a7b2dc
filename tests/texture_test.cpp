// Textures: UVs of the shapes, spheres and mesh files, the pixel footprint along
// the warped ray against finite differences of the projection, the footprint
// study's ordering on a small case, one-line errors for bad textures, and the same
// bytes at 1 and 2 threads.
#include "cezanne/common/error.h"
#include "cezanne/image/exr.h"
#include "cezanne/image/oiio_plugin.h"
#include "cezanne/raster/raster.h"
#include "cezanne/raster/tessellate.h"
#include "cezanne/scene/parse.h"
#include "cezanne/scene/resolve.h"
#include "cezanne/scene/shapes.h"
#include "cezanne/texture/footprint.h"
#include "cezanne/texture/texture.h"
#include "cezanne/trace/embree_scene.h"
#include "cezanne/trace/render.h"
#include "test_dir.h"

#include <gtest/gtest.h>
#include <tbb/global_control.h>

#include <cstring>
#include <filesystem>
#include <fstream>

#include <unistd.h>

using namespace cz;

namespace {

std::filesystem::path tempDir() { return testDir("texture-test"); }

// A checkerboard of `checks` x `checks` black and white squares, `size` pixels.
std::filesystem::path checkerPng(int size, int checks) {
    const auto path = tempDir() / ("checker-" + std::to_string(size) + "-" + std::to_string(checks) + ".png");
    if (std::filesystem::exists(path)) return path;
    Image img(size, size);
    for (int j = 0; j < size; ++j)
        for (int i = 0; i < size; ++i) {
            const float v = float(((i * checks / size) + (j * checks / size)) % 2);
            Pixel& p = img.at(i, j);
            p.r = p.g = p.b = v;
            p.a = 1.0f;
        }
    writePng(path, img);
    return path;
}

// A checkerboard floor seen at a grazing angle, lit by ambient light only (so the
// colour is the texture's), under `projection`.
std::string floorScene(const std::string& projection, int width, int height, int spp) {
    return "[image]\nwidth = " + std::to_string(width) + "\nheight = " + std::to_string(height) +
           "\nspp = " + std::to_string(spp) +
           "\nbackground = [0.5, 0.5, 0.5]\n"
           "[camera]\neye = [0, 1, 6]\nlook_at = [0, 0, 0]\nfov = 50\n"
           "[[material]]\nname = \"checker\"\ntexture = \"" + checkerPng(256, 2).string() +
           "\"\nuv_scale = [40, 40]\n"
           "[[light]]\ntype = \"ambient\"\ncolor = [1, 1, 1]\n"
           "[[object]]\nshape = \"plane\"\nsize = [40, 40]\nmaterial = \"checker\"\n"
           "[[projection]]\nname = \"p\"\n" + projection + "\n";
}

Image renderScene(const std::string& toml, FootprintMode mode, uint64_t seed = 0) {
    const Scene scene = parseScene(toml, "test.toml", ".");
    const ResolvedScene rs = resolveScene(scene);
    const EmbreeScene es(rs);
    RenderSettings settings;
    settings.quiet = true;
    settings.footprint = mode;
    settings.seed = seed;
    return renderImage(rs, es, settings, nullptr);
}

double rmse(const Image& a, const Image& b) {
    double sum = 0.0;
    for (size_t k = 0; k < a.pixels.size(); ++k) {
        const Pixel &p = a.pixels[k], &q = b.pixels[k];
        sum += (p.r - q.r) * (p.r - q.r) + (p.g - q.g) * (p.g - q.g) + (p.b - q.b) * (p.b - q.b);
    }
    return std::sqrt(sum / (3.0 * double(a.pixels.size())));
}

const char* kProjections[] = {
    "preset = \"perspective\"",
    "preset = \"spherical\"",
    "preset = \"inverse\"",
    "n = [1, 0, -1, -1]",
    "n = 1\nsurface = { kind = \"bezier\", depths = [[8, 8, 8, 8], [8, 5, 5, 8], [8, 5, 5, 8], [8, 8, 8, 8]] }",
};

}  // namespace

TEST(Texture, ShapeUvsFollowTheConvention) {
    const TriangleMesh plane = makePlane(Vec3(0), Vec2(2, 4));
    ASSERT_EQ(plane.uvs.size(), plane.positions.size());
    for (size_t k = 0; k < plane.positions.size(); ++k) {
        // u along +x, v along -z, [0, 1] across.
        EXPECT_NEAR(plane.uvs[k].x, plane.positions[k].x / 2.0 + 0.5, 1e-12);
        EXPECT_NEAR(plane.uvs[k].y, -plane.positions[k].z / 4.0 + 0.5, 1e-12);
    }
    for (const TriangleMesh& m : {makeBox(Vec3(-1), Vec3(1)), makeCylinder(Vec3(0), 1, 2, 12), makeCone(Vec3(0), 1, 2, 12),
                                  makeDisk(Vec3(0), 1, 12), makeUvSphere(Vec3(0), 1, 12)}) {
        ASSERT_EQ(m.uvs.size(), m.positions.size());
        for (const Vec2& uv : m.uvs) {
            EXPECT_GE(uv.x, 0.0);
            EXPECT_LE(uv.x, 1.0);
            EXPECT_GE(uv.y, 0.0);
            EXPECT_LE(uv.y, 1.0);
        }
    }
    // The exact sphere's UVs are the tessellated one's, away from the seam and poles.
    const TriangleMesh s = makeUvSphere(Vec3(0), 2.0, 16);
    const CameraFrame cam;  // world = eye up to the z flip of forward
    int checked = 0;
    for (size_t k = 0; k < s.positions.size(); ++k) {
        if (s.uvs[k].x <= 0.0 || s.uvs[k].x >= 1.0 || s.uvs[k].y <= 0.0 || s.uvs[k].y >= 1.0) continue;
        const SurfaceUv su = sphereUv(cam.directionToEye(s.normals[k]), 2.0, cam);
        EXPECT_NEAR(su.uv.x, s.uvs[k].x, 1e-9);
        EXPECT_NEAR(su.uv.y, s.uvs[k].y, 1e-9);
        ++checked;
    }
    EXPECT_GT(checked, 50);
}

// The UV gradients predict the UV at nearby surface points.
TEST(Texture, UvGradientsMatchDifferences) {
    TriangleMesh m;
    m.positions = {Vec3(0, 0, 0), Vec3(2, 0.5, 0), Vec3(0.3, 1.5, 1)};
    m.uvs = {Vec2(0.1, 0.2), Vec2(0.9, 0.3), Vec2(0.2, 0.8)};
    m.triangles = {{0, 1, 2}};
    const CameraFrame cam;
    const SurfaceUv a = meshUv(m, 0, 0.2, 0.3, cam), b = meshUv(m, 0, 0.25, 0.33, cam);
    const Vec3 pa = cam.directionToEye(0.5 * m.positions[0] + 0.2 * m.positions[1] + 0.3 * m.positions[2]);
    const Vec3 pb = cam.directionToEye(0.42 * m.positions[0] + 0.25 * m.positions[1] + 0.33 * m.positions[2]);
    EXPECT_NEAR(b.uv.x - a.uv.x, glm::dot(a.gradU, pb - pa), 1e-12);
    EXPECT_NEAR(b.uv.y - a.uv.y, glm::dot(a.gradV, pb - pa), 1e-12);
    // On a sphere: a small step along the surface.
    const Vec3 n0 = glm::normalize(Vec3(0.3, 0.4, -0.8)), n1 = glm::normalize(n0 + Vec3(1e-4, -2e-4, 0.5e-4));
    const SurfaceUv s0 = sphereUv(n0, 3.0, cam), s1 = sphereUv(n1, 3.0, cam);
    const Vec3 dp = 3.0 * (n1 - n0);
    EXPECT_NEAR(s1.uv.x - s0.uv.x, glm::dot(s0.gradU, dp), 1e-7);
    EXPECT_NEAR(s1.uv.y - s0.uv.y, glm::dot(s0.gradV, dp), 1e-7);
}

// pixelGradient is the derivative of the pixel an eye point lands on (the
// rasterizer's ScreenMap), for straight and bent rays, fitted or not.
TEST(Texture, PixelGradientMatchesFiniteDifferences) {
    for (const char* proj : kProjections) {
        const Scene scene = parseScene(floorScene(proj, 64, 48, 1), "test.toml", ".");
        const ResolvedScene rs = resolveScene(scene);
        for (const ResolvedProjection& rp : rs.projections) {
            const ScreenMap map{&rp.model, rp.placement, rs.window, rs.width, rs.height};
            const PixelMetric metric(rs.window, rs.width, rs.height);
            for (const Vec3 p : {Vec3(0.3, -0.8, 4.0), Vec3(-1.2, -1.0, 9.0), Vec3(0.1, -0.9, 6.0)}) {
                const auto g = pixelGradient(rp.model, rp.placement, metric, p);
                for (int axis = 0; axis < 3; ++axis) {
                    Vec3 h(0.0);
                    h[axis] = 1e-5 * p.z;
                    const Vec2 d = (map.pixel(p + h) - map.pixel(p - h)) / (2.0 * h[axis]);
                    const double scale = glm::length(g[0]) + glm::length(g[1]);
                    EXPECT_NEAR(g[0][axis], d.x, 1e-5 * scale) << proj << " axis " << axis;
                    EXPECT_NEAR(g[1][axis], d.y, 1e-5 * scale) << proj << " axis " << axis;
                }
            }
        }
    }
}

// The tangent-plane point the derivatives give lands one pixel over, to first order.
TEST(Texture, PointDerivativesStepOnePixel) {
    const Scene scene = parseScene(floorScene(kProjections[3], 64, 48, 1), "test.toml", ".");
    const ResolvedScene rs = resolveScene(scene);
    const ResolvedProjection& rp = rs.projections[0];
    const PixelMetric metric(rs.window, rs.width, rs.height);
    const Vec3 p(0.4, -0.9, 5.0), n = glm::normalize(Vec3(0.1, 1.0, 0.2));
    const auto g = pixelGradient(rp.model, rp.placement, metric, p);
    Vec3 dx, dy;
    pointDerivatives(g, n, &dx, &dy);
    EXPECT_NEAR(glm::dot(g[0], dx), 1.0, 1e-9);
    EXPECT_NEAR(glm::dot(g[1], dx), 0.0, 1e-9);
    EXPECT_NEAR(glm::dot(g[0], dy), 0.0, 1e-9);
    EXPECT_NEAR(glm::dot(g[1], dy), 1.0, 1e-9);
    EXPECT_NEAR(glm::dot(n, dx), 0.0, 1e-12);
    EXPECT_NEAR(glm::dot(n, dy), 0.0, 1e-12);
    // Edge-on: no footprint rather than an infinite one.
    pointDerivatives({Vec3(1, 0, 0), Vec3(0, 1, 0)}, Vec3(1, 0, 0), &dx, &dy);
    EXPECT_EQ(dx, Vec3(0.0));
}

// Under the perspective preset the pinhole camera is the projection: the same footprint.
TEST(Texture, PinholeIsTheTrueFootprintUnderPerspective) {
    const Scene scene = parseScene(floorScene(kProjections[0], 64, 48, 1), "test.toml", ".");
    const ResolvedScene rs = resolveScene(scene);
    const Footprints t(rs, FootprintMode::True), pin(rs, FootprintMode::Pinhole);
    ShadePoint a{Vec3(0.3, -0.9, 5.0), Vec3(0, 1, 0), Vec3(0, 0, 1), 0}, b = a;
    SurfaceUv su;
    su.gradU = Vec3(0.1, 0, 0), su.gradV = Vec3(0, 0, -0.1);
    t.fill(a, su, 0);
    pin.fill(b, su, 0);
    EXPECT_GT(glm::length(a.duvdx), 0.0);
    EXPECT_NEAR(glm::length(a.duvdx - b.duvdx), 0.0, 1e-9 * glm::length(a.duvdx));
    EXPECT_NEAR(glm::length(a.duvdy - b.duvdy), 0.0, 1e-9 * glm::length(a.duvdy));
}

// The footprint study on a small case: at 1 spp the true footprint is nearer the
// supersampled unfiltered reference than the pinhole footprint and than none, on
// projections whose rays are not straight.
TEST(Texture, TrueFootprintHasTheLowestError) {
    const int W = 48, H = 36;
    for (const char* proj : {kProjections[1], kProjections[2], kProjections[3], kProjections[4]}) {
        const Image ref = renderScene(floorScene(proj, W, H, 256), FootprintMode::None, 7);
        const double t = rmse(renderScene(floorScene(proj, W, H, 1), FootprintMode::True), ref);
        const double pin = rmse(renderScene(floorScene(proj, W, H, 1), FootprintMode::Pinhole), ref);
        const double none = rmse(renderScene(floorScene(proj, W, H, 1), FootprintMode::None), ref);
        EXPECT_LT(t, pin) << proj;
        EXPECT_LT(t, none) << proj;
    }
}

// Every channel of the image, made linear: a flat-coloured texture under white
// ambient light renders as its linear colour (the PNG holds it sRGB-encoded).
TEST(Texture, ColourIsDecodedToLinearRgb) {
    const Vec3 colour(0.2, 0.6, 0.05);
    const auto path = tempDir() / "flat.png";
    Image img(8, 8);
    for (Pixel& p : img.pixels) p.r = float(colour.r), p.g = float(colour.g), p.b = float(colour.b), p.a = 1.0f;
    writePng(path, img);
    const std::string toml = "[image]\nwidth = 8\nheight = 6\n[camera]\n"
                             "[[material]]\nname = \"m\"\ntexture = \"" + path.string() + "\"\n"
                             "[[light]]\ntype = \"ambient\"\ncolor = [1, 1, 1]\n"
                             "[[object]]\nshape = \"sphere\"\ncenter = [0, 0, -3]\nradius = 2\nmaterial = \"m\"\n";
    const Image out = renderScene(toml, FootprintMode::True);
    const Pixel& p = out.at(4, 3);
    EXPECT_NEAR(p.r, colour.r, 0.01);
    EXPECT_NEAR(p.g, colour.g, 0.01);
    EXPECT_NEAR(p.b, colour.b, 0.01);
}

TEST(Texture, MissingTextureIsOneLineError) {
    const std::string toml = "[camera]\n[[material]]\nname = \"m\"\ntexture = \"no-such.png\"\n";
    try {
        parseScene(toml, "s.toml", tempDir());
        FAIL() << "no error";
    } catch (const InputError& e) {
        const std::string msg = e.what();
        EXPECT_NE(msg.find("s.toml:4"), std::string::npos) << msg;
        EXPECT_NE(msg.find("material[0].texture"), std::string::npos) << msg;
        EXPECT_NE(msg.find("not found"), std::string::npos) << msg;
        EXPECT_EQ(msg.find('\n'), std::string::npos) << msg;
    }
}

TEST(Texture, UndecodableTextureIsInputError) {
    const auto bad = tempDir() / "junk.png";
    std::ofstream(bad) << "not a png at all";
    const std::string toml = "[camera]\n[[material]]\nname = \"m\"\ntexture = \"junk.png\"\n"
                             "[[object]]\nshape = \"sphere\"\nmaterial = \"m\"\ncenter = [0, 0, -3]\n";
    const Scene scene = parseScene(toml, "s.toml", tempDir());
    try {
        TextureSet textures(scene);
        FAIL() << "no error";
    } catch (const InputError& e) {
        const std::string msg = e.what();
        EXPECT_NE(msg.find("s.toml:4"), std::string::npos) << msg;
        EXPECT_NE(msg.find("material[0].texture"), std::string::npos) << msg;
        EXPECT_EQ(msg.find('\n'), std::string::npos) << msg;
    }
}

// A texture whose decoding would pass the memory limit is refused from its header.
TEST(Texture, TextureOverTheMemoryLimitIsRefused) {
    const std::string toml = "[limits]\nmax_memory_gb = 0.000002\n[image]\nwidth = 1\nheight = 1\n[camera]\n"
                             "[[material]]\nname = \"m\"\ntexture = \"" + checkerPng(256, 2).string() + "\"\n";
    const Scene scene = parseScene(toml, "s.toml", ".");
    try {
        TextureSet textures(scene);
        FAIL() << "no error";
    } catch (const InputError& e) {
        const std::string msg = e.what();
        EXPECT_NE(msg.find("material[0].texture"), std::string::npos) << msg;
        EXPECT_NE(msg.find("256 x 256"), std::string::npos) << msg;
        EXPECT_NE(msg.find("max_memory_gb"), std::string::npos) << msg;
    }
}

// OBJ UVs and its MTL's texture reach the object when the scene names no material
// and asks for the file's (file_material = true); without it the object is grey.
TEST(Texture, MeshFileUvsAndMaterial) {
    const auto dir = tempDir();
    std::filesystem::copy_file(checkerPng(64, 2), dir / "tex.png", std::filesystem::copy_options::overwrite_existing);
    std::ofstream(dir / "quad.mtl") << "newmtl skin\nKd 0.2 0.4 0.6\nmap_Kd tex.png\n";
    std::ofstream(dir / "quad.obj") << "mtllib quad.mtl\nv 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\n"
                                       "vt 0 0\nvt 1 0\nvt 1 1\nvt 0 1\nusemtl skin\nf 1/1 2/2 3/3 4/4\n";
    const Scene grey = parseScene("[camera]\n[[object]]\nname = \"q\"\nshape = \"mesh\"\nfile = \"quad.obj\"\n", "s.toml", dir);
    EXPECT_EQ(grey.objects[0].material, -1);
    EXPECT_TRUE(grey.materials.empty());
    const Scene scene = parseScene("[camera]\n[[object]]\nname = \"q\"\nshape = \"mesh\"\nfile = \"quad.obj\"\n"
                                   "file_material = true\n", "s.toml", dir);
    const Object& obj = scene.objects[0];
    const TriangleMesh& m = std::get<TriangleMesh>(obj.geometry);
    ASSERT_EQ(m.uvs.size(), m.positions.size());
    for (size_t k = 0; k < m.positions.size(); ++k) {
        EXPECT_NEAR(m.uvs[k].x, m.positions[k].x, 1e-6);
        EXPECT_NEAR(m.uvs[k].y, m.positions[k].y, 1e-6);
    }
    ASSERT_GE(obj.material, 0);
    EXPECT_EQ(std::filesystem::weakly_canonical(scene.materials[size_t(obj.material)].texture),
              std::filesystem::weakly_canonical(dir / "tex.png"));
    // A scene material wins.
    const Scene own = parseScene("[camera]\n[[material]]\nname = \"red\"\ncolor = [1, 0, 0]\n"
                                 "[[object]]\nshape = \"mesh\"\nfile = \"quad.obj\"\nmaterial = \"red\"\n",
                                 "s.toml", dir);
    EXPECT_EQ(own.materials.size(), 1u);
    EXPECT_TRUE(own.materials[0].texture.empty());
}

// The rasterizer fills its samples' UVs and footprints through the same function:
// the same textured picture as the tracer's, and not the untextured one.
TEST(Texture, RasterAgreesWithTracer) {
    const std::string toml = floorScene(kProjections[3], 64, 48, 1);
    const Scene scene = parseScene(toml, "test.toml", ".");
    const ResolvedScene rs = resolveScene(scene);
    const EmbreeScene es(rs);
    RenderSettings rset;
    rset.quiet = true;
    RasterSettings aset;
    aset.quiet = true;
    const Image traced = renderImage(rs, es, rset, nullptr);
    const Image drawn = rasterImage(rs, es, aset, nullptr);
    Scene flatScene = scene;
    flatScene.materials[0].texture.clear();
    const ResolvedScene frs = resolveScene(flatScene);
    const EmbreeScene fes(frs);
    const Image flat = renderImage(frs, fes, rset, nullptr);
    const double agree = rmse(traced, drawn), differ = rmse(traced, flat);
    EXPECT_LT(agree, 0.02);
    EXPECT_GT(differ, 5.0 * agree);
}

// OpenImageIO is loaded by scenes with a texture only (ctest runs each test in a
// process of its own; where another test loaded it before, there is nothing to see).
TEST(Texture, PluginLoadedOnlyForTextures) {
    if (oiioLoaded()) GTEST_SKIP() << "the plugin was loaded by an earlier test in this process";
    std::string toml = floorScene(kProjections[1], 16, 12, 1);
    const size_t at = toml.find("texture = ");
    toml.erase(at, toml.find('\n', at) - at);
    renderScene(toml, FootprintMode::True);
    EXPECT_FALSE(oiioLoaded());
    renderScene(floorScene(kProjections[1], 16, 12, 1), FootprintMode::True);
    EXPECT_TRUE(oiioLoaded());
}

TEST(Texture, DeterministicAcrossThreads) {
    const std::string toml = floorScene(kProjections[3], 40, 30, 2);
    Image a, b;
    {
        tbb::global_control one(tbb::global_control::max_allowed_parallelism, 1);
        a = renderScene(toml, FootprintMode::True);
    }
    {
        tbb::global_control two(tbb::global_control::max_allowed_parallelism, 2);
        b = renderScene(toml, FootprintMode::True);
    }
    ASSERT_EQ(a.pixels.size(), b.pixels.size());
    EXPECT_EQ(0, std::memcmp(a.pixels.data(), b.pixels.data(), a.pixels.size() * sizeof(Pixel)));
    // And the texture is there: not one flat colour.
    float lo = 1e9f, hi = -1e9f;
    for (const Pixel& p : a.pixels) lo = std::min(lo, p.g), hi = std::max(hi, p.g);
    EXPECT_GT(hi - lo, 0.1f);
}
