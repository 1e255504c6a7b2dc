// STMaps for compositors: where each pixel of a projection's picture looks in a
// perspective plate shot from the same eye (and back), in Nuke's convention.
// Such a 2D map exists only where every warped ray is a ray from the eye.
#pragma once

#include "cezanne/image/pixel.h"
#include "cezanne/projection/projection.h"
#include "cezanne/scene/resolve.h"

#include <optional>

namespace cz {

// Whether every warped ray of `p` is a ray from the eye: straight rays
// (Projection::raysAreStraight) with n = -1 and C = 0, with no skew or one
// pivoted at the eye (z_k = 0). Then a pixel sees, at every depth, what a
// perspective camera at the eye sees in one direction. Parallel rays (n = 0), a
// constant C != 0 (the eye moved to C) and a pivot off the eye are straight too,
// but what their pixels see depends on depth: no single 2D map exists.
bool raysMeetAtEye(const Projection& p);

struct StmapSettings {
    std::optional<double> plateFov;  // degrees on the shorter axis; default: the scene's fov
    double overscan = 1.0;           // the plate spans this many times the fov's extent (in tan)
};

// The plate the map refers to: a perspective render from the scene's eye and
// orientation, plateWidth x plateHeight pixels with `renderFov` on the shorter axis
// (the plate fov widened by the overscan).
struct PlateDesc {
    int width = 0, height = 0;
    double fov = 0.0;        // as asked (degrees)
    double overscan = 1.0;
    double renderFov = 0.0;  // 2 atan(overscan tan(fov / 2)): the fov to render it with
    double tanA = 0.0, tanB = 0.0;  // half extents of the plate in direction tangents
};

struct Stmap {
    PlateDesc plate;
    int projection = 0;  // the projection mapped (the one that holds objects)
    // Output size: for each output pixel, R, G = the plate position (s, t) its ray
    // sees, normalised, (0, 0) the plate's bottom-left corner, pixel centers at
    // (i + 0.5) / width; A = 1 where the pixel has a ray, else 0 with R = G = 0.
    Image forward;
    // Plate size: for each plate pixel, R, G = the output position (s, t) that its
    // direction lands on, same convention; A = 1 where defined (on the principal
    // sheet), else 0.
    Image inverse;
    long forwardUndefined = 0, inverseUndefined = 0;  // pixels with A = 0
};

// Throws InputError (exit 2) when no single map exists: rays that bend, straight
// rays that do not meet at the eye, or more than one projection holding objects;
// and for a plate fov outside (0, 180) or an overscan outside [1, 8].
Stmap makeStmap(const ResolvedScene& rs, const StmapSettings& settings);

}  // namespace cz
