// Stage 1 of a tile: what its rays of each subset share (tile_plan.h).
#include "cezanne/trace/tile_plan.h"

#include <algorithm>

namespace cz {
namespace {

// The subset-screen points of the corners of pixels [a0, a1] x [b0, b1] (with the
// pixel filter's pad around them), in planTile's order.
std::array<Vec2, 4> cornersOf(const RenderContext& ctx, int p, int a0, int a1, int b0, int b1) {
    std::array<Vec2, 4> c;
    const double pad = ctx.pad;
    const double ci[4] = {a0 - pad, a1 + pad, a0 - pad, a1 + pad}, cj[4] = {b0 - pad, b0 - pad, b1 + pad, b1 + pad};
    for (size_t k = 0; k < 4; ++k)
        c[k] = ctx.rs.projections[size_t(p)].placement.invert(ctx.metric.screenPoint(ci[k], cj[k]));
    return c;
}

// Whether a Bezier patch's edges (its clamp, a kink in the surface depth, which
// no interpolation follows) stay clear of the points whose directions s / z are
// `dirs`: their patch coordinates, widened by half their spread, lie on one
// side of each edge (0 and 1) in each axis.
template <size_t N>
bool patchEdgesClear(const BezierSurface& bz, const std::array<Vec2, N>& dirs) {
    Vec2 lo(kInf), hi(-kInf);
    for (const Vec2& d : dirs) {
        const Vec2 pq((std::atan(d.x) + bz.halfA) / (2.0 * bz.halfA), (bz.halfB - std::atan(d.y)) / (2.0 * bz.halfB));
        lo = glm::min(lo, pq), hi = glm::max(hi, pq);
    }
    const Vec2 widen = 0.5 * (hi - lo), from = lo - widen, to = hi + widen;
    auto clear = [](double a, double b) { return (a > 0.0 || b < 0.0) && (a > 1.0 || b < 1.0); };
    return clear(from.x, to.x) && clear(from.y, to.y);
}

// A curved slab's certification (certifySlab): at the test points, how far the
// interpolated ends may land from X (a fraction of tol: the guess budget a
// lean ray's own ends keep, less a fifth for what lies between the test
// points), the interpolated chord's error (its chord test, with 0.15 tol to
// spare for what lies between the test points: with 0.25 the sphere n blend
// refused 8% of its slabs on it, and at 0.15 the 17 x 17 grid of
// Trace.CertifiedSlabsInterpolateWithinTol still finds no chord beyond tol),
// and how far the interpolated shift may move its ends' landing from
// the shift that chord itself takes (an offset that moves a block's
// silhouettes alike: at 0.1 tol the default scene at 240x180 lost 2 silhouette
// pixels more than it gained against a tol-0.002 render).
constexpr double kCertifyEnds = 0.8 * kGuessBudget, kCertifyChord = 0.85, kCertifyShift = 0.05;
// Where in the block it measures: the biquadratic interpolation is exact at
// the bundle's points and, on a smooth surface, off by about a cubic's
// remainder between them, t (t - 1/2) (t - 1) in each axis, whose peaks (t =
// 0.21, 0.79) these quarter points reach to 2%, with each sign of each axis.
constexpr std::array<Vec2, 4> kCertifyAt{Vec2(0.25, 0.25), Vec2(0.75, 0.25), Vec2(0.25, 0.75), Vec2(0.75, 0.75)};

// Whether every ray of a block over the trusted curved slab e may take its
// chord and shift interpolated from the bundle's (SlabEnds::certify): on a
// Bezier surface the patch's edge clear of the bundle, the bundle's ends solved
// to the root and their chords' shifts (kept in e), and at kCertifyAt the
// interpolated ends, chord and shift within the kCertify margins.
bool certifySlab(const Projection& model, const PixelMetric& metric, double tol, const SlabEnds& e) {
    const std::array<Vec2, 4>& corners = e.corners;
    if (const BezierSurface* bz = std::get_if<BezierSurface>(&model.surface)) {
        for (const BundleEnd* end : {e.ea, e.eb}) {
            std::array<Vec2, kBundle> dirs;
            for (size_t k = 0; k < kBundle; ++k) dirs[k] = model.skew(end->p[k]) / end->p[k].z;
            if (!patchEdgesClear(*bz, dirs)) return false;
        }
    }
    const std::array<Vec2, kBundle> X = bundlePoints(corners);
    // The bundle's ends to the root: the plan keeps guesses that land within
    // the guess budget, and interpolating those misses would spend the budget
    // before the interpolation's own error is counted.
    for (size_t k = 0; k < kBundle; ++k) {
        const DepthInverse a = inverseFromSurfaceDepth(model, e.da, X[k], e.ea->logZs[k], metric, 0.0);
        const DepthInverse b = inverseFromSurfaceDepth(model, e.db, X[k], e.eb->logZs[k], metric, 0.0);
        if (!a.inv.ok() || !b.inv.ok()) return false;
        e.pa[k] = a.inv.p, e.pb[k] = b.inv.p;
    }
    for (size_t k = 0; k < kBundle; ++k) {
        ChordShifts sh;
        if (!(e.curvedChord(model, X[k], e.pa[k], e.pb[k], metric, tol, true, sh) <= tol)) return false;
        e.shiftA[k] = sh.a, e.shiftB[k] = sh.b;
    }
    for (const Vec2& uv : kCertifyAt) {
        const BundleWeights w(uv);
        const Vec2 x = bilinear(corners[0], corners[1], corners[2], corners[3], uv.x, uv.y);
        const Vec3 a = bundleInterpolate(e.pa, w), b = bundleInterpolate(e.pb, w);
        if (!(metric.pixels(model.forwardAt(e.da, a) - x) <= kCertifyEnds * tol) ||
            !(metric.pixels(model.forwardAt(e.db, b) - x) <= kCertifyEnds * tol))
            return false;
        ChordShifts own;
        if (!(e.curvedChord(model, x, a, b, metric, kCertifyChord * tol, true, own) <= kCertifyChord * tol))
            return false;
        const Vec3 sa = bundleInterpolate(e.shiftA, w), sb = bundleInterpolate(e.shiftB, w);
        if (!(metric.pixels(model.forwardAt(e.da, a + sa) - model.forwardAt(e.da, a + own.a)) <= kCertifyShift * tol) ||
            !(metric.pixels(model.forwardAt(e.db, b + sb) - model.forwardAt(e.db, b + own.b)) <= kCertifyShift * tol))
            return false;
    }
    return true;
}

// SlabEnds::clearCells of a plane slab e over the block with corners
// `corners`: on a plane a ray's ends are affine in X, and X bilinear in its uv
// with weights >= 0, so the chord ends (chordClear's, with its overlap) of a
// cell's rays lie in the hull of its four corner rays', and chordClear's pad,
// convex in them, is at most theirs. Padded by a billionth of the points'
// size on top, for the rounding of a ray's X and ends against the corners'.
uint16_t planeClearCells(const Projection& model, const SlabEnds& e, const std::array<Vec2, 4>& corners,
                         const EyeBox& bounds) {
    constexpr int S = SlabEnds::kClearCells;
    auto norm = [](const Vec3& v) { return std::max({std::abs(v.x), std::abs(v.y), std::abs(v.z)}); };
    const double cs = glm::length(e.ta.c) + glm::length(e.tb.c);
    // Each cell corner's chord: its two ends and its pad.
    struct Corner {
        Vec3 a, end;
        double pad;
    };
    std::array<Corner, (S + 1) * (S + 1)> at;
    for (int j = 0; j <= S; ++j)
        for (int i = 0; i <= S; ++i) {
            const Vec2 x = bilinear(corners[0], corners[1], corners[2], corners[3], double(i) / S, double(j) / S);
            const Vec3 a = model.planeInverse(e.ta, x, e.za), b = model.planeInverse(e.tb, x, e.zb);
            const Vec3 d = (1.0 + 2e-5) * (b - a);
            Corner& c = at[size_t(i + (S + 1) * j)];
            c.a = a, c.end = a + d;
            c.pad = 1e-6 * (norm(a) + norm(d)) + 1e-9 * (norm(a) + norm(b) + cs + glm::length(x));
        }
    uint16_t clear = 0;
    for (int j = 0; j < S; ++j)
        for (int i = 0; i < S; ++i) {
            Vec3 lo(kInf), hi(-kInf);
            double pad = 0.0;
            for (int k = 0; k < 4; ++k) {
                const Corner& c = at[size_t(i + (k & 1) + (S + 1) * (j + (k >> 1)))];
                lo = minOf(lo, minOf(c.a, c.end)), hi = maxOf(hi, maxOf(c.a, c.end));
                pad = std::max(pad, c.pad);
            }
            if (boxClear(bounds, lo - pad, hi + pad)) clear |= uint16_t(1u << (i + S * j));
        }
    return clear;
}

// SlabEnds::fa, fb and sameShiftTest of a plane slab e whose corner means are
// set: chordShift's inverse of J = g I at each end, and whether its tests
// (J invertible; the shift finite and within a quarter of the chord's length)
// hold for every ray of the block. A ray's mean is the corners' blend, so its
// length is at most the corners' largest (to rounding: the margin); a chord's
// length is at least its depth span zb - za (as computed: its z is exact).
void planeShiftTerms(SlabEnds& e) {
    auto inverseOf = [](const Projection::PlaneTerms& t, double& f) {
        const Mat2 J(t.identity ? 1.0 : t.g);
        const double det = J[0][0] * J[1][1] - J[1][0] * J[0][1];
        if (!(std::abs(det) > 0.0) || !std::isfinite(det)) return false;
        const Mat2 inv = glm::inverse(J);
        f = inv[0][0];
        return std::isfinite(f) && inv[1][1] == f && inv[1][0] == 0.0 && inv[0][1] == 0.0;
    };
    double most = 0.0;
    for (const Vec2& m : e.mean) most = std::max(most, isFinite(m) ? glm::length(m) : kInf);
    const double limit = 0.25 * std::abs(e.zb - e.za);
    e.sameShiftTest = inverseOf(e.ta, e.fa) && inverseOf(e.tb, e.fb) &&
                      std::abs(e.fa) * most * (1.0 + 1e-9) <= limit && std::abs(e.fb) * most * (1.0 + 1e-9) <= limit;
}

}  // namespace

void planeSlabEnds(const Projection& model, const PlannedSlab& ps, const std::array<Vec2, 4>& corners,
                   const PixelMetric& metric, const EyeBox& bounds, const SlabEnds* before, SlabEnds& e) {
    e.za = ps.za, e.zb = ps.zb;
    // Where it meets the slab before, that one's far terms are its near ones.
    e.ta = before && before->zb == ps.za ? before->tb : model.planeTerms(ps.za);
    e.tb = model.planeTerms(ps.zb);
    const auto zc = chordCheckDepths(ps.za, ps.zb);
    for (size_t c = 0; c < zc.size(); ++c) e.pc[c] = model.planeTerms(zc[c]);
    // The chord's mean error at the corners: affine in X on a plane, so the
    // corners give every ray's (SlabEnds::mean).
    auto forwardAt = [&](size_t c, const Vec3& q) { return model.planeForward(e.pc[c], q); };
    for (size_t k = 0; k < 4; ++k)
        chordError(model.planeInverse(e.ta, corners[k], e.za), model.planeInverse(e.tb, corners[k], e.zb), corners[k],
                   metric, kInf, forwardAt, true, &e.mean[k]);
    e.clearCells = planeClearCells(model, e, corners, bounds);
    planeShiftTerms(e);
}

void curvedSlabEnds(const Projection& model, const PlannedSlab& ps, const std::array<Vec2, 4>& corners, bool certify,
                    SlabEnds& e) {
    e.za = ps.za, e.zb = ps.zb;
    e.da = model.depthTerms(ps.za), e.db = model.depthTerms(ps.zb);
    const auto zc = chordCheckDepths(ps.za, ps.zb);
    for (size_t c = 0; c < zc.size(); ++c) e.dc[c] = model.depthTerms(zc[c]);
    e.ea = &ps.endA, e.eb = &ps.endB;
    e.corners = corners;
    e.checkable = certify;
    e.check = SlabEnds::Check::NotYet;
}

bool SlabEnds::certify(const Projection& proj, const PixelMetric& metric, double tol) const {
    return certifySlab(proj, metric, tol, *this);
}

namespace {

// Bent rays: one plan per block; a plan trusted throughout goes to the lean path.
void planBlocks(const RenderContext& ctx, const TileRect& t, int p, TilePlans& out) {
    const Projection& model = ctx.rs.projections[size_t(p)].model;
    const double z0 = ctx.ranges[size_t(p)][0], z1 = ctx.ranges[size_t(p)][1];
    const bool plane = std::holds_alternative<PlaneSurface>(model.surface);
    const int B = ctx.B;
    for (int b = 0; b < ctx.blocksPerTile; ++b) {
        const int bi0 = t.i0 + (b % ctx.blocksAcross) * B, bj0 = t.j0 + (b / ctx.blocksAcross) * B;
        if (bi0 >= t.i1 || bj0 >= t.j1) continue;
        auto& plan = out.plans[size_t(p * ctx.blocksPerTile + b)];
        auto& bs = out.blockSlabs[size_t(p * ctx.blocksPerTile + b)];
        const auto corners = cornersOf(ctx, p, bi0, std::min(t.i1, bi0 + B), bj0, std::min(t.j1, bj0 + B));
        double walkFrom = z1;  // short of z1 where the block's rays end at a fold (planTile)
        if (!planTile(model, corners, z0, z1, ctx.bounds[size_t(p)], ctx.metric, ctx.settings.ray,
                      SubsetNear{&ctx.scene, p}, plan, &walkFrom))
            continue;  // no plan: its rays walk on their own
        bs.walkFrom = walkFrom;
        bs.tailsClear = walkFrom < z1 && foldTailsClear(model, corners, walkFrom, z1, ctx.bounds[size_t(p)]);
        if (!std::all_of(plan.begin(), plan.end(), [](const PlannedSlab& ps) { return ps.trusted; })) continue;
        auto& ends = out.slabEnds[size_t(p)];
        bs.first = uint32_t(ends.size()), bs.count = uint32_t(plan.size()), bs.lean = true;
        for (const PlannedSlab& ps : plan) {
            SlabEnds& e = ends.emplace_back();
            e.za = ps.za, e.zb = ps.zb;
            if (plane) {
                planeSlabEnds(model, ps, corners, ctx.metric, ctx.bounds[size_t(p)],
                              &e != &ends[bs.first] ? &e - 1 : nullptr, e);
            } else {
                curvedSlabEnds(model, ps, corners, ctx.settings.certifySlabs, e);
            }
        }
    }
}

// Straight rays on a plane: the box of the tile's rays' points at depth z, grown
// into [lo, hi]. They are affine in X, so the corner rays' points bound them.
void growByTileDepth(const RenderContext& ctx, const TileRect& t, int p, double z, Vec3& lo, Vec3& hi) {
    const Projection& model = ctx.rs.projections[size_t(p)].model;
    const Projection::PlaneTerms terms = model.planeTerms(z);
    for (const Vec2& x : cornersOf(ctx, p, t.i0, t.i1, t.j0, t.j1)) {
        const Vec3 q = model.planeInverse(terms, x, z);
        lo = minOf(lo, q), hi = maxOf(hi, q);
    }
}
// ... and padded for rounding.
Vec3 roundingPad(const Vec3& lo, const Vec3& hi) { return 1e-9 * (glm::abs(lo) + glm::abs(hi)); }

// Straight rays on a plane: whether the box of the corner rays' ends misses the subset.
bool tileMisses(const RenderContext& ctx, const TileRect& t, int p) {
    Vec3 lo(kInf), hi(-kInf);
    for (double z : ctx.ranges[size_t(p)]) growByTileDepth(ctx, t, p, z, lo, hi);
    const Vec3 pad = roundingPad(lo, hi);
    return boxClear(ctx.bounds[size_t(p)], lo - pad, hi + pad);
}

// Straight rays on a plane: whether every ray's near end lies in the subset's
// box across the view (x and y). Then no chord is clear of the box (a chord's
// box holds its near end), so traceStraight need not test each.
bool tileChordsMeet(const RenderContext& ctx, const TileRect& t, int p) {
    const EyeBox& box = ctx.bounds[size_t(p)];
    Vec3 lo(kInf), hi(-kInf);
    growByTileDepth(ctx, t, p, ctx.ranges[size_t(p)][0], lo, hi);
    const Vec3 pad = roundingPad(lo, hi);
    lo -= pad, hi += pad;
    return !box.cells && insideAcross(box, lo, hi);
}

// Straight rays on a Bezier surface (n = -1, C = 0): whether the patch's slopes
// alone show H' = 1 + grad zs . s / zs > 0.25 at every point. Then H rises
// along the whole half-line from C, its one root is the principal inverse, and
// pointNear's fold test always holds. |grad zs . s| <= |d zs / d a| |u| / (1 + u^2)
// + |d zs / d b| |v| / (1 + v^2) (u = tan a = s_x / z, v = tan b = s_y / z), where
// u / (1 + u^2) = sin(2a) / 2 and d zs / d a = 0 beyond the patch's |a| < A.
bool straightFoldClear(const BezierSurface& bz) {
    const BezierNear near(bz, Vec2(0.0));
    auto most = [](double half) { return 0.5 * std::sin(2.0 * std::min(half, 0.25 * kPi)); };
    const Vec2 k = near.slopes();
    return 1.0 - (k.x * most(bz.halfA) + k.y * most(bz.halfB)) / near.least() > 0.25;
}

// Straight rays on a Bezier surface: the tile's 3 x 3 nodes (every other node
// of the grid) solved; where the patch's edge (its clamp, a kink) stays clear of
// them the tile is `smooth` and its rays interpolate biquadratically in them;
// else the other nodes are solved too, for bilinear cells. Where the fold is
// clear (straightFoldClear) the center is solved from scratch and the others
// by Newton from its surface depth; else the corners from scratch and the
// others by Newton from the corners' bilinear guess. False where a node has no
// inverse.
bool solveNearGrid(const RenderContext& ctx, const TileRect& t, int p, std::array<Vec2, kGridNodes>& q,
                   Vec2& dir, bool& smooth) {
    const Projection& model = ctx.rs.projections[size_t(p)].model;
    const BezierSurface& bz = std::get<BezierSurface>(model.surface);
    const double z0 = ctx.ranges[size_t(p)][0];
    auto node = [&](int a, int b) {
        return ctx.rs.projections[size_t(p)].placement.invert(ctx.metric.screenPoint(
            t.i0 - ctx.pad + (t.i1 - t.i0 + 2.0 * ctx.pad) * double(a) / kGrid,
            t.j0 - ctx.pad + (t.j1 - t.j0 + 2.0 * ctx.pad) * double(b) / kGrid));
    };
    auto at = [&](int a, int b) -> Vec2& { return q[size_t(b * (kGrid + 1) + a)]; };
    auto solve = [&](int a, int b, const Vec2& guess) {
        const Vec2 X = node(a, b);
        Inverse inv = isFinite(guess) ? model.inverseNear(X, z0, guess) : Inverse{};
        if (!inv.ok()) inv = model.inverse(X, z0);
        at(a, b) = inv.s;
        return inv.ok();
    };
    constexpr int H = kGrid / 2;
    auto bilinearGuess = [&](int a, int b) {
        return bilinear(at(0, 0), at(kGrid, 0), at(0, kGrid), at(kGrid, kGrid), double(a) / kGrid, double(b) / kGrid);
    };
    if (straightFoldClear(bz)) {
        const Vec2 Xc = node(H, H);
        const Inverse c = model.inverse(Xc, z0);
        if (!c.ok()) return false;
        at(H, H) = c.s;
        const Projection::DepthTerms dt = model.depthTerms(z0);
        const double logZs = model.logSurfaceDepth(dt, Xc, c.p);
        for (int b = 0; b <= kGrid; b += H)
            for (int a = 0; a <= kGrid; a += H)
                if ((a != H || b != H) && !solve(a, b, model.guessFromSurfaceDepth(dt, node(a, b), logZs)))
                    return false;
    } else {
        for (int k = 0; k < 4; ++k)
            if (!solve((k % 2) * kGrid, (k / 2) * kGrid, Vec2(std::nan("")))) return false;
        for (int b = 0; b <= kGrid; b += H)
            for (int a = 0; a <= kGrid; a += H)
                if ((a == H || b == H) && !solve(a, b, bilinearGuess(a, b))) return false;
    }
    dir = at(H, H) / z0;
    // Smooth: the patch's edges clear of the 3 x 3 nodes.
    std::array<Vec2, 9> dirs;
    for (int b = 0, k = 0; b <= kGrid; b += H)
        for (int a = 0; a <= kGrid; a += H) dirs[size_t(k++)] = at(a, b) / z0;
    smooth = patchEdgesClear(bz, dirs);
    if (smooth) return true;
    for (int b = 0; b <= kGrid; ++b)
        for (int a = 0; a <= kGrid; ++a)
            if ((a % H || b % H) && !solve(a, b, bilinearGuess(a, b))) return false;
    return true;
}

}  // namespace

void planTileShares(const RenderContext& ctx, const TileRect& t, TilePlans& out) {
    const int P = ctx.P;
    out.share.assign(size_t(P), Share::None);
    out.plans.resize(size_t(P) * size_t(ctx.blocksPerTile));
    out.nearGrid.resize(size_t(P));
    out.nearDir.resize(size_t(P));
    out.nearSmooth.assign(size_t(P), 0);
    out.chordsMeet.assign(size_t(P), 0);
    out.slabEnds.resize(size_t(P));
    out.blockSlabs.assign(size_t(P) * size_t(ctx.blocksPerTile), {});
    for (auto& ends : out.slabEnds) ends.clear();
    for (int p = 0; p < P; ++p) {
        if (!ctx.traces(p)) continue;
        const Projection& model = ctx.rs.projections[size_t(p)].model;
        const double z0 = ctx.ranges[size_t(p)][0], z1 = ctx.ranges[size_t(p)][1];
        const bool plane = std::holds_alternative<PlaneSurface>(model.surface);
        Share& share = out.share[size_t(p)];
        if (ctx.settings.planTiles && tilePlannable(model)) {
            planBlocks(ctx, t, p, out);
            share = Share::Plans;
        } else if (ctx.settings.planTiles && plane && z1 > z0) {
            if (tileMisses(ctx, t, p)) share = Share::Culled;
            else out.chordsMeet[size_t(p)] = tileChordsMeet(ctx, t, p);
        } else if (model.raysAreStraight() && model.n[0] != 0.0 &&
                   std::holds_alternative<BezierSurface>(model.surface)) {
            bool smooth = false;
            if (solveNearGrid(ctx, t, p, out.nearGrid[size_t(p)], out.nearDir[size_t(p)], smooth))
                share = Share::Starts;
            out.nearSmooth[size_t(p)] = smooth;
        }
    }
}

NearEnds::NearEnds(const RenderContext& ctx, const TilePlans& plans, int p)
    : ctx_(ctx), model_(ctx.rs.projections[size_t(p)].model), grid_(plans.nearGrid[size_t(p)]),
      z0_(ctx.ranges[size_t(p)][0]), plane_(std::holds_alternative<PlaneSurface>(model_.surface)),
      starts_(plans.share[size_t(p)] == Share::Starts), smooth_(starts_ && plans.nearSmooth[size_t(p)]) {
    if (plane_) planeTerms_ = model_.planeTerms(z0_);
    if (!starts_) return;
    depthTerms_ = model_.depthTerms(z0_);
    // Share::Starts: straight rays on a Bezier surface with n = -1, so C = 0 (raysAreStraight).
    near_.emplace(std::get<BezierSurface>(model_.surface), plans.nearDir[size_t(p)]);
    invZ0_ = 1.0 / z0_;
    budget_ = kGuessBudget * ctx_.settings.ray.tol;
    foldClear_ = straightFoldClear(std::get<BezierSurface>(model_.surface));
}

NearEnds::Verdict NearEnds::quickCheck(const Vec2& X, const Vec2& guess, Inverse& kept, double& miss) const {
    // pointNear's point: on the half-line from C = 0 through X, nearest the
    // guess, s = k X.
    const double xx = glm::dot(X, X);
    if (!(xx > 0.0)) return Verdict::Measure;
    const double k = glm::dot(guess, X) / xx;
    const Vec2 s = k * X;
    if (!(k > 0.0) || !isFinite(s)) return Verdict::Measure;
    const Vec2 dir = s * invZ0_;
    const BezierNear::Depth d = near_->at(dir);
    if (d.err < 0.0) return Verdict::Measure;
    if (!foldClear_) {
        const Vec2 sl = near_->slopes();
        const double lean =
            sl.x * std::abs(dir.x) / (1.0 + dir.x * dir.x) + sl.y * std::abs(dir.y) / (1.0 + dir.y * dir.y);
        if (!(1.0 - lean / std::max(near_->least(), d.zs - d.err) > 0.25)) return Verdict::Measure;
    }
    // T(s) = g s = g k X with g = zs / z (n = -1): off X by |g k - 1| |X|, within
    // k / z times zs's error (and rounding).
    const double px = ctx_.metric.pixels(X);
    const double gk = d.zs * invZ0_ * k;
    miss = std::abs(gk - 1.0) * px;
    const double err = (k * invZ0_ * d.err + 1e-15) * px;
    if (miss + err <= budget_) {
        kept = Inverse{InverseStatus::Ok, s, model_.unskew(s, z0_)};
        return Verdict::Keep;
    }
    return miss - err > budget_ ? Verdict::Newton : Verdict::Measure;
}

Inverse NearEnds::solved(const Vec2& X, const Vec2& inTile, double* miss) const {
    if (miss) *miss = -1.0;
    if (!starts_) return model_.inverse(X, z0_);
    const auto& q = grid_;
    Vec2 guess(0.0);
    if (smooth_) {  // biquadratic in the 3 x 3 nodes (planTile's bundle weights)
        const BundleWeights w(inTile);
        for (size_t i = 0; i < 3; ++i)
            for (size_t j = 0; j < 3; ++j) guess += w.w[3 * i + j] * q[(kGrid + 1) * kGrid / 2 * j + kGrid / 2 * i];
    } else {  // bilinear in its cell
        const Vec2 t = inTile * double(kGrid);
        const int ca = std::min(kGrid - 1, int(t.x)), cb = std::min(kGrid - 1, int(t.y));
        const Vec2 f = t - Vec2(ca, cb);
        const size_t n00 = size_t(cb * (kGrid + 1) + ca), n01 = n00 + kGrid + 1;
        guess = bilinear(q[n00], q[n00 + 1], q[n01], q[n01 + 1], f.x, f.y);
    }
    Inverse kept;
    double quickMiss = -1.0;
    GuessedInverse g;
    const Verdict vv = quickCheck(X, guess, kept, quickMiss);
    switch (vv) {
    case Verdict::Keep:
        if (miss) *miss = quickMiss;
        return kept;
    case Verdict::Newton:  // as keepOrNewton past a guess it does not keep
        g = {model_.inverseNear(X, z0_, guess)};
        break;
    case Verdict::Measure:
        g = keepOrNewton(model_, model_.pointNear(depthTerms_, X, guess), X, z0_, [&] { return guess; },
                         ctx_.metric, budget_);
        if (miss) *miss = g.miss;
        break;
    }
    return g.inv.ok() ? g.inv : model_.inverse(X, z0_);
}

}  // namespace cz
