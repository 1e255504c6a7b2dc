// The tracer's lean path: warped rays whose chords are all known before any is
// traced (straight rays: one chord; bent rays over a tile plan that is trusted
// throughout, planTile), walked as one coherent stream of small ray records,
// with no per-ray subdivision state. A ray whose hit is not within tol goes back
// to the WarpedRayWalker, so every ray ends exactly as the walker would end it.
#pragma once

#include "cezanne/projection/projection.h"
#include "cezanne/trace/embree_scene.h"
#include "cezanne/trace/warped_ray.h"

#include <cstdint>
#include <vector>

namespace cz {

// A trusted slab of a plan with the plane terms at its two ends (shared by every
// ray of the block).
struct SlabEnds {
    double za, zb;
    Projection::PlaneTerms ta, tb;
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
        float tfar;  // 1 + the chord overlap
    };

    void clear() { rays_.clear(); }
    // A straight warped ray: its one chord, from a to b.
    void addChord(uint32_t sample, const Vec2& X, const Vec3& a, const Vec3& b);
    // A bent ray over slabs [first, first + count) of the `slabs` given to trace().
    void addPlanned(uint32_t sample, const Vec2& X, uint32_t first, uint32_t count);
    bool empty() const { return rays_.empty(); }

    // Traces every ray added, wave after wave, into out[sample]. Rays whose hit
    // would need refining are left to the walker: their samples are appended to
    // `toWalker` and their out[] is untouched.
    void trace(const Subset& s, const std::vector<SlabEnds>& slabs, WarpedRayHit* out,
               std::vector<uint32_t>& toWalker);

private:
    struct Ray {
        Vec3 a, b;  // the current chord (when `loaded`)
        Vec2 X;
        uint32_t sample;
        uint32_t next, end;  // slabs still to walk
        int chords;
        bool loaded;  // a, b are the chord to trace next
        bool hasB;    // b is the far end of the last chord loaded
    };
    std::vector<Ray> rays_;
    std::vector<uint32_t> active_, still_;
    std::vector<RTCRayHit> stream_;
};

}  // namespace cz
