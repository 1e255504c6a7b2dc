// A render given as input (to `paint` and `compare`), read through the same limits
// and checks as a scene: its file size and pixel count are checked before anything
// is allocated, and a NaN or infinite colour, or an id that is not an integer, is
// refused rather than carried into the painting or the metrics.
#pragma once

#include "cezanne/common/limits.h"
#include "cezanne/image/exr.h"

#include <filesystem>

namespace cz {

// readRender with the limits of docs/limits.md around it. Throws InputError (exit 2)
// naming the file and what was wrong.
LoadedRender readRenderInput(const std::filesystem::path& exrPath, const Limits& limits = Limits{});

// The checks readRenderInput makes on pixels already read; throws InputError naming
// `file`, the pixel and the channel.
void checkRenderPixels(const LoadedRender& render, const std::string& file);

}  // namespace cz
