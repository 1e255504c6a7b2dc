// An in-memory mip-mapped texture and its filtered lookup (docs/textures.md): the
// pyramid built once from a linear RGB image, sampled by trilinear probes along the
// footprint's major axis (anisotropic), periodic wrap. The renders' texture hot path.
#pragma once

#include "cezanne/common/math.h"

#include <array>
#include <cstdint>
#include <vector>

namespace cz {

class MipMap {
public:
    // At most this many probes along the footprint's major axis: a longer footprint
    // is filtered as if its minor axis were major / kMaxProbes.
    static constexpr int kMaxProbes = 8;

    // From a width x height image of linear RGB (3 floats a pixel, rows from the
    // top). Each level halves the one above (rounding down, at least 1 texel), each
    // texel the area-weighted mean of the texels it covers, down to 1 x 1.
    MipMap(int width, int height, const std::vector<float>& rgb);

    int levels() const { return int(levels_.size()); }
    int width(int level) const { return levels_[size_t(level)].w; }
    int height(int level) const { return levels_[size_t(level)].h; }
    // Texel (x, y) of `level`, RGB.
    Vec3 texel(int level, int x, int y) const;
    // The bytes the pyramid holds.
    size_t bytes() const { return texels_.size() * sizeof(F4); }

    // The colour at `uv` (u right, v up the image, [0, 1]^2 once across; periodic)
    // averaged over the footprint whose derivatives with respect to the pixel are
    // duvdx and duvdy: trilinear probes spaced along the ellipse's major axis, at
    // the level where its minor axis is a texel. Zero derivatives: a bilinear
    // sample of the finest level.
    Vec3 filtered(const Vec2& uv, const Vec2& duvdx, const Vec2& duvdy) const;
    // Bilinear at continuous texel coordinates (x, y) of `level` (texel centres at
    // half-integers, y down), periodic.
    Vec3 bilinear(int level, float x, float y) const;

private:
    // A texel, RGB and a pad lane: the four lanes filtered at once.
    typedef float F4 __attribute__((vector_size(16)));
    struct Level {
        int w, h;
        float fw, fh;
        size_t offset;  // into texels_
    };
    F4 bilinear4(const Level& l, float s, float t, float weight, F4 sum) const;
    std::vector<Level> levels_;
    std::vector<F4> texels_;
};

}  // namespace cz
