// One pixel of a render: colour and the G-buffer channels of docs/outputs.md, in the order
// the EXR file stores them.
#pragma once

#include "cezanne/common/frame_buffer.h"

#include <array>
#include <cmath>
#include <cstdint>
#include <string>
#include <vector>

namespace cz {

// Bits of the `flags` channel (docs/outputs.md).
enum PixelFlags : unsigned {
    kFlagFold = 1u << 0,        // a fold at this pixel
    kFlagUnrefined = 1u << 1,   // hit not refined to tol
    kFlagNoInverse = 1u << 2,   // no inverse found
};

struct Pixel {
    float r = 0, g = 0, b = 0, a = 0;
    float z = INFINITY;                // eye depth, inf where nothing
    float px = 0, py = 0, pz = 0;      // world position
    float nx = 0, ny = 0, nz = 0;      // world shading normal
    float objectId = -1, instanceId = -1, projectionId = -1;
    float residual = 0;                // reprojection residual, pixels
    float flags = 0;                   // PixelFlags as an integer-valued float
};
static_assert(sizeof(Pixel) == 16 * sizeof(float));

inline constexpr int kPixelChannels = 16;
// EXR channel names, in the order of Pixel's members.
inline const std::array<std::string, kPixelChannels> kChannelNames = {
    "R", "G", "B", "A", "Z", "P.X", "P.Y", "P.Z", "N.X", "N.Y", "N.Z",
    "objectId", "instanceId", "projectionId", "residual", "flags"};

// Cryptomatte ranks a pixel keeps (3 RGBA layers of id/coverage pairs).
inline constexpr int kCryptoRanks = 6;
// One name's share of a pixel's samples (the name is objectId's object, copy instanceId).
struct CryptoRank {
    int32_t objectId = -1, instanceId = -1;  // -1: rank unused
    float coverage = 0;
};

// A whole render. Row 0 is the top row (docs/projection.md).
struct Image {
    int width = 0, height = 0;
    std::vector<Pixel> pixels;   // width * height, row-major
    // Empty, or kCryptoRanks per pixel (pixel-major): the names its samples hit, most
    // coverage first. Renderers fill it for spp > 1; with one sample a pixel the ids
    // above say it all.
    std::vector<CryptoRank> crypto;

    Image() = default;
    // On huge pages: first touching 4 KB pages costs more than rendering them.
    Image(int w, int h) : width(w), height(h) { assignFrame(pixels, size_t(w) * size_t(h)); }
    Pixel& at(int i, int j) { return pixels[size_t(j) * width + i]; }
    const Pixel& at(int i, int j) const { return pixels[size_t(j) * width + i]; }
};

}  // namespace cz
