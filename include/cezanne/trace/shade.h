// Shading at a visible point (docs/scene-format.md, docs/lighting.md), shared by the ray
// tracer and the rasterizer: Lambert plus Blinn-Phong toward the physical eye; point,
// directional, ambient (with optional ambient occlusion), area (rect, disk, sphere)
// and environment lights; shadow, occlusion and mirror rays are straight world rays.
// All in eye space, which is world space moved rigidly, so lighting is unchanged.
#pragma once

#include "cezanne/scene/resolve.h"
#include "cezanne/texture/texture.h"
#include "cezanne/trace/embree_scene.h"

#include <cstdint>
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

// Which camera sample a shading is for: the light, occlusion and environment
// samples are stratified over all `count` camera samples of pixel `pixel` and are a
// pure function of these (so of the pixel, never of the thread).
struct ShadeSample {
    uint32_t pixel = 0;
    uint32_t sample = 0, count = 1;
    uint64_t seed = 0;
};

// Straight rays the shading traced, for the reports.
struct ShadeCounts {
    long shadowRays = 0;     // toward point, directional, area and environment lights
    long occlusionRays = 0;  // ambient occlusion
    long mirrorRays = 0;
};

// The side of a surface that a ray arriving along `incoming` sees.
inline Vec3 facingNormal(const Vec3& normal, const Vec3& incoming) {
    return glm::dot(normal, incoming) > 0.0 ? -normal : normal;
}

// A lat-long environment with its sampling distribution: piecewise constant over
// the map's pixels, in proportion to luminance times the pixel's solid angle.
class EnvironmentLight {
public:
    EnvironmentLight(const EnvironmentImage& map, double rotationDegrees, const Vec3& scale);
    // Radiance arriving from world direction `d` (unit), scaled.
    Vec3 radiance(const Vec3& d) const;
    // A direction drawn from the distribution for u in [0, 1)^2, its solid-angle
    // pdf and radiance; false where the map is black throughout.
    bool sample(const Vec2& u, Vec3& d, double& pdf, Vec3& le) const;
    double pdf(const Vec3& d) const;  // of `sample` for direction d
    bool black() const { return total_ <= 0.0; }

private:
    int pixelOf(const Vec3& d, double* sinTheta) const;
    const EnvironmentImage& map_;
    double cosRot_, sinRot_;
    Vec3 scale_;
    std::vector<double> rowCdf_;  // height + 1
    std::vector<double> colCdf_;  // height * (width + 1)
    std::vector<double> prob_;    // per pixel, of the discrete choice
    double total_ = 0.0;
};

class Shader {
public:
    // `scene` answers shadow and mirror rays; it may be null (no shadows, no mirror).
    Shader(const ResolvedScene& rs, const EmbreeScene* scene);
    ~Shader();
    Shader(const Shader&) = delete;
    Shader& operator=(const Shader&) = delete;

    // Linear RGB leaving the point toward the viewer. Without a ShadeSample every
    // light is sampled as for one camera sample of pixel 0.
    Vec3 shade(const ShadePoint& sp) const { return shade(sp, ShadeSample{}, nullptr, 0); }
    Vec3 shade(const ShadePoint& sp, const ShadeSample& at, ShadeCounts* counts) const {
        return shade(sp, at, counts, 0);
    }
    // What a ray that hits nothing sees: the colour of [image] background, or a
    // visible environment along the eye-space direction `eyeDir`.
    Vec3 background() const { return background_; }
    Vec3 background(const Vec3& eyeDir) const;
    // Whether background(eyeDir) depends on the direction (a visible environment).
    bool backgroundVaries() const { return envVisible_; }

private:
    struct EyeLight {
        LightType type;
        Vec3 position, direction, radiance;  // eye space; radiance = color * intensity
        bool shadows;
        Vec3 ex{0.0}, ey{0.0};  // rect: half-size axes; disk: radius axes
        double radius = 0.0;    // sphere
        int samples = 1;
        double occlusion = 0.0;  // ambient: occlusion distance (0: none)
        uint32_t salt = 0;      // decorrelates its samples from the other lights'
    };
    Vec3 shade(const ShadePoint& sp, const ShadeSample& at, ShadeCounts* counts, int depth) const;
    const ResolvedScene& rs_;
    const EmbreeScene* scene_;
    std::vector<EyeLight> lights_;
    std::unique_ptr<EnvironmentLight> env_;
    int envSamples_ = 0;
    bool envShadows_ = true;
    bool envVisible_ = false;
    Vec3 background_;
    double epsilon_;  // ray offset, relative to the scene's size
    TextureSet textures_;
    std::shared_ptr<const Footprints> mirrorUv_;  // UVs of mirrored hits (no footprint)
};

}  // namespace cz
