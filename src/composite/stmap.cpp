// STMaps: the map from a projection's pixels to a perspective plate from the eye and
// its inverse, from the projection's own T and T^-1 (one depth serves the whole ray).
#include "cezanne/composite/stmap.h"

#include "cezanne/common/error.h"

#include <tbb/parallel_for.h>

#include <atomic>
#include <cmath>
#include <cstdio>
#include <string>

namespace cz {

bool raysMeetAtEye(const Projection& p) {
    if (!p.raysAreStraight() || p.n[0] != -1.0 || p.C[0] != Vec2(0.0)) return false;
    return (p.K.x == 0.0 && p.K.y == 0.0) || p.skewPivot == 0.0;
}

namespace {

std::string num(double v) {
    char buf[32];
    std::snprintf(buf, sizeof buf, "%.6g", v);
    return buf;
}

// Why the rays of `p` give no single map, for the message.
std::string whyNoMap(const Projection& p) {
    if (!p.raysAreStraight())
        return "its warped rays bend (n or C change with depth, n is neither 0 nor -1, or C is "
               "not 0 on a curved surface), so a pixel looks in different directions at "
               "different depths";
    if (p.n[0] == 0.0)
        return "its warped rays are straight but parallel (n = 0), not rays from the eye";
    if (p.C[0] != Vec2(0.0))
        return "its warped rays are straight but meet at C = (" + num(p.C[0].x) + ", " + num(p.C[0].y) + "), not at the eye";
    return "its skew pivots at z_k = " + num(p.skewPivot) +
           ", so its straight rays miss the eye (a pivot of 0 keeps them on it)";
}

SourceLoc projectionLoc(const ResolvedScene& rs, size_t i) {
    if (rs.scene && i < rs.scene->projections.size()) {
        SourceLoc loc = rs.scene->projections[i].loc;
        if (loc.file.empty()) loc.file = rs.scene->file.string();
        return loc;
    }
    return SourceLoc{rs.scene ? rs.scene->file.string() : std::string(), 0};
}

// The plate position (s, t) of an eye direction (d.x / d.z, d.y / d.z) = u.
Vec2 plateST(const PlateDesc& plate, const Vec2& u) {
    return {0.5 * (u.x / plate.tanA + 1.0), 0.5 * (u.y / plate.tanB + 1.0)};
}

}  // namespace

Stmap makeStmap(const ResolvedScene& rs, const StmapSettings& settings) {
    const std::string file = rs.scene ? rs.scene->file.string() : std::string();
    // The projection: the only one with objects (projection 0 when none has any).
    int chosen = -1, holding = 0;
    for (size_t i = 0; i < rs.projections.size(); ++i)
        if (rs.projections[i].objectCount > 0) {
            ++holding;
            if (chosen < 0) chosen = int(i);
        }
    if (holding > 1)
        throw InputError(SourceLoc{file, 0}, "",
                         "stmap: " + std::to_string(holding) +
                             " projections hold objects; a pixel's map depends on which subset "
                             "it shows, so one STMap exists only for a scene drawn by one projection");
    if (chosen < 0) chosen = 0;
    const ResolvedProjection& rp = rs.projections[size_t(chosen)];
    const Projection& model = rp.model;
    if (!raysMeetAtEye(model))
        throw InputError(projectionLoc(rs, size_t(chosen)), "",
                         "stmap: projection '" + model.name + "': " + whyNoMap(model) +
                             ": no single 2D map from a perspective plate exists");

    PlateDesc plate;
    plate.fov = settings.plateFov ? *settings.plateFov : (rs.scene ? rs.scene->camera.fov : 90.0);
    if (!(plate.fov > 0.0 && plate.fov < 180.0))
        throw InputError("stmap: --plate-fov " + num(plate.fov) +
                         ": expected degrees in (0, 180)");
    plate.overscan = settings.overscan;
    if (!(plate.overscan >= 1.0 && plate.overscan <= 8.0))
        throw InputError("stmap: --overscan " + num(plate.overscan) +
                         ": expected a factor in [1, 8]");
    const double halfFov = 0.5 * plate.fov * kPi / 180.0;
    plate.renderFov = 2.0 * std::atan(plate.overscan * std::tan(halfFov)) * 180.0 / kPi;
    if (!(plate.renderFov < 180.0))
        throw InputError("stmap: --plate-fov with --overscan gives a plate of " +
                         num(plate.renderFov) + " degrees; expected under 180");
    plate.width = std::max(1, int(std::lround(plate.overscan * rs.width)));
    plate.height = std::max(1, int(std::lround(plate.overscan * rs.height)));
    const auto [A, B] = halfAngles(plate.renderFov, plate.width, plate.height);
    plate.tanA = std::tan(A);
    plate.tanB = std::tan(B);

    Stmap map;
    map.plate = plate;
    map.projection = chosen;
    map.forward = Image(rs.width, rs.height);
    map.inverse = Image(plate.width, plate.height);
    // Every ray from the eye is the same at any depth: L is one depth to solve at.
    const double z = rs.camera.lookAtDepth;
    std::atomic<long> undefinedF{0}, undefinedI{0};

    // Output pixel -> plate: the pixel's ray, a direction from the eye.
    tbb::parallel_for(0, rs.height, [&](int j) {
        long undefined = 0;
        for (int i = 0; i < rs.width; ++i) {
            Pixel& px = map.forward.at(i, j);
            px = Pixel{};
            const Vec2 X = rp.placement.invert(rs.window.screenPoint(i + 0.5, j + 0.5, rs.width, rs.height));
            const Inverse inv = model.inverse(X, z);
            const Vec2 st = inv.ok() && inv.p.z > 0.0
                                ? plateST(plate, Vec2(inv.p.x, inv.p.y) / inv.p.z)
                                : Vec2(NAN);
            if (std::isfinite(st.x) && std::isfinite(st.y)) {
                px.r = float(st.x);
                px.g = float(st.y);
                px.a = 1.0f;
            } else {
                ++undefined;
            }
        }
        undefinedF += undefined;
    });

    // Plate pixel -> output: T of a point in the pixel's direction.
    tbb::parallel_for(0, plate.height, [&](int j) {
        long undefined = 0;
        for (int i = 0; i < plate.width; ++i) {
            Pixel& px = map.inverse.at(i, j);
            px = Pixel{};
            const Vec2 u{(2.0 * (i + 0.5) / plate.width - 1.0) * plate.tanA,
                         (1.0 - 2.0 * (j + 0.5) / plate.height) * plate.tanB};
            const Vec3 p{u.x * z, u.y * z, z};
            bool ok = model.onPrincipalSheet(p);
            Vec2 st(NAN);
            if (ok) {
                const Vec2 image = rs.window.imagePoint(rp.placement.apply(model.forward(p)),
                                                        rs.width, rs.height);
                st = {image.x / rs.width, 1.0 - image.y / rs.height};
            }
            if (ok && std::isfinite(st.x) && std::isfinite(st.y)) {
                px.r = float(st.x);
                px.g = float(st.y);
                px.a = 1.0f;
            } else {
                ++undefined;
            }
        }
        undefinedI += undefined;
    });
    map.forwardUndefined = undefinedF;
    map.inverseUndefined = undefinedI;
    return map;
}

}  // namespace cz
