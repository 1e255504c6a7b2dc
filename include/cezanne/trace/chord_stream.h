// The tracer's lean path for bent rays: warped rays whose chords are all known
// before any is traced (over a tile plan that is trusted throughout, planTile;
// straight rays have their own, trace_batch.cpp), walked as one coherent stream of small ray records,
// with no per-ray subdivision state. A ray whose hit is not within tol goes to
// the WarpedRayWalker at that chord, so every ray ends as the walker would end it.
// On a curved surface a planned ray also checks what the plan cannot promise
// for it: a slab whose chord, guessed from the bundle's eye points (with their
// pad), is clear of the geometry is passed without solving its ends; the ends
// of the others, guessed from the surface depths the bundle saw, must land
// within kGuessBudget tol of X (else Newton from the guess), and each chord that
// can reach the geometry must pass the chord test (chordError, the walker's);
// otherwise the ray walks on its own from that slab's near depth (it missed
// every chord before it); except on a slab the planner certified
// (SlabEnds::certified), whose chord and shift every ray takes interpolated
// from the bundle's. A planned ray's chords are traced shifted to centre
// their error on X (chordShift, as the walker's).
#pragma once

#include "cezanne/projection/projection.h"
#include "cezanne/trace/embree_scene.h"
#include "cezanne/trace/warped_ray.h"

#include <array>
#include <cstdint>
#include <vector>

namespace cz {

// A trusted slab of a plan with what its two ends share for every ray of the
// block: on a plane the plane terms, on a curved surface the depth terms and
// what the bundle saw (the plan's PlannedSlab, which outlives the stream).
struct SlabEnds {
    double za, zb;
    Projection::PlaneTerms ta, tb;
    Projection::DepthTerms da, db;
    std::array<Projection::DepthTerms, kChordChecks.size()> dc;  // at the chord test's depths (chordCheckDepths)
    std::array<Projection::PlaneTerms, kChordChecks.size()> pc;  // the same on a plane
    // On a plane, the chord's mean error (chordError's) for the block's four
    // corner rays, in planTile's order: at one pair of depths T is a scaling, so
    // a chord's points and where they land are affine in X, and so is the mean;
    // a ray's is the corners' bilinear blend at its place in the block (exact).
    std::array<Vec2, 4> mean;
    // On a plane, the block cut into kClearCells x kClearCells cells of [0, 1]^2
    // (the rays' uv): bit i + kClearCells j set where the box of every chord of
    // the cell's rays over this slab, padded as chordClear pads one chord and
    // for rounding, misses the geometry (planeClearCells, tile_plan.cpp). A ray
    // of such a cell passes the slab with no end worked out and no box test of
    // its own: its own chord, inside that box, would pass chordClear too, so
    // the picture is the same.
    static constexpr int kClearCells = 2;
    uint16_t clearCells = 0;
    // On a plane, chordShift for every ray of the block at once: J = g I at
    // each end, so the shift is -(J^-1 mean) with J^-1 = f I, f being
    // glm::inverse's diagonal (fa, fb: the same bits as chordShift's), and
    // `sameShiftTest` where chordShift's tests hold for every ray of the block:
    // J invertible at both ends, and the largest shift over the block (|mean|
    // is convex in X, so a corner's, with a margin for rounding) within a
    // quarter of the slab's depth, which no chord of it is shorter than
    // (planeShiftTerms, tile_plan.cpp). Elsewhere a ray takes chordShifts.
    double fa = 0.0, fb = 0.0;
    bool sameShiftTest = false;
    const BundleEnd *ea = nullptr, *eb = nullptr;
    // On a curved surface, where the planner's check certifies the slab
    // (certify): every ray of the block takes its chord's ends (pa, pb) and
    // their shifts (shiftA, shiftB: chordShift's at the bundle's points)
    // interpolated (bundleInterpolate), with no surface sample, chord test or
    // Jacobian of its own, as a plane's ray does. The check is run at the first
    // ray that needs the slab's ends (most rays pass most slabs on the guessed
    // chord alone), once: a tile's slabs are traced by one thread, and the
    // answer is the same whichever ray asks.
    std::array<Vec2, 4> corners;  // the block's (planTile's), for the check
    bool checkable = false;       // the check may run (RenderSettings::certifySlabs)
    enum class Check : uint8_t { NotYet, Certified, Refused };
    mutable Check check = Check::NotYet;
    // The check's: the bundle's ends solved to the root (pa, pb; the plan's are
    // guesses within the guess budget) and their chords' shifts.
    mutable std::array<Vec3, kBundle> pa, pb, shiftA, shiftB;
    // Whether the slab is certified, running the check where it has not run.
    bool certified(const Projection& proj, const PixelMetric& metric, double tol) const {
        if (check == Check::NotYet) check = checkable && certify(proj, metric, tol) ? Check::Certified : Check::Refused;
        return check == Check::Certified;
    }
    bool certifiedAlready() const { return check == Check::Certified; }
    // The check (tile_plan.cpp): on a Bezier surface the patch's edge clear of
    // the bundle; the bundle's ends solved to the root and their shifts; and at
    // the four points a quarter of the way in from the block's corners, the
    // interpolated ends land within 0.2 tol of X, the interpolated chord passes
    // the chord test within 0.85 tol, and the interpolated shift moves its ends'
    // landing by at most 0.05 tol from the shift that chord takes itself.
    bool certify(const Projection& proj, const PixelMetric& metric, double tol) const;

    // The chord test (chordError) of X's chord from a to b, points of its curve
    // at za and zb, on a curved surface, with the terms of this slab's depths;
    // where it holds, `shift` is the chord's shift (chordShifts, J from
    // Projection::jacobianOnCurve; a's only where `atA`) and `mean` its mean
    // error. The lean path's rule for a ray, and the planner's at the bundle's
    // points when it certifies a slab.
    double curvedChord(const Projection& proj, const Vec2& X, const Vec3& a, const Vec3& b,
                       const PixelMetric& metric, double tol, bool atA, ChordShifts& shift,
                       Vec2* mean = nullptr) const {
        Vec2 m(0.0);
        auto forwardAt = [&](size_t c, const Vec3& p) { return proj.forwardAt(dc[c], p); };
        const double err = chordError(a, b, X, metric, tol, forwardAt, true, &m);
        if (err <= tol) {
            auto jacobianAt = [&](int end, const Vec3& p) {
                return proj.jacobianOnCurve(end ? db : da, X, proj.skew(p));
            };
            shift = chordShifts(a, b, m, jacobianAt, atA);
        }
        if (mean) *mean = m;
        return err;
    }
};

class ChordStream {
public:
    // The chords of subset p's rays, each reported by sample index.
    struct Subset {
        const EmbreeScene* scene;
        int index;
        const Projection* proj;
        const EyeBox* bounds;
        const PixelMetric* metric;
        double tol;
        float tfar;   // 1 + the chord overlap
        bool curved;  // planned rays guess and check their ends (a curved surface)
        double z1 = kInf;  // the far depth (where a ray that walks on would fold: its flag)
    };

    void clear() { rays_.clear(); }
    // A bent ray over slabs [first, first + count) of the `slabs` given to trace();
    // uv: where it is in its block, [0, 1]^2 from corner 0 (planTile's order).
    // `onward`, where finite: its plan stops there, short of the far depth, at
    // a fold (planTile's walkFrom); a ray that misses its slabs walks on from it.
    void addPlanned(uint32_t sample, const Vec2& X, const Vec2& uv, uint32_t first, uint32_t count,
                    double onward = kInf);
    bool empty() const { return rays_.empty(); }

    // A ray whose hit needs refining: the chord that hit, its slabs still to walk
    // [next, end), and its chords so far (WarpedRayWalker picks it up there).
    struct Refine {
        uint32_t sample, next, end;
        Vec3 a, b;
        ChordShifts shift;  // what the chord was traced with (chordShift)
        SegmentHit hit;
        int chords;
    };

    // A ray that walks on its own from depth z, after `chords` chords that
    // missed: one that missed every slab of a plan that stops at a fold
    // (`onward`), or one that could not take the slab from z (on a curved
    // surface, its ends or its chord not within tol).
    struct Onward {
        uint32_t sample;
        double z;
        int chords;
    };

    // Traces every ray added, wave after wave, into out[sample]. Rays the lean
    // path cannot finish are left to the walker, their out[] untouched: those
    // whose hit needs refining in `toRefine`; those that walk on in `toOnward`,
    // past a plan cut at a fold or from the first slab whose ends or chord are
    // not within tol (curved surfaces).
    void trace(const Subset& s, const std::vector<SlabEnds>& slabs, WarpedRayHit* out,
               std::vector<Refine>& toRefine, std::vector<Onward>& toOnward);

private:
    struct Ray {
        Vec3 a, b;  // the current chord (when `loaded`), points of the curve
        ChordShifts shift;  // a bent ray's chord is traced shifted by these (chordShift)
        Vec2 X, uv;
        double onward;    // where a planned ray walks on from after its slabs (addPlanned), or inf
        uint32_t sample;
        uint32_t next, end;  // slabs still to walk
        int chords;
        uint8_t cell;  // on a plane, its cell of the block (SlabEnds::clearCells)
        bool loaded;  // a, b are the chord to trace next
        bool hasB;    // b is the far end of the last chord loaded
        bool traced;  // the last chord loaded was traced (its shift.b is where it ended)
        bool joined;  // the chord loaded goes on from the one traced last
    };
    std::vector<Ray> rays_;
    std::vector<uint32_t> active_, still_;
    std::vector<RTCRayHit> stream_;
};

}  // namespace cz
