// The OpenImageIO plugin: the few things that need OIIO itself (idiff's colour
// metrics for compare and bench; make_kernel and ImageBufAlgo::convolve as the
// paint tests' reference; decoding texture images, and the TextureSystem as the
// texture tests' reference) live in libcezanne_oiio.so beside the executable,
// loaded on first use, so every other command starts without OIIO's ~250 libraries.
#pragma once

#include <string>
#include <vector>

namespace cz {

// A decoded texture image (OiioApi::textureImage).
struct TextureImage {
    int width = 0, height = 0;
    std::vector<float> rgb;  // width * height * 3, linear
};

// The plugin's entry points. Built from the same sources by the same compiler, so
// C++ types cross the boundary. Each returns false and sets *error on failure.
struct OiioApi {
    int version;  // kOiioApiVersion
    // OIIO's "gaussian" kernel `width` pixels wide, 1 high (make_kernel), its taps.
    bool (*gaussianKernel)(float width, std::vector<float>* taps, std::string* error);
    // ImageBufAlgo::convolve of `src` (width x height x channels floats) into `dst` by
    // a kw x kh kernel centred on (kw/2, kh/2) with the given taps, edges clamped.
    bool (*convolve)(float* dst, const float* src, int width, int height, int channels,
                     const float* kernel, int kw, int kh, bool normalize, int threads,
                     std::string* error);
    // ImageBufAlgo::compare of two RGB float images (3 floats a pixel): RMS error and
    // PSNR as idiff prints them.
    bool (*compareRgb)(const float* a, const float* b, int width, int height, int threads,
                       double* rmse, double* psnr, std::string* error);
    // Textures (docs/textures.md). The image at `path` as linear RGB, 3 floats a
    // pixel, rows from the top: 8- and 16-bit images made linear (sRGB), grey
    // repeated, non-finite values 0. Refused from its header alone, before any
    // pixel is read, where decoding it and building its mip-map would take more than
    // `maxBytes` (> 0); with `decode` false only that check is made (and the size
    // filled in). The renders' textures are cezanne's own mip-maps of these pixels.
    bool (*textureImage)(const std::string& path, double maxBytes, bool decode, TextureImage* image,
                         std::string* error);
    // OpenImageIO's TextureSystem, the reference the texture tests and benchmark
    // hold cezanne's lookups against. Opens the image once a process (as
    // textureImage, then mip-mapped by make_texture into a temporary file);
    // *handle names it for the life of the process.
    bool (*textureOpen)(const std::string& path, double maxBytes, void** handle, std::string* error);
    // TextureSystem::texture of `handle` at (s, t) (t down the image) filtered by
    // the derivatives, periodic wrap: linear RGB into rgb[3]. Any thread (each has
    // its own per-thread info).
    void (*textureLookup)(void* handle, float s, float t, float dsdx, float dtdx, float dsdy, float dtdy,
                          float* rgb);
};
inline constexpr int kOiioApiVersion = 3;

// The plugin's C entry point: returns its OiioApi.
using OiioEntry = const OiioApi* (*)();
inline constexpr const char* kOiioEntry = "cezanne_oiio_api";
inline constexpr const char* kOiioPluginFile = "libcezanne_oiio.so";

// Loads the plugin once (thread-safe): $CEZANNE_OIIO_PLUGIN if set, else
// libcezanne_oiio.so in the executable's folder (/proc/self/exe). Throws RenderError
// naming the path tried and why when it is missing or does not load.
const OiioApi& oiio();

// Whether oiio() has loaded the plugin in this process (for tests of start-up).
bool oiioLoaded();

}  // namespace cz
