// The thesis's figures (scenes/thesis/): each caption's claim measured on the
// render and asserted. The measured numbers are printed (docs/gallery.md quotes them).
#include "cezanne/cli/scene_setup.h"
#include "cezanne/trace/render.h"

#include <cstdio>
#include <filesystem>
#include <map>

#include <gtest/gtest.h>

using namespace cz;

namespace {

std::filesystem::path thesis(const std::string& name) {
    return std::filesystem::path(CZ_SOURCE_DIR) / "scenes" / "thesis" / (name + ".toml");
}

struct Rendered {
    std::unique_ptr<LoadedScene> scene;
    Image image;
    RenderStats stats;
};

Rendered render(const std::string& name, int width, int height, int spp = 1) {
    Rendered r;
    SceneOverrides o;
    o.width = width, o.height = height, o.spp = spp;
    r.scene = loadAndResolve(thesis(name), o);
    RenderSettings set;
    set.quiet = true;
    r.image = renderImage(r.scene->resolved, *r.scene->embree, set, &r.stats);
    return r;
}

// The pixels of one (object, instance): area, box, centroid and major axis.
struct Blob {
    long area = 0;
    int i0 = 1 << 30, i1 = -1, j0 = 1 << 30, j1 = -1;
    double sx = 0, sy = 0, sxx = 0, syy = 0, sxy = 0;
    double width() const { return i1 - i0 + 1; }
    double height() const { return j1 - j0 + 1; }
    Vec2 centroid() const { return Vec2(sx, sy) / double(area); }
    Vec2 majorAxis() const {  // image axes (x right, y down)
        const Vec2 c = centroid();
        const double xx = sxx / area - c.x * c.x, yy = syy / area - c.y * c.y, xy = sxy / area - c.x * c.y;
        const double a = 0.5 * std::atan2(2.0 * xy, xx - yy);
        return Vec2(std::cos(a), std::sin(a));
    }
    bool touchesBorder(const Image& img) const { return i0 == 0 || j0 == 0 || i1 == img.width - 1 || j1 == img.height - 1; }
};

std::map<int, Blob> blobs(const Image& img, int objectId) {
    std::map<int, Blob> out;
    for (int j = 0; j < img.height; ++j)
        for (int i = 0; i < img.width; ++i) {
            const Pixel& p = img.at(i, j);
            if (p.objectId != float(objectId)) continue;
            Blob& b = out[int(p.instanceId)];
            ++b.area;
            b.i0 = std::min(b.i0, i), b.i1 = std::max(b.i1, i), b.j0 = std::min(b.j0, j), b.j1 = std::max(b.j1, j);
            const double x = i + 0.5, y = j + 0.5;
            b.sx += x, b.sy += y, b.sxx += x * x, b.syy += y * y, b.sxy += x * y;
        }
    return out;
}

}  // namespace

// Figure 2-2: a 5 x 5 grid of spheres (instance ix + 5 iy, iy = 0 at the bottom).
TEST(Thesis, Figure2_2SphereGrid) {
    constexpr int kCenter = 12, kCorner = 24, kRight = 14, kTop = 22;
    const Rendered b = render("2-2b", 200, 200);
    auto sb = blobs(b.image, 0);
    ASSERT_EQ(sb.size(), 25u);
    const double ratio = double(sb[kCorner].area) / sb[kCenter].area;
    const Vec2 out = glm::normalize(sb[kCorner].centroid() - sb[kCenter].centroid());
    const double along = std::abs(glm::dot(sb[kCorner].majorAxis(), out));
    std::printf("2-2b: corner/center area %.3f, |cos| of long axis to the outward direction %.4f\n", ratio, along);
    EXPECT_GE(ratio, 1.3);
    EXPECT_GT(along, 0.98);

    const Rendered c = render("2-2c", 200, 200);
    auto sc = blobs(c.image, 0);
    ASSERT_EQ(sc.size(), 25u);
    double worst = 0.0;
    for (auto& [id, blob] : sc)
        if (id != kCenter) worst = std::max(worst, double(blob.area) / sc[kCenter].area);
    std::printf("2-2c: largest peripheral/center area %.3f\n", worst);
    EXPECT_LE(worst, 1.0);

    const Rendered d = render("2-2d", 200, 200);
    auto sd = blobs(d.image, 0);
    ASSERT_EQ(sd.size(), 25u);
    const Blob& right = sd[kRight];
    const Blob& top = sd[kTop];
    std::printf("2-2d: right-edge sphere width/height %.3f, top-edge sphere height/width %.3f\n",
                right.width() / right.height(), top.height() / top.width());
    EXPECT_FALSE(right.touchesBorder(d.image));
    EXPECT_FALSE(top.touchesBorder(d.image));
    EXPECT_LE(right.width(), right.height());
    EXPECT_GT(top.height(), top.width());
}
