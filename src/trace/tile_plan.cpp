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
        if (!planTile(model, cornersOf(ctx, p, bi0, std::min(t.i1, bi0 + B), bj0, std::min(t.j1, bj0 + B)), z0, z1,
                      ctx.bounds[size_t(p)], ctx.metric, ctx.settings.ray, SubsetNear{&ctx.scene, p}, plan))
            continue;  // no plan: its rays walk on their own
        if (!std::all_of(plan.begin(), plan.end(), [](const PlannedSlab& ps) { return ps.trusted; })) continue;
        auto& ends = out.slabEnds[size_t(p)];
        bs.first = uint32_t(ends.size()), bs.count = uint32_t(plan.size()), bs.lean = true;
        for (const PlannedSlab& ps : plan) {
            SlabEnds& e = ends.emplace_back();
            e.za = ps.za, e.zb = ps.zb;
            if (plane) {
                e.ta = model.planeTerms(ps.za), e.tb = model.planeTerms(ps.zb);
                const auto zc = chordCheckDepths(ps.za, ps.zb);
                for (size_t c = 0; c < zc.size(); ++c) e.pc[c] = model.planeTerms(zc[c]);
            } else {
                e.da = model.depthTerms(ps.za), e.db = model.depthTerms(ps.zb);
                const auto zc = chordCheckDepths(ps.za, ps.zb);
                for (size_t c = 0; c < zc.size(); ++c) e.dc[c] = model.depthTerms(zc[c]);
                e.ea = &ps.endA, e.eb = &ps.endB;
            }
        }
    }
}

// Straight rays on a plane: whether the box of the corner rays' ends misses the subset.
bool tileMisses(const RenderContext& ctx, const TileRect& t, int p) {
    const Projection& model = ctx.rs.projections[size_t(p)].model;
    const auto X = cornersOf(ctx, p, t.i0, t.i1, t.j0, t.j1);
    Vec3 lo(kInf), hi(-kInf);
    for (double z : {ctx.ranges[size_t(p)][0], ctx.ranges[size_t(p)][1]}) {
        const Projection::PlaneTerms terms = model.planeTerms(z);
        for (const Vec2& x : X) {
            const Vec3 q = model.planeInverse(terms, x, z);
            lo = minOf(lo, q), hi = maxOf(hi, q);
        }
    }
    const Vec3 pad = 1e-9 * (glm::abs(lo) + glm::abs(hi));
    return boxClear(ctx.bounds[size_t(p)], lo - pad, hi + pad);
}

// Straight rays on a Bezier surface: the grid's corners solved from scratch,
// the other nodes by Newton from the corners' bilinear guess; false where one
// has no inverse.
bool solveNearGrid(const RenderContext& ctx, const TileRect& t, int p, std::array<Vec2, kGridNodes>& q) {
    const Projection& model = ctx.rs.projections[size_t(p)].model;
    const double z0 = ctx.ranges[size_t(p)][0];
    auto node = [&](int a, int b) {
        return ctx.rs.projections[size_t(p)].placement.invert(ctx.metric.screenPoint(
            t.i0 - ctx.pad + (t.i1 - t.i0 + 2.0 * ctx.pad) * double(a) / kGrid,
            t.j0 - ctx.pad + (t.j1 - t.j0 + 2.0 * ctx.pad) * double(b) / kGrid));
    };
    std::array<Vec2, 4> corner;
    for (int k = 0; k < 4; ++k) {
        const Inverse inv = model.inverse(node((k % 2) * kGrid, (k / 2) * kGrid), z0);
        if (!inv.ok()) return false;
        corner[size_t(k)] = inv.s;
    }
    for (int b = 0; b <= kGrid; ++b)
        for (int a = 0; a <= kGrid; ++a) {
            if ((a == 0 || a == kGrid) && (b == 0 || b == kGrid)) {  // solved above
                q[size_t(b * (kGrid + 1) + a)] = corner[size_t((a / kGrid) + 2 * (b / kGrid))];
                continue;
            }
            const Vec2 guess =
                bilinear(corner[0], corner[1], corner[2], corner[3], double(a) / kGrid, double(b) / kGrid);
            const Vec2 X = node(a, b);
            Inverse inv = model.inverseNear(X, z0, guess);
            if (!inv.ok()) inv = model.inverse(X, z0);
            if (!inv.ok()) return false;
            q[size_t(b * (kGrid + 1) + a)] = inv.s;
        }
    return true;
}

}  // namespace

void planTileShares(const RenderContext& ctx, const TileRect& t, TilePlans& out) {
    const int P = ctx.P;
    out.share.assign(size_t(P), Share::None);
    out.plans.resize(size_t(P) * size_t(ctx.blocksPerTile));
    out.nearGrid.resize(size_t(P));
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
        } else if (model.raysAreStraight() && model.n[0] != 0.0 &&
                   std::holds_alternative<BezierSurface>(model.surface)) {
            if (solveNearGrid(ctx, t, p, out.nearGrid[size_t(p)])) share = Share::Starts;
        }
    }
}

NearEnds::NearEnds(const RenderContext& ctx, const TilePlans& plans, int p)
    : ctx_(ctx), model_(ctx.rs.projections[size_t(p)].model), grid_(plans.nearGrid[size_t(p)]),
      z0_(ctx.ranges[size_t(p)][0]), plane_(std::holds_alternative<PlaneSurface>(model_.surface)),
      starts_(plans.share[size_t(p)] == Share::Starts) {
    if (plane_) planeTerms_ = model_.planeTerms(z0_);
    if (starts_) depthTerms_ = model_.depthTerms(z0_);
}

Inverse NearEnds::operator()(const Vec2& X, const Vec2& inTile, double* miss) const {
    if (plane_) {  // the same bits as inverse() and forward(), with the terms once
        const Vec2 s = model_.planeSkewed(planeTerms_, X);
        const Inverse a{InverseStatus::Ok, s, model_.unskew(s, z0_)};
        if (miss) *miss = ctx_.metric.pixels(model_.planeForward(planeTerms_, a.p) - X);
        return a;
    }
    if (miss) *miss = -1.0;
    if (!starts_) return model_.inverse(X, z0_);
    const auto& q = grid_;
    const Vec2 t = inTile * double(kGrid);
    const int ca = std::min(kGrid - 1, int(t.x)), cb = std::min(kGrid - 1, int(t.y));
    const Vec2 f = t - Vec2(ca, cb);
    const size_t n00 = size_t(cb * (kGrid + 1) + ca), n01 = n00 + kGrid + 1;
    const Vec2 guess = bilinear(q[n00], q[n00 + 1], q[n01], q[n01 + 1], f.x, f.y);
    const GuessedInverse g = keepOrNewton(model_, model_.pointNear(depthTerms_, X, guess), X, z0_,
                                          [&] { return guess; }, ctx_.metric, kGuessBudget * ctx_.settings.ray.tol);
    if (miss) *miss = g.miss;
    return g.inv.ok() ? g.inv : model_.inverse(X, z0_);
}

}  // namespace cz
