// Adaptive tessellation for the forward mapping (docs/projection.md): one object copy, in eye
// space, clipped at near_clip, split until every edge's image under T is within
// `tol` pixels of a straight screen segment, with what lies off the principal
// sheet (docs/projection.md) cut away.
//
// Crack-freeness. Whether an edge is split, and where its midpoint lies, depend
// on the edge's two end points only (the decision is cached by the edge's key,
// the pair of vertex ids), so two triangles that share an edge split it into the
// same chain of vertices, bit for bit, and their screen images share every edge.
// The vertices a near-clip cut makes are likewise cached by the edge they cut.
//
// Spheres are refined from an icosphere; an edge's midpoint is re-projected onto
// the exact sphere before it is tested, so the test measures the image of the
// surface's midpoint, not of the chord's.
#pragma once

#include "cezanne/common/math.h"
#include "cezanne/projection/projection.h"
#include "cezanne/scene/resolve.h"
#include "cezanne/scene/scene.h"

#include <array>
#include <cstdint>
#include <optional>
#include <vector>

namespace cz {

// An icosahedron split `levels` times, every vertex on the sphere; outward
// counter-clockwise faces, unit normals. Closed (20 * 4^levels triangles).
TriangleMesh makeIcosphere(const Vec3& center, double radius, int levels);

// One object copy in eye space, before tessellation.
struct BaseMesh {
    std::vector<Vec3> positions;                  // eye space
    std::vector<Vec3> normals;                    // per vertex, or empty (flat faces)
    std::vector<std::array<uint32_t, 3>> triangles;
    std::optional<Sphere> sphere;                 // eye space: re-project midpoints onto it
};

// Copy `instanceId` of `object` in the eye space of `camera`; a sphere becomes an
// icosphere to refine from.
BaseMesh eyeSpaceMesh(const Object& object, int instanceId, const CameraFrame& camera);

// Where an eye point lands in the picture: T of its projection, then the
// projection's placement (docs/fitting.md), then image pixels (x right, y down, pixel
// (i, j) covering [i, i + 1) x [j, j + 1)).
struct ScreenMap {
    const Projection* projection = nullptr;
    Similarity placement;
    Window window;
    int width = 1, height = 1;

    Vec2 pixel(const Vec3& p) const {
        return window.imagePoint(placement.apply(projection->forward(p)), width, height);
    }
};

struct TessellationSettings {
    double tol = 0.05;          // pixels: largest midpoint error of an edge left unsplit
    double nearClip = 1e-4;     // eye depth at or below which geometry is clipped
    double sheetLimit = 0.5;    // pixels: how far an edge that leaves the sheet is split
    int maxLevel = 24;          // midpoint generations: a guard against runaway splitting
    int maxLevelOffSheet = 10;  // the same for edges wholly off the sheet
    size_t maxTriangles = 40'000'000;  // per copy; beyond it is an InputError (--tol)
};

// A vertex of the tessellation.
struct RasterVertex {
    Vec3 p{0.0};       // eye space
    Vec3 n{0.0};       // normal, linear in the base triangle (not normalized)
    Vec2 x{0.0};       // image position in pixels; not finite where T overflows
    uint8_t level = 0; // midpoint generation (0: a base or near-clip vertex)
    bool onSheet = false;  // on the principal sheet, with a finite image
    bool chord = false;    // on a near-clip cut: midpoints stay on the chord
};

struct RasterTriangle {
    std::array<uint32_t, 3> v{};  // vertex indices
    uint32_t base = 0;            // the base triangle it came from (flat normals)
};

struct Tessellation {
    std::vector<RasterVertex> vertices;
    std::vector<RasterTriangle> triangles;  // to draw, in a fixed order
    std::vector<RasterTriangle> offSheet;   // dropped beyond a fold (for the flags)
    std::vector<Vec3> faceNormals;          // by base triangle, for flat meshes
    bool flat = false;                      // no per-vertex normals: use faceNormals
    long culled = 0;                        // triangles left out wholly off the image
};

// Tessellates `base` for `map` (docs/projection.md). Deterministic: a pure function of its
// arguments. Throws InputError (the --tol is too small) past settings.maxTriangles.
Tessellation tessellate(const BaseMesh& base, const ScreenMap& map,
                        const TessellationSettings& settings);

// What a tolerance will cost, before tessellating (docs/limits.md). Each triangle
// tessellate() starts splitting from (after the near clip, less those surely off
// the image) has a worst edge midpoint error e in pixels; halving a smooth edge
// quarters it, so the triangle ends in about 4^k triangles, the least k with
// e / 4^k <= tol. Where an image wraps past the eye or runs far off the picture
// that runs far high, as most of those splits are culled as they are made, so the
// triangles with the worst errors are first split and culled as tessellate()
// would, worst first, for up to maxSplits splits: `errors` are then the worst
// edge errors of what is left (0 for a triangle that is split no further), and
// `rootErrors` those of the triangles before splitting. `settled`: the splits
// ran out of triangles worth splitting, or in their second half the errors fell
// as the extrapolation assumes (by at least half a split's quartering, on the
// mean of the logs). Edges beyond a fold or with no
// finite image are split by sheetLimit, not tol, and count as unsplit.
struct SplitEstimate {
    std::vector<double> rootErrors;
    std::vector<double> errors;
    bool settled = true;
};
SplitEstimate estimateSplits(const BaseMesh& base, const ScreenMap& map,
                             const TessellationSettings& settings, size_t maxSplits);

// The errors of every copy's estimate, binned (8 bins an octave, each counted at its
// upper edge: the estimate errs high by at most 9%).
class TriangleEstimate {
public:
    void add(const SplitEstimate& split);
    void merge(const TriangleEstimate& other);
    double roots() const { return roots_; }        // triangles before any split
    // About how many tessellate() makes: the lesser of the counts extrapolated from
    // the split errors and from the root errors.
    double triangles(double tol) const;
    double smallestTol(double triangles) const;    // the smallest tol within `triangles`
    bool settled() const { return settled_; }      // every copy's estimate settled

private:
    static constexpr int kPerOctave = 8, kLowest = -64, kHighest = 64;
    static constexpr int kBins = (kHighest - kLowest) * kPerOctave + 1;
    static double upper(int bin);
    std::vector<double> count_ = std::vector<double>(size_t(kBins), 0.0);      // split errors
    std::vector<double> rootCount_ = std::vector<double>(size_t(kBins), 0.0);  // root errors
    double roots_ = 0.0;
    bool settled_ = true;
};

}  // namespace cz
