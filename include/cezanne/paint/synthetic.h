// A small analytic scene rendered with every G-buffer channel (two spheres at
// different depths over a checkered ground, under a sky), for the painterly
// pass's tests and benchmark: no file and no ray tracer needed.
#pragma once

#include "cezanne/image/exr.h"

namespace cz {

struct SyntheticScene {
    int width = 96, height = 64;
    bool spheres = true;
    bool ground = true;
    double pitchDegrees = 0;  // camera looks down by this much (30: ground fills the frame)
};

// Colour is linear; Z is eye depth; ids: sphere 0, sphere 1, ground 2, sky -1.
LoadedRender makeSyntheticRender(const SyntheticScene& scene);

}  // namespace cz
