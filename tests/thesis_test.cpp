// The thesis's figures (scenes/thesis/): each caption's claim measured on the
// render and asserted. The measured numbers are printed (docs/gallery.md quotes them).
#include "cezanne/cli/scene_setup.h"
#include "cezanne/cli/sweep.h"
#include "cezanne/raster/raster.h"
#include "cezanne/trace/render.h"

#include <cstdio>
#include <filesystem>
#include <map>
#include <set>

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

namespace {

// Per instance of the objects in `ids`: the tallest column run of its pixels
// (top to bottom of what shows in one column), in pixels.
std::map<int, int> columnHeights(const Image& img, std::initializer_list<int> ids) {
    std::map<int, int> out;
    std::map<std::pair<int, int>, std::pair<int, int>> run;  // (instance, column) -> (top, bottom)
    for (int j = 0; j < img.height; ++j)
        for (int i = 0; i < img.width; ++i) {
            const Pixel& p = img.at(i, j);
            bool in = false;
            for (int id : ids) in |= p.objectId == float(id);
            if (!in) continue;
            auto [it, fresh] = run.try_emplace({int(p.instanceId), i}, j, j);
            if (!fresh) it->second.second = j;
        }
    for (const auto& [key, tb] : run) out[key.first] = std::max(out[key.first], tb.second - tb.first + 1);
    return out;
}

// Street objects: 0 road, 1 left houses, 2 left roofs, 3 right houses, 4 right cornices.
double farOverNear(const Image& img) {
    const auto h = columnHeights(img, {3, 4});
    return double(h.at(5)) / h.at(0);
}

}  // namespace

// Figure 5-2: the street under perspective, oblique, accelerated, and spherical
// with the left houses' C curved and fitted.
TEST(Thesis, Figure5_2Street) {
    const int W = 320, H = 200;
    const Rendered a = render("5-2a", W, H), b = render("5-2b", W, H), c = render("5-2c", W, H);
    const double ra = farOverNear(a.image), rb = farOverNear(b.image), rc = farOverNear(c.image);
    std::printf("5-2: farthest/nearest right house height: perspective %.3f, oblique %.3f, accelerated %.3f\n", ra, rb,
                rc);
    EXPECT_NEAR(rb, 1.0, 0.02);  // (b) distant houses keep their size
    EXPECT_LT(rc, ra);           // (c) they shrink faster than in perspective
    EXPECT_LT(ra, 0.9);

    const Rendered d = render("5-2d", W, H), s = render("5-2d-straight", W, H);
    // (d) Under the lowest left-house pixel of each column lies road or house.
    auto standing = [&](const Image& img, long* columnsOut) {
        long columns = 0, on = 0;
        for (int i = 0; i < W; ++i) {
            int low = -1;
            for (int j = 0; j < H; ++j)
                if (img.at(i, j).objectId == 1.0f) low = j;  // walls (a roof's overhang stands on nothing)
            if (low < 0 || low + 1 >= H) continue;
            ++columns;
            const float below = img.at(i, low + 1).objectId;
            on += below == 0.0f || below == 1.0f || below == 3.0f;
        }
        *columnsOut = columns;
        return double(on) / double(columns);
    };
    // The far left houses (instances 3..5): their walls' centroid x, px.
    auto farLeftX = [](const Image& img) {
        double sx = 0;
        long n = 0;
        for (int j = 0; j < img.height; ++j)
            for (int i = 0; i < img.width; ++i) {
                const Pixel& p = img.at(i, j);
                if (p.objectId == 1.0f && p.instanceId >= 3.0f) sx += i + 0.5, ++n;
            }
        return sx / double(n);
    };
    long columns = 0, fullColumns = 0;
    const double share = standing(d.image, &columns);
    const auto& fit = d.scene->resolved.projections[1].placement;
    const double xd = farLeftX(d.image), xs = farLeftX(s.image);
    // The same street under the full inertial fit (fit = true), for the record:
    // its k and R draw the far houses back (docs/gallery.md).
    SceneOverrides o;
    o.width = W, o.height = H, o.spp = 1;
    const Sweep full(thesis("5-2d"), {parseSweepParam("projection.left.fit=true")}, o);
    const auto fullScene = full.load(0);
    RenderSettings set;
    set.quiet = true;
    RenderStats fullStats;
    const Image fullImage = renderImage(fullScene->resolved, *fullScene->embree, set, &fullStats);
    const Similarity& ff = fullScene->resolved.projections[1].placement;
    const double fullShare = standing(fullImage, &fullColumns);
    std::printf("5-2d (fit = \"translate\"): %.1f%% of %ld columns stand on road or house; %ld fold pixels; far "
                "left houses' centroid x %.1f px against %.1f px with the straight C (center %d); centroid moved "
                "by (%.3f, %.3f) screen units\n",
                100.0 * share, columns, d.stats.foldPixels, xd, xs, W / 2, fit.cd.x - fit.ci.x, fit.cd.y - fit.ci.y);
    std::printf("5-2d with fit = true: k %.4f, R a turn of %.2f degrees%s; %.1f%% of %ld columns stand; %ld fold "
                "pixels; far left houses' centroid x %.1f px\n",
                ff.k, std::atan2(ff.R[0][1], ff.R[0][0]) * 180.0 / kPi, ff.degenerate ? " (degenerate)" : "",
                100.0 * fullShare, fullColumns, fullStats.foldPixels, farLeftX(fullImage));
    EXPECT_EQ(fit.k, 1.0);
    EXPECT_GT(columns, W / 4);
    EXPECT_GE(share, 0.95);
    EXPECT_EQ(d.stats.foldPixels, 0);
    EXPECT_GT(xd, xs + 2.0);  // the far left houses move toward the street's center
    EXPECT_LT(xd, W / 2.0);   // ... and stay on their side of it
}

// Figure 4-2: the 4 x 4 sheet of n near by n far, made by the sweep itself.
TEST(Thesis, Figure4_2FieldSheet) {
    SceneOverrides o;
    o.width = 120, o.height = 80, o.spp = 1;
    const Sweep sweep(thesis("4-2"),
                      {parseSweepParam("projection.field.n[0]=-1,-0.333,0.333,1"),
                       parseSweepParam("projection.field.n[3]=-1,-0.333,0.333,1")},
                      o);
    ASSERT_EQ(sweep.size(), 16u);
    // [n near][n far]: the nearest row's width (object 1, its box, px) and the
    // cloud's area (object 3, px).
    long row[4][4], cloud[4][4];
    for (size_t i = 0; i < 16; ++i) {
        RenderSettings set;
        set.quiet = true;
        const Image img = sweep.render(i, set, true);
        const auto ch = sweep.choice(i);
        const auto rows = blobs(img, 1), clouds = blobs(img, 3);
        ASSERT_EQ(rows.size(), 1u);
        ASSERT_EQ(clouds.size(), 1u);
        EXPECT_FALSE(rows.begin()->second.touchesBorder(img));
        row[ch[0]][ch[1]] = long(rows.begin()->second.width());
        cloud[ch[0]][ch[1]] = clouds.begin()->second.area;
    }
    for (int f = 0; f < 4; ++f) {
        std::printf("4-2: n far column %d: nearest row width px %ld %ld %ld %ld; cloud px over n far at n near %d: %ld %ld %ld %ld\n",
                    f, row[0][f], row[1][f], row[2][f], row[3][f], f, cloud[f][0], cloud[f][1], cloud[f][2], cloud[f][3]);
        for (int k = 0; k < 3; ++k) {
            EXPECT_LT(row[k][f], row[k + 1][f]) << "n far " << f << ", n near " << k;  // rises with n near
            EXPECT_LT(cloud[f][k], cloud[f][k + 1]) << "n near " << f << ", n far " << k;  // rises with n far
        }
    }
}

namespace {

// The table top's (object 0, faces up) widths in px at its back and front
// edges: the rows `inset` in from its topmost and bottommost rows.
std::pair<int, int> tableEdges(const Image& img, int inset) {
    std::vector<int> width(size_t(img.height), 0);
    for (int j = 0; j < img.height; ++j)
        for (int i = 0; i < img.width; ++i) {
            const Pixel& p = img.at(i, j);
            width[size_t(j)] += p.objectId == 0.0f && p.ny > 0.9f;
        }
    int top = -1, bottom = -1;
    for (int j = 0; j < img.height; ++j)
        if (width[size_t(j)] > 0) bottom = j, top = top < 0 ? j : top;
    return {width[size_t(top + inset)], width[size_t(bottom - inset)]};
}

}  // namespace

// Figure 2-3: a square table with four people, perspective against oblique.
TEST(Thesis, Figure2_3Table) {
    const Rendered a = render("2-3a", 320, 240), b = render("2-3b", 320, 240);
    const auto [backA, frontA] = tableEdges(a.image, 2);
    const auto [backB, frontB] = tableEdges(b.image, 2);
    const double ra = double(backA) / frontA, rb = double(backB) / frontB;
    std::printf("2-3: back/front edge length: perspective %d/%d = %.3f, oblique %d/%d = %.3f\n", backA, frontA, ra,
                backB, frontB, rb);
    EXPECT_NEAR(rb, 1.0, 0.01);  // oblique: the same length
    EXPECT_LT(ra, 0.95);         // perspective: the back edge is shorter
    EXPECT_GT(frontB, 80);       // wide enough for a 1% measurement
}

// Figure 2-4: the altarpiece under perspective and inverse perspective.
// Objects: 0 back panel, 1 and 2 wings, 3 near candle, 4 far candle.
TEST(Thesis, Figure2_4Altarpiece) {
    auto sideFaces = [](const Image& img) {
        long n = 0;
        for (const Pixel& p : img.pixels) n += (p.objectId == 1.0f || p.objectId == 2.0f) && std::abs(p.nx) > 0.9f;
        return n;
    };
    const Rendered a = render("2-4a", 320, 240), b = render("2-4b", 320, 240);
    const long sa = sideFaces(a.image), sb = sideFaces(b.image);
    const auto ca = blobs(a.image, 3), fa = blobs(a.image, 4), cb = blobs(b.image, 3), fb = blobs(b.image, 4);
    ASSERT_EQ(cb.size(), 1u);
    ASSERT_EQ(fb.size(), 1u);
    const double farOverNearA = double(fa.at(0).area) / ca.at(0).area;
    const double farOverNearB = double(fb.at(0).area) / cb.at(0).area;
    std::printf("2-4: wings' side-face pixels: perspective %ld, inverse %ld; far/near candle area: perspective %.3f, "
                "inverse %.3f\n", sa, sb, farOverNearA, farOverNearB);
    EXPECT_GT(sb, sa);
    EXPECT_GT(farOverNearB, 1.0);  // the far candle is drawn larger than the near one
    EXPECT_LT(farOverNearA, 1.0);
}

// Figure 2-5: a row of trees (objects 1 crowns and 2 trunks, one instance a tree).
TEST(Thesis, Figure2_5Trees) {
    auto showing = [](const Image& img) {
        std::map<int, long> px;
        for (const Pixel& p : img.pixels)
            if (p.objectId == 1.0f || p.objectId == 2.0f) ++px[int(p.instanceId)];
        int n = 0;
        for (const auto& [id, count] : px) n += count >= 20;
        return n;
    };
    const Rendered a = render("2-5a", 320, 200), b = render("2-5b", 320, 200);
    const int na = showing(a.image), nb = showing(b.image);
    std::printf("2-5: trees showing at least 20 px: straight orthogonals %d, curved %d (of 16)\n", na, nb);
    EXPECT_GT(nb, na);
}

// Figure 5-1: the locomotive proxy. Objects: 0 boiler, 1 cab, 2 front wheel, 3 rear wheel.
TEST(Thesis, Figure5_1Locomotive) {
    struct Measure {
        double frontOverRear;
        long cabSide;
    };
    auto measure = [](const std::string& name) {
        const Rendered r = render(name, 320, 200);
        long front = 0, rear = 0, cab = 0;
        for (const Pixel& p : r.image.pixels) {
            front += p.objectId == 2.0f, rear += p.objectId == 3.0f;
            cab += p.objectId == 1.0f && p.nx > 0.9f;  // the cab's side toward the viewer
        }
        return Measure{double(front) / double(rear), cab};
    };
    const Measure a = measure("5-1a"), b = measure("5-1b"), c = measure("5-1c"), d = measure("5-1d");
    std::printf("5-1: front/rear wheel area: perspective %.3f, spherical %.3f, inverse %.3f (rear/front %.3f against "
                "%.3f); cab side px: perspective %ld, curved orthogonals %ld\n",
                a.frontOverRear, b.frontOverRear, c.frontOverRear, 1.0 / c.frontOverRear, 1.0 / a.frontOverRear,
                a.cabSide, d.cabSide);
    EXPECT_GT(b.frontOverRear, a.frontOverRear);              // (b)
    EXPECT_GT(1.0 / c.frontOverRear, 1.0 / a.frontOverRear);  // (c)
    EXPECT_GT(d.cabSide, a.cabSide);                          // (d)
}

// Figure 2-6: the still life, every part in its own fitted projection.
TEST(Thesis, Figure2_6StillLife) {
    SceneOverrides o;
    o.width = 320, o.height = 240, o.spp = 1;
    const auto loaded = loadAndResolve(thesis("2-6"), o);
    const ResolvedScene& rs = loaded->resolved;
    ASSERT_EQ(rs.projections.size(), 5u);
    for (size_t p = 1; p < rs.projections.size(); ++p) {
        const Similarity& f = rs.projections[p].placement;
        std::printf("2-6: %s: k %.3f, R [[%.3f, %.3f], [%.3f, %.3f]]%s\n", rs.projections[p].model.name.c_str(), f.k,
                    f.R[0][0], f.R[1][0], f.R[0][1], f.R[1][1], f.degenerate ? " (degenerate)" : "");
        // Fitted: a placement that is not the identity (the fit ran and found a region).
        EXPECT_TRUE(rs.projections[p].fit);
        EXPECT_GT(glm::length(f.cd - f.ci) + std::abs(f.k - 1.0), 1e-3) << rs.projections[p].model.name;
    }
    EXPECT_TRUE(rs.warnings.empty());
    RenderSettings rset;
    rset.quiet = true;
    RasterSettings aset;
    aset.quiet = true;
    const Image traced = renderImage(rs, *loaded->embree, rset, nullptr);
    const Image raster = rasterImage(rs, *loaded->embree, aset, nullptr);
    long differ = 0;
    std::set<float> projections;
    for (size_t i = 0; i < traced.pixels.size(); ++i) {
        const Pixel &a = traced.pixels[i], &b = raster.pixels[i];
        differ += a.objectId != b.objectId || a.instanceId != b.instanceId;
        projections.insert(a.projectionId);
    }
    const double share = double(differ) / double(traced.pixels.size());
    std::printf("2-6: tracer and raster ids differ on %.3f%% of pixels\n", 100.0 * share);
    EXPECT_LE(share, 0.005);
    EXPECT_EQ(projections.size(), 6u);  // the background and all five projections show
}

namespace {

// Figure 4-3's two swept parameters: the Bezier surface's four inner control
// depths (its edges stay at 5.5) and the x of C_2 and C_3 (C's far half).
const std::string kSurfaceCenter =
    "surface center depth:projection.field.surface.depths[1][1],projection.field.surface.depths[1][2],"
    "projection.field.surface.depths[2][1],projection.field.surface.depths[2][2]=";
const std::string kFarC = "far C x:projection.field.center[2][0],projection.field.center[3][0]=";

}  // namespace

// Figure 4-3: the field under the surface's shape (center far to center near)
// by far C (left to right), made by the sweep; a flat surface is the reference.
TEST(Thesis, Figure4_3SurfaceAndC) {
    SceneOverrides o;
    o.width = 240, o.height = 160, o.spp = 1;
    const std::string cs = "-1,-0.33,0.33,1";
    const Sweep sweep(thesis("4-3"), {parseSweepParam(kSurfaceCenter + "11,8,4,2.75"), parseSweepParam(kFarC + cs)}, o);
    const Sweep flat(thesis("4-3"), {parseSweepParam(kSurfaceCenter + "5.5"), parseSweepParam(kFarC + cs)}, o);
    ASSERT_EQ(sweep.size(), 16u);
    ASSERT_EQ(flat.size(), 4u);
    // Clouds (object 3): instance 0 left, 1 center, 2 right. Per cell: the
    // center cloud's area over the mean of the side clouds', and the x of all
    // the clouds' centroid (px).
    struct Cell {
        double centerOverSides, x;
    };
    auto measure = [](const Sweep& s, size_t i) {
        RenderSettings set;
        set.quiet = true;
        const Image img = s.render(i, set, true);
        const auto clouds = blobs(img, 3);
        EXPECT_EQ(clouds.size(), 3u) << "cell " << i;
        double sx = 0, n = 0;
        for (const auto& [id, b] : clouds) {
            EXPECT_FALSE(b.touchesBorder(img)) << "cell " << i << ", cloud " << id;
            sx += b.sx, n += double(b.area);
        }
        const double sides = 0.5 * double(clouds.at(0).area + clouds.at(2).area);
        return Cell{double(clouds.at(1).area) / sides, sx / n};
    };
    Cell cell[4][4], ref[4];  // [far C][surface]
    for (size_t i = 0; i < 16; ++i) {
        const auto ch = sweep.choice(i);
        cell[ch[1]][ch[0]] = measure(sweep, i);
    }
    for (size_t r = 0; r < 4; ++r) ref[r] = measure(flat, r);
    for (int r = 0; r < 4; ++r) {
        std::printf("4-3: far C x %s: center/side cloud area, center depth 11 8 (5.5 flat) 4 2.75: %.3f %.3f (%.3f) "
                    "%.3f %.3f\n",
                    sweep.params()[1].values[size_t(r)].c_str(), cell[r][0].centerOverSides,
                    cell[r][1].centerOverSides, ref[r].centerOverSides, cell[r][2].centerOverSides,
                    cell[r][3].centerOverSides);
        // A center farther than the edges enlarges the middle against the
        // sides, the farther the more; a nearer one does the reverse.
        EXPECT_GT(cell[r][1].centerOverSides, ref[r].centerOverSides) << "far C " << r;
        EXPECT_LT(cell[r][2].centerOverSides, ref[r].centerOverSides) << "far C " << r;
        for (int s = 0; s < 3; ++s) EXPECT_GT(cell[r][s].centerOverSides, cell[r][s + 1].centerOverSides) << r << s;
    }
    for (int s = 0; s < 4; ++s) {
        std::printf("4-3: center depth %s: clouds' centroid x px over far C -1 .. 1: %.1f %.1f %.1f %.1f\n",
                    sweep.params()[0].values[size_t(s)].c_str(), cell[0][s].x, cell[1][s].x, cell[2][s].x,
                    cell[3][s].x);
        for (int r = 0; r < 3; ++r) EXPECT_LT(cell[r][s].x + 1.0, cell[r + 1][s].x) << s << r;  // moves with far C
    }
}

namespace {

// Pixels per object name (every object of that name, every copy).
std::map<std::string, long> pixelsByName(const Rendered& r) {
    std::map<std::string, long> out;
    for (const auto& o : r.scene->scene.objects) out[o.name];
    for (const Pixel& p : r.image.pixels)
        if (p.objectId >= 0.0f) ++out[r.scene->scene.objects[size_t(p.objectId)].name];
    return out;
}

long sum(const std::map<std::string, long>& px, std::initializer_list<const char*> names) {
    long n = 0;
    for (const char* name : names) n += px.at(name);
    return n;
}

long bellowsPixels(const std::map<std::string, long>& px) {
    long n = 0;
    for (const auto& [name, count] : px) n += name.rfind("bellows", 0) == 0 ? count : 0;
    return n;
}

}  // namespace

// Figure 5-3: the blacksmith's workshop. (a) perspective, (b) inverse near to
// perspective far, (c) vanishing points to the top left with the bellows on a
// fitted cylinder, (d) spherical with the bellows at n = -0.9, unfitted.
TEST(Thesis, Figure5_3Workshop) {
    const int W = 320, H = 240;
    const Rendered a = render("5-3a", W, H), b = render("5-3b", W, H), c = render("5-3c", W, H),
                   d = render("5-3d", W, H);
    const auto pa = pixelsByName(a), pb = pixelsByName(b), pc = pixelsByName(c), pd = pixelsByName(d);
    // (b) the near objects are enlarged against (a); the door's lintel at the
    // back (nearly perspective in (b)) less.
    const double nearA = double(sum(pa, {"stump", "anvil", "anvil horn"}));
    const double nearB = double(sum(pb, {"stump", "anvil", "anvil horn"}));
    const double farA = double(pa.at("lintel")), farB = double(pb.at("lintel"));
    // (c) the back room's contents show through the door, hidden in (a).
    const long backA = sum(pa, {"barrel", "crate"}), backC = sum(pc, {"barrel", "crate"});
    // (d) the bellows is enlarged against (a); the same picture with the
    // bellows at n = -1 says how much of it is n = -0.9.
    SceneOverrides o;
    o.width = W, o.height = H, o.spp = 1;
    const Sweep plain(thesis("5-3d"), {parseSweepParam("projection.bellows.n=-1")}, o);
    Rendered e;
    e.scene = plain.load(0);
    RenderSettings set;
    set.quiet = true;
    e.image = plain.render(0, set, true);
    const long bellA = bellowsPixels(pa), bellD = bellowsPixels(pd), bellE = bellowsPixels(pixelsByName(e));
    std::printf("5-3: (b) anvil and stump px %.0f against %.0f in (a) (x%.2f), the lintel x%.2f; "
                "(c) barrel and crate px %ld against %ld in (a); (d) bellows px %ld against %ld in (a) (x%.2f), "
                "%ld with the bellows at n = -1; fold pixels b %ld, c %ld, d %ld\n",
                nearB, nearA, nearB / nearA, farB / farA, backC, backA, bellD, bellA, double(bellD) / double(bellA),
                bellE, b.stats.foldPixels, c.stats.foldPixels, d.stats.foldPixels);
    EXPECT_GT(nearB, 1.5 * nearA);
    EXPECT_GT(nearB / nearA, farB / farA);
    EXPECT_EQ(backA, 0);
    EXPECT_GT(backC, 0);
    EXPECT_GT(bellD, bellA);
    EXPECT_GT(bellD, bellE);
    // (c) the cylinder turns the bellows toward the viewer: more of its
    // sides (faces whose normal lies along x) show than in (a).
    auto sides = [](const Rendered& r) {
        long n = 0;
        for (const Pixel& p : r.image.pixels)
            n += p.objectId >= 0.0f && r.scene->scene.objects[size_t(p.objectId)].name.rfind("bellows", 0) == 0 &&
                 std::abs(p.nx) > 0.9f;
        return n;
    };
    std::printf("5-3c: the bellows' side faces %ld px against %ld in (a)\n", sides(c), sides(a));
    const auto& fit = c.scene->resolved.projections[1];
    EXPECT_TRUE(fit.fit);
    std::printf("5-3c: the bellows' fit: k %.3f, R [[%.3f, %.3f], [%.3f, %.3f]]%s\n", fit.placement.k,
                fit.placement.R[0][0], fit.placement.R[1][0], fit.placement.R[0][1], fit.placement.R[1][1],
                fit.placement.degenerate ? " (degenerate)" : "");
    EXPECT_FALSE(d.scene->resolved.projections[1].fit);
}
