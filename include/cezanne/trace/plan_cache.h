// Tile plans kept across renders (RenderSettings::planCache): while the
// projections, their placements, the image size and window, the tolerances and
// the tiling stay the same, a tile's plans (tile_plan.h) are the same, so a
// render that passes the same cache plans each tile once. The editor re-renders
// for a material or light edit with the projection unchanged.
#pragma once

#include "cezanne/trace/tile_plan.h"

#include <atomic>
#include <memory>
#include <vector>

namespace cz {

class PlanCache {
public:
    // Drops every plan. The cache checks everything of the render it depends on
    // except the geometry: call this when the geometry changes (an object moved,
    // added or removed) while the EmbreeScene stays the same object.
    void clear();
    size_t plannedTiles() const;
    long reusedTiles() const { return reused_.load(); }  // plans taken from the cache, since made or cleared

    // renderTiles' side. begin(): drops the plans when the render's key differs
    // from the one they were made for. plan(): tile `tile`'s plans, planned on
    // first use. One render at a time per cache; distinct tiles may be planned
    // on different threads.
    void begin(const RenderContext& ctx);
    const TilePlans& plan(const RenderContext& ctx, const TileRect& t, int tile);

private:
    std::vector<double> key_;
    const EmbreeScene* scene_ = nullptr;
    std::vector<std::unique_ptr<TilePlans>> tiles_;  // by tile number; null: not planned
    std::atomic<long> reused_{0};
};

}  // namespace cz
