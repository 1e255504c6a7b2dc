// The occupancy grid (trace/occupancy.h): a box it calls empty holds no geometry.
#include "cezanne/trace/occupancy.h"

#include <gtest/gtest.h>

#include <random>

namespace cz {
namespace {

bool inside(const Vec3& p, const Vec3& lo, const Vec3& hi) {
    return glm::all(glm::greaterThanEqual(p, lo)) && glm::all(glm::lessThanEqual(p, hi));
}

struct Triangle {
    Vec3 a, b, c;
    Vec3 at(double u, double v) const {
        if (u + v > 1.0) u = 1.0 - u, v = 1.0 - v;
        return a + u * (b - a) + v * (c - a);
    }
};

// Random small and large triangles and spheres; random boxes, and boxes around
// points of the geometry. Every box called empty must hold none of thousands of
// points sampled on the geometry, and every box around such a point must be
// called occupied; and the grid must call a good share of the random boxes
// empty (else it culls nothing).
TEST(Occupancy, EmptyBoxesHoldNoGeometry) {
    std::mt19937 rng(7);
    std::uniform_real_distribution<double> U(0.0, 1.0);
    const Vec3 lo(-1.0, -2.0, 3.0), hi(2.0, 1.0, 9.0);
    auto somewhere = [&] { return lo + Vec3(U(rng), U(rng), U(rng)) * (hi - lo); };
    std::vector<Triangle> triangles;
    for (int t = 0; t < 60; ++t) {
        const Vec3 c = somewhere();
        const double size = t < 40 ? 0.02 : 1.5;  // within one cell, and across many
        auto corner = [&] { return glm::clamp(c + size * Vec3(U(rng) - 0.5, U(rng) - 0.5, U(rng) - 0.5), lo, hi); };
        triangles.push_back({corner(), corner(), corner()});
    }
    const std::vector<std::pair<Vec3, double>> spheres{{Vec3(0.5, -0.5, 6.0), 0.7}, {Vec3(-0.5, 0.5, 4.0), 0.05}};
    OccupancyGrid grid(lo, hi);
    for (const Triangle& t : triangles) grid.addTriangle(t.a, t.b, t.c);
    for (const auto& [c, r] : spheres) grid.addSphere(c, r);
    grid.finish();
    ASSERT_TRUE(grid.built());

    std::vector<Vec3> points;  // on the geometry
    for (const Triangle& t : triangles)
        for (int k = 0; k < 400; ++k) points.push_back(t.at(U(rng), U(rng)));
    for (const auto& [c, r] : spheres)
        for (int k = 0; k < 4000; ++k)
            points.push_back(c + r * glm::normalize(Vec3(U(rng) - 0.5, U(rng) - 0.5, U(rng) - 0.5)));

    int empty = 0;
    const int boxes = 4000;
    for (int q = 0; q < boxes; ++q) {
        const Vec3 c = somewhere(), h = 0.3 * Vec3(U(rng), U(rng), U(rng));
        if (!grid.boxEmpty(c - h, c + h)) continue;
        ++empty;
        for (const Vec3& p : points) ASSERT_FALSE(inside(p, c - h, c + h)) << "box " << q;
    }
    EXPECT_GT(empty, boxes / 4);
    for (size_t k = 0; k < points.size(); k += 7) {
        const Vec3 h(1e-9 * (k % 3));  // down to a point
        EXPECT_FALSE(grid.boxEmpty(points[k] - h, points[k] + h)) << k;
    }
    // Beyond the bounds there is nothing; NaN boxes make no claim.
    EXPECT_TRUE(grid.boxEmpty(hi + 1.0, hi + 2.0));
    EXPECT_FALSE(grid.boxEmpty(Vec3(std::nan("")), hi));
}

// Flat geometry (a quad at one depth) gets one layer of cells, and no grid at
// all is built for a point: then nothing is ever called empty within bounds.
TEST(Occupancy, FlatAndDegenerateBounds) {
    const Vec3 a(-1, -1, 5), b(1, -1, 5), c(1, 1, 5);
    OccupancyGrid grid(a, c);
    EXPECT_EQ(grid.cells()[2], 1);
    grid.addTriangle(a, b, c);  // the lower right half only
    grid.finish();
    EXPECT_FALSE(grid.boxEmpty(Vec3(0.5, -0.5, 4.0), Vec3(0.6, -0.4, 6.0)));
    EXPECT_TRUE(grid.boxEmpty(Vec3(-0.9, 0.7, 4.0), Vec3(-0.7, 0.9, 6.0)));  // upper left: empty
    EXPECT_TRUE(grid.boxEmpty(Vec3(-1, -1, 5.5), Vec3(1, 1, 6.0)));        // behind the quad
    const OccupancyGrid none(a, a);
    EXPECT_FALSE(none.built());
    EXPECT_FALSE(none.boxEmpty(a, a));
}

}  // namespace
}  // namespace cz
