// Layer references through OpenImageIO: a separable Gaussian (make_kernel, once
// across and once down) and a Sobel gradient (3x3 kernels built here).
#include "cezanne/paint/reference.h"

#include <OpenImageIO/imagebuf.h>
#include <OpenImageIO/imagebufalgo.h>
#include <tbb/global_control.h>
#include <tbb/task_arena.h>

#include <algorithm>
#include <memory>

#include "cezanne/common/error.h"

namespace cz {

namespace {

using OIIO::ImageBuf;
using OIIO::ImageSpec;
using OIIO::TypeDesc;

// Convolves straight between our buffers: OIIO wraps them instead of copying, so
// a 1080p layer does not allocate and fault in a dozen 25 MB images.
void convolveInto(float* dst, const float* src, int width, int height, int channels,
                  const ImageBuf& kernel, bool normalize) {
    const ImageSpec spec(width, height, channels, TypeDesc::FLOAT);
    const ImageBuf in(spec, const_cast<float*>(src));  // only read
    ImageBuf out(spec, dst);
    if (!OIIO::ImageBufAlgo::convolve(out, in, kernel, normalize, {}, imageThreads()))
        throw RenderError("convolution failed: " + out.geterror());
}

// A 3x3 kernel centred on (0, 0), as make_kernel lays its kernels out.
ImageBuf kernel3x3(const float (&w)[9]) {
    ImageSpec spec(3, 3, 1, TypeDesc::FLOAT);
    spec.x = spec.y = spec.full_x = spec.full_y = -1;
    spec.full_width = spec.full_height = 3;
    ImageBuf k(spec);
    for (int j = 0; j < 3; ++j)
        for (int i = 0; i < 3; ++i) k.setpixel(i - 1, j - 1, &w[j * 3 + i], 1);
    return k;
}

void blurInto(float* dst, const float* src, float* tmp, int width, int height, int channels,
              double sigma) {
    const float w = float(4 * sigma);  // OIIO's gaussian: sigma = width / 4
    const ImageBuf across = OIIO::ImageBufAlgo::make_kernel("gaussian", w, 1);
    const ImageBuf down = OIIO::ImageBufAlgo::make_kernel("gaussian", 1, w);
    if (across.has_error() || down.has_error()) throw RenderError("make_kernel failed");
    convolveInto(tmp, src, width, height, channels, across, true);
    convolveInto(dst, tmp, width, height, channels, down, true);
}

}  // namespace

int imageThreads() {
    const int arena = tbb::this_task_arena::max_concurrency();
    const auto limit =
        tbb::global_control::active_value(tbb::global_control::max_allowed_parallelism);
    return std::max(1, std::min(arena, int(limit)));
}

std::vector<float> gaussianBlur(const std::vector<float>& source, int width, int height,
                                int channels, double sigma) {
    if (sigma <= 0.25) return source;
    std::vector<float> out(source.size()), tmp(source.size());
    blurInto(out.data(), source.data(), tmp.data(), width, height, channels, sigma);
    return out;
}

std::vector<LayerReference> makeReferences(const std::vector<float>& srgb, int width, int height,
                                           const std::vector<double>& sigmas) {
    const size_t n = size_t(width) * height, layers = sigmas.size();
    std::vector<LayerReference> refs(layers);
    std::vector<float> scratch(3 * n);
    // The luminance of every layer as one image of `layers` channels.
    std::vector<float> lum(n * layers);
    for (size_t l = 0; l < layers; ++l) {
        LayerReference& ref = refs[l];
        ref.width = width;
        ref.height = height;
        ref.rgb.resize(3 * n);
        if (sigmas[l] <= 0.25)
            std::copy(srgb.begin(), srgb.end(), ref.rgb.begin());
        else
            blurInto(ref.rgb.data(), srgb.data(), scratch.data(), width, height, 3, sigmas[l]);
        const float* c = ref.rgb.data();
        for (size_t i = 0; i < n; ++i)
            lum[i * layers + l] =
                0.2126f * c[3 * i] + 0.7152f * c[3 * i + 1] + 0.0722f * c[3 * i + 2];
    }
    // OIIO's convolve does not flip the kernel; /8 turns Sobel into units a pixel. It
    // costs little more for several channels than for one, so all layers go at once.
    static const float sx[9] = {-1 / 8.f, 0, 1 / 8.f, -2 / 8.f, 0, 2 / 8.f, -1 / 8.f, 0, 1 / 8.f};
    static const float sy[9] = {-1 / 8.f, -2 / 8.f, -1 / 8.f, 0, 0, 0, 1 / 8.f, 2 / 8.f, 1 / 8.f};
    std::vector<float> gx(n * layers), gy(n * layers);
    convolveInto(gx.data(), lum.data(), width, height, int(layers), kernel3x3(sx), false);
    convolveInto(gy.data(), lum.data(), width, height, int(layers), kernel3x3(sy), false);
    for (size_t l = 0; l < layers; ++l) {
        refs[l].gx.resize(n);
        refs[l].gy.resize(n);
        for (size_t i = 0; i < n; ++i) {
            refs[l].gx[i] = gx[i * layers + l];
            refs[l].gy[i] = gy[i * layers + l];
        }
    }
    return refs;
}

LayerReference makeReference(const std::vector<float>& srgb, int width, int height, double sigma) {
    return std::move(makeReferences(srgb, width, height, {sigma})[0]);
}

}  // namespace cz
