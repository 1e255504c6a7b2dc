// Layer references through OpenImageIO: a separable Gaussian (make_kernel, once
// across and once down) and a Sobel gradient (3x3 kernels built here).
#include "cezanne/paint/reference.h"

#include <OpenImageIO/imagebuf.h>
#include <OpenImageIO/imagebufalgo.h>
#include <tbb/global_control.h>
#include <tbb/task_arena.h>

#include <algorithm>

#include "cezanne/common/error.h"

namespace cz {

namespace {

using OIIO::ImageBuf;
using OIIO::ImageSpec;
using OIIO::TypeDesc;

ImageBuf wrap(const std::vector<float>& data, int width, int height, int channels) {
    ImageBuf buf(ImageSpec(width, height, channels, TypeDesc::FLOAT));
    buf.set_pixels(OIIO::ROI::All(), TypeDesc::FLOAT, data.data());
    return buf;
}

std::vector<float> unwrap(const ImageBuf& buf) {
    if (buf.has_error()) throw RenderError("image filter failed: " + buf.geterror());
    const ImageSpec& s = buf.spec();
    std::vector<float> out(size_t(s.width) * s.height * s.nchannels);
    buf.get_pixels(OIIO::ROI::All(), TypeDesc::FLOAT, out.data());
    return out;
}

ImageBuf convolveChecked(const ImageBuf& src, const ImageBuf& kernel, bool normalize) {
    ImageBuf out = OIIO::ImageBufAlgo::convolve(src, kernel, normalize, {}, imageThreads());
    if (out.has_error()) throw RenderError("convolution failed: " + out.geterror());
    return out;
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
    const float w = float(4 * sigma);  // OIIO's gaussian: sigma = width / 4
    const ImageBuf across = OIIO::ImageBufAlgo::make_kernel("gaussian", w, 1);
    const ImageBuf down = OIIO::ImageBufAlgo::make_kernel("gaussian", 1, w);
    if (across.has_error() || down.has_error()) throw RenderError("make_kernel failed");
    const ImageBuf src = wrap(source, width, height, channels);
    return unwrap(convolveChecked(convolveChecked(src, across, true), down, true));
}

LayerReference makeReference(const std::vector<float>& srgb, int width, int height, double sigma) {
    LayerReference ref;
    ref.width = width;
    ref.height = height;
    ref.rgb = gaussianBlur(srgb, width, height, 3, sigma);

    std::vector<float> lum(size_t(width) * height);
    for (size_t i = 0; i < lum.size(); ++i)
        lum[i] =
            0.2126f * ref.rgb[3 * i] + 0.7152f * ref.rgb[3 * i + 1] + 0.0722f * ref.rgb[3 * i + 2];
    // OIIO's convolve does not flip the kernel; /8 turns Sobel into units a pixel.
    static const float sx[9] = {-1 / 8.f, 0, 1 / 8.f, -2 / 8.f, 0, 2 / 8.f, -1 / 8.f, 0, 1 / 8.f};
    static const float sy[9] = {-1 / 8.f, -2 / 8.f, -1 / 8.f, 0, 0, 0, 1 / 8.f, 2 / 8.f, 1 / 8.f};
    const ImageBuf l = wrap(lum, width, height, 1);
    ref.gx = unwrap(convolveChecked(l, kernel3x3(sx), false));
    ref.gy = unwrap(convolveChecked(l, kernel3x3(sy), false));
    return ref;
}

}  // namespace cz
