// Tessellation of primitives into world-space triangle meshes (docs/outputs.md shapes table).
#include "cezanne/scene/shapes.h"

#include <glm/gtc/matrix_transform.hpp>

#include <algorithm>
#include <cmath>
#include <utility>

namespace cz {

Mat4 Transform::matrix() const {
    Mat4 m(1.0);
    m = glm::translate(m, translate);
    if (degrees != 0.0) m = glm::rotate(m, degrees * kPi / 180.0, glm::normalize(axis));
    m = glm::scale(m, scale);
    return m;
}

bool Transform::isSimilarity() const {
    const double a = std::abs(scale.x), b = std::abs(scale.y), c = std::abs(scale.z);
    // Relative tolerance: 1/3 written as 0.3333333333 is still uniform.
    const double tol = 1e-9 * std::max({a, b, c});
    return std::abs(a - b) <= tol && std::abs(a - c) <= tol;
}

namespace {

// Texture coordinates follow the OBJ convention (docs/textures.md): u right, v up
// the image, [0, 1]^2 once across a face.
uint32_t addVertex(TriangleMesh& mesh, const Vec3& p, const Vec3& n, const Vec2& uv) {
    mesh.positions.push_back(p);
    mesh.normals.push_back(n);
    mesh.uvs.push_back(uv);
    return static_cast<uint32_t>(mesh.positions.size() - 1);
}

// A quad a-b-c-d, counter-clockwise seen from the side `n` points to; UVs (0, 0),
// (1, 0), (1, 1), (0, 1) at a, b, c, d.
void addQuad(TriangleMesh& mesh, const Vec3& a, const Vec3& b, const Vec3& c, const Vec3& d,
             const Vec3& n) {
    const uint32_t i = addVertex(mesh, a, n, Vec2(0.0, 0.0));
    addVertex(mesh, b, n, Vec2(1.0, 0.0));
    addVertex(mesh, c, n, Vec2(1.0, 1.0));
    addVertex(mesh, d, n, Vec2(0.0, 1.0));
    mesh.triangles.push_back({i, i + 1, i + 2});
    mesh.triangles.push_back({i, i + 2, i + 3});
}

// Point on a circle of `radius` in the x-z plane at angle index k of `segments`.
// Angle grows from +x towards -z so that, seen from +y, k increases counter-clockwise.
Vec3 ring(const Vec3& c, double radius, int k, int segments) {
    const double a = 2.0 * kPi * (k % segments) / segments;
    return Vec3(c.x + radius * std::cos(a), c.y, c.z - radius * std::sin(a));
}

// A disk facing +y (up = true) or -y, as a fan around its center; UVs planar, the
// disk filling [0, 1]^2 (u along +x, v along -z).
void addCap(TriangleMesh& mesh, const Vec3& center, double radius, int segments, bool up) {
    const Vec3 n(0.0, up ? 1.0 : -1.0, 0.0);
    auto planar = [&](const Vec3& p) {
        return Vec2(0.5 + 0.5 * (p.x - center.x) / radius, 0.5 - 0.5 * (p.z - center.z) / radius);
    };
    const uint32_t c = addVertex(mesh, center, n, Vec2(0.5));
    for (int k = 0; k < segments; ++k) {
        const Vec3 p = ring(center, radius, k, segments);
        addVertex(mesh, p, n, planar(p));
    }
    for (int k = 0; k < segments; ++k) {
        const uint32_t a = c + 1 + k;
        const uint32_t b = c + 1 + (k + 1) % segments;
        if (up) mesh.triangles.push_back({c, a, b});
        else mesh.triangles.push_back({c, b, a});
    }
}

}  // namespace

TriangleMesh makeBox(const Vec3& lo, const Vec3& hi) {
    TriangleMesh m;
    // Corners named by x (l/h), y (l/h), z (l/h).
    const Vec3 lll(lo.x, lo.y, lo.z), hll(hi.x, lo.y, lo.z), lhl(lo.x, hi.y, lo.z),
        hhl(hi.x, hi.y, lo.z), llh(lo.x, lo.y, hi.z), hlh(hi.x, lo.y, hi.z),
        lhh(lo.x, hi.y, hi.z), hhh(hi.x, hi.y, hi.z);
    addQuad(m, hll, hhl, hhh, hlh, Vec3(1, 0, 0));   // +x
    addQuad(m, lll, llh, lhh, lhl, Vec3(-1, 0, 0));  // -x
    addQuad(m, lhl, lhh, hhh, hhl, Vec3(0, 1, 0));   // +y
    addQuad(m, lll, hll, hlh, llh, Vec3(0, -1, 0));  // -y
    addQuad(m, llh, hlh, hhh, lhh, Vec3(0, 0, 1));   // +z
    addQuad(m, lll, lhl, hhl, hll, Vec3(0, 0, -1));  // -z
    return m;
}

TriangleMesh makePlane(const Vec3& c, const Vec2& size) {
    TriangleMesh m;
    const double hx = 0.5 * size.x, hz = 0.5 * size.y;
    addQuad(m, Vec3(c.x - hx, c.y, c.z + hz), Vec3(c.x + hx, c.y, c.z + hz),
            Vec3(c.x + hx, c.y, c.z - hz), Vec3(c.x - hx, c.y, c.z - hz), Vec3(0, 1, 0));
    return m;
}

TriangleMesh makeDisk(const Vec3& center, double radius, int segments) {
    TriangleMesh m;
    addCap(m, center, radius, segments, true);
    return m;
}

TriangleMesh makeCylinder(const Vec3& base, double radius, double height, int segments) {
    TriangleMesh m;
    const Vec3 top = base + Vec3(0.0, height, 0.0);
    // Side: one bottom and one top vertex per segment, normals radial (smooth);
    // the seam's column twice (u = 0 and u = 1), v from 0 at the base to 1.
    const uint32_t first = static_cast<uint32_t>(m.positions.size());
    for (int k = 0; k <= segments; ++k) {
        const Vec3 p = ring(base, radius, k, segments);
        const Vec3 n = glm::normalize(Vec3(p.x - base.x, 0.0, p.z - base.z));
        const double u = double(k) / segments;
        addVertex(m, p, n, Vec2(u, 0.0));
        addVertex(m, p + Vec3(0.0, height, 0.0), n, Vec2(u, 1.0));
    }
    for (int k = 0; k < segments; ++k) {
        const uint32_t b0 = first + 2 * k, t0 = b0 + 1;
        const uint32_t b1 = first + 2 * (k + 1), t1 = b1 + 1;
        m.triangles.push_back({b0, b1, t1});
        m.triangles.push_back({b0, t1, t0});
    }
    addCap(m, top, radius, segments, true);
    addCap(m, base, radius, segments, false);
    return m;
}

TriangleMesh makeCone(const Vec3& base, double radius, double height, int segments) {
    TriangleMesh m;
    const Vec3 apex = base + Vec3(0.0, height, 0.0);
    // Side: the slant normal at angle a is (h cos a, r, -h sin a), normalized; each
    // segment has its own apex vertex with the normal of the segment's middle.
    auto slant = [&](double k) {
        const double a = 2.0 * kPi * k / segments;
        return glm::normalize(Vec3(height * std::cos(a), radius, -height * std::sin(a)));
    };
    for (int k = 0; k < segments; ++k) {
        const uint32_t b0 = addVertex(m, ring(base, radius, k, segments), slant(k), Vec2(double(k) / segments, 0.0));
        const uint32_t b1 =
            addVertex(m, ring(base, radius, k + 1, segments), slant(k + 1), Vec2(double(k + 1) / segments, 0.0));
        const uint32_t t = addVertex(m, apex, slant(k + 0.5), Vec2((k + 0.5) / segments, 1.0));
        m.triangles.push_back({b0, b1, t});
    }
    addCap(m, base, radius, segments, false);
    return m;
}

TriangleMesh makeUvSphere(const Vec3& c, double radius, int segments) {
    TriangleMesh m;
    const int rings = std::max(2, segments / 2);
    // The exact sphere's UVs (sphereUv): u the longitude / 2 pi, v = 1 - colatitude / pi;
    // each ring has the seam's vertex twice (u = 0 and u = 1), each pole one per segment.
    for (int k = 0; k < segments; ++k) addVertex(m, c + Vec3(0.0, radius, 0.0), Vec3(0, 1, 0), Vec2((k + 0.5) / segments, 1.0));
    for (int i = 1; i < rings; ++i) {
        const double theta = kPi * i / rings;  // from the north pole
        for (int k = 0; k <= segments; ++k) {
            const double phi = 2.0 * kPi * (k % segments) / segments;
            const Vec3 n(std::sin(theta) * std::cos(phi), std::cos(theta),
                         -std::sin(theta) * std::sin(phi));
            addVertex(m, c + radius * n, n, Vec2(double(k) / segments, 1.0 - double(i) / rings));
        }
    }
    const uint32_t south = static_cast<uint32_t>(m.positions.size());
    for (int k = 0; k < segments; ++k) addVertex(m, c - Vec3(0.0, radius, 0.0), Vec3(0, -1, 0), Vec2((k + 0.5) / segments, 0.0));
    auto at = [&](int i, int k) {  // ring i in 1..rings-1, k in 0..segments
        return static_cast<uint32_t>(segments + (i - 1) * (segments + 1) + k);
    };
    for (int k = 0; k < segments; ++k) m.triangles.push_back({uint32_t(k), at(1, k), at(1, k + 1)});
    for (int i = 1; i + 1 < rings; ++i) {
        for (int k = 0; k < segments; ++k) {
            m.triangles.push_back({at(i, k), at(i + 1, k), at(i + 1, k + 1)});
            m.triangles.push_back({at(i, k), at(i + 1, k + 1), at(i, k + 1)});
        }
    }
    for (int k = 0; k < segments; ++k)
        m.triangles.push_back({south + uint32_t(k), at(rings - 1, k + 1), at(rings - 1, k)});
    return m;
}

void transformMesh(TriangleMesh& mesh, const Mat4& m) {
    const Mat3 linear(m);
    const Mat3 normalMatrix = glm::transpose(glm::inverse(linear));
    for (Vec3& p : mesh.positions) p = Vec3(m * Vec4(p, 1.0));
    for (Vec3& n : mesh.normals) {
        const Vec3 t = normalMatrix * n;
        const double len = glm::length(t);
        if (len > 0.0) n = t / len;
    }
    if (glm::determinant(linear) < 0.0) {
        for (auto& t : mesh.triangles) std::swap(t[1], t[2]);
    }
}

Sphere transformSphere(const Sphere& s, const Transform& t) {
    Sphere out;
    out.center = Vec3(t.matrix() * Vec4(s.center, 1.0));
    out.radius = s.radius * std::abs(t.scale.x);
    return out;
}

}  // namespace cz
