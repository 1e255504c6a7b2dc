// libcezanne_oiio.so: the OpenImageIO entry points of OiioApi (make_kernel,
// convolve, compare), loaded by oiio() only by the commands that need them.
#include "cezanne/image/oiio_plugin.h"

#include <OpenImageIO/imagebuf.h>
#include <OpenImageIO/imagebufalgo.h>

#include <limits>

namespace {

bool gaussianKernel(float width, std::vector<float>* taps, std::string* error) {
    const OIIO::ImageBuf k = OIIO::ImageBufAlgo::make_kernel("gaussian", width, 1);
    const OIIO::ImageSpec& s = k.spec();
    if (k.has_error() || s.height != 1 || s.width % 2 != 1 || s.x != -(s.width / 2)) {
        *error = "make_kernel gave an unexpected kernel";
        return false;
    }
    taps->resize(size_t(s.width));
    if (!k.get_pixels(k.roi(), OIIO::TypeDesc::FLOAT, taps->data())) {
        *error = "make_kernel failed: " + k.geterror();
        return false;
    }
    return true;
}

bool convolve(float* dst, const float* src, int width, int height, int channels,
              const float* kernel, int kw, int kh, bool normalize, int threads,
              std::string* error) {
    // The kernel laid out as make_kernel lays its kernels: centred on (0, 0).
    OIIO::ImageSpec ks(kw, kh, 1, OIIO::TypeDesc::FLOAT);
    ks.x = ks.full_x = -(kw / 2);
    ks.y = ks.full_y = -(kh / 2);
    ks.full_width = kw;
    ks.full_height = kh;
    OIIO::ImageBuf k(ks);
    for (int j = 0; j < kh; ++j)
        for (int i = 0; i < kw; ++i) k.setpixel(ks.x + i, ks.y + j, &kernel[j * kw + i], 1);
    const OIIO::ImageSpec spec(width, height, channels, OIIO::TypeDesc::FLOAT);
    const OIIO::ImageBuf in(spec, const_cast<float*>(src));  // only read
    OIIO::ImageBuf out(spec, dst);
    if (!OIIO::ImageBufAlgo::convolve(out, in, k, normalize, {}, threads)) {
        *error = "convolution failed: " + out.geterror();
        return false;
    }
    return true;
}

bool compareRgb(const float* a, const float* b, int width, int height, int threads, double* rmse,
                double* psnr, std::string* error) {
    const OIIO::ImageSpec spec(width, height, 3, OIIO::TypeDesc::FLOAT);
    const OIIO::ImageBuf ba(spec, const_cast<float*>(a)), bb(spec, const_cast<float*>(b));
    // Thresholds out of reach: OIIO flags `error` when any pixel fails them, and here
    // only the statistics are wanted.
    const float never = std::numeric_limits<float>::max();
    const auto cmp = OIIO::ImageBufAlgo::compare(ba, bb, never, never, OIIO::ROI(), threads);
    if (cmp.error) {
        *error = OIIO::geterror();
        return false;
    }
    *rmse = cmp.rms_error;
    *psnr = cmp.PSNR;
    return true;
}

const cz::OiioApi kApi = {cz::kOiioApiVersion, gaussianKernel, convolve, compareRgb};

}  // namespace

extern "C" __attribute__((visibility("default"))) const cz::OiioApi* cezanne_oiio_api() {
    return &kApi;
}
