// Which eye-space boxes of a subset surely hold none of its geometry: a grid of
// cells over the subset's bounds, each marked where a triangle or a sphere's
// surface may touch it, with summed counts, so that any box is answered with
// eight lookups ("model only what the scene needs": chords and slabs through
// empty cells are never traced). Conservative: a box it calls empty meets no
// geometry; one it calls occupied may still be empty at a scale below a cell.
#pragma once

#include "cezanne/common/math.h"

#include <algorithm>
#include <array>
#include <cstdint>
#include <vector>

namespace cz {

class OccupancyGrid {
public:
    // Cells across the bounds' longest side (other sides in proportion): at 128,
    // 8.6 MB of sums a subset; against 64, 28 to 38% fewer chords traced for bent
    // rays and 2 to 8% less time (still life, workshop, knot; 320x240, 1 thread).
    static constexpr int kMaxCells = 128;

    OccupancyGrid() = default;  // no cells: every box within bounds is occupied
    OccupancyGrid(const Vec3& lo, const Vec3& hi);

    bool built() const { return !sums_.empty(); }

    // Mark what a triangle or a sphere's surface may touch (before finish()).
    void addTriangle(const Vec3& a, const Vec3& b, const Vec3& c);
    // Every triangle of a mesh (float xyz vertices, uint32 index triples) moved by
    // `offset`, in parallel.
    void addMesh(const float* vertices, const uint32_t* indices, size_t triangles, const Vec3& offset);
    void addSphere(const Vec3& center, double radius);
    // Sum the marks: from here on, boxEmpty() answers.
    void finish();

    // Whether the box [lo, hi] surely holds no marked geometry (false where it
    // may, and where no grid was built).
    bool boxEmpty(const Vec3& lo, const Vec3& hi) const {
        if (sums_.empty()) return false;
        int a[3], b[3];
        for (int k = 0; k < 3; ++k) {
            const double l = (lo[k] - lo_[k]) * inv_[k], h = (hi[k] - lo_[k]) * inv_[k];
            if (!(l <= h)) return false;  // NaN: no claim
            // Beyond the bounds (by more than a rounding): nothing there.
            if (h < -kEdge || l > double(n_[k]) + kEdge) return true;
            a[k] = l > 0.0 ? std::min(int(l), n_[k] - 1) : 0;
            b[k] = h < double(n_[k] - 1) ? int(h) : n_[k] - 1;
        }
        // Inclusive cell range [a, b]: the summed table is offset by one.
        auto at = [&](int i, int j, int k) { return sums_[(size_t(k) * size_t(n_[1] + 1) + size_t(j)) * size_t(n_[0] + 1) + size_t(i)]; };
        const uint32_t count = at(b[0] + 1, b[1] + 1, b[2] + 1) - at(a[0], b[1] + 1, b[2] + 1) -
                               at(b[0] + 1, a[1], b[2] + 1) - at(b[0] + 1, b[1] + 1, a[2]) +
                               at(a[0], a[1], b[2] + 1) + at(a[0], b[1] + 1, a[2]) + at(b[0] + 1, a[1], a[2]) -
                               at(a[0], a[1], a[2]);
        return count == 0;
    }

    std::array<int, 3> cells() const { return {n_[0], n_[1], n_[2]}; }
    size_t markedCells() const;
    size_t memoryBytes() const { return sums_.size() * sizeof(uint32_t) + marks_.size(); }

private:
    // Points within this fraction of a cell outside the bounds count as on them.
    static constexpr double kEdge = 1e-3;
    // The cell box (i, j, k), padded so that rounding cannot lose a touch.
    void cellBox(int i, int j, int k, Vec3& lo, Vec3& hi) const;
    // Cell index ranges of the box [lo, hi] (clamped); false where it misses.
    bool cellRange(const Vec3& lo, const Vec3& hi, std::array<int, 3>& a, std::array<int, 3>& b) const;
    size_t index(int i, int j, int k) const { return (size_t(k) * size_t(n_[1]) + size_t(j)) * size_t(n_[0]) + size_t(i); }

    Vec3 lo_{0.0}, size_{0.0}, inv_{0.0}, pad_{0.0};
    int n_[3] = {0, 0, 0};
    std::vector<uint8_t> marks_;   // per cell, until finish()
    std::vector<uint32_t> sums_;   // (n + 1)^3 summed marks, zero on the low faces
};

}  // namespace cz
