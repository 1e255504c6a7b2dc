// Near-clipping and adaptive, crack-free splitting of one object copy (docs/projection.md).
#include "cezanne/raster/tessellate.h"

#include "cezanne/common/error.h"

#include <algorithm>
#include <cstdio>
#include <string>
#include <unordered_map>

namespace cz {
namespace {

constexpr uint32_t kNone = ~0u;

// --tol as the user wrote it ("1e-09", not std::to_string's "0.000000").
std::string formatTol(double tol) {
    char buf[32];
    std::snprintf(buf, sizeof buf, "%g", tol);
    return buf;
}

uint64_t edgeKey(uint32_t a, uint32_t b) {
    const uint32_t lo = std::min(a, b), hi = std::max(a, b);
    return (uint64_t(lo) << 32) | hi;
}

// A root with error e is split k times, each quartering the error, until
// e / 4^k <= tol: 4^k triangles.
double perRoot(double e, double tol) {
    if (!(e > tol)) return 1.0;
    return std::exp2(2.0 * std::ceil(0.5 * std::log2(e / tol)));
}

class Tessellator {
public:
    Tessellator(const BaseMesh& base, const ScreenMap& map, const TessellationSettings& set)
        : base_(base), map_(map), set_(set),
          zClip_(std::max(set.nearClip, 1e-300)), baseIndex_(base.positions.size(), kNone) {
        out_.flat = base.normals.size() != base.positions.size();
        if (out_.flat) {
            out_.faceNormals.reserve(base.triangles.size());
            for (const auto& t : base.triangles) {
                const Vec3 n = glm::cross(base.positions[t[1]] - base.positions[t[0]],
                                          base.positions[t[2]] - base.positions[t[0]]);
                const double len = glm::length(n);
                out_.faceNormals.push_back(len > 0.0 ? n / len : Vec3(0.0, 0.0, -1.0));
            }
        }
    }

    Tessellation run() {
        for (uint32_t t = 0; t < base_.triangles.size(); ++t) clipAndSplit(t);
        return std::move(out_);
    }

    // What the estimate extrapolates from (tessellate.h): the roots run() would
    // split, the ones with the worst errors split further as run() splits them and
    // culled as run() culls them, worst first, for at most maxSplits splits.
    SplitEstimate estimate(size_t maxSplits) {
        struct Leaf {
            double err;
            std::array<uint32_t, 3> v;
            size_t order;  // ties go to the earlier: the same result every run
            bool operator<(const Leaf& o) const { return err != o.err ? err < o.err : order > o.order; }
        };
        std::vector<Leaf> heap;
        SplitEstimate out;
        // The triangle's worst finite edge error; false where it is surely off the image.
        auto measure = [&](const std::array<uint32_t, 3>& v, const Edge* e[3], double& err) {
            for (int k = 0; k < 3; ++k) e[k] = &decide(v[size_t(k)], v[size_t((k + 1) % 3)]);
            if (offImage(v, e)) return false;
            err = 0.0;
            for (int k = 0; k < 3; ++k)
                if (std::isfinite(e[k]->err)) err = std::max(err, e[k]->err);
            return true;
        };
        for (uint32_t t = 0; t < base_.triangles.size(); ++t) {
            uint32_t poly[4];
            const int count = clip(t, poly);
            if (count == 0) continue;
            const std::array<uint32_t, 3> roots[2] = {{poly[0], poly[1], poly[2]}, {poly[0], poly[2], poly[3]}};
            for (int r = 0; r < (count == 4 ? 2 : 1); ++r) {
                const Edge* e[3];
                double err;
                if (!measure(roots[r], e, err)) continue;
                out.rootErrors.push_back(err);
                heap.push_back({err, roots[r], heap.size()});
            }
        }
        std::make_heap(heap.begin(), heap.end());
        size_t order = heap.size();
        // How the errors fell in the second half of the splits: the mean of
        // log2(worst child's error / the parent's), each within [-4, 4] (-2 where
        // every child is culled). Halving a smooth edge quarters its error: -2.
        double fall = 0.0;
        size_t fallCount = 0;
        // A leaf of error <= 4 tol ends in at most 4 triangles: splitting it tells little.
        auto done = [&] { return heap.empty() || heap.front().err <= 4.0 * set_.tol; };
        for (size_t splits = 0; splits < maxSplits && !done();) {
            std::pop_heap(heap.begin(), heap.end());
            const Leaf leaf = heap.back();
            heap.pop_back();
            const Edge* e[3] = {&decide(leaf.v[0], leaf.v[1]), &decide(leaf.v[1], leaf.v[2]),
                                &decide(leaf.v[2], leaf.v[0])};
            if (e[0]->mid == kNone && e[1]->mid == kNone && e[2]->mid == kNone) {
                out.errors.push_back(0.0);  // run() keeps it as it is: one triangle
                continue;
            }
            ++splits;
            std::array<std::array<uint32_t, 3>, 4> kids;
            const int n = children(leaf.v, e, kids);
            double worst = -1.0;
            for (int k = 0; k < n; ++k) {
                const Edge* ek[3];
                double err;
                if (!measure(kids[size_t(k)], ek, err)) continue;  // culled, as run() culls it
                worst = std::max(worst, err);
                heap.push_back({err, kids[size_t(k)], order++});
                std::push_heap(heap.begin(), heap.end());
            }
            if (2 * splits > maxSplits) {
                fall += worst < 0.0 ? -2.0 : std::clamp(std::log2(worst / leaf.err), -4.0, 4.0);
                ++fallCount;
            }
        }
        // Settled: nothing is left worth splitting, or in the second half of the
        // splits the errors fell by at least half a split's worth on the mean, as
        // the extrapolation assumes (where an image wraps past the eye they do
        // not fall until the splits reach the part that is culled).
        out.settled = done() || (fallCount > 0 && fall <= -1.0 * double(fallCount));
        for (const Leaf& leaf : heap) out.errors.push_back(leaf.err);
        return out;
    }

private:
    // What an edge does, decided once from its two end points.
    struct Edge {
        uint32_t mid = kNone;  // the midpoint vertex when split
        double err = 0.0;      // pixels between T(midpoint) and the screen chord's midpoint
    };

    RasterVertex makeVertex(const Vec3& p, const Vec3& n, int level, bool chord) const {
        RasterVertex v;
        v.p = p;
        v.n = n;
        v.x = map_.pixel(p);
        v.level = uint8_t(std::min(level, 255));
        v.chord = chord;
        v.onSheet = isFinite(v.x) && map_.projection->onPrincipalSheet(p);
        return v;
    }

    uint32_t push(const RasterVertex& v) {
        out_.vertices.push_back(v);
        return uint32_t(out_.vertices.size() - 1);
    }

    Vec3 baseNormal(uint32_t i) const { return out_.flat ? Vec3(0.0) : base_.normals[i]; }

    uint32_t baseVertex(uint32_t i) {
        if (baseIndex_[i] == kNone)
            baseIndex_[i] = push(makeVertex(base_.positions[i], baseNormal(i), 0, false));
        return baseIndex_[i];
    }

    // Where base edge (a, b) crosses z = near_clip; computed from the edge's lower
    // id so that both triangles beside it get the same point.
    uint32_t clipVertex(uint32_t a, uint32_t b) {
        const uint64_t key = edgeKey(a, b);
        if (auto it = clips_.find(key); it != clips_.end()) return it->second;
        const uint32_t lo = std::min(a, b), hi = std::max(a, b);
        const Vec3 &p0 = base_.positions[lo], &p1 = base_.positions[hi];
        const double t = (zClip_ - p0.z) / (p1.z - p0.z);
        Vec3 p = p0 + t * (p1 - p0);
        p.z = zClip_;
        const Vec3 n = baseNormal(lo) + t * (baseNormal(hi) - baseNormal(lo));
        const uint32_t id = push(makeVertex(p, n, 0, true));
        clips_.emplace(key, id);
        return id;
    }

    // The part of base triangle t in front of near_clip: 0, 3 or 4 vertices.
    int clip(uint32_t t, uint32_t (&poly)[4]) {
        const auto& tri = base_.triangles[t];
        bool front[3];
        int inFront = 0;
        for (int k = 0; k < 3; ++k) inFront += front[k] = base_.positions[tri[k]].z > zClip_;
        if (inFront == 0) return 0;
        int count = 0;
        for (int k = 0; k < 3; ++k) {
            const int l = (k + 1) % 3;
            if (front[k]) poly[count++] = baseVertex(tri[k]);
            if (front[k] != front[l]) poly[count++] = clipVertex(tri[k], tri[l]);
        }
        return count;
    }

    void clipAndSplit(uint32_t t) {
        uint32_t poly[4];
        const int count = clip(t, poly);
        if (count == 0) return;
        split({poly[0], poly[1], poly[2]}, t);
        if (count == 4) split({poly[0], poly[2], poly[3]}, t);
    }

    // The midpoint of edge (a, b) and whether to split there.
    const Edge& decide(uint32_t a, uint32_t b) {
        const uint64_t key = edgeKey(a, b);
        if (auto it = edges_.find(key); it != edges_.end()) return it->second;
        const RasterVertex A = out_.vertices[std::min(a, b)], B = out_.vertices[std::max(a, b)];
        const int level = std::max(A.level, B.level);

        Vec3 m = 0.5 * (A.p + B.p), n = 0.5 * (A.n + B.n);
        if (base_.sphere && !A.chord && !B.chord) {
            // The midpoint of the surface, not of the chord.
            const Vec3 d = m - base_.sphere->center;
            const double len = glm::length(d);
            const Vec3 ms = base_.sphere->center + base_.sphere->radius * (d / len);
            if (len > 0.0 && ms.z > zClip_) m = ms, n = d / len;
        }
        const RasterVertex M = makeVertex(m, n, level + 1, A.chord && B.chord);

        Edge e;
        const bool finite = isFinite(A.x) && isFinite(B.x) && isFinite(M.x);
        e.err = finite ? glm::length(M.x - 0.5 * (A.x + B.x)) : kInf;
        const double length = finite ? glm::length(A.x - B.x) : kInf;
        bool split;
        if (A.onSheet && B.onSheet && M.onSheet) {
            split = e.err > set_.tol && level < set_.maxLevel;
        } else if (!A.onSheet && !B.onSheet && !M.onSheet) {
            // Wholly beyond the fold: only roughly, for the fold flags.
            split = e.err > 1.0 && level < set_.maxLevelOffSheet;
        } else {
            // The edge leaves the principal sheet: split it down to the limit so
            // that what is dropped with the off-sheet part is small.
            split = (length > set_.sheetLimit || e.err > set_.sheetLimit) &&
                    level < (finite ? set_.maxLevel : set_.maxLevelOffSheet);
        }
        if (split) e.mid = push(M);
        return edges_.emplace(key, e).first->second;
    }

    // Whether a triangle surely lands outside the image: its vertices and edge
    // midpoints, padded by the curvature the midpoints show and by a quarter of
    // its size (a curved image can stray from its samples), miss the image.
    bool offImage(const std::array<uint32_t, 3>& v, const Edge* e[3]) const {
        Vec2 lo(kInf), hi(-kInf);
        double err = 0.0;
        for (int k = 0; k < 3; ++k) {
            const Vec2& x = out_.vertices[v[size_t(k)]].x;
            if (!isFinite(x) || !std::isfinite(e[k]->err)) return false;
            lo = glm::min(lo, x), hi = glm::max(hi, x);
            err = std::max(err, e[k]->err);
        }
        const Vec2 size = hi - lo;
        const double pad = std::max(2.0 * err, 0.25 * std::max(size.x, size.y)) + 1.0;
        return hi.x + pad < 0.0 || lo.x - pad > map_.width || hi.y + pad < 0.0 ||
               lo.y - pad > map_.height;
    }

    double pixelDistance(uint32_t a, uint32_t b) const {
        const RasterVertex &A = out_.vertices[a], &B = out_.vertices[b];
        const double d = glm::length(A.x - B.x);
        return std::isfinite(d) ? d : glm::length(A.p - B.p);
    }

    void split(std::array<uint32_t, 3> root, uint32_t base) {
        std::vector<std::array<uint32_t, 3>>& stack = stack_;
        stack.clear();
        stack.push_back(root);
        while (!stack.empty()) {
            const std::array<uint32_t, 3> v = stack.back();
            stack.pop_back();
            const Edge* e[3] = {&decide(v[0], v[1]), &decide(v[1], v[2]), &decide(v[2], v[0])};
            if (offImage(v, e)) {
                ++out_.culled;
                continue;
            }
            const int splits = (e[0]->mid != kNone) + (e[1]->mid != kNone) + (e[2]->mid != kNone);
            if (splits == 0) {
                const bool on = out_.vertices[v[0]].onSheet && out_.vertices[v[1]].onSheet &&
                                out_.vertices[v[2]].onSheet;
                (on ? out_.triangles : out_.offSheet).push_back({v, base});
                if (out_.triangles.size() + out_.offSheet.size() > set_.maxTriangles)
                    throw InputError("--tol " + formatTol(set_.tol) +
                                     ": the tessellation of one object copy passes " +
                                     std::to_string(set_.maxTriangles) +
                                     " triangles (the memory limit, max_memory_gb, allows no "
                                     "more): expected a larger --tol");
                continue;
            }
            std::array<std::array<uint32_t, 3>, 4> kids;
            // Pushed in reverse so that they are emitted in order.
            for (int k = children(v, e, kids) - 1; k >= 0; --k) stack.push_back(kids[size_t(k)]);
        }
    }

    // The triangles that split triangle v, whose edges e say where (at least one
    // splits), in the order run() emits them: 2, 3 or 4, sharing every split
    // edge's midpoint with the neighbour across it.
    int children(const std::array<uint32_t, 3>& v, const Edge* const e[3],
                 std::array<std::array<uint32_t, 3>, 4>& out) const {
        const int splits = (e[0]->mid != kNone) + (e[1]->mid != kNone) + (e[2]->mid != kNone);
        if (splits == 3) {
            const uint32_t m01 = e[0]->mid, m12 = e[1]->mid, m20 = e[2]->mid;
            out = {{{v[0], m01, m20}, {m01, v[1], m12}, {m20, m12, v[2]}, {m01, m12, m20}}};
            return 4;
        }
        // Rotate (keeping the winding) so that the pattern starts at edge 0.
        int r = 0;
        if (splits == 1) {
            while (e[r]->mid == kNone) ++r;  // the split edge
        } else {
            while (e[(r + 2) % 3]->mid != kNone) ++r;  // edge r + 2 is the unsplit one
        }
        const uint32_t a = v[size_t(r)], b = v[size_t((r + 1) % 3)], c = v[size_t((r + 2) % 3)];
        const uint32_t mab = e[r]->mid;
        if (splits == 1) {
            out[0] = {a, mab, c}, out[1] = {mab, b, c};
            return 2;
        }
        const uint32_t mbc = e[(r + 1) % 3]->mid;
        // Corner triangle at b, and the quad a, mab, mbc, c cut along its shorter
        // diagonal (it is inside the triangle: no neighbour sees it).
        out[0] = {mab, b, mbc};
        if (pixelDistance(a, mbc) <= pixelDistance(mab, c))
            out[1] = {a, mab, mbc}, out[2] = {a, mbc, c};
        else
            out[1] = {a, mab, c}, out[2] = {mab, mbc, c};
        return 3;
    }

    const BaseMesh& base_;
    const ScreenMap& map_;
    const TessellationSettings& set_;
    const double zClip_;
    std::vector<uint32_t> baseIndex_;  // base vertex -> tessellation vertex, when used
    std::unordered_map<uint64_t, Edge> edges_;
    std::unordered_map<uint64_t, uint32_t> clips_;
    std::vector<std::array<uint32_t, 3>> stack_;
    Tessellation out_;
};

}  // namespace

TriangleMesh makeIcosphere(const Vec3& center, double radius, int levels) {
    const double t = (1.0 + std::sqrt(5.0)) / 2.0;
    std::vector<Vec3> unit = {{-1, t, 0}, {1, t, 0}, {-1, -t, 0}, {1, -t, 0},
                              {0, -1, t}, {0, 1, t}, {0, -1, -t}, {0, 1, -t},
                              {t, 0, -1}, {t, 0, 1}, {-t, 0, -1}, {-t, 0, 1}};
    for (Vec3& u : unit) u = glm::normalize(u);
    std::vector<std::array<uint32_t, 3>> faces = {
        {0, 11, 5}, {0, 5, 1},  {0, 1, 7},   {0, 7, 10}, {0, 10, 11}, {1, 5, 9}, {5, 11, 4},
        {11, 10, 2}, {10, 7, 6}, {7, 1, 8},  {3, 9, 4},  {3, 4, 2},   {3, 2, 6}, {3, 6, 8},
        {3, 8, 9},  {4, 9, 5},  {2, 4, 11}, {6, 2, 10}, {8, 6, 7},   {9, 8, 1}};
    for (int level = 0; level < levels; ++level) {
        std::unordered_map<uint64_t, uint32_t> mids;
        auto mid = [&](uint32_t a, uint32_t b) {
            const uint64_t key = edgeKey(a, b);
            if (auto it = mids.find(key); it != mids.end()) return it->second;
            unit.push_back(glm::normalize(unit[a] + unit[b]));
            const uint32_t id = uint32_t(unit.size() - 1);
            mids.emplace(key, id);
            return id;
        };
        std::vector<std::array<uint32_t, 3>> next;
        next.reserve(faces.size() * 4);
        for (const auto& f : faces) {
            const uint32_t a = mid(f[0], f[1]), b = mid(f[1], f[2]), c = mid(f[2], f[0]);
            next.push_back({f[0], a, c});
            next.push_back({f[1], b, a});
            next.push_back({f[2], c, b});
            next.push_back({a, b, c});
        }
        faces = std::move(next);
    }
    TriangleMesh mesh;
    for (const Vec3& u : unit) {
        mesh.positions.push_back(center + radius * u);
        mesh.normals.push_back(u);
    }
    // Outward and counter-clockwise, whatever order the table above has.
    for (auto& f : faces) {
        const Vec3 n = glm::cross(unit[f[1]] - unit[f[0]], unit[f[2]] - unit[f[0]]);
        if (glm::dot(n, unit[f[0]] + unit[f[1]] + unit[f[2]]) < 0.0) std::swap(f[1], f[2]);
    }
    mesh.triangles = std::move(faces);
    return mesh;
}

BaseMesh eyeSpaceMesh(const Object& object, int instanceId, const CameraFrame& camera) {
    BaseMesh base;
    const Vec3 offset = object.instanceOffset(instanceId);
    if (const auto* s = std::get_if<Sphere>(&object.geometry)) {
        const Vec3 c = camera.toEye(s->center + offset);
        // Level 2 (320 faces): coarse enough for any tol, fine enough that the
        // midpoint test sees the curvature of every edge.
        TriangleMesh ico = makeIcosphere(c, s->radius, 2);
        base.positions = std::move(ico.positions);
        base.normals = std::move(ico.normals);
        base.triangles = std::move(ico.triangles);
        base.sphere = Sphere{c, s->radius};
        return base;
    }
    const TriangleMesh& mesh = std::get<TriangleMesh>(object.geometry);
    base.positions.reserve(mesh.positions.size());
    for (const Vec3& p : mesh.positions) base.positions.push_back(camera.toEye(p + offset));
    if (mesh.normals.size() == mesh.positions.size()) {
        base.normals.reserve(mesh.normals.size());
        for (const Vec3& n : mesh.normals) base.normals.push_back(camera.directionToEye(n));
    }
    base.triangles = mesh.triangles;
    return base;
}

Tessellation tessellate(const BaseMesh& base, const ScreenMap& map,
                        const TessellationSettings& settings) {
    return Tessellator(base, map, settings).run();
}

SplitEstimate estimateSplits(const BaseMesh& base, const ScreenMap& map,
                             const TessellationSettings& settings, size_t maxSplits) {
    return Tessellator(base, map, settings).estimate(maxSplits);
}

// Bin 0 holds errors up to 2^kLowest; bin b > 0 those up to 2^(kLowest + b / kPerOctave).
double TriangleEstimate::upper(int bin) {
    return std::exp2(double(kLowest) + double(bin) / kPerOctave);
}

void TriangleEstimate::add(const SplitEstimate& split) {
    auto bin = [](std::vector<double>& count, const std::vector<double>& errors) {
        for (const double e : errors) {
            const double octaves = e > 0.0 ? std::log2(e) - kLowest : 0.0;
            count[size_t(std::clamp(int(std::ceil(octaves * kPerOctave)), 0, kBins - 1))] += 1.0;
        }
    };
    bin(count_, split.errors);
    bin(rootCount_, split.rootErrors);
    roots_ += double(split.rootErrors.size());
    settled_ = settled_ && split.settled;
}

void TriangleEstimate::merge(const TriangleEstimate& other) {
    for (size_t b = 0; b < count_.size(); ++b) count_[b] += other.count_[b];
    for (size_t b = 0; b < rootCount_.size(); ++b) rootCount_[b] += other.rootCount_[b];
    roots_ += other.roots_;
    settled_ = settled_ && other.settled_;
}

double TriangleEstimate::triangles(double tol) const {
    // Each way errs high; the split one far less, except where its splits stopped
    // in the middle of a region whose errors do not yet fall as they split.
    auto sum = [&](const std::vector<double>& count) {
        double n = 0.0;
        for (int b = 0; b < kBins; ++b)
            if (count[size_t(b)] > 0.0) n += count[size_t(b)] * perRoot(upper(b), tol);
        return n;
    };
    return std::min(sum(count_), sum(rootCount_));
}

double TriangleEstimate::smallestTol(double triangles) const {
    // triangles(tol) falls as tol grows: bisect on log2(tol).
    double lo = -1100.0, hi = kHighest + 1.0;  // 2^hi: no root splits
    for (int k = 0; k < 100; ++k) {
        const double mid = 0.5 * (lo + hi);
        (this->triangles(std::exp2(mid)) <= triangles ? hi : lo) = mid;
    }
    return std::exp2(hi);
}

}  // namespace cz
