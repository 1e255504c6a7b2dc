// Shading at a visible point (docs/scene-format.md), shared by the ray tracer and the
// rasterizer: Lambert plus Blinn-Phong toward the physical eye, point, directional
// and ambient lights, shadow rays and mirror reflection by straight world rays.
// All in eye space, which is world space moved rigidly, so lighting is unchanged.
#pragma once

#include "cezanne/scene/resolve.h"
#include "cezanne/texture/texture.h"
#include "cezanne/trace/embree_scene.h"

#include <memory>
#include <vector>

namespace cz {

class Footprints;  // texture/footprint.h

struct ShadePoint {
    Vec3 p{0.0};                 // eye-space position
    Vec3 normal{0.0, 0.0, -1.0}; // unit normal, any orientation
    Vec3 incoming{0.0, 0.0, 1.0};// unit direction in which the (warped) ray arrived
    int objectId = -1;
    // Texture inputs (texture/footprint.h, Footprints::fill): UVs (uv_scale applied)
    // and their derivatives with respect to the pixel position, and the point's.
    Vec2 uv{0.0}, duvdx{0.0}, duvdy{0.0};
    Vec3 dpdx{0.0}, dpdy{0.0};
};

// The side of a surface that a ray arriving along `incoming` sees.
inline Vec3 facingNormal(const Vec3& normal, const Vec3& incoming) {
    return glm::dot(normal, incoming) > 0.0 ? -normal : normal;
}

class Shader {
public:
    // `scene` answers shadow and mirror rays; it may be null (no shadows, no mirror).
    Shader(const ResolvedScene& rs, const EmbreeScene* scene);

    // Linear RGB leaving the point toward the viewer.
    Vec3 shade(const ShadePoint& sp) const { return shade(sp, 0); }
    Vec3 background() const { return background_; }

private:
    struct EyeLight {
        LightType type;
        Vec3 position, direction, radiance;  // eye space; radiance = color * intensity
        bool shadows;
    };
    Vec3 shade(const ShadePoint& sp, int depth) const;
    const ResolvedScene& rs_;
    const EmbreeScene* scene_;
    std::vector<EyeLight> lights_;
    Vec3 background_;
    double epsilon_;  // ray offset, relative to the scene's size
    TextureSet textures_;
    std::shared_ptr<const Footprints> mirrorUv_;  // UVs of mirrored hits (no footprint)
};

}  // namespace cz
