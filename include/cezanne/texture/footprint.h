// The footprint of a pixel along the warped ray (docs/textures.md): surface UVs at a
// hit, the hit point's derivatives with respect to the pixel position from the
// projection's Jacobian chained with the surface's tangent plane, and the UV
// derivatives a texture lookup filters by. Shared by the tracer and the rasterizer.
#pragma once

#include "cezanne/scene/resolve.h"
#include "cezanne/trace/embree_scene.h"
#include "cezanne/trace/shade.h"
#include "cezanne/trace/warped_ray.h"

#include <array>
#include <vector>

namespace cz {

// Which footprint texture lookups are filtered by.
enum class FootprintMode {
    True,     // the warped ray's: the projection's own Jacobian at the hit
    Pinhole,  // a straight pinhole camera's of the scene's field of view at the hit
    None,     // none: every lookup is a point sample of the finest level
};
// "true" | "pinhole" | "none"; false where `name` is none of them.
bool parseFootprintMode(const std::string& name, FootprintMode* mode);

// Texture coordinates at a surface point and how they change along the surface:
// uv(p + dp) = uv + (gradU . dp, gradV . dp) for dp in the tangent plane (eye space).
struct SurfaceUv {
    Vec2 uv{0.0};
    Vec3 gradU{0.0}, gradV{0.0};
};

// On triangle `tri` of a mesh at barycentrics (b1, b2) (Embree's u, v). (0, 0) with
// no gradient where the mesh has no UVs.
SurfaceUv meshUv(const TriangleMesh& mesh, uint32_t tri, double b1, double b2, const CameraFrame& camera);
// On an exact sphere at the eye-space unit normal n: longitude and colatitude of
// the world direction, as makeUvSphere's UVs.
SurfaceUv sphereUv(const Vec3& eyeNormal, double radius, const CameraFrame& camera);
// At a tracer's hit (SegmentHit's primitive and barycentrics).
SurfaceUv hitUv(const ResolvedScene& rs, const SegmentHit& hit);
// At eye point p of triangle `tri` of copy `instanceId` of object `objectId`, the
// barycentrics found from p (the rasterizer's surfels); `eyeNormal` for spheres.
SurfaceUv pointUv(const ResolvedScene& rs, int objectId, int instanceId, uint32_t tri, const Vec3& p,
                  const Vec3& eyeNormal);

// d pixel / d p: the rows are the gradients (eye space) of the image position in
// pixels (x right, y down) of the eye point p under `model` then `placement`.
// J = dT/ds (Projection::jacobian) chained with ds/dp (the skew) plus dT/dz at fixed s.
std::array<Vec3, 2> pixelGradient(const Projection& model, const Similarity& placement,
                                  const PixelMetric& metric, const Vec3& p);
// The derivatives of a visible point with respect to the pixel position: the
// tangent-plane point (normal `normal` through p) that pixel (x + dx, y + dy) sees
// is p + dx dpdx + dy dpdy to first order. Zero where the plane is seen edge-on.
void pointDerivatives(const std::array<Vec3, 2>& gradient, const Vec3& normal, Vec3* dpdx, Vec3* dpdy);

// What a render's lookups need: per projection, its model and placement (or the
// pinhole camera's), and which objects' materials have a texture.
class Footprints {
public:
    Footprints(const ResolvedScene& rs, FootprintMode mode);
    bool textured(int objectId) const {
        return objectId >= 0 && size_t(objectId) < textured_.size() && textured_[size_t(objectId)];
    }
    // Fills sp.uv and its derivatives with respect to the pixel (sp.duvdx, sp.duvdy,
    // uv_scale applied) and sp.dpdx, sp.dpdy for a point of subset `projection`
    // whose surface UVs are `su`. The one place the tracer and the rasterizer do it.
    void fill(ShadePoint& sp, const SurfaceUv& su, int projection) const;

private:
    const ResolvedScene& rs_;
    FootprintMode mode_;
    PixelMetric metric_;
    Projection pinhole_;
    PixelMetric pinholeMetric_;
    std::vector<char> textured_;
};

}  // namespace cz
