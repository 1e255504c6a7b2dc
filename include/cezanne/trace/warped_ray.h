// Tracing one warped ray (SPEC 4): the curve gamma(z) = T_z^-1(X) of eye points
// that land on screen point X, as a polyline of straight chords, one per depth
// slab, in depth order, stopping at the first hit; slabs are split only where the
// chord strays more than `tol` pixels from X, and a hit is refined until its
// reprojection residual |T(H) - X| is within `tol`.
//
// The intersector is any callable bool(const Vec3& org, const Vec3& dir,
// SegmentHit& hit) that finds the first hit on org + t dir, t in [0, 1 + eps]
// (the Embree scene of one subset, or a test's analytic scene). The proximity
// query bool(const Vec3& center, double radius) says whether any geometry lies
// within the ball; a slab whose curve surely stays inside a ball with nothing in
// it is skipped instead of subdivided ("model only what the scene needs").
#pragma once

#include "cezanne/image/pixel.h"
#include "cezanne/projection/projection.h"
#include "cezanne/scene/resolve.h"
#include "cezanne/trace/embree_scene.h"

namespace cz {

struct WarpedRaySettings {
    double tol = 0.05;          // pixels
    int maxSplitDepth = 24;     // slab subdivision levels
    int maxRefineSteps = 40;    // hit refinement iterations
    float chordOverlap = 1e-5f; // the intersector's tfar = 1 + overlap: chords share ends
};

struct WarpedRayHit {
    bool hit = false;
    SegmentHit segment;       // what was hit
    Vec3 p{0.0};              // eye-space hit point H
    Vec3 direction{0.0, 0.0, 1.0};  // unit direction of the chord that hit (eye space)
    double residual = 0.0;    // |T(H) - X| in pixels
    unsigned flags = 0;       // PixelFlags
    int chords = 0;           // slab chords traced (refinement excluded)
    int rays = 0;             // segments sent to the intersector, refinement included
};

// Converts screen offsets into pixels for the residual and the chord test.
struct PixelMetric {
    Window window;
    int width = 1, height = 1;
    double pixels(const Vec2& dX) const { return window.pixels(dX, width, height); }
};

// Axis-aligned box in eye space (a subset's geometry).
struct EyeBox {
    Vec3 lo{-kInf}, hi{kInf};
};

namespace detail {

struct CurvePoint {
    double z = 0.0;
    Vec3 p{0.0};
    bool ok = false;
};

}  // namespace detail

// Traces the warped ray of X under `proj` over eye depths [z0, z1], skipping the
// parts of the curve that stay clear of `bounds`.
template <class Intersect, class Near>
WarpedRayHit traceWarpedRay(const Projection& proj, const Vec2& X, double z0, double z1,
                            const EyeBox& bounds, const PixelMetric& metric,
                            const WarpedRaySettings& set, Intersect&& intersect, Near&& near) {
    using detail::CurvePoint;
    WarpedRayHit out;
    if (!(z1 > z0)) {
        out.flags |= kFlagNoInverse;
        return out;
    }
    bool anyInverse = false;
    auto curve = [&](double z) {
        const Inverse inv = proj.inverse(X, z);
        if (inv.status == InverseStatus::Fold) out.flags |= kFlagFold;
        anyInverse |= inv.ok();
        return CurvePoint{z, inv.p, inv.ok()};
    };
    const bool straight = proj.raysAreStraight();
    // The error of a chord (SPEC 4): where its midpoint lands, in pixels from X.
    auto chordError = [&](const Vec3& a, const Vec3& b) {
        return metric.pixels(proj.forward(0.5 * (a + b)) - X);
    };
    auto residual = [&](const Vec3& h) { return metric.pixels(proj.forward(h) - X); };

    // Refines a chord hit: split the chord at the hit's depth, on the curve, and
    // keep the half that still hits, until the residual is within tol.
    // Returns false when the refined curve misses (the chord's hit was not real).
    auto refine = [&](CurvePoint a, CurvePoint b, SegmentHit hit) {
        for (int step = 0;; ++step) {
            const Vec3 h = a.p + double(hit.t) * (b.p - a.p);
            const double r = residual(h);
            if (r <= set.tol || step >= set.maxRefineSteps) {
                if (r > set.tol) out.flags |= kFlagUnrefined;
                out.hit = true;
                out.segment = hit;
                out.p = h;
                out.direction = glm::normalize(b.p - a.p);
                out.residual = r;
                return true;
            }
            const CurvePoint m = curve(h.z);
            if (!m.ok || m.z <= a.z || m.z >= b.z) {
                out.flags |= kFlagUnrefined;  // cannot split further; keep this hit
                out.hit = true, out.segment = hit, out.p = h, out.residual = r;
                out.direction = glm::normalize(b.p - a.p);
                return true;
            }
            SegmentHit sub;
            ++out.rays;
            if (intersect(a.p, m.p - a.p, sub)) {
                b = m, hit = sub;
                continue;
            }
            ++out.rays;
            if (intersect(m.p, b.p - m.p, sub)) {
                a = m, hit = sub;
                continue;
            }
            return false;
        }
    };

    // Where to split a slab: in the middle of log z when it spans more than a
    // factor 2 (the curves are power laws in z near the eye), else in the middle.
    auto splitDepth = [](double za, double zb) {
        return zb > 2.0 * za && za > 0.0 ? std::sqrt(za * zb) : 0.5 * (za + zb);
    };
    // Whether the curve through a, m, b surely misses the geometry: the box of the
    // three points, padded by the curve's bulge off the chord at m, is clear of it.
    // Then, for slabs small against the scene, whether the ball around them holds
    // no geometry (one point query instead of a subtree of chords).
    const double sceneRadius = 0.5 * glm::length(bounds.hi - bounds.lo);
    auto clearOf = [&](const Vec3& a, const Vec3& b, const Vec3& m) {
        const double pad = 2.0 * glm::length(m - 0.5 * (a + b));
        const Vec3 lo = glm::min(glm::min(a, b), m) - pad, hi = glm::max(glm::max(a, b), m) + pad;
        if (lo.x > bounds.hi.x || hi.x < bounds.lo.x || lo.y > bounds.hi.y || hi.y < bounds.lo.y)
            return true;
        const Vec3 mid = 0.5 * (a + b);
        const double radius = std::max(glm::length(b - mid), glm::length(m - mid)) + pad;
        return radius < 0.25 * sceneRadius && !near(mid, radius);
    };

    // Slabs still to visit, nearest on top.
    struct Slab {
        CurvePoint a, b;
        int depth;
    };
    Slab stack[64];
    int top = 0;
    stack[top++] = {curve(z0), curve(z1), 0};
    while (top > 0) {
        Slab s = stack[--top];
        const bool canSplit = s.depth < set.maxSplitDepth && top + 2 <= 64;
        if (!s.a.ok || !s.b.ok) {
            // The curve is broken in this slab. Bisect to where it starts or ends;
            // where both ends are empty, look inside a few levels for a piece.
            if (straight || !canSplit) continue;
            if (!s.a.ok && !s.b.ok) {
                if (s.depth >= 4) continue;
            } else {
                CurvePoint good = s.a.ok ? s.a : s.b, bad = s.a.ok ? s.b : s.a;
                for (int k = 0; k < 48 && std::abs(good.z - bad.z) > 1e-12 * good.z; ++k) {
                    const CurvePoint m = curve(0.5 * (good.z + bad.z));
                    (m.ok ? good : bad) = m;
                }
                if (s.a.ok) s.b = good;
                else s.a = good;
                if (!(s.b.z > s.a.z)) continue;
                if (s.a.ok && s.b.ok) {
                    stack[top++] = {s.a, s.b, s.depth};
                    continue;
                }
            }
            const CurvePoint m = curve(splitDepth(s.a.z, s.b.z));
            stack[top++] = {m, s.b, s.depth + 1};
            stack[top++] = {s.a, m, s.depth + 1};
            continue;
        }
        if (!straight && canSplit && chordError(s.a.p, s.b.p) > set.tol) {
            const CurvePoint m = curve(splitDepth(s.a.z, s.b.z));
            if (m.ok && clearOf(s.a.p, s.b.p, m.p)) continue;
            stack[top++] = {m, s.b, s.depth + 1};
            stack[top++] = {s.a, m, s.depth + 1};
            continue;
        }
        SegmentHit hit;
        ++out.chords;
        ++out.rays;
        if (intersect(s.a.p, s.b.p - s.a.p, hit) && refine(s.a, s.b, hit)) break;
    }
    if (!anyInverse) out.flags |= kFlagNoInverse;
    return out;
}

}  // namespace cz
