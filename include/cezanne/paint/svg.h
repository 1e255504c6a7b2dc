// The strokes of a painting as SVG vector paths (cubic Beziers swept by a round pen).
#pragma once

#include <filesystem>
#include <string>

#include "cezanne/paint/painter.h"

namespace cz {

// Writes the strokes in drawing order, one group per layer. Written to a
// temporary file in the same folder and renamed; throws RenderError on failure.
// Clipping at object ids is not expressed: the paths are the whole strokes.
void writeStrokesSvg(const std::filesystem::path& path, const PaintResult& result, int width,
                     int height);
// The SVG document writeStrokesSvg writes.
std::string strokesSvg(const PaintResult& result, int width, int height);

}  // namespace cz
