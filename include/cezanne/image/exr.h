// Writing renders as EXR (all channels, header attributes, Cryptomatte) plus an sRGB
// PNG beside it, as one set of temporaries renamed together; and reading them back.
// OpenEXR and libpng only: nothing here loads OpenImageIO.
#pragma once

#include "cezanne/common/output_files.h"
#include "cezanne/image/cryptomatte.h"
#include "cezanne/image/pixel.h"

#include <array>
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

namespace cz {

struct RenderMetadata {
    std::string scene;                      // cezanne:scene, the scene file path
    std::array<float, 4> window{};          // cezanne:window  xmin xmax ymin ymax
    std::array<float, 2> depthRange{};      // cezanne:depthRange  z_near z_far
    bool hasResidual = true;                // false for `raster` (docs/projection.md: residual aside)
    std::vector<std::pair<std::string, std::string>> extra;  // more string attributes
    // Object names for the CryptoObject layer; empty: no Cryptomatte channels.
    CryptoNames crypto;
};

// Writes OUT.exr (float, one part, zip) and OUT.png beside it (sRGB 8-bit colour).
// Both are written to temporaries in the same folder and renamed together; on
// failure the earlier files stay as they were and no temporary is left. Throws
// RenderError. Throws InputError for an OUT not ending in .exr or naming the input
// scene (meta.scene).
void writeRender(const std::filesystem::path& exrPath, const Image& image,
                 const RenderMetadata& meta);

// Writes an 8-bit sRGB PNG of the colour channels only (atomic, like above).
void writePng(const std::filesystem::path& pngPath, const Image& image);

// The same, staged into `set` so several renders' files go in together
// (OutputSet::commit renames them).
void stageRender(OutputSet& set, const std::filesystem::path& exrPath, const Image& image,
                 const RenderMetadata& meta);
void stagePng(OutputSet& set, const std::filesystem::path& pngPath, const Image& image);

// The bytes of the EXR and of the PNG, as the functions above write them.
std::string encodeExr(const Image& image, const RenderMetadata& meta);
std::string encodePng(const Image& image);

// Throws InputError unless `path` ends in `ext` (".exr", ".png"; any case): the
// message names the option and the path, e.g. "-o 'out.xyz': expected a .exr file".
void requireExtension(const std::filesystem::path& path, const std::string& ext,
                      const std::string& option);

struct LoadedRender {
    Image image;
    RenderMetadata meta;
    // Which of kChannelNames were present in the file (missing ones keep Pixel's
    // defaults).
    std::array<bool, kPixelChannels> present{};
    bool has(const std::string& channel) const;
};

// Reads an EXR written by cezanne (or any EXR with R, G, B at least).
// Throws InputError for a missing, unreadable or non-EXR file.
LoadedRender readRender(const std::filesystem::path& exrPath);

// Linear -> sRGB transfer, for 8-bit outputs.
float linearToSrgb(float v);

}  // namespace cz
