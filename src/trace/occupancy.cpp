// Marking and summing the occupancy grid's cells (triangle-box overlap after
// Akenine-Moller, "Fast 3D triangle-box overlap testing", 2001).
#include "cezanne/trace/occupancy.h"

#include <tbb/parallel_for.h>

#include <atomic>
#include <cmath>

namespace cz {
namespace {

// Whether triangle (v0, v1, v2) meets the box of center c and half sizes h: no
// separating axis among the box's faces, the triangle's normal and the nine
// edge cross products.
bool triangleMeetsBox(const Vec3& c, const Vec3& h, Vec3 v0, Vec3 v1, Vec3 v2) {
    v0 -= c, v1 -= c, v2 -= c;
    const Vec3 e[3] = {v1 - v0, v2 - v1, v0 - v2};
    auto separates = [&](const Vec3& axis) {
        const double p0 = glm::dot(axis, v0), p1 = glm::dot(axis, v1), p2 = glm::dot(axis, v2);
        const double r = h.x * std::abs(axis.x) + h.y * std::abs(axis.y) + h.z * std::abs(axis.z);
        return std::min({p0, p1, p2}) > r || std::max({p0, p1, p2}) < -r;
    };
    static const Vec3 unit[3] = {Vec3(1, 0, 0), Vec3(0, 1, 0), Vec3(0, 0, 1)};
    for (const Vec3& u : unit)
        if (separates(u)) return false;
    if (separates(glm::cross(e[0], e[1]))) return false;
    for (const Vec3& ed : e)
        for (const Vec3& u : unit)
            if (separates(glm::cross(u, ed))) return false;
    return true;
}

void mark(std::vector<uint8_t>& marks, size_t k) {
    std::atomic_ref<uint8_t> m(marks[k]);
    if (!m.load(std::memory_order_relaxed)) m.store(1, std::memory_order_relaxed);
}

}  // namespace

OccupancyGrid::OccupancyGrid(const Vec3& lo, const Vec3& hi) {
    const Vec3 extent = hi - lo;
    const double longest = std::max({extent.x, extent.y, extent.z});
    if (!(longest > 0.0) || !isFinite(lo) || !isFinite(hi)) return;  // no grid: never empty
    lo_ = lo;
    for (int k = 0; k < 3; ++k) {
        n_[k] = std::clamp(int(std::ceil(kMaxCells * extent[k] / longest)), 1, kMaxCells);
        size_[k] = std::max(extent[k], 1e-9 * longest) / n_[k];
        inv_[k] = 1.0 / size_[k];
    }
    // Geometry is in floats (Embree's buffers), tests in doubles: a cell is
    // widened by a few float roundings of the coordinates around it.
    const double scale = glm::length(glm::abs(lo) + glm::abs(hi)) + longest;
    pad_ = Vec3(4e-7 * scale);
    marks_.assign(size_t(n_[0]) * size_t(n_[1]) * size_t(n_[2]), 0);
}

bool OccupancyGrid::cellRange(const Vec3& lo, const Vec3& hi, std::array<int, 3>& a,
                              std::array<int, 3>& b) const {
    for (int k = 0; k < 3; ++k) {
        const double l = (lo[k] - pad_[k] - lo_[k]) * inv_[k], h = (hi[k] + pad_[k] - lo_[k]) * inv_[k];
        if (!(l <= h) || h < -kEdge || l > double(n_[k]) + kEdge) return false;
        a[size_t(k)] = l > 0.0 ? std::min(int(l), n_[k] - 1) : 0;
        b[size_t(k)] = h < double(n_[k] - 1) ? int(h) : n_[k] - 1;
    }
    return true;
}

void OccupancyGrid::cellBox(int i, int j, int k, Vec3& lo, Vec3& hi) const {
    const Vec3 c(i, j, k);
    lo = lo_ + c * size_ - pad_;
    hi = lo_ + (c + 1.0) * size_ + pad_;
}

void OccupancyGrid::addTriangle(const Vec3& a, const Vec3& b, const Vec3& c) {
    if (marks_.empty()) return;
    std::array<int, 3> r0, r1;
    if (!cellRange(minOf(minOf(a, b), c), maxOf(maxOf(a, b), c), r0, r1)) return;
    // A small triangle touches the few cells of its box: no test.
    const bool few = r1[0] - r0[0] <= 1 && r1[1] - r0[1] <= 1 && r1[2] - r0[2] <= 1;
    for (int k = r0[2]; k <= r1[2]; ++k)
        for (int j = r0[1]; j <= r1[1]; ++j)
            for (int i = r0[0]; i <= r1[0]; ++i) {
                if (!few) {
                    Vec3 lo, hi;
                    cellBox(i, j, k, lo, hi);
                    if (!triangleMeetsBox(0.5 * (lo + hi), 0.5 * (hi - lo), a, b, c)) continue;
                }
                mark(marks_, index(i, j, k));
            }
}

void OccupancyGrid::addMesh(const float* v, const uint32_t* idx, size_t triangles, const Vec3& offset) {
    if (marks_.empty()) return;
    tbb::parallel_for(tbb::blocked_range<size_t>(0, triangles, 4096), [&](const tbb::blocked_range<size_t>& r) {
        auto vert = [&](uint32_t k) { return Vec3(v[3 * k], v[3 * k + 1], v[3 * k + 2]) + offset; };
        for (size_t t = r.begin(); t != r.end(); ++t)
            addTriangle(vert(idx[3 * t]), vert(idx[3 * t + 1]), vert(idx[3 * t + 2]));
    });
}

void OccupancyGrid::addSphere(const Vec3& center, double radius) {
    if (marks_.empty()) return;
    std::array<int, 3> r0, r1;
    if (!cellRange(center - radius, center + radius, r0, r1)) return;
    const double slack = 1e-5 * radius;  // Embree's float sphere
    for (int k = r0[2]; k <= r1[2]; ++k)
        for (int j = r0[1]; j <= r1[1]; ++j)
            for (int i = r0[0]; i <= r1[0]; ++i) {
                Vec3 lo, hi;
                cellBox(i, j, k, lo, hi);
                // The surface meets the cell where the cell's nearest point is
                // inside the sphere and its farthest point outside.
                const Vec3 near = glm::clamp(center, lo, hi);
                const Vec3 far = maxOf(glm::abs(lo - center), glm::abs(hi - center));
                if (glm::length(near - center) > radius + slack || glm::length(far) < radius - slack) continue;
                mark(marks_, index(i, j, k));
            }
}

void OccupancyGrid::finish() {
    if (marks_.empty()) return;
    const size_t nx = size_t(n_[0]) + 1, ny = size_t(n_[1]) + 1, nz = size_t(n_[2]) + 1;
    sums_.assign(nx * ny * nz, 0u);
    auto S = [&](size_t i, size_t j, size_t k) -> uint32_t& { return sums_[(k * ny + j) * nx + i]; };
    for (size_t k = 1; k < nz; ++k)
        for (size_t j = 1; j < ny; ++j)
            for (size_t i = 1; i < nx; ++i)
                S(i, j, k) = uint32_t(marks_[index(int(i - 1), int(j - 1), int(k - 1))]) + S(i - 1, j, k) +
                             S(i, j - 1, k) + S(i, j, k - 1) - S(i - 1, j - 1, k) - S(i - 1, j, k - 1) -
                             S(i, j - 1, k - 1) + S(i - 1, j - 1, k - 1);
}

size_t OccupancyGrid::markedCells() const {
    size_t n = 0;
    for (uint8_t m : marks_) n += m;
    return n;
}

}  // namespace cz
