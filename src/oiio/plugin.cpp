// libcezanne_oiio.so: the OpenImageIO entry points of OiioApi (make_kernel,
// convolve, compare, texture images and the TextureSystem reference), loaded by
// oiio() only by the commands that need them.
#include "cezanne/image/oiio_plugin.h"

#include <OpenImageIO/imagebuf.h>
#include <OpenImageIO/imagebufalgo.h>

#include <OpenImageIO/texture.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <limits>
#include <map>
#include <mutex>

#include <unistd.h>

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

// The TextureSystem reference: one shared TextureSystem, the textures it reads made
// once a process.
struct Textures {
    std::mutex mutex;
    OIIO::TextureSystem* system = nullptr;
    std::map<std::string, OIIO::TextureSystem::TextureHandle*> byPath;
    std::vector<std::string> made;  // the temporary .exr files, removed at exit
};
Textures& textures() {
    static Textures* t = new Textures;  // never destroyed: OIIO's threads outlive statics
    return *t;
}
void removeMade() {
    for (const std::string& f : textures().made) std::remove(f.c_str());
}

float srgbToLinear(float c) {
    return c <= 0.04045f ? c / 12.92f : std::pow((c + 0.055f) / 1.055f, 2.4f);
}

// The image at `path` as linear RGB (OiioApi::textureImage).
bool textureImage(const std::string& path, double maxBytes, bool decode, cz::TextureImage* image,
                  std::string* error) {
    OIIO::ImageBuf in(path);
    if (!in.init_spec(path, 0, 0)) {
        *error = in.geterror();
        if (error->empty()) *error = "cannot be decoded";
        return false;
    }
    {
        // Decoding holds the file's channels in floats twice (the buffer and its
        // copy) and RGB; then cezanne's mip-map takes RGB and four floats a texel, a
        // third more for the coarser levels.
        const OIIO::ImageSpec& head = in.spec();
        const double perPixel = std::max(2.0 * head.nchannels + 3.0, 3.0 + 4.0 * 4.0 / 3.0) * 4.0;
        const double bytes = double(head.width) * double(head.height) * perPixel;
        if (maxBytes > 0.0 && bytes > maxBytes) {
            *error = "is " + std::to_string(head.width) + " x " + std::to_string(head.height) + " x " +
                     std::to_string(head.nchannels) + ", about " + std::to_string(int64_t(bytes / 1048576.0)) +
                     " MiB to decode, more than the memory limit allows (max_memory_gb in [limits])";
            return false;
        }
        image->width = head.width, image->height = head.height;
    }
    if (!decode) return true;
    if (!in.read(0, 0, true, OIIO::TypeDesc::FLOAT)) {
        *error = in.geterror();
        if (error->empty()) *error = "cannot be decoded";
        return false;
    }
    const OIIO::ImageSpec& spec = in.spec();
    if (spec.nchannels < 1 || spec.width < 1 || spec.height < 1) {
        *error = "has no pixels";
        return false;
    }
    // RGB (grey repeated), linear: 8- and 16-bit images are sRGB-encoded.
    const bool encoded = spec.format.basetype == OIIO::TypeDesc::UINT8 || spec.format.basetype == OIIO::TypeDesc::UINT16 ||
                         spec.get_string_attribute("oiio:ColorSpace") == "sRGB";
    // Every channel, then RGB: the first three, or the first (grey) three times.
    const size_t count = size_t(spec.width) * size_t(spec.height), nc = size_t(spec.nchannels);
    std::vector<float> all(count * nc);
    if (!in.get_pixels(OIIO::ROI(spec.x, spec.x + spec.width, spec.y, spec.y + spec.height, 0, 1, 0, spec.nchannels),
                       OIIO::TypeDesc::FLOAT, all.data())) {
        *error = "cannot be decoded: " + in.geterror();
        return false;
    }
    std::vector<float>& pixels = image->rgb;
    pixels.assign(count * 3, 0.0f);
    for (size_t k = 0; k < count; ++k)
        for (size_t c = 0; c < 3; ++c) pixels[3 * k + c] = all[k * nc + (nc >= 3 ? c : 0)];
    for (float& v : pixels) {
        if (!std::isfinite(v)) v = 0.0f;
        if (encoded) v = srgbToLinear(std::max(0.0f, v));
    }
    image->width = spec.width, image->height = spec.height;
    return true;
}

// The TextureSystem reference (OiioApi::textureOpen).
bool textureOpen(const std::string& path, double maxBytes, void** handle, std::string* error) {
    Textures& tx = textures();
    std::lock_guard<std::mutex> lock(tx.mutex);
    cz::TextureImage image;
    if (!textureImage(path, maxBytes, false, &image, error)) return false;
    if (auto it = tx.byPath.find(path); it != tx.byPath.end()) {
        *handle = it->second;
        return true;
    }
    if (!textureImage(path, maxBytes, true, &image, error)) return false;
    const OIIO::ImageSpec rgbSpec(image.width, image.height, 3, OIIO::TypeDesc::FLOAT);
    const OIIO::ImageBuf rgb(rgbSpec, image.rgb.data());
    static int serial = 0;
    const std::string made = (std::filesystem::temp_directory_path() /
                              ("cezanne-texture-" + std::to_string(::getpid()) + "-" + std::to_string(serial++) + ".exr"))
                                 .string();
    OIIO::ImageSpec config;
    config.set_format(OIIO::TypeDesc::HALF);
    config.attribute("wrapmodes", "periodic,periodic");
    config.attribute("compression", "none");  // a scratch file: written and read once
    if (!OIIO::ImageBufAlgo::make_texture(OIIO::ImageBufAlgo::MakeTxTexture, rgb, made, config)) {
        *error = "cannot be mip-mapped: " + OIIO::geterror();
        std::remove(made.c_str());
        return false;
    }
    if (tx.made.empty()) std::atexit(removeMade);
    tx.made.push_back(made);
    if (!tx.system) {
        tx.system = OIIO::TextureSystem::create(true);
        tx.system->attribute("max_open_files", 1000);
    }
    OIIO::TextureSystem::TextureHandle* h = tx.system->get_texture_handle(OIIO::ustring(made));
    if (!h) {
        *error = "cannot be opened as a texture: " + tx.system->geterror();
        return false;
    }
    *handle = h;
    tx.byPath.emplace(path, h);
    return true;
}

void textureLookup(void* handle, float s, float t, float dsdx, float dtdx, float dsdy, float dtdy, float* rgb) {
    Textures& tx = textures();
    // Each thread's own per-thread info, fetched once (the TextureSystem is never
    // destroyed, so the pointer stays valid).
    thread_local OIIO::TextureSystem::Perthread* perThread = nullptr;
    if (!perThread) perThread = tx.system->get_perthread_info();
    auto* h = static_cast<OIIO::TextureSystem::TextureHandle*>(handle);
    OIIO::TextureOpt opt;
    opt.swrap = opt.twrap = OIIO::TextureOpt::WrapPeriodic;
    // Anisotropic (OIIO's default mip mode) with bilinear probes, at most 8 along
    // the footprint's long axis (OIIO's defaults, bicubic and 32, cost more still).
    opt.interpmode = OIIO::TextureOpt::InterpBilinear;
    opt.anisotropic = 8;
    if (!tx.system->texture(h, perThread, opt, s, t, dsdx, dtdx, dsdy, dtdy, 3, rgb))
        rgb[0] = rgb[1] = rgb[2] = 0.0f;
    for (int k = 0; k < 3; ++k)
        if (!std::isfinite(rgb[k])) rgb[k] = 0.0f;
}

const cz::OiioApi kApi = {cz::kOiioApiVersion, gaussianKernel, convolve, compareRgb, textureImage, textureOpen,
                          textureLookup};

}  // namespace

extern "C" __attribute__((visibility("default"))) const cz::OiioApi* cezanne_oiio_api() {
    return &kApi;
}
