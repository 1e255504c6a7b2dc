// Compositing of subsets (docs/fitting.md): per pixel the subset hit with the smallest eye
// depth wins, unless a projection's `layer` puts it over the others.
#pragma once

namespace cz {

struct LayeredHit {
    bool hit = false;
    int layer = 0;
    double z = 0.0;  // eye depth, untouched by every projection
};

// Whether `candidate` is drawn over `current`.
inline bool drawnOver(const LayeredHit& candidate, const LayeredHit& current) {
    if (!candidate.hit) return false;
    if (!current.hit) return true;
    if (candidate.layer != current.layer) return candidate.layer > current.layer;
    return candidate.z < current.z;
}

}  // namespace cz
