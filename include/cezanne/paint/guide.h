// Meier 1996's guidance from the G-buffer: eye depth normalized over the hit
// pixels (for brush size and drawing order), the surface normal projected into
// the image (for orientation where colour says little), and object ids.
#pragma once

#include <glm/glm.hpp>
#include <string>
#include <vector>

#include "cezanne/image/exr.h"

namespace cz {

struct PaintParams;

struct Guide {
    int width = 0, height = 0;
    bool hasDepth = false;              // Z present with at least one finite value
    bool hasNormals = false;            // N present
    bool hasIds = false;                // objectId present
    std::vector<float> depth;           // 0 nearest hit .. 1 farthest hit; background 1
    std::vector<glm::vec2> normalDir;   // unit image-space direction of N, (0, 0) if none
    std::vector<float> normalTilt;      // length of N's part along the surface seen
                                        // in the image, in [0, 1]: 0 facing the eye
    std::vector<int> ids;               // objectId, -1 background (0 everywhere without ids)
    std::vector<std::string> warnings;  // what is missing and what the pass does instead
};

// The projected normal comes from the local image derivatives of P and Z alone (see
// guide.cpp), so it needs no camera and holds for the non-linear projections too;
// without P or Z it falls back to (N.x, -N.y).
Guide makeGuide(const LoadedRender& in, const PaintParams& p);

// Whether the render file had `channel` (one of kChannelNames).
bool hasChannel(const LoadedRender& in, const char* channel);

}  // namespace cz
