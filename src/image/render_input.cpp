// Reading a render that is input to paint or compare: limits first, then readRender,
// then the pixels' values.
#include "cezanne/image/render_input.h"

#include "cezanne/common/error.h"


#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <fstream>
#include <string_view>
#include <vector>

namespace cz {

namespace {

// Memory a render of this many pixels and channels costs its reader and the
// painter or comparer after it (the read buffer, the G-buffer, working images).
constexpr double kBytesPerInputPixel = 256.0;
constexpr double kMaxIdValue = 16777216.0;  // 2^24: ids are integer-valued floats

std::string formatNumber(double v) {
    char buf[32];
    std::snprintf(buf, sizeof buf, "%.0f", v);
    return buf;
}

// The data window of an OpenEXR file's first header, read by hand: OpenEXR itself
// allocates line buffers for the declared width when it opens a file (a 100 KB file
// that declares 200000 x 200000 pixels took it more than 10 s: fuzz_exr), and each
// attribute's declared size, which is refused when larger than the file. Returns
// {width, height}, or {-1, -1} when the file is not an EXR or has no data window (the
// reader then says what is wrong).
std::array<double, 2> exrDataWindow(const std::filesystem::path& file) {
    std::ifstream in(file, std::ios::binary);
    std::vector<char> head(1 << 16);
    in.read(head.data(), std::streamsize(head.size()));
    const size_t n = size_t(in.gcount());
    auto u32 = [&](size_t at) {
        uint32_t v = 0;
        for (int k = 3; k >= 0; --k) v = (v << 8) | uint8_t(head[at + size_t(k)]);
        return v;
    };
    if (n < 8 || u32(0) != 20000630u) return {-1, -1};
    std::error_code ec;
    const double fileBytes = double(std::filesystem::file_size(file, ec));
    if (ec) return {-1, -1};
    size_t at = 8;
    while (at < n && head[at] != '\0') {
        const size_t nameEnd = std::find(head.begin() + long(at), head.begin() + long(n), '\0') - head.begin();
        if (nameEnd >= n) break;
        const size_t typeEnd = std::find(head.begin() + long(nameEnd + 1), head.begin() + long(n), '\0') - head.begin();
        if (typeEnd + 5 > n) break;
        const uint32_t size = u32(typeEnd + 1);
        const size_t value = typeEnd + 5;
        if (std::string_view(&head[at], nameEnd - at) == "dataWindow" && size == 16 && value + 16 <= n) {
            const double x0 = int32_t(u32(value)), y0 = int32_t(u32(value + 4));
            const double x1 = int32_t(u32(value + 8)), y1 = int32_t(u32(value + 12));
            return {x1 - x0 + 1, y1 - y0 + 1};
        }
        // OpenEXR allocates each attribute's declared size when it opens the file: a
        // 2 KB file declaring a 1.7 GB attribute (fuzz_exr) is refused here.
        if (double(size) > fileBytes)
            throw InputError(SourceLoc{file.string(), 0}, "",
                             "header attribute '" + std::string(&head[at], nameEnd - at) +
                                 "' declares " + std::to_string(size) + " bytes, more than the file's " +
                                 std::to_string(size_t(fileBytes)) + ": not a valid OpenEXR file");
        if (size > n) break;
        at = value + size;
    }
    return {-1, -1};
}

}  // namespace

void checkRenderPixels(const LoadedRender& render, const std::string& file) {
    const Image& im = render.image;
    const int zChannel = 4;
    for (int c = 0; c < kPixelChannels; ++c) {
        if (!render.present[size_t(c)]) continue;
        const bool isId = c >= 11 && c <= 13;  // objectId, instanceId, projectionId
        const bool isFlags = c == 15;
        for (size_t i = 0; i < im.pixels.size(); ++i) {
            const float v = reinterpret_cast<const float*>(&im.pixels[i])[c];
            bool ok = std::isfinite(v) || (c == zChannel && v == INFINITY);
            if (ok && isId) ok = v >= -1.0f && v <= kMaxIdValue && v == std::floor(v);
            if (ok && isFlags) ok = v >= 0.0f && v <= kMaxIdValue && v == std::floor(v);
            if (ok) continue;
            const std::string expected = isId      ? "an integer id in [-1, 16777216]"
                                         : isFlags ? "integer flags in [0, 16777216]"
                                         : c == zChannel ? "a finite depth or +inf"
                                                         : "a finite value";
            char got[32];
            std::snprintf(got, sizeof got, "%g", double(v));
            if (std::isnan(v)) std::snprintf(got, sizeof got, "nan");  // not "-nan"
            throw InputError(SourceLoc{file, 0}, "",
                             "channel '" + kChannelNames[size_t(c)] + "' at pixel (" +
                                 std::to_string(i % size_t(im.width)) + ", " +
                                 std::to_string(i / size_t(im.width)) + ") is " + got +
                                 ": expected " + expected);
        }
    }
}

LoadedRender readRenderInput(const std::filesystem::path& exrPath, const Limits& limits) {
    const std::string file = exrPath.string();
    if (std::string why = fileSizeRefusal(exrPath, limits.maxFileBytes, "max_file_mb");
        !why.empty())
        throw InputError(SourceLoc{file, 0}, "", "expected a smaller EXR: " + why);

    // The header alone, for the pixel count, before OpenEXR or readRender allocate
    // for it: a few hundred bytes can declare a 100000 x 100000 image.
    std::error_code ec;
    if (std::filesystem::is_regular_file(exrPath, ec)) {
        const auto [w, h] = exrDataWindow(exrPath);
        const double bytes = w * h * (kBytesPerInputPixel + 4.0 * kPixelChannels);
        if (w > 0 && h > 0 && limits.maxMemoryBytes > 0.0 && bytes > limits.maxMemoryBytes)
            throw InputError(SourceLoc{file, 0}, "",
                             formatNumber(w) + " x " + formatNumber(h) + " pixels need about " +
                                 formatBytes(bytes) + ", more than " +
                                 memoryLimitText(limits, false) + ": expected a smaller image");
    }
    LoadedRender render = readRender(exrPath);
    checkRenderPixels(render, file);
    return render;
}

}  // namespace cz
