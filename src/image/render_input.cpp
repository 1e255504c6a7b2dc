// Reading a render that is input to paint or compare: limits first, then readRender,
// then the pixels' values.
#include "cezanne/image/render_input.h"

#include "cezanne/common/error.h"


#include <algorithm>
#include <array>
#include <cctype>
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

// What an OpenEXR file's first header declares, read by hand before OpenEXR opens it.
struct ExrDeclared {
    double width = -1, height = -1;  // the data window; -1 when not found
    double chunks = 0;               // blocks of pixels the file must hold (at least)
    std::string layout;              // how the chunks were counted, for a message
    double bytesPerPixel = 0;        // of the channels, uncompressed
    double channelBytes = 0;         // of the channels, ignoring their sampling
    double tileW = 0, tileH = 0;     // 0 where the file is not tiled
    int compression = -1;
};

// The most a compression can shrink pixel data (none, RLE's 128-byte runs in 2 bytes,
// deflate's 1032:1), by OpenEXR's numbering; 0 where there is no simple bound.
constexpr double kMaxCompressionRatio[] = {1, 64, 1032, 1032, 0, 0, 0, 0, 0, 0};
constexpr const char* kCompressionNames[] = {"no", "RLE", "ZIPS", "ZIP", "PIZ", "PXR24",
                                             "B44", "B44A", "DWAA", "DWAB"};

// Lines in one scan-line block for each OpenEXR compression (its numbering):
// none, RLE, ZIPS, ZIP, PIZ, PXR24, B44, B44A, DWAA, DWAB.
constexpr int kLinesPerBlock[] = {1, 1, 1, 16, 32, 16, 32, 32, 32, 256};

// The bytes OpenEXR reads for a value of `type` that starts at `v` (`size` bytes are
// there): fixed for most types, the channel list up to its end, a preview by its
// dimensions; -1 for types it reads by their declared size (string, floatvector,
// unknown types).
long exrValueBytes(std::string_view type, const char* v, uint32_t size) {
    static const std::pair<std::string_view, long> kFixed[] = {
        {"box2i", 16}, {"box2f", 16}, {"chromaticities", 32}, {"compression", 1}, {"double", 8},
        {"envmap", 1}, {"float", 4}, {"int", 4}, {"keycode", 28}, {"lineOrder", 1}, {"m33f", 36},
        {"m33d", 72}, {"m44f", 64}, {"m44d", 128}, {"rational", 8}, {"tiledesc", 9}, {"timecode", 8},
        {"v2i", 8}, {"v2f", 8}, {"v2d", 16}, {"v3i", 12}, {"v3f", 12}, {"v3d", 24}, {"deepImageState", 1}};
    for (const auto& [t, bytes] : kFixed)
        if (type == t) return bytes;
    auto u32 = [&](size_t at) {
        uint32_t x = 0;
        for (int k = 3; k >= 0; --k) x = (x << 8) | uint8_t(v[at + size_t(k)]);
        return x;
    };
    if (type == "chlist") {
        // Each channel: a name of at most 255 characters and its end, 16 bytes; then
        // an empty name.
        size_t at = 0;
        while (at < size && v[at] != '\0') {
            const size_t end = size_t(std::find(v + at, v + size, '\0') - v);
            if (end >= size || end - at > 255) return long(size) + 1;  // runs past the value
            at = end + 1 + 16;
        }
        return long(at + 1);
    }
    if (type == "preview") {  // width, height, then 4 bytes a pixel
        if (size < 8) return 8;
        const double want = 8.0 + 4.0 * double(u32(0)) * double(u32(4));
        return want > double(size) ? long(size) + 1 : long(want);
    }
    if (type == "floatvector") return long(size - size % 4);
    if (type == "stringvector") {
        // Strings of 4-byte length each, to the declared end.
        size_t at = 0;
        while (at + 4 <= size) {
            const uint32_t len = u32(at);
            if (len > size - at - 4) return long(size) + 1;
            at += 4 + len;
        }
        return long(at) == long(size) ? long(size) : long(size) + 1;
    }
    return -1;
}

// The first header, read by hand: OpenEXR itself allocates line buffers for the
// declared width when it opens a file (a 100 KB file that declared 200000 x 200000
// pixels took it more than 10 s: fuzz_exr), allocates each attribute's declared size
// (refused here when larger than the file), and reads and rebuilds an offset table of
// one entry a chunk (refused by readRenderInput when the file cannot hold it).
// The header as it lies in the first `want` bytes; `cut` when it runs on past them.
ExrDeclared exrDeclaredIn(const std::filesystem::path& file, size_t want, bool& cut) {
    ExrDeclared d;
    cut = false;
    std::ifstream in(file, std::ios::binary);
    std::vector<char> head(want);
    in.read(head.data(), std::streamsize(head.size()));
    const size_t n = size_t(in.gcount());
    auto u32 = [&](size_t at) {
        uint32_t v = 0;
        for (int k = 3; k >= 0; --k) v = (v << 8) | uint8_t(head[at + size_t(k)]);
        return v;
    };
    if (n < 8 || u32(0) != 20000630u) return d;
    const bool tiledFlag = (u32(4) & 0x200u) != 0;
    std::error_code ec;
    const double fileBytes = double(std::filesystem::file_size(file, ec));
    if (ec) return d;
    int compression = 0;
    double tileW = 0, tileH = 0, chunkCount = -1;
    // A multi-part file holds one header a part, each ended by a NUL, the list
    // ended by an empty header; OpenEXR reads them all when it opens the file (a
    // 726-byte file's second header declared 1.7 GB: fuzz_exr), so every header's
    // attributes are checked, and the first part's describe the image.
    const bool multiPart = (u32(4) & 0x1000u) != 0;
    size_t at = 8;
    for (int part = 0;; ++part) {
    while (at < n && head[at] != '\0') {
        const size_t nameEnd = std::find(head.begin() + long(at), head.begin() + long(n), '\0') - head.begin();
        if (nameEnd >= n) {
            cut = true;
            break;
        }
        const size_t typeEnd = std::find(head.begin() + long(nameEnd + 1), head.begin() + long(n), '\0') - head.begin();
        if (typeEnd + 5 > n) {
            cut = true;
            break;
        }
        const uint32_t size = u32(typeEnd + 1);
        const size_t value = typeEnd + 5;
        const std::string_view name(&head[at], nameEnd - at);
        // The name as a message shows it: bytes that are not printable as '?',
        // and the part where the file has several.
        std::string attr = "header attribute '";
        for (const char ch : name.substr(0, 64)) attr += std::isprint(uint8_t(ch)) ? ch : '?';
        attr += part > 0 ? "' of part " + std::to_string(part + 1) : "'";
        // OpenEXR allocates each attribute's declared size when it opens the file: a
        // 2 KB file declaring a 1.7 GB attribute (fuzz_exr) is refused here.
        if (double(size) > fileBytes)
            throw InputError(SourceLoc{file.string(), 0}, "",
                             attr + " declares " + std::to_string(size) +
                                 " bytes, more than the file's " + std::to_string(size_t(fileBytes)) +
                                 ": not a valid OpenEXR file");
        // A value that runs past the end of the file would be read from what follows
        // the header by OpenEXR (a chlist running off the end sent it reading a 1 GB
        // attribute from the pixels: fuzz_exr).
        if (double(value) + double(size) > fileBytes)
            throw InputError(SourceLoc{file.string(), 0}, "",
                             attr + " runs past the end of the file (" +
                                 std::to_string(size) + " bytes from byte " + std::to_string(value) + " of " +
                                 std::to_string(size_t(fileBytes)) + "): not a valid OpenEXR file");
        if (value + size > n) {  // past the bytes read: read more (exrDeclared)
            cut = true;
            break;
        }
        // OpenEXR reads a value of a known type by its type, not by the declared size:
        // where the two disagree, its reading and this one part ways (a mutated
        // chlist size hid a huge attribute from this check: fuzz_exr).
        const std::string_view type(&head[nameEnd + 1], typeEnd - nameEnd - 1);
        const long expected = exrValueBytes(type, &head[value], size);
        if (expected >= 0 && expected != long(size))
            throw InputError(SourceLoc{file.string(), 0}, "",
                             attr + " of type " + std::string(type) +
                                 " declares " + std::to_string(size) + " bytes but holds " +
                                 std::to_string(expected) + ": not a valid OpenEXR file");
        if (part > 0) {
            // Only the sizes of a later part's attributes matter here.
        } else if (name == "dataWindow" && size == 16) {
            const double x0 = int32_t(u32(value)), y0 = int32_t(u32(value + 4));
            const double x1 = int32_t(u32(value + 8)), y1 = int32_t(u32(value + 12));
            d.width = x1 - x0 + 1;
            d.height = y1 - y0 + 1;
        } else if (name == "compression" && size == 1) {
            compression = uint8_t(head[value]);
        } else if (name == "channels") {
            // name, pixel type (0 uint, 1 half, 2 float), linear, 3 reserved, x and
            // y sampling; exrValueBytes has checked that the list ends in the value.
            for (size_t c = value; c < value + size && head[c] != '\0';) {
                c = size_t(std::find(head.begin() + long(c), head.begin() + long(value + size), '\0') - head.begin()) + 1;
                const uint32_t type = u32(c), xs = u32(c + 8), ys = u32(c + 12);
                if (xs > 0 && ys > 0) d.bytesPerPixel += (type == 1 ? 2.0 : 4.0) / (double(xs) * double(ys));
                d.channelBytes += type == 1 ? 2.0 : 4.0;
                c += 16;
            }
        } else if (name == "tiles" && size == 9) {
            tileW = u32(value);
            tileH = u32(value + 4);
        } else if (name == "chunkCount" && size == 4) {
            chunkCount = int32_t(u32(value));
        }
        at = value + size;
    }
    if (cut || !multiPart || at >= n) break;
    ++at;                                     // past this header's NUL
    if (at < n && head[at] == '\0') break;  // the empty header: no more parts
    }
    if (at >= n) cut = true;
    // A header without a data window gets OpenEXR's default one, 64 x 64 (an 8.7 KB
    // tiled file without one asked OpenEXR for 5.1 GB: fuzz_exr).
    if (!cut && d.width == -1 && d.height == -1) d.width = d.height = 64;
    if (d.width <= 0 || d.height <= 0) return d;
    if (tiledFlag || tileW > 0) {
        // Tiled: at least the tiles of the full-resolution level.
        if (tileW >= 1 && tileH >= 1) {
            d.tileW = tileW;
            d.tileH = tileH;
            d.chunks = std::ceil(d.width / tileW) * std::ceil(d.height / tileH);
            char buf[96];
            std::snprintf(buf, sizeof buf, "tiles of %.0f x %.0f", tileW, tileH);
            d.layout = buf;
        }
    } else if (compression >= 0 && compression < int(std::size(kLinesPerBlock))) {
        const int lines = kLinesPerBlock[compression];
        d.chunks = std::ceil(d.height / lines);
        d.layout = "blocks of " + std::to_string(lines) + (lines == 1 ? " line" : " lines");
    }
    d.compression = compression;
    if (chunkCount > d.chunks) {
        d.chunks = chunkCount;
        d.layout = "its chunkCount";
    }
    return d;
}

// The whole header, read in growing steps up to 64 MiB (most headers take a few
// hundred bytes): an attribute past the first 64 KiB of a 79 KB file declared a
// size OpenEXR allocated for over 10 s under ASan (fuzz_exr).
ExrDeclared exrDeclared(const std::filesystem::path& file) {
    std::error_code ec;
    const uintmax_t fileBytes = std::filesystem::file_size(file, ec);
    for (size_t want = 1 << 16;; want *= 8) {
        bool cut = false;
        ExrDeclared d = exrDeclaredIn(file, want, cut);
        if (!cut || ec || want >= fileBytes || want >= (size_t(64) << 20)) return d;
    }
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
        const ExrDeclared d = exrDeclared(exrPath);
        const double w = d.width, h = d.height;
        const double bytes = w * h * (kBytesPerInputPixel + 4.0 * kPixelChannels);
        if (w > 0 && h > 0 && limits.maxMemoryBytes > 0.0 && bytes > limits.maxMemoryBytes)
            throw InputError(SourceLoc{file, 0}, "",
                             formatNumber(w) + " x " + formatNumber(h) + " pixels need about " +
                                 formatBytes(bytes) + ", more than " +
                                 memoryLimitText(limits, false) + ": expected a smaller image");
        // OpenEXR allocates a buffer of one whole tile when it opens a tiled file,
        // whatever the image's size: a 274-byte file declaring a 1 x 1 image in tiles
        // of 1 x 134 million pixels took over 10 s under ASan (fuzz_exr). Read by
        // lines, it also caches a whole row of tiles, the image's width by a tile's
        // height (a 8.7 KB file asked it for 5.1 GB: fuzz_exr).
        const double tileBytes = std::max(d.tileW, d.width) * d.tileH * d.channelBytes;
        if (limits.maxMemoryBytes > 0.0 && tileBytes > limits.maxMemoryBytes)
            throw InputError(SourceLoc{file, 0}, "",
                             "tiles of " + formatNumber(d.tileW) + " x " + formatNumber(d.tileH) + " pixels need about " +
                                 formatBytes(tileBytes) + " each, more than " + memoryLimitText(limits, false) +
                                 ": expected smaller tiles");
        // Each chunk has an 8-byte entry in the offset table after the header: a file
        // smaller than its table is cut short, and OpenEXR would read and rebuild the
        // whole table before saying so.
        const double fileBytes = double(std::filesystem::file_size(exrPath, ec));
        if (!ec && d.chunks * 8.0 > fileBytes)
            throw InputError(SourceLoc{file, 0}, "",
                             formatNumber(w) + " x " + formatNumber(h) + " pixels in " + d.layout + " make " +
                                 formatNumber(d.chunks) + " chunks, whose offsets alone need " +
                                 formatBytes(d.chunks * 8.0) + ", more than the file's " +
                                 formatBytes(fileBytes) + ": expected a whole OpenEXR file");
        // Pixel data cannot shrink more than its compression allows: a 2 KB file that
        // declared 65512 x 12 pixels of 16 channels in ZIP took OpenEXR 30 s to read
        // under ASan (fuzz_exr), and 8 s to paint in release.
        const double raw = w * h * d.bytesPerPixel;
        if (w > 0 && h > 0 && d.compression >= 0 && d.compression < int(std::size(kMaxCompressionRatio)) &&
            kMaxCompressionRatio[d.compression] > 0 && !ec && raw > kMaxCompressionRatio[d.compression] * fileBytes)
            throw InputError(SourceLoc{file, 0}, "",
                             formatNumber(w) + " x " + formatNumber(h) + " pixels of " + formatNumber(d.bytesPerPixel) +
                                 " bytes are " + formatBytes(raw) + ", more than a file of " +
                                 formatBytes(fileBytes) + " can hold with " +
                                 kCompressionNames[d.compression] + " compression (at most " +
                                 formatNumber(kMaxCompressionRatio[d.compression]) + ":1): expected a whole OpenEXR file");
    }
    LoadedRender render = readRender(exrPath);
    checkRenderPixels(render, file);
    return render;
}

}  // namespace cz
