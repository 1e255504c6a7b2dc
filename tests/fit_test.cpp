// Inertial fitting and subset compositing (SPEC 7): identity for identical
// projections, a known rotation and scale recovered, the isotropic path, depth
// order across subsets with `layer` as the override, and empty subsets.
#include "cezanne/composite/fit.h"
#include "cezanne/scene/parse.h"
#include "cezanne/raster/raster.h"
#include "cezanne/trace/render.h"

#include <filesystem>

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
