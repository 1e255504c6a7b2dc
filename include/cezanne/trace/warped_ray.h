// Tracing one warped ray (docs/projection.md): the curve gamma(z) = T_z^-1(X) of eye points
// that land on screen point X, as a polyline of straight chords, one per depth
// slab, in depth order, stopping at the first hit; slabs are split only where the
// chord's midpoint strays more than `tol` pixels from X (or, stricter than the
// docs/projection.md, its quarter points do: kChordChecks), each chord is traced shifted to centre
// its error on X (chordShift), and a hit is refined until its residual |T(H) - X| is within `tol`.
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
#include "cezanne/trace/occupancy.h"

#include <algorithm>
#include <array>
#include <limits>
#include <optional>
#include <type_traits>
#include <vector>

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

// Pixels and screen units, with the window's divisions done once: every sample
// position, hit residual and chord test goes through it.
struct PixelMetric {
    Vec2 origin{-1.0, 1.0};   // the screen point of image position (0, 0): (xmin, ymax)
    Vec2 perPixel{2.0, 2.0};  // screen units a pixel, per axis
    Vec2 scale{0.5, 0.5};     // pixels a screen unit, per axis

    PixelMetric() = default;
    PixelMetric(const Window& w, int width, int height)
        : origin(w.xmin, w.ymax), perPixel((w.xmax - w.xmin) / width, (w.ymax - w.ymin) / height),
          scale(double(width) / (w.xmax - w.xmin), double(height) / (w.ymax - w.ymin)) {}
    // Window::screenPoint (to rounding): image position (px, py) in pixels, py
    // from the top, to the screen point (docs/projection.md).
    Vec2 screenPoint(double px, double py) const {
        return {origin.x + px * perPixel.x, origin.y - py * perPixel.y};
    }
    // Window::pixels: the length of a screen offset in pixels.
    double pixels(const Vec2& dX) const {
        const double px = dX.x * scale.x, py = dX.y * scale.y;
        return std::sqrt(px * px + py * py);
    }
};

// Where a subset's geometry is in eye space: an axis-aligned box, and where
// given, the grid of its occupied cells (EmbreeScene::subsetCells).
struct EyeBox {
    Vec3 lo{-kInf}, hi{kInf};
    const OccupancyGrid* cells = nullptr;
    // Whether a ball of this radius is small against the box (a quarter of its
    // half-diagonal): then one point query may drop what lies in the ball.
    bool smallAgainst(double radius) const { return radius < 0.125 * glm::length(hi - lo); }
};

// A curved surface's plan bundle (planTile): a block's corners (0, 0), (1, 0),
// (0, 1), (1, 1), its center, and its edges' midpoints (1/2, 0), (0, 1/2),
// (1, 1/2), (1/2, 1), in [0, 1]^2.
constexpr size_t kBundle = 9;

// The screen points of a curved surface's plan bundle, kBundle's order, from
// the block's corners.
inline std::array<Vec2, kBundle> bundlePoints(const std::array<Vec2, 4>& corners) {
    std::array<Vec2, kBundle> X;
    for (size_t k = 0; k < 4; ++k) X[k] = corners[k];
    X[4] = 0.25 * (corners[0] + corners[1] + corners[2] + corners[3]);
    X[5] = 0.5 * (corners[0] + corners[1]), X[6] = 0.5 * (corners[0] + corners[2]);
    X[7] = 0.5 * (corners[1] + corners[3]), X[8] = 0.5 * (corners[2] + corners[3]);
    return X;
}

// What a curved surface's plan bundle saw at one end of a slab: each point's
// eye point and surface depth (log zs), for the guesses of the rays between
// them (bundleInterpolate), and `pad`, how far those rays' eye points may stray
// from the interpolated ones: twice the center's stray from the corners' mean,
// as the plan pads its boxes, and a hundredth of the bundle's diagonal (for
// where that stray is zero by symmetry). Over the bench scenes' 16x16 blocks at
// 320x240 on the sphere it is 3.5 (n blend) to 69 times the largest error
// (Trace.CurvedPlanPadsBoundTheInterpolation asserts twice).
struct BundleEnd {
    std::array<double, kBundle> logZs;
    std::array<Vec3, kBundle> p;
    double pad = 0.0;
};

// A slab of depth [za, zb] that a tile's warped rays must walk. `trusted`: the
// chord error is within tol at every point of the plan's bundle (on a plane,
// then for every ray of the tile, so no ray splits it). On a curved surface,
// endA and endB are what the bundle saw at its ends (planTile).
struct PlannedSlab {
    double za, zb;
    bool trusted;
    int depth;  // subdivision level it came from
    BundleEnd endA, endB;
};

// Guesses of T_z^-1(X) from a neighbouring solution are kept where they land
// within this fraction of tol of X (then so does the chord through them, to
// within the rest of tol).
constexpr double kGuessBudget = 0.25;

// T_z^-1(X) from a guess of it (from a neighbour's solution): the guess itself
// where one surface sample showed it lands within `budget` pixels of X (`np`,
// Projection::pointNear's; `miss`: how far, in pixels), else Newton from the
// guess that `guess()` gives (Projection::inverseNear; `miss` negative), not ok
// where Newton refuses.
struct GuessedInverse {
    Inverse inv;
    double miss = -1.0;
};
template <class Guess>
GuessedInverse keepOrNewton(const Projection& proj, const Projection::NearPoint& np, const Vec2& X, double z,
                            Guess&& guess, const PixelMetric& metric, double budget) {
    const double miss = metric.pixels(np.miss);
    if (np.inv.ok() && miss <= budget) return {np.inv, miss};
    const Vec2 g = guess();
    if (!isFinite(g)) return {};
    return {proj.inverseNear(X, z, g)};
}
// Whether a point that lands (e^h - 1) (X - C) from X (Projection::SurfacePoint)
// is within `budget` pixels of it, `toC` = pixels(X - C): the decision of
// pixels(T(s) - X) <= budget, from bounds of e^h - 1 where they settle it
// (|h| - h^2 / 2 <= |e^h - 1| <= |h| + h^2 for |h| <= 1), else from expm1.
inline bool landsWithin(const Projection::SurfacePoint& sp, double toC, double budget) {
    const double a = std::abs(sp.h);
    if (a <= 1.0) {
        if (a * (1.0 + a) * toC <= budget) return true;
        if ((a - 0.5 * a * a) * toC > budget) return false;
    }
    return std::abs(std::expm1(sp.h)) * toC <= budget;
}

// T_z^-1(X) from a guess of the surface depth it sees (log zs = logZs): the
// guess's point where it lands within `budget` pixels of X; else Newton from it
// in the surface depth (one exp and one log a step, Projection::nextSurfaceDepth)
// to the root, |H| <= 1e-14, while it stays within inverseNear's reach of the
// guess and H' above its 0.25: the root inverseNear finds from that guess, to
// rounding, without its set-up or, on a sphere centred on the axis, the radial
// solve from scratch. Either is kept with `logZs`, the surface depth that puts
// it there. Else Newton from the guess (Projection::inverseNear; `logZs` NaN),
// not ok where Newton refuses.
struct DepthInverse {
    Inverse inv;
    double logZs = std::numeric_limits<double>::quiet_NaN();
};
// The part after the guess's point `sp` (pointFromSurfaceDepth at logZs) missed
// the budget: Newton in the surface depth, else inverseNear; for a caller that
// tested the guess itself (the lean path).
inline DepthInverse finishFromSurfaceDepth(const Projection& proj, const Projection::DepthTerms& t,
                                           const Vec2& X, double logZs, Projection::SurfacePoint sp) {
    double l = logZs, moved = 0.0;
    for (int step = 0; step < 4 && sp.inv.ok(); ++step) {
        if (std::abs(sp.h) <= 1e-14) return {sp.inv, l};
        moved += sp.h / sp.slope;  // the step in log rho
        if (!(std::abs(moved) <= Projection::kNearReach)) break;
        l = Projection::nextSurfaceDepth(t, l, sp);
        sp = proj.pointFromSurfaceDepth(t, X, l);
    }
    const Vec2 g = proj.guessFromSurfaceDepth(t, X, logZs);
    if (!isFinite(g)) return {};
    return {proj.inverseNear(X, t.z, g)};
}
inline DepthInverse inverseFromSurfaceDepth(const Projection& proj, const Projection::DepthTerms& t,
                                            const Vec2& X, double logZs, const PixelMetric& metric,
                                            double budget) {
    const Projection::SurfacePoint sp = proj.pointFromSurfaceDepth(t, X, logZs);
    if (sp.inv.ok() && landsWithin(sp, metric.pixels(X - t.c), budget)) return {sp.inv, logZs};
    return finishFromSurfaceDepth(proj, t, X, logZs, sp);
}

// log zs at depth z on a curve between its points at za (log zs la) and zb (lb):
// interpolated in log z, as the curves are power laws in z.
inline double logZsBetween(double za, double la, double zb, double lb, double z) {
    return la + std::log(z / za) / std::log(zb / za) * (lb - la);
}

// Bilinear in (u, v) in [0, 1]^2 over corners q00, q10 (u = 1), q01 and q11.
inline Vec2 bilinear(const Vec2& q00, const Vec2& q10, const Vec2& q01, const Vec2& q11, double u, double v) {
    return (1.0 - v) * ((1.0 - u) * q00 + u * q10) + v * ((1.0 - u) * q01 + u * q11);
}

// The biquadratic interpolation weights at uv of the bundle's points, in the
// order bundleInterpolate sums them: once per ray, for all its interpolations.
struct BundleWeights {
    std::array<double, kBundle> w{};  // node (i, j) at 3 i + j, i, j in {0, 1, 2} (halves)
    BundleWeights() = default;
    explicit BundleWeights(const Vec2& uv) {
        auto basis = [](double t) {
            return std::array<double, 3>{2.0 * (t - 0.5) * (t - 1.0), -4.0 * t * (t - 1.0), 2.0 * t * (t - 0.5)};
        };
        const auto bu = basis(uv.x), bv = basis(uv.y);
        for (size_t i = 0; i < 3; ++i)
            for (size_t j = 0; j < 3; ++j) w[3 * i + j] = bu[i] * bv[j];
    }
};
// Biquadratic interpolation of values at the bundle's points.
template <class T>
T bundleInterpolate(const std::array<T, kBundle>& f, const BundleWeights& bw) {
    // The bundle point at node (i, j).
    constexpr size_t kNode[kBundle] = {0, 6, 2, 5, 4, 8, 1, 7, 3};
    T v(0.0);
    for (size_t k = 0; k < kBundle; ++k) v += bw.w[k] * f[kNode[k]];
    return v;
}
template <class T>
T bundleInterpolate(const std::array<T, kBundle>& f, const Vec2& uv) {
    return bundleInterpolate(f, BundleWeights(uv));
}

// Where on a chord (as a fraction of the way from its near end) its error is
// measured. docs/projection.md measures the midpoint; its quarter points are measured too,
// where the midpoint holds, because a warped ray's image can bend one way and
// then the other (an inflection: n blends on a curved surface). Such a chord was
// within tol at its midpoint and 0.44 px off at t = 0.8 (the workshop, sphere n
// blend), and on the default scene chords like it missed 12 of 32,796 hits.
inline constexpr std::array<double, 3> kChordChecks{0.5, 0.25, 0.75};

// The chord test, the one every path uses (planTile's bundles, the walker, the
// lean ChordStream path): the error of the chord from a to b of the warped ray
// of X, in pixels, the most that its points at kChordChecks land from X. The
// midpoint first; the quarter points only where it holds and `all` (a chord
// that cannot reach the geometry needs its midpoint alone, to be split or not);
// it stops at the first point over tol, so compare the result with tol only.
// `forwardAt(c, p)`: T(p) for the chord's point p at kChordChecks[c] (a caller
// with the terms of that depth uses them; the same bits as Projection::forward).
// `mean`, where given and all three points were measured: the mean over the
// chord of where its points land, minus X (screen units), by Milne's rule on
// the three points, exact for a chord's bulge off its curve (a parabola, where
// the chord is short against the bend) and for its ends' own misses; the
// chord's shift (chordShift) centres it.
template <class Forward>
double chordError(const Vec3& a, const Vec3& b, const Vec2& X, const PixelMetric& metric, double tol,
                  Forward&& forwardAt, bool all = true, Vec2* mean = nullptr) {
    std::array<Vec2, kChordChecks.size()> e;
    double err = 0.0;
    size_t measured = 0;
    while (measured < kChordChecks.size()) {
        const size_t c = measured++;
        e[c] = forwardAt(c, a + kChordChecks[c] * (b - a)) - X;
        err = std::max(err, metric.pixels(e[c]));
        if (err > tol || !all) break;
    }
    if (mean && measured == kChordChecks.size()) *mean = (2.0 * (e[1] + e[2]) - e[0]) / 3.0;
    return err;
}
// The same with forward() itself.
inline double chordError(const Projection& proj, const Vec3& a, const Vec3& b, const Vec2& X,
                         const PixelMetric& metric, double tol, bool all = true, Vec2* mean = nullptr) {
    return chordError(a, b, X, metric, tol, [&](size_t, const Vec3& p) { return proj.forward(p); }, all, mean);
}

// The chord's shift, the rule that keeps silhouettes unbiased, the one every
// path uses for the bent chords it traces (the walker's and the lean path's).
// A chord within tol of its curve still lies on one side of it, inside the
// bend, so all its points land off X the same way, and a silhouette across
// that way moves by up to tol, alike over the image: on the default scene the
// chords of its n blend land outward, and the floor and the objects shrank (13
// silhouette pixels lost, none gained, at 640x480). The chord traced is moved
// across its depth, at each end, by the eye-space offset that moves where that
// end lands by -mean (chordError's), to first order: its points then land on
// both sides of X, about X on the whole, and its error is at most 2/3 of what
// it was. J: dT/ds at the end (Projection::jacobianOnCurve; on a plane g I, T being a
// scaling there). s is p's x and y less the skew, which at one depth is a
// translation, so ds is the offset's x and y. Zero where J is singular or the
// offset is not finite or not small against the chord (`length`, |b - a|).
inline Vec3 chordShift(const Mat2& J, const Vec2& mean, double length) {
    const double det = J[0][0] * J[1][1] - J[1][0] * J[0][1];
    if (!(std::abs(det) > 0.0) || !std::isfinite(det)) return Vec3(0.0);
    const Vec2 d = -(glm::inverse(J) * mean);
    if (!isFinite(d) || !(glm::length(d) <= 0.25 * length)) return Vec3(0.0);
    return Vec3(d.x, d.y, 0.0);
}
// Both ends' shifts of the chord from a to b; a's only where `atA` (a chord
// that goes on from the one traced before it starts where that one ended, and
// needs none). `jacobianAt(end, p)`: J at the chord's end p (end 0 is a, 1 is
// b; a caller with the terms of that depth uses them).
struct ChordShifts {
    Vec3 a{0.0}, b{0.0};
};
template <class Jacobian>
ChordShifts chordShifts(const Vec3& a, const Vec3& b, const Vec2& mean, Jacobian&& jacobianAt, bool atA = true) {
    const double length = glm::length(b - a);
    return {atA ? chordShift(jacobianAt(0, a), mean, length) : Vec3(0.0), chordShift(jacobianAt(1, b), mean, length)};
}
// The same for a and b, points of X's curve, with J from Projection::jacobianOnCurve
// (the lean path's rule).
inline ChordShifts chordShifts(const Projection& proj, const Vec2& X, const Vec3& a, const Vec3& b,
                               const Vec2& mean, bool atA = true) {
    auto jacobianAt = [&](int, const Vec3& p) { return proj.jacobianOnCurve(X, proj.skew(p), p.z); };
    return chordShifts(a, b, mean, jacobianAt, atA);
}
// The depths of a slab [za, zb] at which the chord test measures (kChordChecks).
inline std::array<double, kChordChecks.size()> chordCheckDepths(double za, double zb) {
    std::array<double, kChordChecks.size()> z;
    for (size_t c = 0; c < z.size(); ++c) z[c] = za + kChordChecks[c] * (zb - za);
    return z;
}

// The hit-acceptance test, the one every path uses (the walker's refinement and
// the lean path): a chord from a to b hit at fraction t; its point H and the
// residual |T(H) - X| in pixels (`known`, where not negative: the residual the
// caller already has, a straight ray's, which T keeps along the chord). The hit
// is accepted where the residual is within tol (never where it is NaN); else it
// is refined.
struct HitTest {
    Vec3 p;
    double residual;
    bool accepted;
};
inline HitTest testHit(const Projection& proj, const PixelMetric& metric, const Vec2& X, const Vec3& a,
                       const Vec3& b, float t, double tol, double known = -1.0) {
    const Vec3 H = a + double(t) * (b - a);
    const double r = known >= 0.0 ? known : metric.pixels(proj.forward(H) - X);
    return {H, r, r <= tol};
}

// What an accepted hit records in a ray's result, the same on every path (the
// walker's refinement, both lean paths): the chord from a to b that hit, the
// hit point and residual of its test.
inline void recordHit(WarpedRayHit& out, const SegmentHit& hit, const HitTest& test, const Vec3& a, const Vec3& b) {
    out.hit = true;
    out.segment = hit;
    out.p = test.p;
    out.direction = glm::normalize(b - a);
    out.residual = test.residual;
}

// Split in the middle of log z where a slab spans more than a factor 2 (the
// curves are power laws in z near the eye), else in the middle.
inline double splitDepth(double za, double zb) {
    return zb > 2.0 * za && za > 0.0 ? std::sqrt(za * zb) : 0.5 * (za + zb);
}

// Whether the box [lo, hi] holds none of the geometry: it misses `bounds`
// across the view (x or y), or lies in empty cells of its grid.
inline bool boxClear(const EyeBox& bounds, const Vec3& lo, const Vec3& hi) {
    return lo.x > bounds.hi.x || hi.x < bounds.lo.x || lo.y > bounds.hi.y || hi.y < bounds.lo.y ||
           (bounds.cells && bounds.cells->boxEmpty(lo, hi));
}

// Whether the chord from a to b misses `bounds` (then it cannot hit). Its box is
// widened to what Embree traces: on beyond b by the overlap (chordOverlap, at
// most 2e-5), and in floats, org + t dir off by a few ulps of |org| + t |dir|
// (so the box of the two ends, each widened by its own).
// `slack`: how far the ends may still move (guessed ends, not yet solved).
inline bool chordClear(const EyeBox& bounds, const Vec3& a, const Vec3& b, double slack = 0.0) {
    const Vec3 d = (1.0 + 2e-5) * (b - a), end = a + d;
    auto norm = [](const Vec3& v) { return std::max({std::abs(v.x), std::abs(v.y), std::abs(v.z)}); };
    const double padA = 1e-6 * norm(a) + slack, padEnd = padA + 1e-6 * norm(d);
    return boxClear(bounds, minOf(a - padA, end - padEnd), maxOf(a + padA, end + padEnd));
}

// Whether geometry lies within r of c. `known`, a point of the geometry found
// for an earlier ball, answers where this ball still holds it (most balls near a
// surface do): one point query fewer. Otherwise `near` is asked; where it takes a
// third argument it gives the point it found, kept in `found` for later balls.
template <class Near>
bool ballOccupied(const Near& near, const Vec3& c, double r, const std::optional<Vec3>& known,
                  std::optional<Vec3>& found) {
    if (known && glm::length(*known - c) <= r) return true;
    if constexpr (std::is_invocable_v<const Near&, const Vec3&, double, Vec3*>) {
        Vec3 w;
        if (!near(c, r, &w)) return false;
        found = w;
        return true;
    } else {
        return bool(near(c, r));
    }
}

// Whether a tile's rays can share one plan (planTile): bent rays (a straight
// ray is one chord already).
//
// On a plane surface the plan holds for every ray: the eye point T_z^-1(X) at
// each depth is affine in X (s = C + (X - C) / g(z), then the skew), so the
// points of the tile's corners bound those of every ray in it, and the chord
// error, g(z_m) times an affine function of X, is greatest at a corner.
//
// On a curved surface T_z^-1 is only close to affine across a block. The plan
// adds the block's center and edge midpoints to its bundle (kBundle), and pads
// the bundle's boxes by twice how far the center strays from the corners' mean
// (zero on a plane). It is a guide: each ray that walks it guesses its ends
// from the surface depths the bundle saw (bundleInterpolate), checks them and
// its chords (ChordStream), and walks on its own where they are not within tol.
inline bool tilePlannable(const Projection& proj) { return !proj.raysAreStraight(); }

// Where the curves of a block's rays, whose bundle is X, are sure to reach
// without folding, where they end at a fold before z1 and that end is exact: on
// the radial problem with n < -1 and n, C constant (curvesMonotone), where
// foldDepth is exact and the end's depth falls as the distance of X from the
// axis (|X| on a sphere, |X_x| on a cylinder) grows. That distance, convex in
// X, is greatest over the block at a corner, so the nearest of the bundle's
// ends is the block's; the plan stops kFoldPlanShort of the depth short of it.
// NaN where no point of the bundle folds before z1 or the end is not exact
// there.
//
// Why short of it: near its end a curve's distance from the axis goes as the
// square root of the depth left, the bundle's curves spread apart, and the
// plan there is many short slabs that each ray checks; past the cut each ray
// walks on its own, and most of those walks end at once (foldTailClear). On
// fold.toml at 640x480 on 1 thread, render time best of 7, interleaved: a
// thousandth short 0.223 s, a hundredth 0.207, 3% 0.198, a tenth 0.198.
constexpr double kFoldPlanShort = 0.03;
template <size_t N>
double foldPlanEnd(const Projection& proj, const std::array<Vec2, N>& X, double z0, double z1) {
    if (!proj.curvesMonotone()) return std::numeric_limits<double>::quiet_NaN();
    double zEnd = kInf;
    for (const Vec2& x : X) {
        const double zf = proj.foldDepth(x, z0, x, z1);
        if (zf < zEnd) zEnd = zf;
    }
    const double z = zEnd * (1.0 - kFoldPlanShort);
    return z > z0 && z < z1 ? z : std::numeric_limits<double>::quiet_NaN();
}

namespace detail {

// planTile over a bundle of N points: the 4 corners on a plane, kBundle on a
// curved surface.
template <size_t N, class Near>
bool planBundle(const Projection& proj, const std::array<Vec2, 4>& corners, double z0, double z1,
                const EyeBox& bounds, const PixelMetric& metric, const WarpedRaySettings& set,
                const Near& near, std::vector<PlannedSlab>& out, double* walkFrom) {
    constexpr bool plane = N == 4;
    // The bundle: the corners, and on a curved surface the center and the edges'
    // midpoints too (kBundle's order), whose surface depths interpolate.
    std::array<Vec2, N> X;
    if constexpr (plane) X = corners;
    else X = bundlePoints(corners);
    constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
    struct Ends {
        double z;
        std::array<Vec3, N> p;
        std::array<double, N> logZs;  // curved surfaces: the surface depth each point saw
    };
    bool whole = true;  // every point of the bundle has its inverse so far
    // Where the bundle's curves end at a fold before z1 and that end is exact
    // (foldPlanEnd), the plan stops short of the nearest end, and the block's
    // rays walk on their own from there, or from its first slab that is not
    // trusted. Such a plan's points take the inverse's closed form (there
    // inverseClosed): cheaper than a guess from the surface depth and its check
    // (fold.toml at 640x480, 2 threads: 0.102 against 0.108 s, best of 7).
    const double zEnd = walkFrom ? foldPlanEnd(proj, X, z0, z1) : kNaN;
    const bool cut = zEnd < z1;
    // The bundle's points at depth z; on a curved surface by Newton from where
    // the surface depths seen at a and b (interpolated in log z) put them.
    auto at = [&](double z, const Ends* a, const Ends* b) {
        Ends e;
        e.z = z;
        e.logZs.fill(kNaN);
        if constexpr (plane) {
            const Projection::PlaneTerms t = proj.planeTerms(z);
            for (size_t k = 0; k < 4; ++k) e.p[k] = proj.planeInverse(t, X[k], z);
            return e;
        } else {
            const Projection::DepthTerms t = proj.depthTerms(z);
            const double budget = kGuessBudget * set.tol;
            // A snake through the 3 x 3 points, each next to the one before.
            constexpr std::array<size_t, N> kOrder{0, 5, 1, 7, 4, 6, 2, 8, 3};
            // How far the interpolation was off at the point before: neighbours
            // are off alike, so each guess is corrected by it.
            double lastMiss = 0.0;
            for (size_t o = 0; o < N; ++o) {
                const size_t k = kOrder[o];
                DepthInverse g;
                double between = kNaN;
                // Between a and b: the surface depth interpolated in log z, kept
                // where it lands within budget, else for Newton.
                if (cut) {
                    g = {proj.inverse(X[k], z)};
                } else if (a && b && std::isfinite(a->logZs[k]) && std::isfinite(b->logZs[k])) {
                    between = logZsBetween(a->z, a->logZs[k], b->z, b->logZs[k], z);
                    g = inverseFromSurfaceDepth(proj, t, X[k], between + lastMiss, metric, budget);
                }
                // Then from the surface depth of the point before; then from scratch.
                // (Newton, not kept: a neighbour's guess at the same depth, kept,
                // changed 20 pixels' objects on scenes/thesis/5-2d.toml.)
                if (!g.inv.ok() && o > 0) {
                    const Vec2 guess = proj.guessFromSurfaceDepth(t, X[k], e.logZs[kOrder[o - 1]]);
                    if (isFinite(guess)) g = {proj.inverseNear(X[k], z, guess)};
                }
                if (!g.inv.ok()) g = {proj.inverse(X[k], z)};
                whole &= g.inv.ok();
                e.p[k] = g.inv.p;
                // A kept guess lands where its own surface depth puts it.
                if (g.inv.ok()) {
                    e.logZs[k] = std::isfinite(g.logZs) ? g.logZs : proj.logSurfaceDepth(t, X[k], g.inv.p);
                    if (std::isfinite(between)) lastMiss = e.logZs[k] - between;
                }
            }
            return e;
        }
    };
    // The chord error at the bundle's points of the chords between a and b, at
    // the chord points of kChordChecks (the quarters where the midpoint holds).
    // (chordError, each point's, with the terms of the check depths once).
    auto chordError = [&](const Ends& a, const Ends& b) {
        const auto z = chordCheckDepths(a.z, b.z);
        using Terms = std::conditional_t<plane, Projection::PlaneTerms, Projection::DepthTerms>;
        std::array<Terms, kChordChecks.size()> t;
        for (size_t c = 0; c < t.size(); ++c) {
            if constexpr (plane) t[c] = proj.planeTerms(z[c]);
            else t[c] = proj.depthTerms(z[c]);
        }
        auto forwardAt = [&](size_t c, const Vec3& p) {
            if constexpr (plane) return proj.planeForward(t[c], p);
            else return proj.forwardAt(t[c], p);
        };
        double err = 0.0;
        for (size_t k = 0; k < N && err <= set.tol; ++k)
            err = std::max(err, cz::chordError(a.p[k], b.p[k], X[k], metric, set.tol, forwardAt));
        return err;
    };
    // How far the center strays from the corners' mean (0 on a plane).
    auto stray = [&](const Ends& e) {
        if constexpr (plane) return 0.0;
        else return glm::length(e.p[4] - 0.25 * (e.p[0] + e.p[1] + e.p[2] + e.p[3]));
    };
    // What the bundle saw at one end (curved surfaces).
    auto end = [&](const Ends& e) {
        BundleEnd be;
        if constexpr (plane) {
            be.logZs.fill(kNaN);
        } else {
            be.logZs = e.logZs, be.p = e.p;
            be.pad = 2.0 * stray(e) + 0.01 * glm::length(e.p[3] - e.p[0]);
        }
        return be;
    };
    // A planned slab from a to b, with what its bundle saw there.
    auto slab = [&](const Ends& a, const Ends& b, bool trusted, int depth) {
        return PlannedSlab{a.z, b.z, trusted, depth, end(a), end(b)};
    };
    struct Piece {
        PlannedSlab slab;
        Ends a, b;
    };
    thread_local std::vector<Piece> pieces;
    pieces.clear();
    const int maxDepth = std::min(set.maxSplitDepth, 16);
    // A slab within tol is still split a few levels to drop its empty parts; where
    // nothing is dropped, its pieces are merged back into one chord. Not on a
    // curved surface, where each level's nine inverses cost more than it saves.
    constexpr int kPruneLevels = plane ? 2 : 0;
    // `witness`: a point of the geometry inside an enclosing ball (ballOccupied).
    auto node = [&](auto& self, const Ends& a, const Ends& b, int depth, int trustedAt,
                    const std::optional<Vec3>& witness) -> void {
        if (!whole) return;
        const Ends m = at(splitDepth(a.z, b.z), &a, &b);
        if (!whole) return;
        Vec3 lo(kInf), hi(-kInf);
        double pad = 2.0 * std::max({stray(a), stray(b), stray(m)});
        for (size_t k = 0; k < N; ++k) {
            lo = minOf(minOf(lo, a.p[k]), minOf(b.p[k], m.p[k]));
            hi = maxOf(maxOf(hi, a.p[k]), maxOf(b.p[k], m.p[k]));
            pad = std::max(pad, 2.0 * glm::length(m.p[k] - 0.5 * (a.p[k] + b.p[k])));
        }
        if (boxClear(bounds, lo - pad, hi + pad)) return;
        const double radius = 0.5 * glm::length(hi - lo) + pad;
        const bool small = bounds.smallAgainst(radius);
        std::optional<Vec3> found;
        // With an occupancy grid (boxClear above) the point query drops next to
        // nothing more: the same chords within 2%, 0 to 7% less time (bench
        // scenes, 320x240, 2 threads); it serves where no grid was built.
        if (small && !bounds.cells && !ballOccupied(near, 0.5 * (lo + hi), radius, witness, found)) return;
        const std::optional<Vec3>& inside = found ? found : witness;
        const bool trusted = chordError(a, b) <= set.tol;
        if (trusted && trustedAt < 0) trustedAt = depth;
        if (depth >= maxDepth || (trusted && (depth - trustedAt >= kPruneLevels || !small))) {
            pieces.push_back({slab(a, b, trusted, depth), a, b});
            return;
        }
        const size_t first = pieces.size();
        self(self, a, m, depth + 1, trustedAt, inside);
        self(self, m, b, depth + 1, trustedAt, inside);
        // Nothing dropped: one chord for the whole slab.
        if (trusted && pieces.size() > first + 1 && pieces[first].slab.za == a.z &&
            pieces.back().slab.zb == b.z) {
            bool all = true;
            for (size_t k = first; k < pieces.size(); ++k)
                all &= pieces[k].slab.trusted && (k == first || pieces[k - 1].slab.zb == pieces[k].slab.za);
            if (all) {
                pieces.resize(first);
                pieces.push_back({slab(a, b, true, depth), a, b});
            }
        }
    };
    if (walkFrom) *walkFrom = z1;
    node(node, at(z0, nullptr, nullptr), at(cut ? zEnd : z1, nullptr, nullptr), 0, -1, std::nullopt);
    if (!whole) return false;
    if (cut) {
        const auto untrusted = std::find_if(pieces.begin(), pieces.end(), [](const Piece& q) { return !q.slab.trusted; });
        *walkFrom = untrusted == pieces.end() ? zEnd : untrusted->slab.za;
        pieces.erase(untrusted, pieces.end());
    }

    // Consecutive trusted slabs become one where that one chord is still within
    // tol at every point (across a dropped gap too: nothing there to hit).
    size_t kept = 0;
    for (size_t k = 0; k < pieces.size(); ++k) {
        Piece& last = pieces[kept > 0 ? kept - 1 : 0];
        if (kept > 0 && last.slab.trusted && pieces[k].slab.trusted &&
            chordError(last.a, pieces[k].b) <= set.tol) {
            last.slab.zb = pieces[k].slab.zb;
            last.slab.endB = pieces[k].slab.endB;
            last.slab.depth = std::min(last.slab.depth, pieces[k].slab.depth);
            last.b = pieces[k].b;
            continue;
        }
        pieces[kept++] = pieces[k];
    }
    out.reserve(kept);
    for (size_t k = 0; k < kept; ++k) out.push_back(pieces[k].slab);
    return true;
}

}  // namespace detail

// The slabs that the warped rays of a whole tile, the screen quadrilateral with
// corners `X` (its rays lie inside), must walk over [z0, z1]: the subdivision of
// WarpedRayWalker, done once for the bundle of rays instead of once a ray. Slabs
// whose bundle surely misses the geometry are dropped; slabs are split until the
// chord error at every point of the bundle is within tol (then `trusted`), or
// until `maxDepth`; then neighbouring trusted slabs are merged while one chord
// does. False (and no plan) where a point of the bundle has no inverse at some
// depth, on a curved surface: its rays walk on their own. Only valid where
// tilePlannable().
//
// `walkFrom`, where given: a curved surface's plan may stop short of z1 where
// the block's rays end at a fold whose depth is exact (foldPlanEnd). It then
// covers [z0, *walkFrom) with trusted slabs only (up to the nearest fold end,
// cut at its first slab that is not trusted), and each ray walks on its own
// from *walkFrom, past the slabs; elsewhere *walkFrom = z1.
template <class Near>
bool planTile(const Projection& proj, const std::array<Vec2, 4>& corners, double z0, double z1,
              const EyeBox& bounds, const PixelMetric& metric, const WarpedRaySettings& set,
              const Near& near, std::vector<PlannedSlab>& out, double* walkFrom = nullptr) {
    out.clear();
    if (walkFrom) *walkFrom = z1;
    if (!(z1 > z0)) return true;
    if (std::holds_alternative<PlaneSurface>(proj.surface))
        return detail::planBundle<4>(proj, corners, z0, z1, bounds, metric, set, near, out, nullptr);
    return detail::planBundle<kBundle>(proj, corners, z0, z1, bounds, metric, set, near, out, walkFrom);
}

// Whether the curve between its points a and b surely misses the geometry,
// where its coordinates are monotone in z (Projection::curvesMonotone): the box
// of the two ends, which holds the curve, and every chord between its points,
// padded as chordClear pads a chord (Embree's overlap and float rounding), is
// clear. With the skew, s is monotone and p = s + k (z - zk): the box of s,
// plus the box of the skew's offsets at the two depths.
inline bool monotoneCurveClear(const Projection& proj, const EyeBox& bounds, const Vec3& a, const Vec3& b) {
    const Vec2 sa = proj.skew(a), sb = proj.skew(b);
    const Vec3 ka = a - Vec3(sa, a.z), kb = b - Vec3(sb, b.z);
    auto norm = [](const Vec3& v) { return std::max({std::abs(v.x), std::abs(v.y), std::abs(v.z)}); };
    const double pad = 1e-6 * std::max(norm(a), norm(b)) + 2e-5 * norm(b - a);
    const Vec3 lo = Vec3(std::min(sa.x, sb.x), std::min(sa.y, sb.y), std::min(a.z, b.z)) + minOf(ka, kb);
    const Vec3 hi = Vec3(std::max(sa.x, sb.x), std::max(sa.y, sb.y), std::max(a.z, b.z)) + maxOf(ka, kb);
    return boxClear(bounds, lo - pad, hi + pad);
}

// Where the fold end's probes go either side of foldDepth's guess (the walk's
// bracket is then within its billionth of the depth).
constexpr double kFoldProbe = 4e-10;

// Whether the walk of X's curve over [z0, z1] (WarpedRayWalker), where the
// curve is monotone (Projection::curvesMonotone) and z0 is on it, ends at
// once: the walk's own first steps, without a walker. The curve folds before
// z1; foldDepth's end (exact there), probed either side as the walk probes it,
// brackets the end within the walk's billionth; and the box of the curve from
// z0 to there is clear of the geometry. Then the walk's result is a miss
// flagged as a fold, and nothing else (a ray picked up past a plan cut at a
// fold: most of them end so). The inverses at the far probe and at z1, which
// the walk takes, are not taken: both lie past the exact end by at least the
// probe's 4e-10 of the depth, where the radial equation has no root by a margin
// far above its rounding, so both fold.
//
// foldProbeNear is the part without inverses: the depth of the walk's near
// probe (kFoldProbe short of the exact end), where the curve of X, on at z0
// (its skewed point there s0; on the radial problem any point, foldDepth
// reading X alone), folds before z1 and the two probes bracket the end within
// the walk's billionth; else NaN.
inline double foldProbeNear(const Projection& proj, const Vec2& X, const Vec2& s0, double z0, double z1) {
    constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
    const double zf = proj.foldDepth(X, z0, s0, z1);
    if (!std::isfinite(zf)) return kNaN;
    const double zg = zf * (1.0 - kFoldProbe), zb = zf * (1.0 + kFoldProbe);
    return zg > z0 && zb < z1 && std::abs(zb - zg) <= 1e-9 * zg ? zg : kNaN;
}
inline bool foldTailClear(const Projection& proj, const Vec2& X, double z0, double z1, const EyeBox& bounds) {
    // The box of a tail's two ends holds it only where curves are monotone: the
    // walker tests it there alone (and a lean ray that walks on from a slab it
    // could not take may be on any curved surface).
    if (!proj.curvesMonotone() || !(std::abs(z1 - z0) > 1e-9 * z0)) return false;
    const Inverse a = proj.inverse(X, z0);
    if (!a.ok()) return false;
    const double zg = foldProbeNear(proj, X, a.s, z0, z1);
    if (!std::isfinite(zg)) return false;
    const Inverse g = proj.inverse(X, zg);
    return g.ok() && monotoneCurveClear(proj, bounds, a.p, g.p);
}

// A box that holds the tail of every ray of a block cut at a fold, where
// foldTailClear would test it: the curve of each X in the quadrilateral with
// corners `corners` (planTile's) from z0 (the block's walkFrom) to its near
// probe (foldProbeNear), padded as monotoneCurveClear pads a tail. On the
// cylinder with C_x = 0, n < -1 and n, C constant (curvesMonotone), whose
// curves are monotone in the depth and in X: with r = |s_x| and rho = |X_x|,
// r = z t(w), w = rho R^n z^-(1 + n), t rising with w up to the fold's t_f
// (t_f^2 = -1 / (1 + n)), so r rises with z and with rho, and on the principal
// branch r <= z t_f; a tail's depths end short of the fold end of the least
// rho, which falls as rho grows; and s_y - C_y = (X_y - C_y) / g with 1 / g =
// (sqrt(z^2 + r^2) / R)^-n rising with z and r. So the tails' r lie between the
// least of the corners' r at z0 and t_f times that greatest depth, their 1 / g
// between its values at those two ends, and X_y - C_y between the corners'
// (affine over the block). False (no box) on other surfaces, where X_x changes
// sign over the block (its rays near the axis fold far), or where a corner has
// no inverse at z0.
inline bool foldTailsBox(const Projection& proj, const std::array<Vec2, 4>& corners, double z0, double z1, Vec3& lo,
                         Vec3& hi) {
    const auto* cy = std::get_if<CylinderSurface>(&proj.surface);
    if (!cy || !proj.curvesMonotone() || !(z1 > z0) || !(z0 > 0.0)) return false;
    const double n = proj.n[0], R = cy->radius;
    const Vec2 C = proj.C[0];
    const double side = corners[0].x > 0.0 ? 1.0 : -1.0;
    double rhoMin = kInf, rLo = kInf, yLo = kInf, yHi = -kInf;
    size_t nearest = 0;
    for (size_t k = 0; k < 4; ++k) {
        const Vec2& x = corners[k];
        if (!(x.x * side > 0.0)) return false;
        if (std::abs(x.x) < rhoMin) rhoMin = std::abs(x.x), nearest = k;
        const Inverse a = proj.inverse(x, z0);
        if (!a.ok()) return false;
        rLo = std::min(rLo, std::abs(a.s.x));
        yLo = std::min(yLo, x.y - C.y), yHi = std::max(yHi, x.y - C.y);
    }
    // The depths: a tail that foldProbeNear lets through ends short of z1 and
    // of the nearest corner's fold end (to rounding: the 1e-9s).
    const double zf = proj.foldDepth(corners[nearest], z0, corners[nearest], z1);
    const double zHi = std::isfinite(zf) ? std::min(z1, zf * (1.0 + 1e-9)) : z1;
    const double tf = std::sqrt(-1.0 / (1.0 + n));
    rLo *= 1.0 - 1e-9;
    const double rHi = zHi * tf * (1.0 + 1e-9);
    auto invG = [&](double z, double r) { return std::pow(std::sqrt(z * z + r * r) / R, -n); };
    const double gLo = invG(z0, rLo) * (1.0 - 1e-9), gHi = invG(zHi, rHi) * (1.0 + 1e-9);
    const double sxLo = side > 0.0 ? rLo : -rHi, sxHi = side > 0.0 ? rHi : -rLo;
    const double sy[4] = {yLo * gLo, yLo * gHi, yHi * gLo, yHi * gHi};
    const double syLo = C.y + *std::min_element(sy, sy + 4), syHi = C.y + *std::max_element(sy, sy + 4);
    // The skew moves s by k (z - zk): its offsets at the two depths, as
    // monotoneCurveClear adds them.
    const Vec3 ka = proj.unskew(Vec2(0.0), z0) - Vec3(0.0, 0.0, z0), kb = proj.unskew(Vec2(0.0), zHi) - Vec3(0.0, 0.0, zHi);
    lo = Vec3(sxLo, syLo, z0) + minOf(ka, kb);
    hi = Vec3(sxHi, syHi, zHi) + maxOf(ka, kb);
    // monotoneCurveClear's pad, for the largest coordinates and extent in the box.
    auto norm = [](const Vec3& v) { return std::max({std::abs(v.x), std::abs(v.y), std::abs(v.z)}); };
    const double pad = 1e-6 * std::max(norm(lo), norm(hi)) + 2e-5 * norm(hi - lo);
    lo -= pad, hi += pad;
    return isFinite(lo) && isFinite(hi);
}
// Whether that box is clear of the geometry: then every ray of the block whose
// foldProbeNear is finite ends at once, as foldTailClear would find, without
// its inverses (both exist there: z0 and the near probe lie short of the ray's
// own fold end, z0 by the plan's kFoldPlanShort, the probe by 4e-10 of the
// depth, where the radial equation has its root by a margin far above its
// rounding).
inline bool foldTailsClear(const Projection& proj, const std::array<Vec2, 4>& corners, double z0, double z1,
                           const EyeBox& bounds) {
    Vec3 lo, hi;
    return foldTailsBox(proj, corners, z0, z1, lo, hi) && boxClear(bounds, lo, hi);
}

template <class Near>
class WarpedRayWalker {
public:
    // The warped ray of X under `proj` over eye depths [z0, z1], skipping the
    // parts of the curve that stay clear of `bounds` or of everything `near` knows.
    // `atZ0`: T_z0^-1(X), where the caller already has it.
    WarpedRayWalker(const Projection& proj, const Vec2& X, double z0, double z1,
                    const EyeBox& bounds, const PixelMetric& metric,
                    const WarpedRaySettings& set, Near near, const Inverse* atZ0 = nullptr)
        : proj_(proj), X_(X), bounds_(bounds), metric_(metric), set_(set), near_(near),
          straight_(proj.raysAreStraight()),
          warmStart_(!straight_ && !proj.inverseClosed()), monotone_(!straight_ && proj.curvesMonotone()) {
        if (!(z1 > z0)) {
            out_.flags |= kFlagNoInverse;
            state_ = State::Done;
            return;
        }
        if (straight_) {
            const Inverse a = atZ0 ? *atZ0 : proj_.inverse(X_, z0);
            stack_[top_++] = {point(a, z0), point(proj_.alongStraightRay(a, z0, z1), z1), 0, false};
        } else {
            stack_[top_++] = {curve(z0), curve(z1), 0, false};
        }
    }

    // The warped ray of X over the slabs of its tile's plan (planTile) on a plane
    // surface, in order (a curved surface's plan is only a guide: ChordStream);
    // `plan` must outlive the walk.
    WarpedRayWalker(const Projection& proj, const Vec2& X, const std::vector<PlannedSlab>& plan,
                    const EyeBox& bounds, const PixelMetric& metric, const WarpedRaySettings& set,
                    Near near)
        : proj_(proj), X_(X), bounds_(bounds), metric_(metric), set_(set), near_(near),
          straight_(false),
          plan_(plan.data()), planLeft_(plan.size()) {
        anyInverse_ = true;  // a plane's inverse exists at every depth
    }

    // The warped ray of X picked up at a chord from a to b, points of its curve,
    // traced shifted by `shift` (chordShift), that hit `h` with a residual over
    // tol after `chords` chords (ChordStream):
    // the hit refined as the walk refines it; where it was not on the curve, the
    // walk goes on over the plan's slabs `rest` (`restCount` of them, on a plane
    // surface) or else, for a bent ray, over [b.z, z1].
    WarpedRayWalker(const Projection& proj, const Vec2& X, const Vec3& a, const Vec3& b, const ChordShifts& shift,
                    const SegmentHit& h, int chords, const PlannedSlab* rest, size_t restCount, double z1, const EyeBox& bounds,
                    const PixelMetric& metric, const WarpedRaySettings& set, Near near)
        : proj_(proj), X_(X), bounds_(bounds), metric_(metric), set_(set), near_(near),
          straight_(proj.raysAreStraight()),
          warmStart_(!straight_ && !proj.inverseClosed()), monotone_(!straight_ && proj.curvesMonotone()),
          plan_(rest), planLeft_(rest ? restCount : 0) {
        anyInverse_ = true;
        out_.chords = out_.rays = chords;
        const CurvePoint ca = point(Inverse{InverseStatus::Ok, proj.skew(a), a}, a.z);
        const CurvePoint cb = point(Inverse{InverseStatus::Ok, proj.skew(b), b}, b.z);
        if (rest) {
            planEnd_ = cb;
            havePlanEnd_ = true;
        } else if (!straight_ && z1 > b.z) {
            stack_[top_++] = {cb, curve(z1), 0, false};
        }
        startRefine(ca, cb, shift, h);
    }

    // A walk built over [z0, z1] that goes on from a plan whose `chords`
    // chords, over [.., z0], missed (a plan cut at a fold, planTile's
    // walkFrom): its counts go on from them, and its curve is known to exist.
    void pickedUp(int chords) {
        out_.chords += chords;
        out_.rays += chords;
        anyInverse_ = true;
    }

    // The next segment org + t dir (t in [0, 1 + overlap]) to intersect; false
    // when the walk is over (then result() is final).
    bool next(Vec3& org, Vec3& dir) {
        if (state_ == State::Refine || state_ == State::RefineSecond) {
            org = state_ == State::Refine ? ra_.p : rm_.p;
            dir = (state_ == State::Refine ? rm_.p : rb_.p) - org;
            tracedEndZ_ = kNaN;
            ++out_.rays;
            return true;
        }
        if (state_ == State::Done || !nextChord()) {
            finish();
            return false;
        }
        org = joined_ ? tracedEnd_ : chordA_.p + shift_.a;
        dir = chordB_.p + shift_.b - org;
        tracedEnd_ = org + dir;
        tracedEndZ_ = chordB_.z;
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
            if (hit) startRefine(chordA_, chordB_, shift_, h);
            break;
        case State::Refine:
            if (hit) {
                rb_ = rm_;
                refineShift_ = {};  // the halves are traced as they are (their bulge is a quarter)
                refineStep(h);
            } else {
                state_ = State::RefineSecond;
            }
            break;
        case State::RefineSecond:
            if (hit) {
                ra_ = rm_;
                refineShift_ = {};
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
    // Plain aggregates without initializers: a walker is built per sample, and
    // its slab stack must not be cleared every time.
    struct CurvePoint {
        double z;
        Vec3 p;
        bool ok;
        bool fold;     // not ok because the principal sheet folds before X here
        double logZs;  // log of the surface depth it saw (curveBetween's start); NaN unless warmStart_
    };
    struct Slab {
        CurvePoint a, b;
        int depth;
        bool trusted;  // chord error known to be within tol (planTile)
    };
    enum class State { Search, Chord, Refine, RefineSecond, Done };

    CurvePoint curve(double z) { return point(proj_.inverse(X_, z), z); }
    // The curve at depth z between two of its points: Newton started from the
    // chord between them (Projection::inverseNear), solved afresh where refused.
    // The principal sheet is continuous in z, so a root next to the chord is the
    // principal one. (Planes have a closed form: no need.)
    //
    // The start: s - C(z) lies along X - C(z), at the distance rho with
    // rho g = |X - C|, g = (z / zs)^n(z) (docs/projection.md). Each end's own rho gives the
    // surface depth zs it saw; log zs is interpolated in log z between the ends,
    // and n(z), C(z) are taken at z itself, so the guess is exact on a plane and
    // off only by the surface's change along the curve. (The chord's own point,
    // linear in z, is further off where the curve bends, and Newton then
    // refuses it.)
    CurvePoint curveBetween(const CurvePoint& a, const CurvePoint& b, double z) {
        if (warmStart_ && a.ok && b.ok && b.z > a.z && a.z > 0.0) {
            const Vec2 guess = startBetween(a, b, z);
            const Inverse inv = proj_.inverseNear(X_, z, guess);
            if (inv.ok()) return point(inv, z);
        }
        return curve(z);
    }
    // log zs at the curve's point p at depth z (NaN where n = 0 there): once a
    // point, as it is made, since each split point is an end of two slabs.
    double logSurfaceAt(double z, const Vec3& p) const {
        return proj_.logSurfaceDepth(proj_.depthTerms(z), X_, p);
    }
    Vec2 startBetween(const CurvePoint& a, const CurvePoint& b, double z) const {
        const double la = a.logZs, lb = b.logZs;
        if (std::isfinite(la) && std::isfinite(lb)) {
            const Vec2 guess = proj_.guessFromSurfaceDepth(proj_.depthTerms(z), X_, logZsBetween(a.z, la, b.z, lb, z));
            if (isFinite(guess)) return guess;
        }
        const double t = (z - a.z) / (b.z - a.z);  // the chord's point
        return proj_.skew(a.p + t * (b.p - a.p));
    }
    CurvePoint point(const Inverse& inv, double z) {
        if (inv.status == InverseStatus::Fold) out_.flags |= kFlagFold;
        anyInverse_ |= inv.ok();
        return {z, inv.p, inv.ok(), inv.status == InverseStatus::Fold,
                warmStart_ && inv.ok() ? logSurfaceAt(z, inv.p) : std::nan("")};
    }


    // Whether the curve through a, m, b surely misses the geometry: the box of the
    // three points, padded by the curve's bulge off the chord at m, is clear of the
    // subset's box; or, for slabs small against the scene, the ball around them
    // holds nothing (one point query instead of a subtree of chords).
    bool clearOf(const Vec3& a, const Vec3& b, const Vec3& m) {
        const Vec3 mid = 0.5 * (a + b);
        const double pad = 2.0 * glm::length(m - mid);
        if (boxClear(bounds_, minOf(minOf(a, b), m) - pad, maxOf(maxOf(a, b), m) + pad))
            return true;
        const double radius = std::max(glm::length(b - mid), glm::length(m - mid)) + pad;
        return bounds_.smallAgainst(radius) && !ballOccupied(near_, mid, radius, witness_, witness_);
    }

    bool curveClear(const Vec3& a, const Vec3& b) const { return monotoneCurveClear(proj_, bounds_, a, b); }

    void push(const CurvePoint& a, const CurvePoint& b, int depth) { stack_[top_++] = {a, b, depth, false}; }

    // The next slab of the plan, onto the stack; its near end is the last one's
    // far end when they meet.
    bool pullPlan() {
        if (planLeft_ == 0) return false;
        const PlannedSlab& ps = *plan_++;
        --planLeft_;
        const CurvePoint a = havePlanEnd_ && planEnd_.z == ps.za ? planEnd_ : curve(ps.za);
        planEnd_ = curve(ps.zb);
        havePlanEnd_ = true;
        stack_[top_++] = {a, planEnd_, ps.depth, ps.trusted};
        return true;
    }

    // Narrows the bracket [good, bad] of where the curve ends at a fold (bad's
    // inverse folds): probes at 4e-10 of Projection::foldDepth's guess either
    // side, each kept as the bisection keeps its midpoints (so a wrong guess
    // costs two inverses and leaves a bracket as valid as before).
    void probeFold(CurvePoint& good, CurvePoint& bad) {
        const double zf = proj_.foldDepth(X_, good.z, proj_.skew(good.p), bad.z);
        if (!std::isfinite(zf)) return;
        const double toward = bad.z > good.z ? 1.0 : -1.0;
        for (const double z : {zf * (1.0 - toward * kFoldProbe), zf * (1.0 + toward * kFoldProbe)}) {
            if (!((z - good.z) * toward > 0.0 && (bad.z - z) * toward > 0.0)) continue;
            const CurvePoint m = curve(z);
            (m.ok ? good : bad) = m;
        }
    }

    // Pops slabs until one is a chord to trace (chordA_, chordB_).
    bool nextChord() {
        while (top_ > 0 || pullPlan()) {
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
                for (int k = 0; k < 48 && std::abs(good.z - bad.z) > 1e-9 * good.z; ++k) {
                    // At a fold, Newton's guess of the end (foldDepth) and a probe
                    // either side of it before each step: where both land as
                    // guessed, the bracket is within the bisection's width at once
                    // (a guess that fails costs a few surface samples, no inverse).
                    if (bad.fold) probeFold(good, bad);
                    if (std::abs(good.z - bad.z) <= 1e-9 * good.z) break;
                    const CurvePoint m = curve(0.5 * (good.z + bad.z));
                    (m.ok ? good : bad) = m;
                }
                if (s.a.ok) s.b = good;
                else s.a = good;
                if (s.b.z > s.a.z) push(s.a, s.b, s.depth);
                continue;
            }
            // A curve known to lie in the box of its ends, and that box clear of
            // the geometry: nothing in the slab to hit, at any depth of split.
            if (monotone_ && curveClear(s.a.p, s.b.p)) continue;
            // A chord clear of the subset's box cannot hit (and may be far beyond
            // what Embree accepts: a sphere's curve outside its disk runs to 1e18);
            // its curve still may, where it strays from the chord.
            const bool clear = chordClear(bounds_, s.a.p, s.b.p);
            // The test measures all three points of a chord that may hit (!clear):
            // their mean error, for the chord's shift.
            const bool tested = !straight_ && !s.trusted && canSplit;
            Vec2 mean(0.0);
            if (tested && chordError(proj_, s.a.p, s.b.p, X_, metric_, set_.tol, !clear, &mean) > set_.tol) {
                const CurvePoint m = curveBetween(s.a, s.b, splitDepth(s.a.z, s.b.z));
                if (m.ok && clearOf(s.a.p, s.b.p, m.p)) continue;
                push(m, s.b, s.depth + 1);
                push(s.a, m, s.depth + 1);
                continue;
            }
            if (clear) continue;
            chordA_ = s.a;
            chordB_ = s.b;
            // A bent chord is traced shifted to centre its error (chordShift);
            // one the test did not measure (trusted, or at the depth limit) is
            // measured now.
            shift_ = {};
            joined_ = false;
            if (!straight_) {
                if (!tested) chordError(proj_, s.a.p, s.b.p, X_, metric_, kInf, true, &mean);
                // Where it goes on from the chord traced last, from where that
                // one ended: shifted chords with a gap between them let a
                // surface through at the depth they share (the floor, seen
                // nearly edge on, lost 6 interior pixels at 640x480 so).
                joined_ = s.a.z == tracedEndZ_;
                shift_ = chordShifts(proj_, X_, s.a.p, s.b.p, mean, !joined_);
                if (joined_) shift_.a = tracedEnd_ - s.a.p;
            }
            return true;
        }
        return false;
    }

    // A chord hit: refine by splitting the chord at the hit's depth, on the curve,
    // and keeping the half that still hits, until the residual is within tol.
    void startRefine(const CurvePoint& a, const CurvePoint& b, const ChordShifts& shift, const SegmentHit& h) {
        ra_ = a;
        rb_ = b;
        refineShift_ = shift;
        step_ = 0;
        refineStep(h);
    }

    void refineStep(const SegmentHit& h) {
        const HitTest test =
            testHit(proj_, metric_, X_, ra_.p + refineShift_.a, rb_.p + refineShift_.b, h.t, set_.tol);
        const Vec3& H = test.p;
        const double r = test.residual;
        bool accept = test.accepted || step_ >= set_.maxRefineSteps;
        if (!accept) {
            rm_ = curveBetween(ra_, rb_, H.z);
            if (!rm_.ok || rm_.z <= ra_.z || rm_.z >= rb_.z) accept = true;  // cannot split further
        }
        if (accept) {
            if (r > set_.tol) out_.flags |= kFlagUnrefined;
            recordHit(out_, h, test, ra_.p, rb_.p);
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
    bool warmStart_ = false;  // inverses are numeric (not inverseClosed()): start them from known points
    bool monotone_ = false;   // the curve's coordinates are monotone in z (Projection::curvesMonotone)
    WarpedRayHit out_;
    bool anyInverse_ = false;
    State state_ = State::Search;
    Slab stack_[kStack];
    int top_ = 0;
    CurvePoint chordA_, chordB_;  // the chord handed out
    ChordShifts shift_;           // and its shift (chordShift)
    CurvePoint ra_, rb_, rm_;     // refinement: the hit chord and its split point
    ChordShifts refineShift_;     // the shift the hit chord was traced with
    static constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
    Vec3 tracedEnd_{0.0};         // where the last chord traced ended (shifted),
    double tracedEndZ_ = kNaN;    // at this depth of the curve
    bool joined_ = false;         // the chord handed out starts there
    int step_ = 0;
    const PlannedSlab* plan_ = nullptr;  // slabs still to pull (planned walks)
    size_t planLeft_ = 0;
    CurvePoint planEnd_;
    bool havePlanEnd_ = false;
    std::optional<Vec3> witness_;  // the last point of the geometry a proximity query found
};

// Runs a walk with one intersector call, bool(const Vec3& org, const Vec3& dir,
// SegmentHit&), per segment.
template <class Walker, class Intersect>
WarpedRayHit runWalk(Walker& walker, Intersect&& intersect) {
    Vec3 org, dir;
    while (walker.next(org, dir)) {
        SegmentHit hit;
        const bool h = intersect(org, dir, hit);
        walker.report(h, hit);
    }
    return walker.result();
}

// Traces the warped ray of X under `proj` over eye depths [z0, z1], one
// intersector call per segment.
template <class Intersect, class Near>
WarpedRayHit traceWarpedRay(const Projection& proj, const Vec2& X, double z0, double z1,
                            const EyeBox& bounds, const PixelMetric& metric,
                            const WarpedRaySettings& set, Intersect&& intersect, Near&& near) {
    WarpedRayWalker<Near&> walker(proj, X, z0, z1, bounds, metric, set, near);
    return runWalk(walker, intersect);
}

// The same over the slabs of X's tile plan (planTile).
template <class Intersect, class Near>
WarpedRayHit traceWarpedRay(const Projection& proj, const Vec2& X, const std::vector<PlannedSlab>& plan,
                            const EyeBox& bounds, const PixelMetric& metric,
                            const WarpedRaySettings& set, Intersect&& intersect, Near&& near) {
    WarpedRayWalker<Near&> walker(proj, X, plan, bounds, metric, set, near);
    return runWalk(walker, intersect);
}

}  // namespace cz
