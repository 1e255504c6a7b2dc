// The reference image of one Hertzmann layer: the render (as sRGB 0..255) blurred
// by a Gaussian, and the Sobel gradient of its luminance. Both go through
// OpenImageIO's ImageBufAlgo::convolve (separable Gaussian, hand-made Sobel).
#pragma once

#include <vector>

namespace cz {

struct LayerReference {
    int width = 0, height = 0;
    std::vector<float> rgb;     // 3 floats a pixel, sRGB on 0..255, blurred
    std::vector<float> gx, gy;  // luminance gradient, 0..255 per pixel (Sobel / 8)
};

// `source` holds width*height*channels floats. sigma <= 0.25 leaves it as is.
// OpenImageIO's "gaussian" kernel of width w has sigma w/4 and ends at 2 sigma.
// The edges are clamped, so a flat image stays flat up to its border.
std::vector<float> gaussianBlur(const std::vector<float>& source, int width, int height,
                                int channels, double sigma);

// The reference of every layer: `srgb` (3 floats a pixel, 0..255) blurred by each
// sigma, and the gradients, all layers' in one pair of Sobel convolutions (OIIO
// convolves several channels for little more than one).
std::vector<LayerReference> makeReferences(const std::vector<float>& srgb, int width, int height,
                                           const std::vector<double>& sigmas);
LayerReference makeReference(const std::vector<float>& srgb, int width, int height, double sigma);

// Threads OpenImageIO may use: the TBB limit in force (--threads, global_control),
// so both libraries honour the same setting.
int imageThreads();

}  // namespace cz
