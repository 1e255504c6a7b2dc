// The hit-loss table (`cezanne bench --sections hitloss`): each scene rendered at
// the default tol and at a fine reference tol, and the pixels whose hit the
// default render lost or gained against the reference, split into interior
// pixels (all in-image neighbours show the same object in the reference) and
// silhouette pixels.
#pragma once

#include "cezanne/trace/render.h"

#include <filesystem>
#include <string>
#include <vector>

namespace cz {

struct HitLoss {
    std::string scene;
    int width = 0, height = 0;
    double tol = 0.0, refTol = 0.0;
    long refHits = 0, hits = 0;
    long lostInterior = 0, lostSilhouette = 0;      // a hit in the reference, a miss here
    long gainedInterior = 0, gainedSilhouette = 0;  // a miss in the reference, a hit here
    long otherInterior = 0, otherSilhouette = 0;    // both hit, another object
};

// Counts by pixel of `image` against `reference` (same size, 1 spp): objectId
// and instanceId name the object, -1 a miss.
HitLoss compareHits(const Image& image, const Image& reference);

// One scene file at width x height (0: the scene's own; -k: k times it), 1 spp, rendered with
// `settings` at settings.ray.tol and at refTol. Throws InputError as `render` does.
HitLoss hitLoss(const std::filesystem::path& sceneFile, int width, int height, const RenderSettings& settings,
                double refTol);

// The table's rows: scenes/default.toml at 160x120, 240x180, 320x240, 480x360
// and 640x480, and every scene of scenes/validation/ at its own size and at
// twice it, from `root` (the repository).
std::vector<HitLoss> hitLossTable(const std::filesystem::path& root, const RenderSettings& settings,
                                  double refTol, bool quiet);

}  // namespace cz
