// A render (or one of its channels) as 8-bit RGB and as PNG bytes, for the editor.
#include "cezanne/edit/frame_image.h"

#include "cezanne/common/error.h"
#include "cezanne/image/exr.h"

#include <png.h>

#include <algorithm>
#include <cmath>

namespace cz {

bool isChannelView(const std::string& view) {
    return view == "z" || view == "residual" || view == "flags" || view == "ids";
}

namespace {

uint8_t byte(double v) { return uint8_t(std::lround(std::clamp(v, 0.0, 1.0) * 255.0)); }

}  // namespace

std::vector<uint8_t> viewPixels(const Image& image, const std::string& view, double zNear, double zFar,
                                double tol) {
    std::vector<uint8_t> rgb(size_t(image.width) * size_t(image.height) * 3);
    const double span = zFar > zNear ? zFar - zNear : 1.0;
    for (size_t i = 0; i < image.pixels.size(); ++i) {
        const Pixel& p = image.pixels[i];
        uint8_t* o = &rgb[3 * i];
        if (view == "z") {
            const double t = std::isfinite(p.z) ? std::clamp((p.z - zNear) / span, 0.0, 1.0) : -1.0;
            const uint8_t g = t < 0.0 ? 0 : byte(1.0 - 0.8 * t);
            o[0] = o[1] = o[2] = g;
        } else if (view == "residual") {
            const double t = p.objectId >= 0 ? p.residual / (2.0 * tol) : 0.0;
            o[0] = byte(t), o[1] = t > 1.0 ? byte(t - 1.0) : 0, o[2] = 0;
        } else if (view == "flags") {
            const unsigned f = unsigned(p.flags);
            o[0] = f & kFlagFold ? 255 : 0, o[1] = f & kFlagUnrefined ? 255 : 0, o[2] = f & kFlagNoInverse ? 255 : 0;
        } else if (view == "ids") {
            if (p.objectId < 0) {
                o[0] = o[1] = o[2] = 0;
            } else {  // golden-ratio hues: neighbours in id far apart in colour
                const double h = std::fmod(double(p.objectId) * 0.618033988749895, 1.0) * 6.0;
                const double x = 1.0 - std::fabs(std::fmod(h, 2.0) - 1.0);
                const int k = int(h);
                const double r[6] = {1, x, 0, 0, x, 1}, g[6] = {x, 1, 1, x, 0, 0}, b[6] = {0, 0, x, 1, 1, x};
                o[0] = byte(0.2 + 0.8 * r[k]), o[1] = byte(0.2 + 0.8 * g[k]), o[2] = byte(0.2 + 0.8 * b[k]);
            }
        } else {
            const float c[3] = {p.r, p.g, p.b};
            for (int k = 0; k < 3; ++k)  // as the PNG beside an EXR (image/exr.cpp)
                o[k] = std::uint8_t(std::lround(linearToSrgb(c[k]) * 255.0f));
        }
    }
    return rgb;
}

namespace {

void appendBytes(png_structp png, png_bytep data, png_size_t length) {
    auto* out = static_cast<std::string*>(png_get_io_ptr(png));
    out->append(reinterpret_cast<const char*>(data), length);
}

void noFlush(png_structp) {}

}  // namespace

std::string encodePng(const std::vector<uint8_t>& rgb, int width, int height) {
    std::string out;
    png_structp png = png_create_write_struct(PNG_LIBPNG_VER_STRING, nullptr, nullptr, nullptr);
    if (!png) throw RenderError("png: cannot create a writer");
    png_infop info = png_create_info_struct(png);
    if (!info || setjmp(png_jmpbuf(png))) {
        png_destroy_write_struct(&png, &info);
        throw RenderError("png: encoding failed");
    }
    png_set_write_fn(png, &out, appendBytes, noFlush);
    png_set_compression_level(png, 1);  // loopback: speed over size
    png_set_filter(png, 0, PNG_FILTER_SUB);
    png_set_IHDR(png, info, png_uint_32(width), png_uint_32(height), 8, PNG_COLOR_TYPE_RGB,
                 PNG_INTERLACE_NONE, PNG_COMPRESSION_TYPE_DEFAULT, PNG_FILTER_TYPE_DEFAULT);
    png_write_info(png, info);
    for (int y = 0; y < height; ++y)
        png_write_row(png, const_cast<png_bytep>(&rgb[size_t(y) * size_t(width) * 3]));
    png_write_end(png, nullptr);
    png_destroy_write_struct(&png, &info);
    return out;
}

}  // namespace cz
