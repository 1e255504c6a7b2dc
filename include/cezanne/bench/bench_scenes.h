// The scenes and projections of `cezanne bench`, made in code so that nothing
// large is committed: a still life (scenes/perspective.toml's), a grid of exact
// spheres, a workshop-like room of boxes, and a torus knot of >= 1M triangles
// tessellated in memory; and the nine projections the sweep runs on each.
#pragma once

#include "cezanne/scene/scene.h"

#include <string>
#include <vector>

namespace cz {

// One projection of the sweep, as the user would write it; `desc.name` is its
// short name in the CSVs. With `bezierRelative`, Bezier depths and the skew pivot
// are relative to L (the look_at depth) and scaled when the scene is made.
struct BenchProjection {
    std::string name;
    ProjectionDesc desc;
    bool bezierRelative = false;
};

// perspective, spherical, inverse, n-blend (n = [1, 0, -1, -1]), curved-C
// (C = [[0,0],[0.3,0],[0.9,0.4],[1.8,1.0]]), sphere-n-blend and sphere-curved-C
// (the same on the spherical preset's sphere: bent rays on a curved surface) and
// bezier (n = -1, C = 0 on a Bezier surface whose middle is nearer than its rim)
// and bezier-bent (the n blend, the curved C and a skew K = (0.2, 0.1, 1) about
// 1 L, all on that Bezier surface).
const std::vector<BenchProjection>& benchProjections();

// still-life, sphere-grid, workshop, knot.
const std::vector<std::string>& benchSceneNames();

// Scene `name` at width x height, 1 spp, every object on one perspective
// projection (replace scene.projections to change it). `knotTriangles` sizes the
// torus knot of the `knot` scene. Throws InputError for an unknown name.
Scene makeBenchScene(const std::string& name, int width, int height,
                     long knotTriangles = 1'000'000);

// `proj` as scene.projections[index], Bezier depths and skew pivot scaled by the scene's L.
ProjectionDesc projectionFor(const Scene& scene, const BenchProjection& proj);

// A (p, q) torus knot tube around the z axis in the x-y plane: the curve
// ((2 + cos q t) cos p t, (2 + cos q t) sin p t, -sin q t) scaled by `scale`,
// with a tube of radius `tube` (before scaling), about `triangles` triangles,
// smooth normals, counter-clockwise seen from outside.
TriangleMesh makeTorusKnot(int p, int q, double tube, double scale, const Vec3& center,
                           long triangles);

// Triangles and exact spheres of all object copies in `scene`.
long sceneTriangles(const Scene& scene);
long sceneSpheres(const Scene& scene);

}  // namespace cz
