// Inertial fitting and subset compositing (docs/fitting.md): identity for identical
// projections, a known rotation and scale recovered, the isotropic path, depth
// order across subsets with `layer` as the override, and empty subsets.
#include "cezanne/composite/fit.h"
#include "cezanne/scene/parse.h"
#include "cezanne/raster/raster.h"
#include "cezanne/trace/render.h"

#include <filesystem>
#include <fstream>
#include <unistd.h>

#include <gtest/gtest.h>

using namespace cz;

namespace {

struct Setup {
    Scene scene;
    ResolvedScene rs;
    std::unique_ptr<EmbreeScene> es;
};

std::unique_ptr<Setup> setup(const std::string& toml) {
    auto s = std::make_unique<Setup>();
    s->scene = parseScene(toml, "fit.toml", ".");
    s->rs = resolveScene(s->scene);
    s->es = std::make_unique<EmbreeScene>(s->rs);
    fitProjections(s->rs, *s->es);
    return s;
}

const char* kCamera = "[image]\nwidth = 80\nheight = 60\n[camera]\neye = [0, 0, 0]\nlook_at = [0, 0, -6]\nfov = 50\n";

// A filled L shape, rotated by `angle` and scaled by `scale` about `center`, as
// covered cells of size `cell`.
Region lShape(double angle, double scale, Vec2 center, double cell) {
    Region r;
    r.cell = {cell, cell};
    const double c = std::cos(angle), s = std::sin(angle);
    for (double y = -3.0; y <= 3.0; y += cell)
        for (double x = -3.0; x <= 3.0; x += cell) {
            // Inverse-map the cell center into the unrotated, unscaled shape.
            const double u = (c * x + s * y) / scale, v = (-s * x + c * y) / scale;
            const bool in = (u >= -1.0 && u <= 1.2 && v >= -0.6 && v <= -0.2) ||
                            (u >= -1.0 && u <= -0.6 && v >= -0.6 && v <= 0.8);
            if (in) r.points.push_back(center + Vec2(x, y));
        }
    return r;
}

}  // namespace

TEST(Fit, IdenticalProjectionsGiveIdentity) {
    auto s = setup(std::string(kCamera) +
                   "[[object]]\nshape = \"box\"\nmin = [-2, -0.5, -7]\nmax = [1, 0.2, -6]\n"
                   "[[object]]\nshape = \"box\"\nmin = [0.5, -1, -5]\nmax = [1.5, 1.5, -4]\nprojection = \"b\"\n"
                   "[[projection]]\nname = \"a\"\npreset = \"perspective\"\n"
                   "[[projection]]\nname = \"b\"\npreset = \"perspective\"\n");
    const Similarity& f = s->rs.projections[1].placement;
    EXPECT_NEAR(glm::length(f.ci - f.cd), 0.0, 1e-6);
    EXPECT_NEAR(f.k, 1.0, 1e-6);
    EXPECT_NEAR(f.R[0][0], 1.0, 1e-6);
    EXPECT_NEAR(f.R[1][0], 0.0, 1e-6);
    EXPECT_FALSE(f.degenerate);
}

// p_i's image is p_d's rotated by 20 degrees and scaled by 1/1.3: the fit
// recovers R = rotation by -20 degrees and k = 1.3.
TEST(Fit, RecoversKnownRotationAndScale) {
    const double angle = 20.0 * kPi / 180.0, scale = 1.0 / 1.3;
    const Region target = lShape(0.0, 1.0, Vec2(0.4, -0.2), 0.004);
    const Region source = lShape(angle, scale, Vec2(-1.0, 0.5), 0.004);
    const Similarity f = fitRegions(regionMoments(source), regionMoments(target));
    ASSERT_FALSE(f.degenerate);
    const double got = std::atan2(f.R[0][1], f.R[0][0]);
    EXPECT_NEAR(got * 180.0 / kPi, -20.0, 0.5);
    EXPECT_NEAR(f.k / 1.3, 1.0, 0.005);
    // The similarity maps the source centroid onto the target's.
    EXPECT_NEAR(glm::length(f.apply(f.ci) - f.cd), 0.0, 1e-12);
    EXPECT_NEAR(glm::length(f.invert(f.apply(Vec2(0.3, 0.7))) - Vec2(0.3, 0.7)), 0.0, 1e-12);
}

TEST(Fit, WelzlCircleIsExact) {
    const Circle c = smallestEnclosingCircle({Vec2(0, 0), Vec2(2, 0), Vec2(1, 0.2), Vec2(1, -0.3), Vec2(0.5, 0.5)});
    EXPECT_NEAR(c.center.x, 1.0, 1e-12);
    EXPECT_NEAR(c.center.y, 0.0, 1e-12);
    EXPECT_NEAR(c.radius, 1.0, 1e-12);
    const Circle t = smallestEnclosingCircle({Vec2(0, 0), Vec2(1, 0), Vec2(0.5, 0.9)});
    EXPECT_NEAR(glm::length(t.center - Vec2(0, 0)), t.radius, 1e-12);
    EXPECT_NEAR(glm::length(t.center - Vec2(0.5, 0.9)), t.radius, 1e-12);
}

// One sphere on the axis images as a disk under both projections: no unique
// axes, R stays the identity, and the render says so.
TEST(Fit, IsotropicSubsetIsDegenerate) {
    auto s = setup(std::string(kCamera) +
                   "[[object]]\nshape = \"box\"\nmin = [-2, -2, -9]\nmax = [2, -1.5, -8]\n"
                   "[[object]]\nshape = \"sphere\"\ncenter = [0, 0, -5]\nradius = 1\nprojection = \"ball\"\n"
                   "[[projection]]\nname = \"main\"\n"
                   "[[projection]]\nname = \"ball\"\npreset = \"spherical\"\nn = -0.5\n");
    const Similarity& f = s->rs.projections[1].placement;
    EXPECT_TRUE(f.degenerate);
    EXPECT_EQ(f.R, Mat2(1.0));
    bool warned = false;
    for (const auto& w : s->rs.warnings) warned |= w.find("isotropic") != std::string::npos;
    EXPECT_TRUE(warned);
}

// An object of p_1 nearer the eye hides one of p_d, whatever the order of the
// subsets; a higher `layer` reverses that.
TEST(Fit, DepthCompositingAndLayer) {
    auto centerId = [](const std::string& projections, bool nearIsSecond) {
        const std::string objects =
            std::string("[[object]]\nname = \"far\"\nshape = \"sphere\"\ncenter = [0, 0, -8]\nradius = 1.5\nprojection = \"") +
            (nearIsSecond ? "pd" : "p1") + "\"\n"
            "[[object]]\nname = \"near\"\nshape = \"sphere\"\ncenter = [0, 0, -4]\nradius = 0.5\nprojection = \"" +
            (nearIsSecond ? "p1" : "pd") + "\"\n";
        auto s = setup(std::string(kCamera) + objects + projections);
        RenderSettings set;
        set.quiet = true;
        const Image img = renderImage(s->rs, *s->es, set, nullptr);
        return std::pair<float, float>(img.at(40, 30).objectId, img.at(40, 30).projectionId);
    };
    const std::string pdFirst = "[[projection]]\nname = \"pd\"\n[[projection]]\nname = \"p1\"\nfit = false\n";
    const std::string p1First = "[[projection]]\nname = \"p1\"\n[[projection]]\nname = \"pd\"\nfit = false\n";
    EXPECT_EQ(centerId(pdFirst, true).first, 1.0f);   // "near" (object 1) wins in p1
    EXPECT_EQ(centerId(pdFirst, true).second, 1.0f);
    EXPECT_EQ(centerId(p1First, true).first, 1.0f);   // same with p1 listed first
    EXPECT_EQ(centerId(pdFirst, false).first, 1.0f);  // and with near in pd
    // A higher layer on the far sphere's projection draws it over.
    const std::string layered = "[[projection]]\nname = \"pd\"\nlayer = 1\n[[projection]]\nname = \"p1\"\nfit = false\n";
    EXPECT_EQ(centerId(layered, true).first, 0.0f);
}

// A projection with no objects is a warning, not a crash, and renders.
TEST(Fit, EmptySubsetIsNotACrash) {
    auto s = setup(std::string(kCamera) +
                   "[[object]]\nshape = \"sphere\"\ncenter = [0, 0, -5]\nradius = 1\n"
                   "[[projection]]\nname = \"main\"\n[[projection]]\nname = \"unused\"\npreset = \"inverse\"\n");
    bool warned = false;
    for (const auto& w : s->rs.warnings) warned |= w.find("unused") != std::string::npos;
    EXPECT_TRUE(warned);
    RenderSettings set;
    set.quiet = true;
    RenderStats st;
    const Image img = renderImage(s->rs, *s->es, set, &st);
    EXPECT_GT(st.hits, 100);
    EXPECT_EQ(img.at(40, 30).objectId, 0.0f);
}

// On the multi-projection scenes, the ray tracer and the forward-warp raster
// (which applies the same fitted placement) agree: id mismatch <= 1%.
TEST(Fit, RenderAgreesWithRasterOnMultiProjectionScenes) {
    for (const char* name : {"workshop.toml", "workshop-unfitted.toml", "street.toml"}) {
        Scene scene = loadScene(std::filesystem::path(CZ_SOURCE_DIR) / "scenes" / name);
        scene.image.width = 96;
        scene.image.height = 72;
        scene.image.spp = 1;
        ResolvedScene rs = resolveScene(scene);
        const EmbreeScene es(rs);
        fitProjections(rs, es);
        RenderSettings rset;
        rset.quiet = true;
        RasterSettings aset;
        aset.quiet = true;
        const Image traced = renderImage(rs, es, rset, nullptr);
        const Image raster = rasterImage(rs, es, aset, nullptr);
        int differ = 0, fromSecond = 0;
        for (size_t i = 0; i < traced.pixels.size(); ++i) {
            const Pixel &a = traced.pixels[i], &b = raster.pixels[i];
            differ += a.objectId != b.objectId || a.instanceId != b.instanceId;
            fromSecond += a.projectionId == 1.0f;
        }
        EXPECT_LE(double(differ) / traced.pixels.size(), 0.01) << name;
        EXPECT_GT(fromSecond, 20) << name;  // the second subset is in the picture
    }
}

// ---------------------------------------------------------------------------
// The fitted region is cropped by the window (and its fit_margin), the manual
// controls and fit = "translate", and the degenerate and empty cases.

namespace {

// The centroid (screen units) of the pixels of projection `p` in an unfitted
// render of `rs` over `window`, at `width` x `height` pixels.
Vec2 renderedCentroid(const Setup& s, int p, const Window& window, int width, int height, long* count = nullptr) {
    ResolvedScene rs = s.rs;
    for (auto& rp : rs.projections) rp.placement = Similarity{};
    rs.window = window, rs.width = width, rs.height = height, rs.spp = 1;
    RenderSettings set;
    set.quiet = true;
    set.shade = false;
    const Image img = renderImage(rs, *s.es, set, nullptr);
    Vec2 sum(0.0);
    long n = 0;
    for (int j = 0; j < height; ++j)
        for (int i = 0; i < width; ++i)
            if (img.at(i, j).projectionId == float(p)) sum += window.screenPoint(i + 0.5, j + 0.5, width, height), ++n;
    if (count) *count = n;
    return n ? sum / double(n) : Vec2(0.0);
}

// A sphere half outside the window's right edge, in a projection identical to
// the default one, plus `extra` keys on that projection.
std::string halfOutside(const std::string& extra) {
    return std::string(kCamera) +
           "[[object]]\nshape = \"box\"\nmin = [-2, -2, -9]\nmax = [-1, -1.5, -8]\n"
           "[[object]]\nshape = \"sphere\"\ncenter = [3.3, 0.3, -6]\nradius = 1.2\nprojection = \"b\"\n"
           "[[projection]]\nname = \"a\"\n[[projection]]\nname = \"b\"\n" + extra;
}

double pixelSize(const ResolvedScene& rs) { return (rs.window.xmax - rs.window.xmin) / rs.width; }

}  // namespace

// The sphere's visible part is what is fitted: both centroids are the centroid
// of its pixels inside the window (the whole disk's lies at the window's edge,
// where the old uncropped fit put them), and a fit_margin of 0.5 takes in the
// part of the disk inside the window enlarged by half its size a side.
TEST(Fit, RegionIsCroppedByTheWindowAndItsMargin) {
    auto s = setup(halfOutside(""));
    const Similarity& f = s->rs.projections[1].placement;
    const Window& win = s->rs.window;
    const Vec2 seen = renderedCentroid(*s, 1, win, 320, 240);
    const double px = pixelSize(s->rs);
    EXPECT_LT(f.cd.x, win.xmax - 0.05 * (win.xmax - win.xmin));
    EXPECT_NEAR(f.cd.x, seen.x, px);
    EXPECT_NEAR(f.cd.y, seen.y, px);
    EXPECT_NEAR(glm::length(f.ci - f.cd), 0.0, 1e-9);  // the same projection: the same region
    EXPECT_NEAR(f.k, 1.0, 1e-9);

    auto m = setup(halfOutside("fit_margin = 0.5\n"));
    const Similarity& g = m->rs.projections[1].placement;
    const Window wide = fitCanvas(win, 0.5);
    EXPECT_NEAR(wide.xmax - wide.xmin, 2.0 * (win.xmax - win.xmin), 1e-12);
    const Vec2 seenWide = renderedCentroid(*m, 1, wide, 640, 480);
    EXPECT_GT(g.cd.x, f.cd.x + 2.0 * px);  // more of the disk, to the right
    EXPECT_NEAR(g.cd.x, seenWide.x, px);
    EXPECT_NEAR(g.cd.y, seenWide.y, px);
    EXPECT_EQ(m->rs.projections[1].fitControls.margin, 0.5);
}

// fit_offset adds to c_d, fit_rotate multiplies R, fit_scale multiplies k, on
// top of the inertial fit; fit = "translate" keeps R = I and k = 1 and the
// centroids of the inertial fit.
TEST(Fit, ManualControlsAndTranslateMode) {
    const std::string scene = std::string(kCamera) +
        "[[object]]\nshape = \"box\"\nmin = [-2, -2, -9]\nmax = [-1, -1.5, -8]\n"
        "[[object]]\nshape = \"box\"\nmin = [-1.5, -0.8, -7]\nmax = [1.8, 0.1, -5]\nprojection = \"b\"\n"
        "[[projection]]\nname = \"a\"\n[[projection]]\nname = \"b\"\npreset = \"oblique\"\n";
    auto plain = setup(scene);
    const Similarity& f = plain->rs.projections[1].placement;
    ASSERT_FALSE(f.degenerate);
    EXPECT_GT(std::abs(f.k - 1.0), 0.01);  // oblique against perspective: a real fit to adjust

    auto manual = setup(scene + "fit_offset = [0.25, -0.5]\nfit_rotate = 30\nfit_scale = 1.5\n");
    const Similarity& g = manual->rs.projections[1].placement;
    EXPECT_NEAR(g.cd.x, f.cd.x + 0.25, 1e-12);
    EXPECT_NEAR(g.cd.y, f.cd.y - 0.5, 1e-12);
    EXPECT_NEAR(glm::length(g.ci - f.ci), 0.0, 1e-12);
    EXPECT_NEAR(g.k, 1.5 * f.k, 1e-12);
    const Mat2 expect = rotation(30.0) * f.R;
    for (int a = 0; a < 2; ++a)
        for (int b = 0; b < 2; ++b) EXPECT_NEAR(g.R[a][b], expect[a][b], 1e-12);
    // rotation() is counter-clockwise: the x axis turns toward +y.
    EXPECT_NEAR((rotation(90.0) * Vec2(1.0, 0.0)).y, 1.0, 1e-12);
    // The adjusted placement still maps c_i onto the (moved) c_d.
    EXPECT_NEAR(glm::length(g.apply(g.ci) - (f.cd + Vec2(0.25, -0.5))), 0.0, 1e-12);

    auto translate = setup(scene + "fit = \"translate\"\n");
    const ResolvedProjection& tp = translate->rs.projections[1];
    EXPECT_TRUE(tp.fit);
    EXPECT_TRUE(tp.fitControls.translateOnly);
    EXPECT_EQ(tp.placement.R, Mat2(1.0));
    EXPECT_EQ(tp.placement.k, 1.0);
    EXPECT_FALSE(tp.placement.degenerate);
    EXPECT_NEAR(glm::length(tp.placement.ci - f.ci), 0.0, 1e-12);
    EXPECT_NEAR(glm::length(tp.placement.cd - f.cd), 0.0, 1e-12);
    EXPECT_GT(glm::length(tp.placement.cd - tp.placement.ci), 0.01);  // it does move
}

// A nearly isotropic region (a sphere a little off the axis) drops the
// rotation only: k is the circles' ratio and c_d is the visible
// region's centroid, as in a non-degenerate fit.
TEST(Fit, DegenerateKeepsTranslationAndScale) {
    auto s = setup(std::string(kCamera) +
                   "[[object]]\nshape = \"box\"\nmin = [-2, -2, -9]\nmax = [2, -1.5, -8]\n"
                   "[[object]]\nshape = \"sphere\"\ncenter = [-0.3, 0.2, -5]\nradius = 1\nprojection = \"ball\"\n"
                   "[[projection]]\nname = \"main\"\n"
                   "[[projection]]\nname = \"ball\"\npreset = \"spherical\"\nn = -0.5\nfit_rotate = 0\n");
    const Similarity& f = s->rs.projections[1].placement;
    ASSERT_TRUE(f.degenerate);
    EXPECT_EQ(f.R, Mat2(1.0));
    EXPECT_GT(std::abs(f.k - 1.0), 0.05);  // the scale still applies
    const Vec2 seen = renderedCentroid(*s, 1, s->rs.window, 320, 240);
    EXPECT_NEAR(f.cd.x, seen.x, pixelSize(s->rs));
    EXPECT_NEAR(f.cd.y, seen.y, pixelSize(s->rs));
    EXPECT_GT(glm::length(f.cd - f.ci), 0.01);  // and the translation
    bool warned = false;
    for (const auto& w : s->rs.warnings) warned |= w.find("isotropic") != std::string::npos;
    EXPECT_TRUE(warned);
}

// A subset wholly outside the window under its own projection (skewed 18
// screen units to the right) has an empty region: the identity, with a warning
// (the old fit, on the whole image, fitted it).
TEST(Fit, EmptyRegionGivesIdentity) {
    auto s = setup(std::string(kCamera) +
                   "[[object]]\nshape = \"sphere\"\ncenter = [0, 0, -6]\nradius = 1\n"
                   "[[object]]\nshape = \"sphere\"\ncenter = [0, 0, -6]\nradius = 0.5\nprojection = \"away\"\n"
                   "[[projection]]\nname = \"main\"\n"
                   "[[projection]]\nname = \"away\"\nskew = [3, 0, 1]\nskew_pivot = 0\n");
    const Similarity& f = s->rs.projections[1].placement;
    EXPECT_EQ(f.k, 1.0);
    EXPECT_EQ(f.R, Mat2(1.0));
    EXPECT_EQ(f.ci, Vec2(0.0));
    EXPECT_EQ(f.cd, Vec2(0.0));
    bool warned = false;
    for (const auto& w : s->rs.warnings) warned |= w.find("covers nothing inside the window") != std::string::npos;
    EXPECT_TRUE(warned);
}

// Each fit key is checked: type, finiteness and range, one line naming it.
TEST(Fit, BadFitKeysAreInputErrors) {
    const std::string base = std::string(kCamera) + "[[object]]\nshape = \"sphere\"\n"
                             "[[projection]]\nname = \"a\"\n[[projection]]\nname = \"b\"\n";
    const std::pair<const char*, const char*> cases[] = {
        {"fit = \"rotate\"\n", "projection[1].fit"},
        {"fit = 1\n", "projection[1].fit"},
        {"fit_margin = -0.1\n", "projection[1].fit_margin"},
        {"fit_margin = 100\n", "projection[1].fit_margin"},
        {"fit_margin = nan\n", "projection[1].fit_margin"},
        {"fit_offset = [1]\n", "projection[1].fit_offset"},
        {"fit_offset = [1, inf]\n", "projection[1].fit_offset"},
        {"fit_offset = 0.5\n", "projection[1].fit_offset"},
        {"fit_rotate = \"90\"\n", "projection[1].fit_rotate"},
        {"fit_rotate = inf\n", "projection[1].fit_rotate"},
        {"fit_scale = 0\n", "projection[1].fit_scale"},
        {"fit_scale = -2\n", "projection[1].fit_scale"},
        {"fit_scale = [1, 2]\n", "projection[1].fit_scale"},
    };
    for (const auto& [keys, key] : cases) {
        try {
            parseScene(base + keys, "bad.toml", ".");
            ADD_FAILURE() << "accepted: " << keys;
        } catch (const InputError& e) {
            const std::string what = e.what();
            EXPECT_NE(what.find(key), std::string::npos) << what;
            EXPECT_NE(what.find("bad.toml:"), std::string::npos) << what;
            EXPECT_EQ(what.find('\n'), std::string::npos) << what;
        }
    }
    // Manual keys where nothing is fitted are warned about, not applied.
    const Scene off = parseScene(base + "fit = false\nfit_scale = 2\n", "off.toml", ".");
    bool warned = false;
    for (const auto& w : off.warnings) warned |= w.find("fit = false") != std::string::npos;
    EXPECT_TRUE(warned);
}

// check --json reports every projection's fit with the mode and the controls,
// and the isotropic warning.
TEST(Fit, CheckJsonReportsTheFit) {
    const auto dir = std::filesystem::temp_directory_path() / ("cz_fit_json_" + std::to_string(::getpid()));
    std::filesystem::create_directories(dir);
    const auto scene = dir / "s.toml";
    {
        std::ofstream out(scene);
        out << kCamera
            << "[[object]]\nshape = \"box\"\nmin = [-2, -2, -9]\nmax = [2, -1.5, -8]\n"
               "[[object]]\nshape = \"sphere\"\ncenter = [0, 0, -5]\nradius = 1\nprojection = \"ball\"\n"
               "[[projection]]\nname = \"main\"\n"
               "[[projection]]\nname = \"ball\"\npreset = \"spherical\"\nn = -0.5\n"
               "fit_margin = 0.25\nfit_offset = [0.1, 0.2]\nfit_rotate = 15\nfit_scale = 0.8\n";
    }
    const auto json = dir / "s.json";
    const std::string cmd = std::string(CZ_BINARY) + " check --json " + scene.string() + " > " + json.string();
    ASSERT_EQ(std::system(cmd.c_str()), 0);
    std::ifstream in(json);
    const std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    for (const char* key : {"\"mode\": \"inertial\"", "\"margin\": 0.25", "\"rotate\": 15.0", "\"scale\": 0.8",
                            "\"degenerate\": true", "\"offset\": [", "nearly isotropic"})
        EXPECT_NE(text.find(key), std::string::npos) << key;
    std::filesystem::remove_all(dir);
}

// projection_groups splits a mesh by OBJ group (and, for names that are not
// groups, by material): groups "left" and "right" share the material "wall",
// so only a group key can tell them apart.
TEST(Fit, ProjectionGroupsSplitAMeshByGroupAndMaterial) {
    const std::filesystem::path models = std::filesystem::path(CZ_SOURCE_DIR) / "scenes" / "models";
    const std::string head = std::string(kCamera) +
        "[[projection]]\nname = \"main\"\n[[projection]]\nname = \"b\"\nfit = false\n"
        "[[projection]]\nname = \"c\"\nfit = false\n"
        "[[object]]\nname = \"ball\"\nshape = \"sphere\"\ncenter = [0, -2, -9]\nradius = 0.3\n"
        "[[object]]\nname = \"houses\"\nshape = \"mesh\"\nfile = \"two-houses.obj\"\ntranslate = [0, -0.8, -6]\n";
    const Scene s = parseScene(head + "projection_groups = { right = \"b\", tile = \"c\" }\n"
                               "[[object]]\nname = \"last\"\nshape = \"sphere\"\ncenter = [2, 2, -9]\nradius = 0.2\n",
                               "groups.toml", models);
    // The file's objects keep their indices; the parts follow them.
    ASSERT_EQ(s.objects.size(), 5u);
    EXPECT_EQ(s.objects[1].name, "houses");
    EXPECT_EQ(s.objects[2].name, "last");
    EXPECT_EQ(s.objects[3].name, "houses:b");
    EXPECT_EQ(s.objects[4].name, "houses:c");
    const int want[5] = {0, 0, 0, 1, 2};
    for (size_t i = 0; i < 5; ++i) EXPECT_EQ(s.objects[i].projection, want[i]) << i;
    auto mesh = [&](size_t i) { return std::get<TriangleMesh>(s.objects[i].geometry); };
    EXPECT_EQ(mesh(1).triangles.size(), 12u);  // left
    EXPECT_EQ(mesh(3).triangles.size(), 12u);  // right
    EXPECT_EQ(mesh(4).triangles.size(), 12u);  // roof
    for (const Vec3& p : mesh(1).positions) EXPECT_LT(p.x, 0.0);  // left box only
    for (const Vec3& p : mesh(3).positions) EXPECT_GT(p.x, 0.0);
    for (const Vec3& p : mesh(4).positions) EXPECT_GT(p.y, 0.6);

    // Rendered, each part's pixels carry its projection.
    ResolvedScene rs = resolveScene(s);
    EmbreeScene es(rs);
    RenderSettings set;
    set.quiet = true;
    const Image img = renderImage(rs, es, set, nullptr);
    long seen[3] = {0, 0, 0};
    const std::pair<float, float> partOf[3] = {{1.0f, 0.0f}, {3.0f, 1.0f}, {4.0f, 2.0f}};
    for (int j = 0; j < img.height; ++j)
        for (int i = 0; i < img.width; ++i)
            for (size_t k = 0; k < 3; ++k) {
                if (img.at(i, j).objectId != partOf[k].first) continue;
                EXPECT_EQ(img.at(i, j).projectionId, partOf[k].second);
                ++seen[k];
            }
    for (long n : seen) EXPECT_GT(n, 20);

    // Unknown names and projections are errors naming the key.
    for (const auto& [groups, what] : std::initializer_list<std::pair<const char*, const char*>>{
             {"projection_groups = { chimney = \"b\" }\n", "projection_groups.\"chimney\""},
             {"projection_groups = { left = \"nope\" }\n", "projection_groups.\"left\""},
             {"projection_groups = { left = 3 }\n", "projection_groups.\"left\""},
             {"projection_groups = \"left\"\n", "projection_groups"}}) {
        try {
            parseScene(head + groups, "groups.toml", models);
            ADD_FAILURE() << "accepted: " << groups;
        } catch (const InputError& e) {
            EXPECT_NE(std::string(e.what()).find(what), std::string::npos) << e.what();
            EXPECT_NE(std::string(e.what()).find("groups.toml:"), std::string::npos) << e.what();
        }
    }
    try {
        parseScene(std::string(kCamera) + "[[object]]\nshape = \"box\"\nprojection_groups = { a = \"b\" }\n", "g.toml", ".");
        ADD_FAILURE() << "projection_groups accepted on a box";
    } catch (const InputError& e) {
        EXPECT_NE(std::string(e.what()).find("object[0].projection_groups"), std::string::npos) << e.what();
    }
}

// A subset wider and taller than the window: every cell of its region lies
// inside the window, on all four sides (the fine grid runs past the top and
// the right: at 99 cells across, 60/80 x 99 = 74.25 rows become 75, the top
// row's centers a quarter cell above the window), and the region covers it.
TEST(Fit, RegionStaysInsideTheWindow) {
    const std::string scene = std::string(kCamera) +
                              "[[object]]\nshape = \"box\"\nmin = [-40, -30, -9]\nmax = [40, 30, -8]\n"
                              "[[object]]\nshape = \"box\"\nmin = [-40, -30, -9]\nmax = [40, 30, -8]\n"
                              "projection = \"b\"\n[[projection]]\nname = \"a\"\n[[projection]]\nname = \"b\"\n"
                              "preset = \"spherical\"\n";
    auto s = setup(scene);
    const Window& w = s->rs.window;
    const Region r = imageSubset(s->rs, *s->es, 1, s->rs.projections[1].model, w, 99, 0.0);
    ASSERT_FALSE(r.points.empty());
    Vec2 lo(1e300), hi(-1e300);
    for (const Vec2& p : r.points) lo = glm::min(lo, p), hi = glm::max(hi, p);
    EXPECT_GE(lo.x, w.xmin);
    EXPECT_LE(hi.x, w.xmax);
    EXPECT_GE(lo.y, w.ymin);
    EXPECT_LE(hi.y, w.ymax);
    // Covered to within a cell of each edge.
    EXPECT_LT(lo.x - w.xmin, r.cell.x);
    EXPECT_LT(w.xmax - hi.x, r.cell.x);
    EXPECT_LT(lo.y - w.ymin, r.cell.y);
    EXPECT_LT(w.ymax - hi.y, r.cell.y);
}
