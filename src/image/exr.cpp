// Render outputs (docs/outputs.md) with OpenEXR and libpng: the EXR with every channel, the
// header attributes and the Cryptomatte layer, the sRGB PNG beside it, written as
// one set of temporaries (OutputSet); and reading an EXR back.
#include "cezanne/image/exr.h"

#include "cezanne/common/error.h"
#include "cezanne/common/frame_buffer.h"

#include <OpenEXR/ImfChannelList.h>
#include <OpenEXR/ImfFloatVectorAttribute.h>
#include <OpenEXR/ImfFrameBuffer.h>
#include <OpenEXR/ImfHeader.h>
#include <OpenEXR/ImfIO.h>
#include <OpenEXR/ImfInputFile.h>
#include <OpenEXR/ImfOutputFile.h>
#include <OpenEXR/ImfStringAttribute.h>
#include <OpenEXR/ImfThreading.h>
#include <OpenEXR/ImfVecAttribute.h>
#include <OpenEXR/ImfVersion.h>
#include <png.h>
#include <tbb/global_control.h>
#include <tbb/task_arena.h>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <fstream>
#include <memory>
#include <system_error>

namespace cz {

namespace fs = std::filesystem;

namespace {

// Attributes that belong to the format or to other writers, not the `extra` strings a
// cezanne writer put in, so readRender leaves them out.
bool isFormatAttribute(const std::string& name) {
    static const char* const kPrefixes[] = {"oiio:", "openexr:", "exr:", "cryptomatte/"};
    for (const char* p : kPrefixes)
        if (name.rfind(p, 0) == 0) return true;
    return name == "compression" || name == "cezanne:scene" || name == "type" ||
           name == "name" || name == "view";
}

void checkImage(const Image& image, const fs::path& path) {
    if (image.width <= 0 || image.height <= 0 ||
        image.pixels.size() != size_t(image.width) * size_t(image.height))
        throw RenderError("cannot write '" + path.string() + "': the image is " +
                          std::to_string(image.width) + " x " + std::to_string(image.height) +
                          " with " + std::to_string(image.pixels.size()) + " pixels");
}

// An EXR written into memory: the file is then written in one go and every write
// error is seen (OpenEXR's own file stream reports a failure in its destructor to
// no one).
class MemoryStream : public Imf::OStream {
public:
    MemoryStream() : Imf::OStream("memory") {}
    void write(const char c[], int n) override {
        if (pos_ + size_t(n) > bytes.size()) bytes.resize(pos_ + size_t(n));
        std::memcpy(bytes.data() + pos_, c, size_t(n));
        pos_ += size_t(n);
    }
    uint64_t tellp() override { return pos_; }
    void seekp(uint64_t pos) override { pos_ = size_t(pos); }
    std::string bytes;

private:
    size_t pos_ = 0;
};

// Threads for compressing or decompressing scanline blocks: the TBB limit in force
// (--threads), at most 8; the bytes do not depend on it. OpenEXR runs a file's
// blocks on its global pool, sized here once. Small images stay on this thread.
int exrThreads(size_t pixels) {
    if (pixels < 256 * 256) return 0;
    static const int threads = [] {
        const int arena = tbb::this_task_arena::max_concurrency();
        const auto limit =
            tbb::global_control::active_value(tbb::global_control::max_allowed_parallelism);
        const int n = std::max(1, std::min({arena, int(limit), 8}));
        Imf::setGlobalThreadCount(n);
        return n;
    }();
    return threads;
}

bool samePath(const fs::path& a, const fs::path& b) {
    std::error_code ec;
    return fs::exists(a, ec) && fs::exists(b, ec) && fs::equivalent(a, b, ec);
}

std::string lower(std::string s) {
    for (char& c : s) c = char(std::tolower(static_cast<unsigned char>(c)));
    return s;
}

// What a file that is not an EXR looks like, from its first bytes ("" if unknown).
std::string sniffFormat(const fs::path& path) {
    std::ifstream f(path, std::ios::binary);
    char b[12] = {};
    f.read(b, sizeof b);
    const auto starts = [&](const char* magic, size_t n) { return std::memcmp(b, magic, n) == 0; };
    if (starts("\x89PNG", 4)) return "png";
    if (starts("\xff\xd8\xff", 3)) return "jpeg";
    if (starts("II*\0", 4) || starts("MM\0*", 4)) return "tiff";
    if (starts("GIF8", 4)) return "gif";
    if (starts("#?RADIANCE", 10) || starts("#?RGBE", 6)) return "hdr";
    if (starts("RIFF", 4) && std::memcmp(b + 8, "WEBP", 4) == 0) return "webp";
    return "";
}

// Reads a float array attribute of N values (a float vector, V2f, or V4f-sized vector).
template <size_t N>
bool readFloats(const Imf::Header& h, const char* name, std::array<float, N>& out) {
    if (const auto* v = h.findTypedAttribute<Imf::FloatVectorAttribute>(name)) {
        if (v->value().size() != N) return false;
        std::copy(v->value().begin(), v->value().end(), out.begin());
        return true;
    }
    if constexpr (N == 2) {
        if (const auto* v = h.findTypedAttribute<Imf::V2fAttribute>(name)) {
            out = {v->value().x, v->value().y};
            return true;
        }
    }
    return false;
}

}  // namespace

float linearToSrgb(float v) {
    // IEC 61966-2-1; out-of-range and NaN inputs clamp to [0, 1] first, since the
    // result is meant for 8-bit outputs.
    if (!(v > 0.0f)) return 0.0f;
    if (v >= 1.0f) return 1.0f;
    if (v <= 0.0031308f) return 12.92f * v;
    return 1.055f * std::pow(v, 1.0f / 2.4f) - 0.055f;
}

bool LoadedRender::has(const std::string& channel) const {
    for (int c = 0; c < kPixelChannels; ++c)
        if (kChannelNames[c] == channel) return present[c];
    return false;
}

void requireExtension(const fs::path& path, const std::string& ext, const std::string& option) {
    if (lower(path.extension().string()) != lower(ext) || path.stem().empty())
        throw InputError(option + " '" + path.string() + "': expected a " + ext + " file");
}

std::string encodePng(const Image& image) {
    // The 8-bit sRGB RGB of the colour channels, row 0 at the top like the image.
    std::vector<std::uint8_t> rgb(image.pixels.size() * 3);
    for (size_t i = 0; i < image.pixels.size(); ++i) {
        const Pixel& p = image.pixels[i];
        const float c[3] = {p.r, p.g, p.b};
        for (int k = 0; k < 3; ++k)
            rgb[3 * i + k] = std::uint8_t(std::lround(linearToSrgb(c[k]) * 255.0f));
    }
    png_image png;
    std::memset(&png, 0, sizeof png);
    png.version = PNG_IMAGE_VERSION;
    png.width = png_uint_32(image.width);
    png.height = png_uint_32(image.height);
    png.format = PNG_FORMAT_RGB;  // sRGB: the writer marks it so
    png_alloc_size_t size = 0;
    if (!png_image_write_to_memory(&png, nullptr, &size, 0, rgb.data(), 0, nullptr))
        throw RenderError(std::string("PNG encoding failed: ") + png.message);
    std::string bytes(size, '\0');
    if (!png_image_write_to_memory(&png, bytes.data(), &size, 0, rgb.data(), 0, nullptr))
        throw RenderError(std::string("PNG encoding failed: ") + png.message);
    bytes.resize(size);
    return bytes;
}

std::string encodeExr(const Image& image, const RenderMetadata& meta) {
    // The channels of kChannelNames; NaN never reaches the file (0, inf for Z).
    constexpr int zChannel = 4, residualChannel = 14;
    std::vector<Pixel> clean = copyFrame(image.pixels);
    for (Pixel& p : clean) {
        float* v = reinterpret_cast<float*>(&p);
        for (int c = 0; c < kPixelChannels; ++c)
            if (std::isnan(v[c])) v[c] = c == zChannel ? INFINITY : 0.0f;
    }
    const int W = image.width, H = image.height;
    Imf::Header header(W, H);  // zip, increasing y, one part
    header.compression() = Imf::ZIP_COMPRESSION;
    Imf::FrameBuffer fb;
    const size_t xs = sizeof(Pixel), ys = xs * size_t(W);
    for (int c = 0; c < kPixelChannels; ++c) {
        if (c == residualChannel && !meta.hasResidual) continue;
        header.channels().insert(kChannelNames[c], Imf::Channel(Imf::FLOAT));
        fb.insert(kChannelNames[c],
                  Imf::Slice(Imf::FLOAT, reinterpret_cast<char*>(clean.data()) + c * sizeof(float),
                             xs, ys));
    }
    std::vector<float> crypto;
    if (!meta.crypto.empty()) {
        std::string manifest;
        crypto = cryptoChannels(image, meta.crypto, &manifest);
        const std::vector<std::string> names = cryptoChannelNames();
        const size_t n = names.size();
        for (size_t k = 0; k < n; ++k) {
            header.channels().insert(names[k], Imf::Channel(Imf::FLOAT));
            fb.insert(names[k], Imf::Slice(Imf::FLOAT, reinterpret_cast<char*>(crypto.data() + k),
                                           n * sizeof(float), n * sizeof(float) * size_t(W)));
        }
        for (const auto& [key, value] : cryptoAttributes(manifest))
            header.insert(key, Imf::StringAttribute(value));
    }
    header.insert("cezanne:scene", Imf::StringAttribute(meta.scene));
    header.insert("cezanne:window",
                  Imf::FloatVectorAttribute(std::vector<float>(meta.window.begin(), meta.window.end())));
    header.insert("cezanne:depthRange",
                  Imf::V2fAttribute(Imath::V2f(meta.depthRange[0], meta.depthRange[1])));
    for (const auto& [key, value] : meta.extra) header.insert(key, Imf::StringAttribute(value));

    MemoryStream stream;
    try {
        Imf::OutputFile file(stream, header, exrThreads(image.pixels.size()));
        file.setFrameBuffer(fb);
        file.writePixels(H);
    } catch (const std::exception& e) {
        throw RenderError(std::string("EXR encoding failed: ") + e.what());
    }
    return std::move(stream.bytes);
}

void stagePng(OutputSet& set, const fs::path& pngPath, const Image& image) {
    checkImage(image, pngPath);
    set.stage(pngPath, encodePng(image));
}

void stageRender(OutputSet& set, const fs::path& exrPath, const Image& image,
                 const RenderMetadata& meta) {
    requireExtension(exrPath, ".exr", "output");
    fs::path pngPath = exrPath;
    pngPath.replace_extension(".png");
    if (!meta.scene.empty()) {
        // Never overwrite the scene that was rendered (-o scene.exr would lose it).
        for (const fs::path& out : {exrPath, pngPath})
            if (samePath(out, meta.scene))
                throw InputError("output '" + out.string() + "' is the input scene '" +
                                 meta.scene + "'; choose another -o");
    }
    checkImage(image, exrPath);
    set.stage(exrPath, encodeExr(image, meta));
    set.stage(pngPath, encodePng(image));
}

void writePng(const fs::path& pngPath, const Image& image) {
    OutputSet set;
    stagePng(set, pngPath, image);
    set.commit();
}

void writeRender(const fs::path& exrPath, const Image& image, const RenderMetadata& meta) {
    OutputSet set;
    stageRender(set, exrPath, image, meta);
    set.commit();
}

LoadedRender readRender(const fs::path& exrPath) {
    const std::string file = exrPath.string();
    std::error_code ec;
    if (!fs::exists(exrPath, ec)) throw InputError(SourceLoc{file, 0}, "", "no such file");
    if (!fs::is_regular_file(exrPath, ec))
        throw InputError(SourceLoc{file, 0}, "", "not a regular file");
    {
        std::ifstream f(exrPath, std::ios::binary);
        char magic[4] = {};
        f.read(magic, 4);
        if (!f || !Imf::isImfMagic(magic)) {
            const std::string other = sniffFormat(exrPath);
            throw InputError(SourceLoc{file, 0}, "",
                             "not an OpenEXR file" +
                                 (other.empty() ? std::string() : " (it reads as " + other + ")"));
        }
    }

    LoadedRender out;
    try {
        auto opened = std::make_unique<Imf::InputFile>(file.c_str(), 0);
        const Imath::Box2i dw = opened->header().dataWindow();
        const long w = long(dw.max.x) - dw.min.x + 1, hgt = long(dw.max.y) - dw.min.y + 1;
        if (w <= 0 || hgt <= 0) throw InputError(SourceLoc{file, 0}, "", "not a 2D image");
        if (w > (1L << 20) || hgt > (1L << 20) || w * hgt > (1L << 30))
            throw InputError(SourceLoc{file, 0}, "", "image too large to read");
        // A large image is read again with threads decompressing its blocks.
        if (const int threads = exrThreads(size_t(w) * size_t(hgt)))
            opened = std::make_unique<Imf::InputFile>(file.c_str(), threads);
        Imf::InputFile& in = *opened;
        const Imf::Header& h = in.header();
        for (int c = 0; c < kPixelChannels; ++c)
            out.present[c] = h.channels().findChannel(kChannelNames[c]) != nullptr;
        for (int c = 0; c < 3; ++c)
            if (!out.present[c])
                throw InputError(SourceLoc{file, 0}, "",
                                 "channel '" + kChannelNames[c] + "' missing (R, G, B are needed)");
        try {
            out.image = Image(int(w), int(hgt));
        } catch (const std::bad_alloc&) {
            throw InputError(SourceLoc{file, 0}, "", "image too large to read");
        }
        Imf::FrameBuffer fb;
        char* base = reinterpret_cast<char*>(out.image.pixels.data());
        for (int c = 0; c < kPixelChannels; ++c)
            if (out.present[c])
                fb.insert(kChannelNames[c],
                          Imf::Slice::Make(Imf::FLOAT, base + c * sizeof(float), dw, sizeof(Pixel),
                                           sizeof(Pixel) * size_t(w)));
        in.setFrameBuffer(fb);
        in.readPixels(dw.min.y, dw.max.y);

        if (const auto* s = h.findTypedAttribute<Imf::StringAttribute>("cezanne:scene"))
            out.meta.scene = s->value();
        readFloats(h, "cezanne:window", out.meta.window);
        readFloats(h, "cezanne:depthRange", out.meta.depthRange);
        for (auto it = h.begin(); it != h.end(); ++it) {
            const std::string name = it.name();
            const auto* s = dynamic_cast<const Imf::StringAttribute*>(&it.attribute());
            if (s && !isFormatAttribute(name)) out.meta.extra.emplace_back(name, s->value());
        }
    } catch (const InputError&) {
        throw;
    } catch (const std::bad_alloc&) {
        throw InputError(SourceLoc{file, 0}, "", "image too large to read");
    } catch (const std::exception& e) {
        throw InputError(SourceLoc{file, 0}, "", std::string("unreadable: ") + e.what());
    }
    out.meta.hasResidual = out.present[14];
    return out;
}

}  // namespace cz
