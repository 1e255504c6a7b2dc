// Presets, defaults, depth range, near_clip and window (docs/projection.md "Presets" and 3).
#include "cezanne/scene/resolve.h"

#include <algorithm>
#include <map>

namespace cz {
namespace {

// One row of the preset table of docs/projection.md, with L = |look_at - eye|.
struct Preset {
    double n;
    std::string surface;  // plane, sphere or cylinder, pinned at L
    Vec3 skew{0.0, 0.0, 1.0};
    bool pivotAtL = false;
};

const std::map<std::string, Preset>& presets() {
    static const std::map<std::string, Preset> table = {
        {"perspective", {-1.0, "plane"}},
        {"orthographic", {0.0, "plane"}},
        {"inverse", {1.0, "plane"}},
        {"accelerated", {-2.0, "plane"}},
        {"oblique", {0.0, "plane", {-0.3536, -0.3536, 1.0}, true}},
        {"spherical", {-1.0, "sphere"}},
        {"cylindrical", {-1.0, "cylinder"}},
    };
    return table;
}

Surface resolveSurface(const std::string& kind, const std::optional<SurfaceDesc>& desc, double L,
                       double halfA, double halfB) {
    if (kind == "sphere") return SphereSurface{desc && desc->radius ? *desc->radius : L};
    if (kind == "cylinder") return CylinderSurface{desc && desc->radius ? *desc->radius : L};
    if (kind == "bezier") {
        BezierSurface b;
        for (auto& row : b.depths) row.fill(L);
        if (desc && desc->depths) b.depths = *desc->depths;
        b.halfA = halfA;
        b.halfB = halfB;
        return b;
    }
    return PlaneSurface{desc && desc->distance ? *desc->distance : L};
}

}  // namespace

std::array<double, 2> halfAngles(double fovDegrees, int width, int height) {
    const double half = 0.5 * fovDegrees * kPi / 180.0;
    const double aspect = double(width) / double(height);
    if (aspect >= 1.0) return {std::atan(aspect * std::tan(half)), half};
    return {half, std::atan(std::tan(half) / aspect)};
}

Window surfaceWindow(const Surface& surface, double halfA, double halfB, int width, int height) {
    // Dense samples of the field of view: its boundary and a grid inside.
    constexpr int N = 64;
    double xmin = kInf, xmax = -kInf, ymin = kInf, ymax = -kInf;
    for (int j = 0; j <= N; ++j) {
        for (int i = 0; i <= N; ++i) {
            const double a = -halfA + 2.0 * halfA * i / N, b = -halfB + 2.0 * halfB * j / N;
            const double ta = std::tan(a), tb = std::tan(b);
            const double zs = surfaceDepth(surface, ta, tb);
            xmin = std::min(xmin, zs * ta), xmax = std::max(xmax, zs * ta);
            ymin = std::min(ymin, zs * tb), ymax = std::max(ymax, zs * tb);
        }
    }
    // Widen about the center in one axis to the image aspect.
    const double aspect = double(width) / double(height);
    const double cx = 0.5 * (xmin + xmax), cy = 0.5 * (ymin + ymax);
    double w = xmax - xmin, h = ymax - ymin;
    if (w < h * aspect) w = h * aspect;
    else h = w / aspect;
    return {cx - 0.5 * w, cx + 0.5 * w, cy - 0.5 * h, cy + 0.5 * h};
}

std::array<double, 2> objectDepthRange(const Object& object, const CameraFrame& camera) {
    double lo = kInf, hi = -kInf;
    if (const auto* s = std::get_if<Sphere>(&object.geometry)) {
        const double z = camera.toEye(s->center).z;
        lo = z - s->radius, hi = z + s->radius;
    } else {
        for (const Vec3& v : std::get<TriangleMesh>(object.geometry).positions) {
            const double z = camera.toEye(v).z;
            lo = std::min(lo, z), hi = std::max(hi, z);
        }
    }
    // Depth is linear, so the copies shift the range by their offsets' depths.
    double shiftLo = 0.0, shiftHi = 0.0;
    for (int k = 0; k < 3; ++k) {
        Vec3 step(0.0);
        step[k] = object.repeatStep[k] * (object.repeatCount[k] - 1);
        const double dz = glm::dot(step, camera.forward);
        shiftLo += std::min(0.0, dz), shiftHi += std::max(0.0, dz);
    }
    return {lo + shiftLo, hi + shiftHi};
}

ResolvedScene resolveScene(const Scene& scene) {
    ResolvedScene rs;
    rs.scene = &scene;
    rs.width = scene.image.width;
    rs.height = scene.image.height;
    rs.spp = scene.image.spp;
    rs.warnings = scene.warnings;

    // Camera frame (docs/projection.md).
    const CameraDesc& cam = scene.camera;
    CameraFrame& frame = rs.camera;
    frame.eye = cam.eye;
    const Vec3 view = cam.lookAt - cam.eye;
    frame.lookAtDepth = glm::length(view);
    if (!(frame.lookAtDepth > 0.0))
        throw InputError(cam.loc, "camera.look_at", "expected a point different from camera.eye");
    frame.forward = view / frame.lookAtDepth;
    const Vec3 side = glm::cross(frame.forward, cam.up);
    if (!(glm::length(side) > 1e-12 * glm::length(cam.up)))
        throw InputError(cam.loc, "camera.up", "expected a vector not parallel to look_at - eye");
    frame.right = glm::normalize(side);
    frame.up = glm::cross(frame.right, frame.forward);
    const auto [A, B] = halfAngles(cam.fov, rs.width, rs.height);
    frame.halfA = A;
    frame.halfB = B;
    const double L = frame.lookAtDepth;

    // Depth range and near_clip (docs/projection.md): geometry depths, in front of near_clip.
    double geomLo = kInf, geomHi = -kInf;
    for (const Object& o : scene.objects) {
        const auto r = objectDepthRange(o, frame);
        geomLo = std::min(geomLo, r[0]), geomHi = std::max(geomHi, r[1]);
    }
    const double zFar = cam.depthRange ? (*cam.depthRange)[1] : geomHi;
    rs.nearClip = cam.nearClip ? *cam.nearClip : 1e-4 * (zFar > 0.0 ? zFar : L);
    if (cam.depthRange) {
        rs.zNear = (*cam.depthRange)[0];
        rs.zFar = (*cam.depthRange)[1];
    } else if (geomHi > rs.nearClip) {
        rs.zNear = std::max(geomLo, rs.nearClip);
        rs.zFar = geomHi;
    } else if (cam.nearClip && geomHi > 0.0) {
        // Geometry in front of the eye, all of it closer than near_clip: every pixel
        // would be clipped (and flagged) without a word.
        throw InputError(cam.loc, "camera.near_clip",
                         "near_clip = " + std::to_string(*cam.nearClip) +
                             " lies beyond all the geometry (the farthest is at depth " +
                             std::to_string(geomHi) + "): expected a near_clip below it");
    } else {
        rs.zNear = rs.zFar = L;  // nothing in front of the eye
        rs.warnings.push_back(scene.file.string() + ": no geometry in front of the camera");
    }

    // Projections: preset row, then the explicit parameters over it.
    for (size_t i = 0; i < scene.projections.size(); ++i) {
        const ProjectionDesc& d = scene.projections[i];
        const std::string presetName = d.preset.value_or("perspective");
        const auto it = presets().find(presetName);
        if (it == presets().end())
            throw InputError(d.loc, "projection[" + std::to_string(i) + "].preset",
                             "expected one of perspective, orthographic, inverse, accelerated, "
                             "oblique, spherical, cylindrical; got '" + presetName + "'");
        const Preset& pre = it->second;

        ResolvedProjection rp;
        Projection& m = rp.model;
        m.name = d.name;
        m.n.fill(pre.n);
        if (d.n) m.n = *d.n;
        m.C.fill(Vec2(0.0));
        if (d.center) m.C = *d.center;
        m.K = d.skew ? *d.skew : pre.skew;
        m.skewPivot = d.skewPivot ? *d.skewPivot : (pre.pivotAtL ? L : 0.0);
        const std::string kind = d.surface && !d.surface->kind.empty() ? d.surface->kind : pre.surface;
        m.surface = resolveSurface(kind, d.surface, L, A, B);
        m.zNear = rs.zNear;
        m.zFar = rs.zFar;
        rp.fit = d.fit;
        rp.fitControls = d.fitControls;
        rp.layer = d.layer;
        rs.projections.push_back(std::move(rp));

        if (i > 0 && d.window)
            rs.warnings.push_back(formatLocation(d.loc, "projection[" + std::to_string(i) + "].window") +
                                  "ignored: every projection is drawn in the default projection's window");
    }
    for (const Object& o : scene.objects) rs.projections[size_t(o.projection)].objectCount++;

    // The window of the default projection (docs/projection.md).
    const ProjectionDesc& pd = scene.projections.front();
    if (pd.window) {
        const auto& w = *pd.window;
        rs.window = {w[0], w[1], w[2], w[3]};
    } else {
        rs.window = surfaceWindow(rs.projections.front().model.surface, A, B, rs.width, rs.height);
    }
    return rs;
}

}  // namespace cz
