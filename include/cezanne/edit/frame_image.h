// The visualization window's pictures: a render's colour or one of its channels
// (Z, residual, flags, ids) as 8-bit RGB, and that as PNG bytes in memory.
#pragma once

#include "cezanne/image/pixel.h"

#include <cstdint>
#include <string>
#include <vector>

namespace cz {

// True for the views made from a render's channels rather than its colour.
bool isChannelView(const std::string& view);

// width * height * 3 bytes, row 0 at the top. "z" maps [zNear, zFar] to white ..
// dark grey (nothing: black); "residual" 0 .. 2 tol from black to red (over: yellow);
// "flags" fold red, not refined green, no inverse blue; "ids" a colour per
// objectId. Any other view: the colour, sRGB as the PNG beside an EXR.
std::vector<uint8_t> viewPixels(const Image& image, const std::string& view, double zNear, double zFar,
                                double tol);

// An 8-bit RGB PNG of `rgb` (width * height * 3 bytes), fast zlib level.
std::string encodePng(const std::vector<uint8_t>& rgb, int width, int height);

}  // namespace cz
