// Tessellated primitives: closed shapes are watertight and every face and normal
// points outward; transforms move normals by the inverse transpose.
#include "cezanne/scene/shapes.h"

#include <gtest/gtest.h>

#include <map>
#include <tuple>

namespace cz {
namespace {

// Vertices welded by position (rounded to 1e-9), then each undirected edge's count.
// A watertight, consistently wound mesh uses every directed edge exactly once and
// every undirected edge exactly twice.
void expectWatertight(const TriangleMesh& m) {
    std::map<std::tuple<long long, long long, long long>, uint32_t> weld;
    std::vector<uint32_t> id(m.positions.size());
    for (size_t i = 0; i < m.positions.size(); ++i) {
        const Vec3& p = m.positions[i];
        const auto key = std::make_tuple(std::llround(p.x * 1e9), std::llround(p.y * 1e9),
                                         std::llround(p.z * 1e9));
        id[i] = weld.emplace(key, static_cast<uint32_t>(weld.size())).first->second;
    }
    std::map<std::pair<uint32_t, uint32_t>, int> undirected, directed;
    for (const auto& t : m.triangles) {
        for (int e = 0; e < 3; ++e) {
            const uint32_t a = id[t[e]], b = id[t[(e + 1) % 3]];
            ASSERT_NE(a, b) << "degenerate triangle";
            ++directed[{a, b}];
            ++undirected[{std::min(a, b), std::max(a, b)}];
        }
    }
    for (const auto& [edge, count] : undirected) {
        EXPECT_EQ(count, 2) << "edge " << edge.first << "-" << edge.second;
    }
    for (const auto& [edge, count] : directed) EXPECT_EQ(count, 1) << "inconsistent winding";
}

// Faces and vertex normals point away from `inside`, a point inside a convex shape;
// vertex normals agree with the faces that use them.
void expectOutward(const TriangleMesh& m, const Vec3& inside) {
    ASSERT_EQ(m.normals.size(), m.positions.size());
    for (const auto& t : m.triangles) {
        const Vec3 a = m.positions[t[0]], b = m.positions[t[1]], c = m.positions[t[2]];
        const Vec3 fn = glm::normalize(glm::cross(b - a, c - a));
        const Vec3 centroid = (a + b + c) / 3.0;
        EXPECT_GT(glm::dot(fn, centroid - inside), 0.0);
        for (uint32_t v : t) {
            EXPECT_NEAR(glm::length(m.normals[v]), 1.0, 1e-12);
            EXPECT_GT(glm::dot(m.normals[v], fn), 0.0);
        }
    }
}

TEST(Shapes, BoxIsWatertightWithFlatOutwardNormals) {
    const TriangleMesh m = makeBox(Vec3(-1, 0, 2), Vec3(3, 1, 5));
    EXPECT_EQ(m.positions.size(), 24u);
    EXPECT_EQ(m.triangles.size(), 12u);
    expectWatertight(m);
    expectOutward(m, Vec3(1, 0.5, 3.5));
    // Flat: each face's normals equal its geometric normal exactly.
    for (const auto& t : m.triangles) {
        EXPECT_EQ(m.normals[t[0]], m.normals[t[1]]);
        EXPECT_EQ(m.normals[t[0]], m.normals[t[2]]);
    }
}

TEST(Shapes, CylinderIsWatertightWithSmoothSide) {
    const Vec3 base(1, -2, 0.5);
    const TriangleMesh m = makeCylinder(base, 0.7, 3.0, 24);
    EXPECT_EQ(m.triangles.size(), 24u * 4);
    expectWatertight(m);
    expectOutward(m, base + Vec3(0, 1.5, 0));
    // Side normals are radial (horizontal) and point at the vertex from the axis.
    int radial = 0;
    for (size_t i = 0; i < m.positions.size(); ++i) {
        const Vec3& n = m.normals[i];
        if (std::abs(n.y) > 1e-12) continue;
        ++radial;
        const Vec3 d = m.positions[i] - base;
        EXPECT_NEAR(glm::dot(glm::normalize(Vec3(d.x, 0, d.z)), n), 1.0, 1e-12);
    }
    EXPECT_EQ(radial, 50);  // 24 columns, the seam twice (u = 0 and 1), at the bottom and top
}

TEST(Shapes, ConeIsWatertightWithOutwardNormals) {
    const Vec3 base(0, 0, 0);
    const TriangleMesh m = makeCone(base, 1.0, 2.0, 16);
    EXPECT_EQ(m.triangles.size(), 32u);
    expectWatertight(m);
    expectOutward(m, Vec3(0, 0.5, 0));
}

TEST(Shapes, UvSphereIsWatertight) {
    const TriangleMesh m = makeUvSphere(Vec3(1, 2, 3), 2.0, 12);
    expectWatertight(m);
    expectOutward(m, Vec3(1, 2, 3));
}

TEST(Shapes, DiskAndPlaneFaceUp) {
    for (const TriangleMesh& m : {makeDisk(Vec3(0, 1, 0), 2.0, 10),
                                  makePlane(Vec3(0, 1, 0), Vec2(2, 3))}) {
        ASSERT_EQ(m.normals.size(), m.positions.size());
        for (const Vec3& n : m.normals) EXPECT_EQ(n, Vec3(0, 1, 0));
        for (const auto& t : m.triangles) {
            const Vec3 a = m.positions[t[0]], b = m.positions[t[1]], c = m.positions[t[2]];
            EXPECT_GT(glm::cross(b - a, c - a).y, 0.0);
        }
    }
    EXPECT_EQ(makeDisk(Vec3(0), 1.0, 10).triangles.size(), 10u);
    EXPECT_EQ(makePlane(Vec3(0), Vec2(1, 1)).triangles.size(), 2u);
}

TEST(Shapes, MirroringTransformKeepsFacesOutward) {
    Transform t;
    t.scale = Vec3(-1, 2, 0.5);
    t.axis = Vec3(1, 1, 0);
    t.degrees = 30;
    t.translate = Vec3(4, 0, 0);
    EXPECT_FALSE(t.isSimilarity());
    TriangleMesh m = makeCylinder(Vec3(0), 1.0, 1.0, 16);
    transformMesh(m, t.matrix());
    expectWatertight(m);
    const Vec3 inside = Vec3(t.matrix() * Vec4(0, 0.5, 0, 1));
    expectOutward(m, inside);
}

TEST(Shapes, SimilarityKeepsSpheresExact) {
    Transform t;
    t.scale = Vec3(-2, 2, 2);
    t.translate = Vec3(0, 1, 0);
    ASSERT_TRUE(t.isSimilarity());
    const Sphere s = transformSphere(Sphere{Vec3(1, 0, 0), 1.5}, t);
    EXPECT_EQ(s.center, Vec3(-2, 1, 0));
    EXPECT_EQ(s.radius, 3.0);
}

}  // namespace
}  // namespace cz
