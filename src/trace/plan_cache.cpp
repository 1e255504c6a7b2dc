// Tile plans kept across renders while what they depend on is unchanged (plan_cache.h).
#include "cezanne/trace/plan_cache.h"

#include <cstring>
#include <initializer_list>
#include <type_traits>
#include <variant>

namespace cz {
namespace {

// Everything of a render that a tile's plans depend on, but the geometry.
std::vector<double> planKey(const RenderContext& ctx) {
    std::vector<double> k;
    const ResolvedScene& rs = ctx.rs;
    const RenderSettings& s = ctx.settings;
    auto add = [&](std::initializer_list<double> vs) {
        for (double v : vs) k.push_back(v);
    };
    auto v2 = [&](const Vec2& v) { k.push_back(v.x), k.push_back(v.y); };
    auto v3 = [&](const Vec3& v) { k.push_back(v.x), k.push_back(v.y), k.push_back(v.z); };
    add({double(rs.width), double(rs.height), rs.window.xmin, rs.window.xmax, rs.window.ymin,
                       rs.window.ymax, double(s.tileSize), double(s.planBlock), double(s.planTiles),
                       double(s.occupancy), double(s.certifySlabs), ctx.pad, s.ray.tol, double(s.ray.maxSplitDepth), double(s.subset),
                       double(ctx.P)});
    for (int p = 0; p < ctx.P; ++p) {
        const ResolvedProjection& rp = rs.projections[size_t(p)];
        const Projection& m = rp.model;
        k.push_back(double(ctx.traces(p)));
        for (double n : m.n) k.push_back(n);
        for (const Vec2& c : m.C) v2(c);
        k.push_back(double(m.surface.index()));
        std::visit(
            [&](const auto& sf) {
                using T = std::decay_t<decltype(sf)>;
                if constexpr (std::is_same_v<T, PlaneSurface>) k.push_back(sf.distance);
                else if constexpr (std::is_same_v<T, BezierSurface>) {
                    for (const auto& row : sf.depths)
                        for (double d : row) k.push_back(d);
                    k.push_back(sf.halfA), k.push_back(sf.halfB);
                } else k.push_back(sf.radius);
            },
            m.surface);
        v3(m.K);
        add({m.skewPivot, m.zNear, m.zFar});
        const Similarity& pl = rp.placement;
        v2(pl.ci), v2(pl.cd);
        add({pl.R[0][0], pl.R[0][1], pl.R[1][0], pl.R[1][1], pl.k});
        add({ctx.ranges[size_t(p)][0], ctx.ranges[size_t(p)][1]});
        v3(ctx.bounds[size_t(p)].lo), v3(ctx.bounds[size_t(p)].hi);
        k.push_back(double(ctx.bounds[size_t(p)].cells != nullptr));
    }
    return k;
}

// Bitwise: a NaN in the key must still match itself.
bool sameKey(const std::vector<double>& a, const std::vector<double>& b) {
    return a.size() == b.size() && std::memcmp(a.data(), b.data(), a.size() * sizeof(double)) == 0;
}

}  // namespace

void PlanCache::clear() {
    key_.clear();
    scene_ = nullptr;
    tiles_.clear();
    reused_ = 0;
}

size_t PlanCache::plannedTiles() const {
    size_t n = 0;
    for (const auto& t : tiles_) n += t != nullptr;
    return n;
}

void PlanCache::begin(const RenderContext& ctx) {
    std::vector<double> key = planKey(ctx);
    if (scene_ != &ctx.scene || !sameKey(key, key_)) {
        clear();
        key_ = std::move(key);
        scene_ = &ctx.scene;
    }
    tiles_.resize(size_t(ctx.grid.count()));
}

const TilePlans& PlanCache::plan(const RenderContext& ctx, const TileRect& t, int tile) {
    auto& slot = tiles_[size_t(tile)];
    if (slot) {
        reused_.fetch_add(1, std::memory_order_relaxed);
        return *slot;
    }
    auto plans = std::make_unique<TilePlans>();
    planTileShares(ctx, t, *plans);
    slot = std::move(plans);
    return *slot;
}

}  // namespace cz
