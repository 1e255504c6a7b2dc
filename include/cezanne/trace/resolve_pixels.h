// Stage 4 of a tile (render.cpp): resolving its samples into pixels. Each
// sample shaded (and its shading input kept for the editor), the colors
// averaged, the G-buffer of the sample nearest the center (gbuffer.h), and the
// names the samples hit ranked by coverage (Cryptomatte).
#pragma once

#include "cezanne/trace/kernel.h"

#include <vector>

namespace cz {

// Where a tile's pixels go: pixel (i, j) of the image at out[at(i, j)], its
// Cryptomatte ranks (when `crypto` is not null) at crypto[at(i, j) * kCryptoRanks].
struct TileOutput {
    Pixel* out;
    CryptoRank* crypto;
    size_t base;     // packed: where the tile starts; image: 0
    bool packed;     // false: the whole image, row-major
    size_t at(const RenderContext& ctx, const TileRect& t, int i, int j) const {
        return packed ? base + size_t(j - t.j0) * size_t(t.i1 - t.i0) + size_t(i - t.i0)
                      : size_t(j) * size_t(ctx.rs.width) + size_t(i);
    }
};

void resolvePixels(const RenderContext& ctx, const Shader& shader, const TileRect& t,
                   const std::vector<Sample>& samples, const std::vector<SampleResult>& results,
                   const TileOutput& out, TileStats& ts);

}  // namespace cz
