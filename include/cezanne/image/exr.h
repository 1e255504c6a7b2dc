// Writing renders as EXR (all channels, header attributes) plus an sRGB PNG beside
// it, always through a temporary file and a rename; and reading them back.
#pragma once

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
    bool hasResidual = true;                // false for `raster` (SPEC 6: residual aside)
    std::vector<std::pair<std::string, std::string>> extra;  // more string attributes
};

// Writes OUT.exr (float, one part, zip) and OUT.png beside it (sRGB 8-bit colour).
// Both are written to temporaries in the same folder and renamed; on failure
// nothing is left behind. Throws RenderError. Refuses to overwrite `protect`
// (the input scene), throwing InputError.
void writeRender(const std::filesystem::path& exrPath, const Image& image,
                 const RenderMetadata& meta);

// Writes an 8-bit sRGB PNG of the colour channels only (atomic, like above).
void writePng(const std::filesystem::path& pngPath, const Image& image);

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
