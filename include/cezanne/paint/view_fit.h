// Recovering where a render was seen from, out of its own channels: the view axis
// F from Z = (P - E) . F, and for a pinhole camera the eye E from how P maps to
// pixels. The painterly pass needs view rays to project normals into the image,
// and an EXR carries no camera.
#pragma once

#include <glm/glm.hpp>

#include "cezanne/image/pixel.h"

namespace cz {

struct ViewFit {
    bool hasAxis = false;  // F found: Z is affine in P over the hit pixels
    bool hasEye = false;   // E found: the pixels are a pinhole projection of P
    glm::dvec3 axis{0};    // F, unit, pointing away from the eye
    glm::dvec3 eye{0};     // E
    double pixelRms = 0;   // reprojection error of the pinhole fit, pixels

    // The direction from the eye through a visible point: (P - E) normalized for a
    // pinhole, else F (exact for orthographic views, a stand-in for warped rays).
    glm::dvec3 viewRay(const glm::dvec3& p) const {
        return hasEye ? glm::normalize(p - eye) : axis;
    }
};

// Least squares over (a regular subsample of) the hit pixels: Z against P for F,
// then u Z and v Z against P (u, v the pixel centre) for the pinhole's rows, whose
// null space is E. A pinhole is accepted within half a pixel.
ViewFit fitView(const Image& image);

}  // namespace cz
