// Layer references: a separable Gaussian (OpenImageIO's make_kernel, once across and
// once down) and a Sobel gradient, convolved by our own row loops or, as the
// reference, by ImageBufAlgo::convolve through the OIIO plugin (oiio()). The fast
// path's taps are make_kernel's, computed here without loading OIIO.
//
// The two agree to the bit with OIIO 2.4 (tests/paint_test.cpp holds them to
// 1e-5): ImageBufAlgo::convolve reads its source through a WrapClamp iterator
// (out-of-image taps take the nearest edge pixel), does not flip the kernel, sums
// each pixel's taps in kernel order from zero and, when normalizing, multiplies
// the sum by 1 / the kernel's (float) sum. The fast loops do the same, a row at a
// time, so the whole difference is the speed: convolve visits every tap through
// an iterator with a bounds check, about 10x slower than a vectorized sweep.
#include "cezanne/paint/reference.h"

#include <tbb/blocked_range.h>
#include <tbb/global_control.h>
#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>

#include <algorithm>
#include <cmath>
#include <memory>

#include "cezanne/common/error.h"
#include "cezanne/common/frame_buffer.h"
#include "cezanne/image/oiio_plugin.h"

// Header only (inline functions): links nothing of OIIO.
#include <OpenImageIO/fmath.h>

namespace cz {

namespace {

// OIIO's convolve does not flip the kernel; /8 turns Sobel into units a pixel.
constexpr float kSobelX[9] = {-1 / 8.f, 0, 1 / 8.f, -2 / 8.f, 0, 2 / 8.f, -1 / 8.f, 0, 1 / 8.f};
constexpr float kSobelY[9] = {-1 / 8.f, -2 / 8.f, -1 / 8.f, 0, 0, 0, 1 / 8.f, 2 / 8.f, 1 / 8.f};

// ---- The reference path: ImageBufAlgo::convolve, in the OIIO plugin ---------------

// Convolves straight between our buffers by a kw x kh kernel centred as make_kernel
// centres its kernels.
void convolveInto(float* dst, const float* src, int width, int height, int channels,
                  const float* kernel, int kw, int kh, bool normalize) {
    std::string error;
    if (!oiio().convolve(dst, src, width, height, channels, kernel, kw, kh, normalize,
                         imageThreads(), &error))
        throw RenderError(error);
}

float widthOf(double sigma) { return float(4 * sigma); }  // OIIO's gaussian: sigma = width / 4

void blurOiio(float* dst, const float* src, float* tmp, int width, int height, int channels,
              double sigma) {
    const std::vector<float> taps = oiioGaussianTaps(sigma);
    const int n = int(taps.size());
    convolveInto(tmp, src, width, height, channels, taps.data(), n, 1, true);
    convolveInto(dst, tmp, width, height, channels, taps.data(), 1, n, true);
}

// ---- The fast path ------------------------------------------------------------

// d[i] = scale * (sum over k of taps[k] * rows[k][i]), summed from zero in tap
// order as convolve sums, for i in [0, len). Worked in chunks so d stays in L1 while the
// taps go by; the inner loop is a plain vectorizable axpy.
void tapSum(float* __restrict d, const float* const* rows, const float* taps, int n, float scale,
            size_t len) {
    constexpr size_t kChunk = 512;
    for (size_t c0 = 0; c0 < len; c0 += kChunk) {
        const size_t c1 = std::min(len, c0 + kChunk);
        for (size_t i = c0; i < c1; ++i) d[i] = 0.0f;
        for (int k = 0; k < n; ++k) {
            const float t = taps[k];
            const float* __restrict s = rows[k];
            for (size_t i = c0; i < c1; ++i) d[i] += t * s[i];
        }
        for (size_t i = c0; i < c1; ++i) d[i] *= scale;
    }
}

// Rows: each padded by `r` clamped pixels on both sides, then tap k of pixel x
// reads the padded row at x + k.
void blurAcross(float* dst, const float* src, int width, int height, int channels,
                const std::vector<float>& taps, float scale) {
    const int n = int(taps.size()), r = n / 2, C = channels;
    const size_t len = size_t(width) * C;
    tbb::parallel_for(
        tbb::blocked_range<int>(0, height, 16), [&](const tbb::blocked_range<int>& b) {
            std::vector<float> pad(size_t(width + 2 * r) * C);
            std::vector<const float*> rows(static_cast<size_t>(n));
            for (int k = 0; k < n; ++k) rows[size_t(k)] = pad.data() + size_t(k) * C;
            for (int y = b.begin(); y < b.end(); ++y) {
                const float* s = src + size_t(y) * len;
                float* p = pad.data();
                for (int x = -r; x < 0; ++x, p += C) std::copy(s, s + C, p);
                p = std::copy(s, s + len, p);
                for (int x = 0; x < r; ++x, p += C) std::copy(s + len - C, s + len, p);
                tapSum(dst + size_t(y) * len, rows.data(), taps.data(), n, scale, len);
            }
        });
}

// Columns: tap k of row y is row clamp(y + k - r), a whole row at a time.
void blurDown(float* dst, const float* src, int width, int height, int channels,
              const std::vector<float>& taps, float scale) {
    const int n = int(taps.size()), r = n / 2;
    const size_t len = size_t(width) * channels;
    tbb::parallel_for(
        tbb::blocked_range<int>(0, height, 16), [&](const tbb::blocked_range<int>& b) {
            std::vector<const float*> rows(static_cast<size_t>(n));
            for (int y = b.begin(); y < b.end(); ++y) {
                for (int k = 0; k < n; ++k)
                    rows[size_t(k)] = src + size_t(std::clamp(y + k - r, 0, height - 1)) * len;
                tapSum(dst + size_t(y) * len, rows.data(), taps.data(), n, scale, len);
            }
        });
}

void blurInto(float* dst, const float* src, float* tmp, int width, int height, int channels,
              double sigma, Convolver how) {
    if (how == Convolver::Oiio) return blurOiio(dst, src, tmp, width, height, channels, sigma);
    const std::vector<float> taps = gaussianTaps(sigma);
    // What convolve does with normalize: the sum times 1 / the taps' float sum.
    float sum = 0.0f;
    for (float t : taps) sum += t;
    const float scale = 1.0f / sum;
    blurAcross(tmp, src, width, height, channels, taps, scale);
    blurDown(dst, tmp, width, height, channels, taps, scale);
}

// A 3x3 correlation of a one-channel image, edges clamped, the taps summed from
// zero in kernel order (zeros included: they are what convolve adds too).
void correlate3x3(float* dst, const float* src, int width, int height, const float (&k)[9]) {
    tbb::parallel_for(
        tbb::blocked_range<int>(0, height, 16), [&](const tbb::blocked_range<int>& b) {
            for (int y = b.begin(); y < b.end(); ++y) {
                const float* rows[3] = {src + size_t(std::max(0, y - 1)) * width,
                                        src + size_t(y) * width,
                                        src + size_t(std::min(height - 1, y + 1)) * width};
                float* __restrict d = dst + size_t(y) * width;
                auto at = [&](int x) {
                    float s = 0.0f;
                    for (int j = 0; j < 3; ++j)
                        for (int i = 0; i < 3; ++i)
                            s += k[3 * j + i] * rows[j][std::clamp(x + i - 1, 0, width - 1)];
                    return s;
                };
                d[0] = at(0);
                const float *u = rows[0], *m = rows[1], *w = rows[2];
                for (int x = 1; x < width - 1; ++x) {
                    float s = 0.0f;
                    s += k[0] * u[x - 1];
                    s += k[1] * u[x];
                    s += k[2] * u[x + 1];
                    s += k[3] * m[x - 1];
                    s += k[4] * m[x];
                    s += k[5] * m[x + 1];
                    s += k[6] * w[x - 1];
                    s += k[7] * w[x];
                    s += k[8] * w[x + 1];
                    d[x] = s;
                }
                if (width > 1) d[width - 1] = at(width - 1);
            }
        });
}

}  // namespace

int imageThreads() {
    const int arena = tbb::this_task_arena::max_concurrency();
    const auto limit =
        tbb::global_control::active_value(tbb::global_control::max_allowed_parallelism);
    return std::max(1, std::min(arena, int(limit)));
}

std::vector<float> gaussianTaps(double sigma) {
    // What make_kernel("gaussian", width, 1) computes in OIIO 2.4: an odd number of
    // taps at integer offsets, each the product of the 1D Gaussian filter across
    // (radius width / 2) and down (radius 1/2, at 0), then divided by their float
    // sum taken in order. fast_exp is the inline function of OIIO's fmath.h, so no
    // OIIO library is loaded; PaintReference.TapsAreMakeKernels holds the taps to
    // make_kernel's own, bit for bit.
    const float width = widthOf(sigma);
    const int n = std::max(1, int(std::ceil(width))) | 1;
    auto gauss1d = [](float x) {
        x = std::fabs(x);
        return x < 1.0f ? OIIO::fast_exp(-2.0f * (x * x)) : 0.0f;
    };
    const float acrossInv = 2.0f / width, downInv = 2.0f / 1.0f;
    std::vector<float> taps(static_cast<size_t>(n));
    for (int i = 0; i < n; ++i)
        taps[size_t(i)] = gauss1d(float(i - n / 2) * acrossInv) * gauss1d(0.0f * downInv);
    float sum = 0.0f;
    for (float t : taps) sum += t;
    if (sum != 0.0f)
        for (float& t : taps) t = t / sum;
    return taps;
}

std::vector<float> oiioGaussianTaps(double sigma) {
    std::vector<float> taps;
    std::string error;
    if (!oiio().gaussianKernel(widthOf(sigma), &taps, &error)) throw RenderError(error);
    return taps;
}

std::vector<float> gaussianBlur(const std::vector<float>& source, int width, int height,
                                int channels, double sigma, Convolver how) {
    if (sigma <= 0.25) return source;
    std::vector<float> out, tmp;
    resizeFrame(out, source.size());
    resizeFrame(tmp, source.size());
    blurInto(out.data(), source.data(), tmp.data(), width, height, channels, sigma, how);
    return out;
}

void sobelInto(float* gx, float* gy, const float* lum, int width, int height, Convolver how) {
    if (size_t(width) * height == 0) return;
    if (how == Convolver::Oiio) {
        convolveInto(gx, lum, width, height, 1, kSobelX, 3, 3, false);
        convolveInto(gy, lum, width, height, 1, kSobelY, 3, 3, false);
        return;
    }
    correlate3x3(gx, lum, width, height, kSobelX);
    correlate3x3(gy, lum, width, height, kSobelY);
}

void sobel(const std::vector<float>& lum, int width, int height, std::vector<float>& gx,
           std::vector<float>& gy, Convolver how) {
    const size_t n = size_t(width) * height;
    resizeFrame(gx, n);
    resizeFrame(gy, n);
    sobelInto(gx.data(), gy.data(), lum.data(), width, height, how);
}

void makeReferenceInto(LayerReference& ref, const std::vector<float>& srgb, int width, int height,
                       double sigma, std::vector<float>& scratch, Convolver how) {
    const size_t n = size_t(width) * height;
    ref.width = width;
    ref.height = height;
    resizeFrame(ref.rgb, 3 * n);
    resizeFrame(ref.gx, n);
    resizeFrame(ref.gy, n);
    resizeFrame(scratch, 3 * n);
    if (sigma <= 0.25)
        std::copy(srgb.begin(), srgb.end(), ref.rgb.begin());
    else
        blurInto(ref.rgb.data(), srgb.data(), scratch.data(), width, height, 3, sigma, how);
    // The blur's first pass is spent: its storage holds the luminance.
    float* lum = scratch.data();
    const float* c = ref.rgb.data();
    tbb::parallel_for(
        tbb::blocked_range<size_t>(0, n, 4096), [&](const tbb::blocked_range<size_t>& b) {
            for (size_t i = b.begin(); i < b.end(); ++i)
                lum[i] = 0.2126f * c[3 * i] + 0.7152f * c[3 * i + 1] + 0.0722f * c[3 * i + 2];
        });
    sobelInto(ref.gx.data(), ref.gy.data(), lum, width, height, how);
}

std::vector<LayerReference> makeReferences(const std::vector<float>& srgb, int width, int height,
                                           const std::vector<double>& sigmas, Convolver how) {
    std::vector<LayerReference> refs(sigmas.size());
    std::vector<float> scratch;
    for (size_t l = 0; l < sigmas.size(); ++l)
        makeReferenceInto(refs[l], srgb, width, height, sigmas[l], scratch, how);
    return refs;
}

LayerReference makeReference(const std::vector<float>& srgb, int width, int height, double sigma,
                             Convolver how) {
    return std::move(makeReferences(srgb, width, height, {sigma}, how)[0]);
}

}  // namespace cz
