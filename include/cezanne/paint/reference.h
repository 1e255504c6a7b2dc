// The reference image of one Hertzmann layer: the render (as sRGB 0..255) blurred
// by a Gaussian, and the Sobel gradient of its luminance. The Gaussian is
// OpenImageIO's (ImageBufAlgo::make_kernel "gaussian", reproduced); the convolutions are our
// own separable loops (Convolver::Fast), which give what ImageBufAlgo::convolve
// gives (Convolver::Oiio, kept as the reference the tests hold them to) about ten
// times faster.
#pragma once

#include <vector>

namespace cz {

struct LayerReference {
    int width = 0, height = 0;
    std::vector<float> rgb;     // 3 floats a pixel, sRGB on 0..255, blurred
    std::vector<float> gx, gy;  // luminance gradient, 0..255 per pixel (Sobel / 8)
};

// Who convolves. Both use the same kernel taps, clamp at the image edges as
// OpenImageIO's WrapClamp does and sum the taps in the same order; Fast is a
// TBB loop over rows, each output pixel computed on its own (same bytes at any
// thread count).
enum class Convolver { Fast, Oiio };

// The taps of OpenImageIO's "gaussian" kernel for `sigma` as make_kernel gives
// them (width 4 sigma, ending at 2 sigma, rounded up to an odd count, summing to 1
// up to rounding), computed without loading OIIO.
std::vector<float> gaussianTaps(double sigma);
// The same taps from make_kernel itself, through the OIIO plugin (the reference).
std::vector<float> oiioGaussianTaps(double sigma);

// `source` holds width*height*channels floats. sigma <= 0.25 leaves it as is.
// The edges are clamped, so a flat image stays flat up to its border.
std::vector<float> gaussianBlur(const std::vector<float>& source, int width, int height,
                                int channels, double sigma, Convolver how = Convolver::Fast);

// The Sobel gradient / 8 of a one-channel image (x right, y down, not flipped:
// gx = (right - left) weighted 1 2 1 down the column), edges clamped.
void sobel(const std::vector<float>& lum, int width, int height, std::vector<float>& gx,
           std::vector<float>& gy, Convolver how = Convolver::Fast);

// One layer's reference into `out`: `srgb` (3 floats a pixel, 0..255) blurred by
// sigma, and the gradient of the blur's luminance. `out` and `scratch` (3 floats a
// pixel) keep their storage, so a painter can recycle the previous layers'.
void makeReferenceInto(LayerReference& out, const std::vector<float>& srgb, int width, int height,
                       double sigma, std::vector<float>& scratch, Convolver how = Convolver::Fast);

// The reference of every layer, as makeReferenceInto makes each.
std::vector<LayerReference> makeReferences(const std::vector<float>& srgb, int width, int height,
                                           const std::vector<double>& sigmas,
                                           Convolver how = Convolver::Fast);
LayerReference makeReference(const std::vector<float>& srgb, int width, int height, double sigma,
                             Convolver how = Convolver::Fast);

// Threads OpenImageIO may use: the TBB limit in force (--threads, global_control),
// so both libraries honour the same setting.
int imageThreads();

}  // namespace cz
