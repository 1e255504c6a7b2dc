// Lambert + Blinn-Phong under point, directional, ambient, area and environment
// lights; stratified shadow, occlusion and environment samples traced in coherent
// batches; mirrors; a headlight when the scene has no light (docs/lighting.md).
#include "cezanne/trace/shade.h"

#include "cezanne/texture/footprint.h"
#include "cezanne/trace/sampler.h"

#include <algorithm>
#include <array>

namespace cz {
namespace {

constexpr int kMaxMirrorDepth = 4;
constexpr size_t kChunk = 64;  // shadow rays sent to Embree together
const Material kDefaultMaterial{};  // grey diffuse: the defaults

// An orthonormal basis around unit n (Duff et al. 2017).
struct Basis {
    Vec3 t, b, n;
    explicit Basis(const Vec3& nn) : n(nn) {
        const double sign = std::copysign(1.0, n.z);
        const double a = -1.0 / (sign + n.z);
        const double c = n.x * n.y * a;
        t = Vec3(1.0 + sign * n.x * n.x * a, sign * c, -sign * n.x);
        b = Vec3(c, sign + n.y * n.y * a, -n.y);
    }
    Vec3 toWorld(const Vec3& v) const { return v.x * t + v.y * b + v.z * n; }
};

// [0, 1)^2 onto the unit disk, strata kept (Shirley and Chiu's concentric map).
Vec2 concentricDisk(const Vec2& u) {
    const Vec2 o = 2.0 * u - Vec2(1.0);
    if (o.x == 0.0 && o.y == 0.0) return Vec2(0.0);
    double r, theta;
    if (std::abs(o.x) > std::abs(o.y)) {
        r = o.x, theta = (kPi / 4.0) * (o.y / o.x);
    } else {
        r = o.y, theta = kPi / 2.0 - (kPi / 4.0) * (o.x / o.y);
    }
    return r * Vec2(std::cos(theta), std::sin(theta));
}

// A cosine-weighted direction about `basis.n` (pdf cos / pi).
Vec3 cosineDirection(const Vec2& u, const Basis& basis) {
    const Vec2 d = concentricDisk(u);
    return basis.toWorld(Vec3(d.x, d.y, std::sqrt(std::max(0.0, 1.0 - glm::dot(d, d)))));
}

double luminance(double r, double g, double b) { return 0.2126 * r + 0.7152 * g + 0.0722 * b; }

// The index of the interval of the cumulative `cdf[first .. first + n]` holding u,
// and where in it u lies, [0, 1).
size_t sampleCdf(const double* cdf, size_t n, double u, double& within) {
    const double* it = std::upper_bound(cdf, cdf + n + 1, u);
    size_t k = size_t(std::max<std::ptrdiff_t>(1, it - cdf)) - 1;
    k = std::min(k, n - 1);
    const double width = cdf[k + 1] - cdf[k];
    within = width > 0.0 ? std::clamp((u - cdf[k]) / width, 0.0, std::nextafter(1.0, 0.0)) : 0.5;
    return k;
}

}  // namespace

// ---------------------------------------------------------------------------------
// Environment

EnvironmentLight::EnvironmentLight(const EnvironmentImage& map, double rotationDegrees, const Vec3& scale)
    : map_(map), cosRot_(std::cos(rotationDegrees * kPi / 180.0)),
      sinRot_(std::sin(rotationDegrees * kPi / 180.0)), scale_(scale) {
    const size_t W = size_t(map.width), H = size_t(map.height);
    prob_.assign(W * H, 0.0);
    rowCdf_.assign(H + 1, 0.0);
    colCdf_.assign(H * (W + 1), 0.0);
    const double sl = luminance(scale.r, scale.g, scale.b) > 0.0 ? 1.0 : 0.0;
    for (size_t j = 0; j < H; ++j) {
        const double sinTheta = std::sin((double(j) + 0.5) / double(H) * kPi);
        double* cdf = &colCdf_[j * (W + 1)];
        for (size_t i = 0; i < W; ++i) {
            const float* c = &map.rgb[3 * (j * W + i)];
            const double w = sl * std::max(0.0, luminance(c[0], c[1], c[2])) * sinTheta;
            prob_[j * W + i] = w;
            cdf[i + 1] = cdf[i] + w;
        }
        const double row = cdf[W];
        for (size_t i = 1; i <= W; ++i) cdf[i] = row > 0.0 ? cdf[i] / row : double(i) / double(W);
        rowCdf_[j + 1] = rowCdf_[j] + row;
    }
    total_ = rowCdf_[H];
    for (size_t j = 1; j <= H; ++j) rowCdf_[j] = total_ > 0.0 ? rowCdf_[j] / total_ : double(j) / double(H);
    for (double& p : prob_) p = total_ > 0.0 ? p / total_ : 0.0;
}

int EnvironmentLight::pixelOf(const Vec3& d, double* sinTheta) const {
    // World to the map's frame: the map turned by `rotation` about +y.
    const Vec3 m(cosRot_ * d.x - sinRot_ * d.z, d.y, sinRot_ * d.x + cosRot_ * d.z);
    const double y = std::clamp(m.y, -1.0, 1.0);
    const double u = 0.5 + std::atan2(m.x, -m.z) / (2.0 * kPi);
    const double v = std::acos(y) / kPi;
    const int i = std::clamp(int(u * map_.width), 0, map_.width - 1);
    const int j = std::clamp(int(v * map_.height), 0, map_.height - 1);
    if (sinTheta) *sinTheta = std::sqrt(std::max(0.0, 1.0 - y * y));
    return j * map_.width + i;
}

Vec3 EnvironmentLight::radiance(const Vec3& d) const {
    const float* c = &map_.rgb[3 * size_t(pixelOf(d, nullptr))];
    return Vec3(c[0], c[1], c[2]) * scale_;
}

double EnvironmentLight::pdf(const Vec3& d) const {
    double sinTheta;
    const int k = pixelOf(d, &sinTheta);
    if (!(sinTheta > 0.0)) return 0.0;
    return prob_[size_t(k)] * double(map_.width) * double(map_.height) / (2.0 * kPi * kPi * sinTheta);
}

bool EnvironmentLight::sample(const Vec2& u, Vec3& d, double& pdf, Vec3& le) const {
    if (total_ <= 0.0) return false;
    const size_t W = size_t(map_.width), H = size_t(map_.height);
    double dv, du;
    const size_t j = sampleCdf(rowCdf_.data(), H, u.y, dv);
    const size_t i = sampleCdf(&colCdf_[j * (W + 1)], W, u.x, du);
    const double theta = (double(j) + dv) / double(H) * kPi;
    const double phi = ((double(i) + du) / double(W) - 0.5) * 2.0 * kPi;
    const double sinTheta = std::sin(theta);
    if (!(sinTheta > 0.0)) return false;
    const Vec3 m(sinTheta * std::sin(phi), std::cos(theta), -sinTheta * std::cos(phi));
    d = Vec3(cosRot_ * m.x + sinRot_ * m.z, m.y, -sinRot_ * m.x + cosRot_ * m.z);  // back to world
    pdf = prob_[j * W + i] * double(W) * double(H) / (2.0 * kPi * kPi * sinTheta);
    const float* c = &map_.rgb[3 * (j * W + i)];
    le = Vec3(c[0], c[1], c[2]) * scale_;
    return pdf > 0.0;
}

// ---------------------------------------------------------------------------------
// Shader

Shader::Shader(const ResolvedScene& rs, const EmbreeScene* scene)
    : rs_(rs), scene_(scene), background_(rs.scene->image.background), textures_(*rs.scene),
      mirrorUv_(std::make_shared<const Footprints>(rs, FootprintMode::None)) {
    const CameraFrame& cam = rs.camera;
    uint32_t salt = 0;
    for (const Light& l : rs.scene->lights) {
        ++salt;
        if (l.type == LightType::Environment) {
            env_ = std::make_unique<EnvironmentLight>(*l.map, l.rotation, l.color * l.intensity);
            envSamples_ = l.samples, envShadows_ = l.shadows, envVisible_ = l.visible;
            continue;
        }
        EyeLight e{l.type, cam.toEye(l.position), glm::normalize(cam.directionToEye(l.direction)),
                   l.color * l.intensity, l.shadows};
        e.samples = l.samples;
        e.salt = salt;
        if (l.type == LightType::Ambient) e.occlusion = l.occlusionDistance;
        if (l.type == LightType::Rect) {
            const Vec3 up = cam.directionToEye(l.up);
            const Vec3 ey = glm::normalize(up - glm::dot(up, e.direction) * e.direction);
            e.ey = ey * (0.5 * l.size.y);
            e.ex = glm::normalize(glm::cross(ey, e.direction)) * (0.5 * l.size.x);
        } else if (l.type == LightType::Disk) {
            const Basis b(e.direction);
            e.ex = b.t * l.radius, e.ey = b.b * l.radius;
        } else if (l.type == LightType::Sphere) {
            e.radius = l.radius;
        }
        lights_.push_back(e);
    }
    if (lights_.empty() && !env_) {
        // A headlight at the eye plus a little ambient.
        lights_.push_back({LightType::Point, Vec3(0.0), Vec3(0, 0, 1), Vec3(1.0), false});
        lights_.push_back({LightType::Ambient, Vec3(0.0), Vec3(0, 0, 1), Vec3(0.1), false});
    }
    epsilon_ = 1e-5 * std::max({rs.zFar, rs.camera.lookAtDepth, 1e-30});
}

Shader::~Shader() = default;

Vec3 Shader::background(const Vec3& eyeDir) const {
    if (!envVisible_) return background_;
    return env_->radiance(glm::normalize(rs_.camera.directionToWorld(eyeDir)));
}

Vec3 Shader::shade(const ShadePoint& sp, const ShadeSample& at, ShadeCounts* counts, int depth) const {
    const Material& m = sp.objectId >= 0 && rs_.scene->objects[size_t(sp.objectId)].material >= 0
                            ? rs_.scene->materials[size_t(rs_.scene->objects[size_t(sp.objectId)].material)]
                            : kDefaultMaterial;
    const Vec3 N = facingNormal(sp.normal, sp.incoming);
    const Vec3 V = glm::length(sp.p) > 0.0 ? glm::normalize(-sp.p) : -sp.incoming;  // toward E
    const double eps = epsilon_ + 1e-6 * glm::length(sp.p);
    const Vec3 origin = sp.p + N * eps;
    const CameraFrame& cam = rs_.camera;
    const Vec3 albedo = textures_.albedo(sp, m);

    // Lambert plus Blinn-Phong toward L (unit), with n.L = ndl > 0.
    auto reflected = [&](const Vec3& L, double ndl) {
        Vec3 c = albedo * ndl;
        if (m.specular > 0.0) {
            const Vec3 H = glm::normalize(L + V);
            c += Vec3(m.specular * std::pow(std::max(0.0, glm::dot(N, H)), m.shininess));
        }
        return c;
    };
    // Sample j of n of light `salt` for this camera sample: stratified over all of
    // the pixel's camera samples times n.
    auto lightU = [&](uint32_t salt, int j, int n) {
        const uint64_t seed = at.seed ^ ((uint64_t(salt) * 0x9E3779B97F4A7C15ull) + uint64_t(depth) * 0xD1B54A32D192ED03ull);
        return samplePosition(at.sample * uint32_t(n) + uint32_t(j), at.count * uint32_t(n), at.pixel, seed);
    };
    // Shadow rays in chunks: `add` queues one with its weight, `flush` traces them
    // and sums the weights of the clear ones.
    std::array<RTCRay, kChunk> rays;
    std::array<Vec3, kChunk> weights;
    size_t queued = 0;
    Vec3 clear(0.0);
    auto flush = [&] {
        if (queued == 0) return;
        scene_->occludedBatch(rays.data(), queued);
        for (size_t k = 0; k < queued; ++k)
            if (!(rays[k].tfar < 0.0f)) clear += weights[k];
        queued = 0;
    };
    auto add = [&](const Vec3& dir, float tfar, const Vec3& w, long* counter) {
        EmbreeScene::setShadowRay(rays[queued], origin, dir, tfar);
        weights[queued++] = w;
        if (counts) ++*counter;
        if (queued == kChunk) flush();
    };
    long unused = 0;
    long* shadowCounter = counts ? &counts->shadowRays : &unused;

    Vec3 color(0.0);
    for (const EyeLight& l : lights_) {
        if (l.type == LightType::Ambient) {
            if (!(l.occlusion > 0.0) || !scene_) {
                color += l.radiance * albedo;
                continue;
            }
            // Ambient occlusion: the fraction of cosine-weighted rays that leave
            // the point without meeting anything within the distance.
            const Basis basis(N);
            clear = Vec3(0.0);
            for (int j = 0; j < l.samples; ++j)
                add(cosineDirection(lightU(l.salt, j, l.samples), basis), float(l.occlusion), Vec3(1.0),
                    counts ? &counts->occlusionRays : &unused);
            flush();
            color += l.radiance * albedo * (clear.x / double(l.samples));
            continue;
        }
        if (isAreaLight(l.type)) {
            // `samples` points on the light, stratified; each a point light of
            // 1/samples of the radiance.
            clear = Vec3(0.0);
            Vec3 unshadowed(0.0);
            for (int j = 0; j < l.samples; ++j) {
                const Vec2 u = lightU(l.salt, j, l.samples);
                Vec3 q;
                if (l.type == LightType::Rect) {
                    q = l.position + (2.0 * u.x - 1.0) * l.ex + (2.0 * u.y - 1.0) * l.ey;
                } else if (l.type == LightType::Disk) {
                    const Vec2 d = concentricDisk(u);
                    q = l.position + d.x * l.ex + d.y * l.ey;
                } else {
                    // Sphere: uniform in the cone of directions it fills (its
                    // visible cap), or over the whole sphere from inside.
                    const Vec3 toC = l.position - sp.p;
                    const double dc = glm::length(toC);
                    if (dc > l.radius) {
                        const double sin2 = (l.radius * l.radius) / (dc * dc);
                        const double cosMax = std::sqrt(std::max(0.0, 1.0 - sin2));
                        const double cosT = 1.0 - u.x * (1.0 - cosMax);
                        const double sinT = std::sqrt(std::max(0.0, 1.0 - cosT * cosT));
                        const double phi = 2.0 * kPi * u.y;
                        const Basis b(toC / dc);
                        const Vec3 w = b.toWorld(Vec3(sinT * std::cos(phi), sinT * std::sin(phi), cosT));
                        // The nearer intersection of the ray along w with the sphere.
                        const double proj = dc * cosT;
                        const double t = proj - std::sqrt(std::max(0.0, l.radius * l.radius - (dc * dc - proj * proj)));
                        q = sp.p + t * w;
                    } else {
                        const double z = 1.0 - 2.0 * u.x, r = std::sqrt(std::max(0.0, 1.0 - z * z));
                        const double phi = 2.0 * kPi * u.y;
                        q = l.position + l.radius * Vec3(r * std::cos(phi), r * std::sin(phi), z);
                    }
                }
                Vec3 L = q - sp.p;
                const double dist = glm::length(L);
                if (!(dist > 0.0)) continue;
                L /= dist;
                const double ndl = glm::dot(N, L);
                if (ndl <= 0.0) continue;
                // Rect and disk lights emit toward `direction` only.
                if (l.type != LightType::Sphere && glm::dot(L, l.direction) >= 0.0) continue;
                const Vec3 w = reflected(L, ndl);
                const float tfar = float(dist - 2.0 * eps);
                if (l.shadows && scene_ && tfar > 0.0f) add(L, tfar, w, shadowCounter);
                else unshadowed += w;
            }
            if (scene_) flush();
            color += (clear + unshadowed) * l.radiance / double(l.samples);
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
            if (tfar > 0.0f) {
                if (counts) ++counts->shadowRays;
                if (scene_->occluded(origin, L, 0.0f, tfar)) continue;
            }
        }
        color += reflected(L, ndl) * l.radiance;
    }

    if (env_ && envSamples_ > 0) {
        // Diffuse light from the environment, by multiple importance sampling:
        // nE directions from the map's distribution and nC cosine-weighted ones,
        // each weighted by the balance heuristic 1 / (nE pE + nC pC).
        const int n = envSamples_, nE = (n + 1) / 2, nC = n / 2;
        const Basis basis(N);
        const uint32_t salt = uint32_t(rs_.scene->lights.size()) + 1u;
        const Vec3 diffuse = albedo / kPi;
        clear = Vec3(0.0);
        Vec3 unshadowed(0.0);
        for (int j = 0; j < n; ++j) {
            const Vec2 u = lightU(salt, j, n);
            Vec3 dEye, le;
            double pe, cosine;
            if (j < nE) {
                Vec3 dWorld;
                if (!env_->sample(u, dWorld, pe, le)) continue;
                dEye = cam.directionToEye(dWorld);
                cosine = glm::dot(N, dEye);
                if (cosine <= 0.0) continue;
            } else {
                dEye = cosineDirection(u, basis);
                cosine = glm::dot(N, dEye);
                if (cosine <= 0.0) continue;
                const Vec3 dWorld = cam.directionToWorld(dEye);
                le = env_->radiance(dWorld);
                pe = env_->pdf(dWorld);
            }
            if (le == Vec3(0.0)) continue;
            const Vec3 w = le * diffuse * cosine / (double(nE) * pe + double(nC) * cosine / kPi);
            if (envShadows_ && scene_) add(dEye, INFINITY, w, shadowCounter);
            else unshadowed += w;
        }
        if (scene_) flush();
        color += clear + unshadowed;
    }

    if (m.mirror > 0.0 && scene_) {
        Vec3 mirrored = background_;
        if (depth < kMaxMirrorDepth) {
            const Vec3 r = glm::reflect(sp.incoming, N);
            mirrored = background(r);
            SegmentHit hit;
            if (counts) ++counts->mirrorRays;
            if (scene_->intersect(-1, origin, r, 0.0f, INFINITY, hit)) {
                ShadePoint next{origin + double(hit.t) * r, hit.normal, r, hit.objectId};
                if (mirrorUv_->textured(hit.objectId)) mirrorUv_->fill(next, hitUv(rs_, hit), -1);
                mirrored = shade(next, at, counts, depth + 1);
            }
        }
        color = (1.0 - m.mirror) * color + m.mirror * mirrored;
    }
    return color;
}

}  // namespace cz
