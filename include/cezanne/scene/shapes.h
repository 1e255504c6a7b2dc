// Tessellation of the scene file's primitives (docs/outputs.md, shapes table) into triangle
// meshes, and the object transform (scale, then rotate, then translate).
//
// Every mesh made here has one normal per vertex and counter-clockwise triangles
// seen from outside, so cross(b - a, c - a) and the normals point outward.
//
//   box        min, max                      12 triangles, flat (24 vertices)
//   plane      center, size [sx, sz]         x-z plane, facing +y, 2 triangles
//   disk       center, radius, segments      x-z plane, facing +y, triangle fan
//   cylinder   center (of base), radius, height, segments   along +y, capped
//   cone       center (of base), radius, height, segments   along +y, capped
//   ellipsoid  a UV sphere, only for spheres under a non-uniform scale
#pragma once

#include "cezanne/common/math.h"
#include "cezanne/scene/scene.h"

namespace cz {

inline constexpr int kDefaultSegments = 64;

// The object's transform as the file gives it.
struct Transform {
    Vec3 scale{1.0, 1.0, 1.0};      // every component non-zero
    Vec3 axis{0.0, 1.0, 0.0};       // rotation axis, non-zero
    double degrees = 0.0;           // rotation angle about `axis`
    Vec3 translate{0.0, 0.0, 0.0};

    // translate * rotate * scale, acting on column vectors.
    Mat4 matrix() const;
    // True when |sx| == |sy| == |sz|: spheres stay spheres.
    bool isSimilarity() const;
};

TriangleMesh makeBox(const Vec3& min, const Vec3& max);
TriangleMesh makePlane(const Vec3& center, const Vec2& size);
TriangleMesh makeDisk(const Vec3& center, double radius, int segments);
TriangleMesh makeCylinder(const Vec3& baseCenter, double radius, double height, int segments);
TriangleMesh makeCone(const Vec3& baseCenter, double radius, double height, int segments);
// `segments` around the equator, segments / 2 (at least 2) from pole to pole.
TriangleMesh makeUvSphere(const Vec3& center, double radius, int segments);

// Positions by `m`, normals by its inverse transpose (renormalized); a mirroring
// transform (negative determinant) reverses the winding so faces stay outward.
void transformMesh(TriangleMesh& mesh, const Mat4& m);

// The sphere under a similarity transform: center moved, radius * |scale|.
Sphere transformSphere(const Sphere& sphere, const Transform& t);

}  // namespace cz
