// Colour helpers of the painterly pass: the sRGB transfer both ways and
// Hertzmann's colour jitter in HSV and RGB.
#pragma once

#include <array>
#include <cstdint>

namespace cz {

struct PaintParams;

using Rgb = std::array<float, 3>;

// Linear light (clamped to [0, 1]) to sRGB-encoded [0, 1], and back.
float srgbEncode(float linear);
float srgbDecode(float encoded);

// Adds seeded jitter to an sRGB colour in [0, 1]: each component moves by
// j * (u - 1/2), u uniform from the stroke's hash; hue wraps, the rest clamp.
Rgb jitterColor(const Rgb& rgb, const PaintParams& p, std::uint64_t layer, std::uint64_t stroke);

}  // namespace cz
