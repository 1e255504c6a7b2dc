// Stage 1 of a tile (render.cpp): planning. What the tile's rays of each subset
// share, where its projection allows:
// - bent rays: one slab plan per block (planTile), and where a plan is trusted
//   throughout, its slabs with their terms for the lean path (ChordStream);
// - straight rays on a plane: the chords lie in the box of the corner rays'
//   ends (affine in X), so a box that misses the subset's drops the subset;
// - straight rays on a Bezier surface: a kGrid x kGrid grid of solved inverses
//   at the near depth, to interpolate each ray's near end in (other surfaces
//   have closed forms).
#pragma once

#include "cezanne/trace/chord_stream.h"
#include "cezanne/trace/kernel.h"

#include <array>
#include <optional>
#include <vector>

namespace cz {

enum class Share {
    None,    // every ray walks on its own
    Plans,   // one slab plan per block (planTile)
    Culled,  // no ray of the tile can reach the subset
    Starts,  // the near ends of straight rays on a Bezier surface, to interpolate
};

// Straight rays on a Bezier surface: a kGrid x kGrid grid of cells a tile, whose
// nodes are solved exactly; a ray's near end interpolated in its cell is kept
// where it lands within kGuessBudget tol of X (warped_ray.h).
constexpr int kGrid = 4;
constexpr size_t kGridNodes = size_t(kGrid + 1) * size_t(kGrid + 1);

// Whether the box [lo, hi] lies in `box` across the view (x and y). A chord's
// box (chordClear's) holds its near end, so a chord whose near end lies so is
// never clear of a box without cells (straight rays' boxes have none).
inline bool insideAcross(const EyeBox& box, const Vec3& lo, const Vec3& hi) {
    return lo.x >= box.lo.x && hi.x <= box.hi.x && lo.y >= box.lo.y && hi.y <= box.hi.y;
}

// A tile's plans, per subset (and per subset and block: index p * blocksPerTile + b).
struct TilePlans {
    std::vector<Share> share;
    std::vector<std::vector<PlannedSlab>> plans;         // Share::Plans
    std::vector<std::array<Vec2, kGridNodes>> nearGrid;  // Share::Starts: s of T_z0^-1 at the grid nodes
    std::vector<Vec2> nearDir;  // Share::Starts: the direction s / z0 of the grid's center node (BezierNear)
    // Share::Starts: whether the patch is smooth over the tile, so that only every
    // other node is solved and rays interpolate biquadratically in those 3 x 3
    // (else bilinearly in their cell of all the nodes).
    std::vector<uint8_t> nearSmooth;
    // Straight rays on a plane: whether every near end of the tile lies in the
    // subset's box across the view, so that no chord is clear of the box and
    // traceStraight skips the test (chordClear, 8% of a perspective render).
    std::vector<uint8_t> chordsMeet;
    // The lean path: per subset, the trusted plans' slabs with their terms, and
    // per block where its plan's slabs are in them (not lean: some slab is not
    // trusted, or there is no plan, so its rays walk).
    // `walkFrom`: where the plan stops short of the far depth at a fold
    // (planTile), the depth from which each ray that missed its slabs walks on
    // its own; else the far depth.
    struct BlockSlabs {
        uint32_t first = 0, count = 0;
        bool lean = false;
        double walkFrom = kInf;
        // Cut at a fold, and the box of every ray's tail past walkFrom is clear
        // (foldTailsClear): a ray that misses the slabs and folds before the far
        // depth ends at once, with no inverse.
        bool tailsClear = false;
    };
    std::vector<std::vector<SlabEnds>> slabEnds;
    std::vector<BlockSlabs> blockSlabs;
};

// A trusted slab `ps` of a plane's plan over the block with corners `corners`
// (planTile's), for the lean path: its depths' terms, its corners' mean errors,
// its clear cells against `bounds` and its shift terms (SlabEnds). `before`:
// the block's slab before it, or null.
void planeSlabEnds(const Projection& model, const PlannedSlab& ps, const std::array<Vec2, 4>& corners,
                   const PixelMetric& metric, const EyeBox& bounds, const SlabEnds* before, SlabEnds& e);

// A trusted slab `ps` of a curved surface's plan over the block with corners
// `corners` (planTile's), for the lean path: its depths' terms and what its
// bundle saw; where `certify`, the planner's check (SlabEnds::certify) runs at
// the first ray that needs the slab's ends.
void curvedSlabEnds(const Projection& model, const PlannedSlab& ps, const std::array<Vec2, 4>& corners, bool certify,
                    SlabEnds& e);

// Plans tile t into `out` (its storage reused).
void planTileShares(const RenderContext& ctx, const TileRect& t, TilePlans& out);

// The near end T_z0^-1(X) of subset p's straight rays in a planned tile. On a
// plane, from terms computed once. On a Bezier surface (Share::Starts),
// interpolated in the tile's grid of solved inverses and kept where it lands
// within a quarter of tol of X (then so does the whole straight chord); else
// Newton from there; else solved from scratch. Where it lands is measured with
// the patch's depth near the tile's center direction (BezierNear, no atan) and
// that depth's error bound: the guess is kept where even the bound keeps it
// within a quarter of tol, sent to Newton where even the bound leaves it out,
// and in between (or where BezierNear cannot answer) measured as pointNear
// measures it, so each ray takes the path it took with pointNear alone.
class NearEnds {
public:
    NearEnds(const RenderContext& ctx, const TilePlans& plans, int p);
    // `inTile`: the ray's place in the tile ([0, 1]^2); `miss`, where not null:
    // |T - X| there in pixels where known at no cost, which T keeps along the
    // whole straight ray (else negative).
    Inverse operator()(const Vec2& X, const Vec2& inTile, double* miss = nullptr) const {
        return plane_ ? onPlane(X, miss) : solved(X, inTile, miss);
    }
    // On a plane, the miss operator() gives for X and its near end p: for a
    // caller that needs it only where the ray hits.
    bool plane() const { return plane_; }
    double planeMiss(const Vec2& X, const Vec3& p) const {
        return ctx_.metric.pixels(model_.planeForward(planeTerms_, p) - X);
    }

    // On a plane: the same bits as inverse() and forward(), with the terms once.
    // Inline, and field by field into the object returned: through the call, a
    // braced Inverse copied out stalled on store forwarding (13% of a
    // perspective render's CPU, still life, 640x480).
    Inverse onPlane(const Vec2& X, double* miss) const {
        Inverse a;
        a.status = InverseStatus::Ok;
        a.s = model_.planeSkewed(planeTerms_, X);
        a.p = model_.unskew(a.s, z0_);
        if (miss) *miss = planeMiss(X, a.p);
        return a;
    }

private:
    Inverse solved(const Vec2& X, const Vec2& inTile, double* miss) const;

    const RenderContext& ctx_;
    const Projection& model_;
    const std::array<Vec2, kGridNodes>& grid_;
    double z0_;
    bool plane_, starts_, smooth_;
    Projection::PlaneTerms planeTerms_{};
    Projection::DepthTerms depthTerms_{};
    std::optional<BezierNear> near_;  // Share::Starts
    double invZ0_ = 0.0, budget_ = 0.0;
    // Where the patch's slopes alone show that pointNear's fold test (H' > 0.25)
    // holds at every point: the test is skipped.
    bool foldClear_ = false;

    // The guess measured with near_: Keep (ok, miss in pixels), Newton (off by
    // more than the budget), or Measure (pointNear decides).
    enum class Verdict { Keep, Newton, Measure };
    Verdict quickCheck(const Vec2& X, const Vec2& guess, Inverse& kept, double& miss) const;
};

}  // namespace cz
