// Lambert + Blinn-Phong, shadows and mirrors, with a headlight when the scene has
// no light (docs/scene-format.md).
#include "cezanne/trace/shade.h"

#include "cezanne/texture/footprint.h"

#include <algorithm>

namespace cz {
namespace {

constexpr int kMaxMirrorDepth = 4;
const Material kDefaultMaterial{};  // grey diffuse: the defaults

}  // namespace

Shader::Shader(const ResolvedScene& rs, const EmbreeScene* scene)
    : rs_(rs), scene_(scene), background_(rs.scene->image.background), textures_(*rs.scene),
      mirrorUv_(std::make_shared<const Footprints>(rs, FootprintMode::None)) {
    const CameraFrame& cam = rs.camera;
    for (const Light& l : rs.scene->lights) {
        lights_.push_back({l.type, cam.toEye(l.position),
                           glm::normalize(cam.directionToEye(l.direction)),
                           l.color * l.intensity, l.shadows});
    }
    if (lights_.empty()) {
        // A headlight at the eye plus a little ambient.
        lights_.push_back({LightType::Point, Vec3(0.0), Vec3(0, 0, 1), Vec3(1.0), false});
        lights_.push_back({LightType::Ambient, Vec3(0.0), Vec3(0, 0, 1), Vec3(0.1), false});
    }
    epsilon_ = 1e-5 * std::max({rs.zFar, rs.camera.lookAtDepth, 1e-30});
}

Vec3 Shader::shade(const ShadePoint& sp, int depth) const {
    const Material& m = sp.objectId >= 0 && rs_.scene->objects[size_t(sp.objectId)].material >= 0
                            ? rs_.scene->materials[size_t(rs_.scene->objects[size_t(sp.objectId)].material)]
                            : kDefaultMaterial;
    const Vec3 N = facingNormal(sp.normal, sp.incoming);
    const Vec3 V = glm::length(sp.p) > 0.0 ? glm::normalize(-sp.p) : -sp.incoming;  // toward E
    const double eps = epsilon_ + 1e-6 * glm::length(sp.p);
    const Vec3 origin = sp.p + N * eps;
    const Vec3 albedo = textures_.albedo(sp, m);

    Vec3 color(0.0);
    for (const EyeLight& l : lights_) {
        if (l.type == LightType::Ambient) {
            color += l.radiance * albedo;
            continue;
        }
        Vec3 L;
        double dist = kInf;
        if (l.type == LightType::Point) {
            L = l.position - sp.p;
            dist = glm::length(L);
            if (!(dist > 0.0)) continue;
            L /= dist;
        } else {
            L = -l.direction;
        }
        const double ndl = glm::dot(N, L);
        if (ndl <= 0.0) continue;
        if (l.shadows && scene_) {
            const float tfar = std::isfinite(dist) ? float(dist - 2.0 * eps) : INFINITY;
            if (tfar > 0.0f && scene_->occluded(origin, L, 0.0f, tfar)) continue;
        }
        Vec3 c = albedo * ndl;
        if (m.specular > 0.0) {
            const Vec3 H = glm::normalize(L + V);
            c += Vec3(m.specular * std::pow(std::max(0.0, glm::dot(N, H)), m.shininess));
        }
        color += c * l.radiance;
    }

    if (m.mirror > 0.0 && scene_) {
        Vec3 reflected = background_;
        if (depth < kMaxMirrorDepth) {
            const Vec3 r = glm::reflect(sp.incoming, N);
            SegmentHit hit;
            if (scene_->intersect(-1, origin, r, 0.0f, INFINITY, hit)) {
                ShadePoint next{origin + double(hit.t) * r, hit.normal, r, hit.objectId};
                if (mirrorUv_->textured(hit.objectId)) mirrorUv_->fill(next, hitUv(rs_, hit), -1);
                reflected = shade(next, depth + 1);
            }
        }
        color = (1.0 - m.mirror) * color + m.mirror * reflected;
    }
    return color;
}

}  // namespace cz
