// Render outputs (SPEC 9): the EXR with every channel and the header attributes, the
// sRGB PNG beside it, both written through temporaries and renamed; and reading back.
#include "cezanne/image/exr.h"

#include "cezanne/common/error.h"

#include <OpenImageIO/imageio.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdint>
#include <system_error>
#include <unistd.h>

namespace cz {

namespace fs = std::filesystem;

namespace {

// Attributes the OpenEXR reader makes up or that belong to the format itself: they are
// not the `extra` strings a writer put in, so readRender leaves them out.
bool isFormatAttribute(const std::string& name) {
    static const char* const kPrefixes[] = {"oiio:", "openexr:", "exr:"};
    for (const char* p : kPrefixes)
        if (name.rfind(p, 0) == 0) return true;
    return name == "compression" || name == "cezanne:scene" || name == "type" ||
           name == "name" || name == "view";
}

// A temporary beside `final`: same folder so the rename is atomic; hidden, unique per
// process and call so concurrent writers never share one.
fs::path temporaryFor(const fs::path& final) {
    static std::atomic<unsigned> counter{0};
    // Appended piece by piece: GCC 12 warns falsely (-Wrestrict) on "." + string.
    std::string name(1, '.');
    name += final.filename().string();
    name += ".tmp-";
    name += std::to_string(::getpid());
    name += '-';
    name += std::to_string(counter++);
    return final.parent_path() / name;
}

// Removes the temporaries of a failed write; errors are ignored because the original
// failure is what the caller needs to see.
struct TempFiles {
    std::vector<fs::path> paths;
    ~TempFiles() {
        for (const auto& p : paths) {
            std::error_code ec;
            fs::remove(p, ec);
        }
    }
    void release() { paths.clear(); }
};

// Creates the destination folder if missing.
void makeFolder(const fs::path& file) {
    const fs::path dir = file.parent_path();
    if (dir.empty()) return;
    std::error_code ec;
    if (fs::is_directory(dir, ec)) return;
    fs::create_directories(dir, ec);
    if (ec || !fs::is_directory(dir))
        throw RenderError("cannot create folder '" + dir.string() + "' for '" + file.string() +
                          "': " + (ec ? ec.message() : std::string("not a folder")));
}

void checkImage(const Image& image, const fs::path& path) {
    if (image.width <= 0 || image.height <= 0 ||
        image.pixels.size() != size_t(image.width) * size_t(image.height))
        throw RenderError("cannot write '" + path.string() + "': the image is " +
                          std::to_string(image.width) + " x " + std::to_string(image.height) +
                          " with " + std::to_string(image.pixels.size()) + " pixels");
}

// Writes `pixels` (nchannels values per pixel, `format`) to `tmp` with the named
// OIIO plugin. Throws RenderError naming `final`, the file the user asked for.
void writeWith(const char* plugin, const fs::path& tmp, const fs::path& final,
               const OIIO::ImageSpec& spec, OIIO::TypeDesc format, const void* pixels) {
    auto out = OIIO::ImageOutput::create(plugin);
    if (!out)
        throw RenderError("cannot write '" + final.string() + "': no " + plugin +
                          " writer: " + OIIO::geterror());
    if (!out->open(tmp.string(), spec))
        throw RenderError("cannot write '" + final.string() + "': " + out->geterror());
    const bool ok = out->write_image(format, pixels);
    std::string err = ok ? std::string() : out->geterror();
    if (!out->close() && ok) err = out->geterror();
    if (!ok || !err.empty())
        throw RenderError("cannot write '" + final.string() + "': " +
                          (err.empty() ? std::string("write failed") : err));
}

// The 8-bit sRGB RGB of the colour channels, row 0 at the top like the PNG.
std::vector<std::uint8_t> srgbBytes(const Image& image) {
    std::vector<std::uint8_t> bytes(image.pixels.size() * 3);
    for (size_t i = 0; i < image.pixels.size(); ++i) {
        const Pixel& p = image.pixels[i];
        const float c[3] = {p.r, p.g, p.b};
        for (int k = 0; k < 3; ++k)
            bytes[3 * i + k] = std::uint8_t(std::lround(linearToSrgb(c[k]) * 255.0f));
    }
    return bytes;
}

OIIO::ImageSpec pngSpec(const Image& image) {
    OIIO::ImageSpec spec(image.width, image.height, 3, OIIO::TypeDesc::UINT8);
    spec.attribute("oiio:ColorSpace", "sRGB");
    spec.attribute("png:compressionLevel", 6);
    return spec;
}

// Renames every temporary onto its final name; if one rename fails the files already
// renamed are removed too, so the pair is there whole or not at all.
void commit(TempFiles& temps, const std::vector<fs::path>& finals) {
    for (size_t i = 0; i < finals.size(); ++i) {
        std::error_code ec;
        fs::rename(temps.paths[i], finals[i], ec);
        if (ec) {
            for (size_t k = 0; k < i; ++k) {
                std::error_code ignored;
                fs::remove(finals[k], ignored);
            }
            throw RenderError("cannot write '" + finals[i].string() + "': " + ec.message());
        }
    }
    temps.release();
}

bool samePath(const fs::path& a, const fs::path& b) {
    std::error_code ec;
    return fs::exists(a, ec) && fs::exists(b, ec) && fs::equivalent(a, b, ec);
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

void writePng(const fs::path& pngPath, const Image& image) {
    checkImage(image, pngPath);
    makeFolder(pngPath);
    const std::vector<std::uint8_t> bytes = srgbBytes(image);
    TempFiles temps;
    temps.paths.push_back(temporaryFor(pngPath));
    writeWith("png", temps.paths[0], pngPath, pngSpec(image), OIIO::TypeDesc::UINT8,
              bytes.data());
    commit(temps, {pngPath});
}

void writeRender(const fs::path& exrPath, const Image& image, const RenderMetadata& meta) {
    fs::path pngPath = exrPath;
    pngPath.replace_extension(".png");
    if (pngPath == exrPath)
        throw InputError("output '" + exrPath.string() +
                         "': the EXR must not end in .png (the PNG is written beside it)");
    if (!meta.scene.empty()) {
        // Never overwrite the scene that was rendered (-o scene.toml would lose it).
        for (const fs::path& out : {exrPath, pngPath})
            if (samePath(out, meta.scene))
                throw InputError("output '" + out.string() + "' is the input scene '" +
                                 meta.scene + "'; choose another -o");
    }
    checkImage(image, exrPath);
    makeFolder(exrPath);

    // The channels in kChannelNames order; NaN never reaches the file (0, inf for Z).
    const int zChannel = 4, residualChannel = 14;
    std::vector<int> channels;
    for (int c = 0; c < kPixelChannels; ++c)
        if (c != residualChannel || meta.hasResidual) channels.push_back(c);
    const size_t nch = channels.size();
    std::vector<float> data(image.pixels.size() * nch);
    for (size_t i = 0; i < image.pixels.size(); ++i) {
        const float* src = reinterpret_cast<const float*>(&image.pixels[i]);
        for (size_t k = 0; k < nch; ++k) {
            const float v = src[channels[k]];
            data[i * nch + k] = std::isnan(v) ? (channels[k] == zChannel ? INFINITY : 0.0f) : v;
        }
    }

    OIIO::ImageSpec spec(image.width, image.height, int(nch), OIIO::TypeDesc::FLOAT);
    spec.channelnames.clear();
    for (int c : channels) spec.channelnames.push_back(kChannelNames[c]);
    spec.alpha_channel = 3;
    spec.z_channel = zChannel;
    spec.attribute("compression", "zip");
    spec.attribute("oiio:ColorSpace", "Linear");
    // OIIO stamps the current time when DateTime is unset; an empty one keeps the
    // bytes the same from run to run.
    spec.attribute("DateTime", "");
    spec.attribute("cezanne:scene", meta.scene);
    // Float arrays: OpenEXR stores float[4] as a floatvector and float[2] as a v2f;
    // readRender takes either.
    spec.attribute("cezanne:window", OIIO::TypeDesc(OIIO::TypeDesc::FLOAT, 4),
                   meta.window.data());
    spec.attribute("cezanne:depthRange", OIIO::TypeDesc(OIIO::TypeDesc::FLOAT, 2),
                   meta.depthRange.data());
    for (const auto& [key, value] : meta.extra) spec.attribute(key, value);

    const std::vector<std::uint8_t> bytes = srgbBytes(image);
    TempFiles temps;
    temps.paths = {temporaryFor(exrPath), temporaryFor(pngPath)};
    writeWith("openexr", temps.paths[0], exrPath, spec, OIIO::TypeDesc::FLOAT, data.data());
    writeWith("png", temps.paths[1], pngPath, pngSpec(image), OIIO::TypeDesc::UINT8,
              bytes.data());
    commit(temps, {exrPath, pngPath});
}

namespace {

// Reads a float array attribute of n values (any float aggregate: float[n], vec2, ...).
template <size_t N>
bool readFloats(const OIIO::ImageSpec& spec, const char* name, std::array<float, N>& out) {
    const OIIO::ParamValue* p = spec.find_attribute(name);
    if (!p || p->type().basetype != OIIO::TypeDesc::FLOAT) return false;
    if (size_t(p->type().basevalues()) * size_t(p->nvalues()) != N) return false;
    const float* v = static_cast<const float*>(p->data());
    std::copy(v, v + N, out.begin());
    return true;
}

}  // namespace

LoadedRender readRender(const fs::path& exrPath) {
    const std::string file = exrPath.string();
    std::error_code ec;
    if (!fs::exists(exrPath, ec))
        throw InputError(SourceLoc{file, 0}, "", "no such file");
    if (!fs::is_regular_file(exrPath, ec))
        throw InputError(SourceLoc{file, 0}, "", "not a regular file");

    // Open with the OpenEXR reader only, so another format under a .exr name is refused
    // rather than read by whichever plugin accepts it.
    auto in = OIIO::ImageInput::create("openexr");
    OIIO::ImageSpec spec;
    if (!in || !in->open(file, spec) || std::string(in->format_name()) != "openexr") {
        std::string what = "not an OpenEXR file";
        if (auto any = OIIO::ImageInput::open(file)) {
            what += std::string(" (it reads as ") + any->format_name() + ")";
        } else {
            OIIO::geterror();  // clear the error the probe left behind
        }
        throw InputError(SourceLoc{file, 0}, "", what);
    }
    if (spec.width <= 0 || spec.height <= 0 || spec.depth != 1)
        throw InputError(SourceLoc{file, 0}, "", "not a 2D image");

    LoadedRender out;
    std::array<int, kPixelChannels> index;
    index.fill(-1);
    for (int c = 0; c < kPixelChannels; ++c) {
        const auto& names = spec.channelnames;
        const auto it = std::find(names.begin(), names.end(), kChannelNames[c]);
        if (it != names.end()) index[c] = int(it - names.begin());
        out.present[c] = index[c] >= 0;
    }
    for (int c = 0; c < 3; ++c)
        if (!out.present[c])
            throw InputError(SourceLoc{file, 0}, "",
                             "channel '" + kChannelNames[c] + "' missing (R, G, B are needed)");

    const size_t nch = size_t(spec.nchannels);
    const size_t npix = size_t(spec.width) * size_t(spec.height);
    std::vector<float> data;
    try {
        data.resize(npix * nch);
    } catch (const std::bad_alloc&) {
        throw InputError(SourceLoc{file, 0}, "", "image too large to read");
    }
    if (!in->read_image(0, 0, 0, int(nch), OIIO::TypeDesc::FLOAT, data.data()))
        throw InputError(SourceLoc{file, 0}, "", "unreadable: " + in->geterror());

    out.image = Image(spec.width, spec.height);
    for (size_t i = 0; i < npix; ++i) {
        float* dst = reinterpret_cast<float*>(&out.image.pixels[i]);
        for (int c = 0; c < kPixelChannels; ++c)
            if (index[c] >= 0) dst[c] = data[i * nch + size_t(index[c])];
    }

    out.meta.scene = spec.get_string_attribute("cezanne:scene");
    readFloats(spec, "cezanne:window", out.meta.window);
    readFloats(spec, "cezanne:depthRange", out.meta.depthRange);
    out.meta.hasResidual = out.present[14];
    for (const OIIO::ParamValue& p : spec.extra_attribs) {
        const std::string name = p.name().string();
        if (p.type() == OIIO::TypeDesc::STRING && !isFormatAttribute(name))
            out.meta.extra.emplace_back(name, p.get_string());
    }
    return out;
}

}  // namespace cz
