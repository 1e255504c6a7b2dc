// Tracing one warped ray (SPEC 4): the curve gamma(z) = T_z^-1(X) of eye points
// that land on screen point X, as a polyline of straight chords, one per depth
// slab, in depth order, stopping at the first hit; slabs are split only where the
// chord's midpoint strays more than `tol` pixels from X, and a hit is refined
// until its reprojection residual |T(H) - X| is within `tol`.
//
// The walk is resumable (WarpedRayWalker): it hands out one segment at a time and
// is told whether it hit, so a tile can send the segments of all its rays to
// Embree as one coherent stream (trace/render.cpp), and traceWarpedRay() runs it
// with one intersector call per segment.
//
// The proximity query bool(const Vec3& center, double radius) says whether any
// geometry lies within a ball; a slab whose curve surely stays inside a ball with
// nothing in it is skipped instead of subdivided ("model only what the scene
// needs").
#pragma once

#include "cezanne/image/pixel.h"
#include "cezanne/projection/projection.h"
#include "cezanne/scene/resolve.h"
#include "cezanne/trace/embree_scene.h"

namespace cz {

struct WarpedRaySettings {
    double tol = 0.05;          // pixels
    int maxSplitDepth = 24;     // slab subdivision levels (at most 29: the walk keeps 32 slabs)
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

template <class Near>
class WarpedRayWalker {
public:
    // The warped ray of X under `proj` over eye depths [z0, z1], skipping the
    // parts of the curve that stay clear of `bounds` or of everything `near` knows.
    WarpedRayWalker(const Projection& proj, const Vec2& X, double z0, double z1,
                    const EyeBox& bounds, const PixelMetric& metric,
                    const WarpedRaySettings& set, Near near)
        : proj_(proj), X_(X), bounds_(bounds), metric_(metric), set_(set), near_(near),
          straight_(proj.raysAreStraight()),
          sceneRadius_(0.5 * glm::length(bounds.hi - bounds.lo)) {
        if (!(z1 > z0)) {
            out_.flags |= kFlagNoInverse;
            state_ = State::Done;
            return;
        }
        stack_[top_++] = {curve(z0), curve(z1), 0};
    }

    // The next segment org + t dir (t in [0, 1 + overlap]) to intersect; false
    // when the walk is over (then result() is final).
    bool next(Vec3& org, Vec3& dir) {
        if (state_ == State::Refine || state_ == State::RefineSecond) {
            org = state_ == State::Refine ? ra_.p : rm_.p;
            dir = (state_ == State::Refine ? rm_.p : rb_.p) - org;
            ++out_.rays;
            return true;
        }
        if (state_ == State::Done || !nextChord()) {
            finish();
            return false;
        }
        org = chordA_.p;
        dir = chordB_.p - chordA_.p;
        ++out_.chords;
        ++out_.rays;
        state_ = State::Chord;
        return true;
    }

    // Whether the segment last handed out hit, and what.
    void report(bool hit, const SegmentHit& h) {
        switch (state_) {
        case State::Chord:
            state_ = State::Search;
            if (hit) startRefine(chordA_, chordB_, h);
            break;
        case State::Refine:
            if (hit) {
                rb_ = rm_;
                refineStep(h);
            } else {
                state_ = State::RefineSecond;
            }
            break;
        case State::RefineSecond:
            if (hit) {
                ra_ = rm_;
                refineStep(h);
            } else {
                state_ = State::Search;  // the chord's hit was not on the curve: go on
            }
            break;
        default:
            break;
        }
    }

    bool done() const { return state_ == State::Done; }
    const WarpedRayHit& result() const { return out_; }

private:
    struct CurvePoint {
        double z = 0.0;
        Vec3 p{0.0};
        bool ok = false;
    };
    struct Slab {
        CurvePoint a, b;
        int depth;
    };
    enum class State { Search, Chord, Refine, RefineSecond, Done };

    CurvePoint curve(double z) {
        const Inverse inv = proj_.inverse(X_, z);
        if (inv.status == InverseStatus::Fold) out_.flags |= kFlagFold;
        anyInverse_ |= inv.ok();
        return {z, inv.p, inv.ok()};
    }

    // The error of a chord (SPEC 4): where its midpoint lands, in pixels from X.
    double chordError(const Vec3& a, const Vec3& b) const {
        return metric_.pixels(proj_.forward(0.5 * (a + b)) - X_);
    }

    // Split in the middle of log z where a slab spans more than a factor 2 (the
    // curves are power laws in z near the eye), else in the middle.
    static double splitDepth(double za, double zb) {
        return zb > 2.0 * za && za > 0.0 ? std::sqrt(za * zb) : 0.5 * (za + zb);
    }

    // Whether the curve through a, m, b surely misses the geometry: the box of the
    // three points, padded by the curve's bulge off the chord at m, is clear of the
    // subset's box; or, for slabs small against the scene, the ball around them
    // holds nothing (one point query instead of a subtree of chords).
    bool clearOf(const Vec3& a, const Vec3& b, const Vec3& m) {
        const Vec3 mid = 0.5 * (a + b);
        const double pad = 2.0 * glm::length(m - mid);
        if (boxClear(glm::min(glm::min(a, b), m) - pad, glm::max(glm::max(a, b), m) + pad)) return true;
        const double radius = std::max(glm::length(b - mid), glm::length(m - mid)) + pad;
        return radius < 0.25 * sceneRadius_ && !near_(mid, radius);
    }

    // Whether the box [lo, hi] misses the subset's box across the view (x or y).
    bool boxClear(const Vec3& lo, const Vec3& hi) const {
        return lo.x > bounds_.hi.x || hi.x < bounds_.lo.x || lo.y > bounds_.hi.y || hi.y < bounds_.lo.y;
    }
    bool chordClear(const Vec3& a, const Vec3& b) const { return boxClear(glm::min(a, b), glm::max(a, b)); }

    void push(const CurvePoint& a, const CurvePoint& b, int depth) { stack_[top_++] = {a, b, depth}; }

    // Pops slabs until one is a chord to trace (chordA_, chordB_).
    bool nextChord() {
        while (top_ > 0) {
            Slab s = stack_[--top_];
            const bool canSplit = s.depth < set_.maxSplitDepth && top_ + 2 <= kStack;
            if (!s.a.ok || !s.b.ok) {
                // The curve is broken in this slab. Bisect to where it starts or
                // ends; where both ends are empty, look inside a few levels.
                if (straight_ || !canSplit) continue;
                if (!s.a.ok && !s.b.ok) {
                    if (s.depth >= 4) continue;
                    const CurvePoint m = curve(splitDepth(s.a.z, s.b.z));
                    push(m, s.b, s.depth + 1);
                    push(s.a, m, s.depth + 1);
                    continue;
                }
                CurvePoint good = s.a.ok ? s.a : s.b, bad = s.a.ok ? s.b : s.a;
                for (int k = 0; k < 48 && std::abs(good.z - bad.z) > 1e-12 * good.z; ++k) {
                    const CurvePoint m = curve(0.5 * (good.z + bad.z));
                    (m.ok ? good : bad) = m;
                }
                if (s.a.ok) s.b = good;
                else s.a = good;
                if (s.b.z > s.a.z) push(s.a, s.b, s.depth);
                continue;
            }
            if (!straight_ && canSplit && chordError(s.a.p, s.b.p) > set_.tol) {
                const CurvePoint m = curve(splitDepth(s.a.z, s.b.z));
                if (m.ok && clearOf(s.a.p, s.b.p, m.p)) continue;
                push(m, s.b, s.depth + 1);
                push(s.a, m, s.depth + 1);
                continue;
            }
            // A chord clear of the subset's box cannot hit (and may be far beyond
            // what Embree accepts: a sphere's curve outside its disk runs to 1e18).
            if (chordClear(s.a.p, s.b.p)) continue;
            chordA_ = s.a;
            chordB_ = s.b;
            return true;
        }
        return false;
    }

    // A chord hit: refine by splitting the chord at the hit's depth, on the curve,
    // and keeping the half that still hits, until the residual is within tol.
    void startRefine(const CurvePoint& a, const CurvePoint& b, const SegmentHit& h) {
        ra_ = a;
        rb_ = b;
        step_ = 0;
        refineStep(h);
    }

    void refineStep(const SegmentHit& h) {
        const Vec3 H = ra_.p + double(h.t) * (rb_.p - ra_.p);
        const double r = metric_.pixels(proj_.forward(H) - X_);
        bool accept = r <= set_.tol || step_ >= set_.maxRefineSteps;
        if (!accept) {
            rm_ = curve(H.z);
            if (!rm_.ok || rm_.z <= ra_.z || rm_.z >= rb_.z) accept = true;  // cannot split further
        }
        if (accept) {
            if (r > set_.tol) out_.flags |= kFlagUnrefined;
            out_.hit = true;
            out_.segment = h;
            out_.p = H;
            out_.direction = glm::normalize(rb_.p - ra_.p);
            out_.residual = r;
            state_ = State::Done;
            finish();
            return;
        }
        ++step_;
        state_ = State::Refine;
    }

    void finish() {
        if (!anyInverse_) out_.flags |= kFlagNoInverse;
        state_ = State::Done;
    }

    static constexpr int kStack = 32;  // depth-first: at most maxSplitDepth + 2 slabs wait
    const Projection& proj_;
    Vec2 X_;
    const EyeBox& bounds_;
    const PixelMetric& metric_;
    const WarpedRaySettings& set_;
    Near near_;
    bool straight_;
    double sceneRadius_;
    WarpedRayHit out_;
    bool anyInverse_ = false;
    State state_ = State::Search;
    Slab stack_[kStack];
    int top_ = 0;
    CurvePoint chordA_, chordB_;  // the chord handed out
    CurvePoint ra_, rb_, rm_;     // refinement: the hit chord and its split point
    int step_ = 0;
};

// Traces the warped ray of X under `proj` over eye depths [z0, z1] with one
// intersector call, bool(const Vec3& org, const Vec3& dir, SegmentHit&), per segment.
template <class Intersect, class Near>
WarpedRayHit traceWarpedRay(const Projection& proj, const Vec2& X, double z0, double z1,
                            const EyeBox& bounds, const PixelMetric& metric,
                            const WarpedRaySettings& set, Intersect&& intersect, Near&& near) {
    WarpedRayWalker<Near&> walker(proj, X, z0, z1, bounds, metric, set, near);
    Vec3 org, dir;
    while (walker.next(org, dir)) {
        SegmentHit hit;
        const bool h = intersect(org, dir, hit);
        walker.report(h, hit);
    }
    return walker.result();
}

}  // namespace cz
