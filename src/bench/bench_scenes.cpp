// The bench scenes (TOML text parsed like a user's file, plus the torus knot made
// in memory) and the nine projections of the sweep.
#include "cezanne/bench/bench_scenes.h"

#include "cezanne/common/error.h"
#include "cezanne/scene/parse.h"

#include <cmath>

namespace cz {
namespace {

// Materials and lights every bench scene shares.
const char* kCommon = R"(
[[material]]
name = "floor"
color = [0.75, 0.74, 0.70]

[[material]]
name = "red"
color = [0.80, 0.18, 0.12]
specular = 0.3
shininess = 40

[[material]]
name = "gold"
color = [0.85, 0.65, 0.25]
specular = 0.6
shininess = 80

[[material]]
name = "slate"
color = [0.30, 0.38, 0.48]

[[material]]
name = "wood"
color = [0.55, 0.33, 0.18]
specular = 0.15
shininess = 20

[[light]]
type = "point"
position = [6, 9, 5]
intensity = 0.9
shadows = true

[[light]]
type = "ambient"
color = [0.2, 0.2, 0.22]
)";

// scenes/perspective.toml's still life.
const char* kStillLife = R"(
[camera]
eye = [4.5, 3.5, 8]
look_at = [0, 0.8, 0]
up = [0, 1, 0]
fov = 45

[[object]]
name = "floor"
shape = "plane"
center = [0, 0, 0]
size = [14, 14]
material = "floor"

[[object]]
name = "crate"
shape = "box"
min = [-2.2, 0, -1.6]
max = [-0.8, 1.4, -0.2]
material = "slate"

[[object]]
name = "ball"
shape = "sphere"
center = [0.6, 0.8, 0.6]
radius = 0.8
material = "red"

[[object]]
name = "column"
shape = "cylinder"
center = [1.8, 0, -1.8]
radius = 0.4
height = 2.4
material = "gold"

[[object]]
name = "cone"
shape = "cone"
center = [-1.6, 0, 1.4]
radius = 0.6
height = 1.3
material = "gold"

[[object]]
name = "row"
shape = "box"
min = [-0.2, 0, -4.0]
max = [0.2, 0.4, -3.6]
material = "slate"
repeat = { count = [6, 1, 1], step = [0.9, 0, 0] }
)";

// 100 exact spheres on a floor, receding from the eye.
const char* kSphereGrid = R"(
[camera]
eye = [0.3, 4.0, 10.0]
look_at = [0, 0.4, 0]
up = [0, 1, 0]
fov = 45

[[object]]
name = "floor"
shape = "plane"
center = [0, 0, 0]
size = [16, 16]
material = "floor"

[[object]]
name = "balls"
shape = "sphere"
center = [-4.5, 0.4, -4.5]
radius = 0.4
material = "red"
repeat = { count = [10, 1, 10], step = [1.0, 0, 1.0] }
)";

// A room of boxes after scenes/workshop.toml, on one projection, with shelves of
// crates.
const char* kWorkshop = R"(
[camera]
eye = [0.5, 1.7, 7.5]
look_at = [0, 1.1, 0]
up = [0, 1, 0]
fov = 50

[[object]]
name = "floor"
shape = "box"
min = [-4, -0.1, -4]
max = [4, 0, 4]
material = "floor"

[[object]]
name = "back wall"
shape = "box"
min = [-4, 0, -4.2]
max = [4, 3.5, -4]
material = "floor"

[[object]]
name = "left wall"
shape = "box"
min = [-4.2, 0, -4]
max = [-4, 3.5, 4]
material = "floor"

[[object]]
name = "bench"
shape = "box"
min = [-3.5, 0, -3.6]
max = [1.5, 0.9, -2.6]
material = "wood"

[[object]]
name = "bench legs"
shape = "box"
min = [-3.4, 0, 1.0]
max = [-3.2, 0.9, 1.2]
material = "wood"
repeat = { count = [3, 1, 1], step = [1.2, 0, 0] }

[[object]]
name = "columns"
shape = "cylinder"
center = [2.8, 0, -3.2]
radius = 0.25
height = 3.5
material = "slate"
repeat = { count = [1, 1, 3], step = [0, 0, 2.6] }

[[object]]
name = "drum"
shape = "cylinder"
center = [-2.6, 0, 0.2]
radius = 0.5
height = 0.9
material = "slate"

[[object]]
name = "crates"
shape = "box"
min = [-3.9, 0, -1.9]
max = [-3.5, 0.4, -1.5]
material = "wood"
repeat = { count = [1, 4, 5], step = [0, 0.45, 0.5] }

[[object]]
name = "frame body"
shape = "box"
min = [-0.5, 0.9, -0.6]
max = [0.5, 1.7, 0.0]
material = "wood"

[[object]]
name = "bellows"
shape = "box"
min = [-0.38, 1.0, 0.0]
max = [0.38, 1.6, 1.1]
material = "red"

[[object]]
name = "lens board"
shape = "box"
min = [-0.45, 0.95, 1.1]
max = [0.45, 1.65, 1.2]
material = "wood"

[[object]]
name = "lens"
shape = "cylinder"
center = [0, 0, 0]
radius = 0.18
height = 0.3
rotate = [1, 0, 0, 90]
translate = [0, 1.3, 1.2]
material = "slate"

[[object]]
name = "rail"
shape = "box"
min = [-1.4, 0.8, -0.7]
max = [1.4, 0.9, 1.3]
material = "slate"
)";

// A floor; the knot itself is added in memory.
const char* kKnot = R"(
[camera]
eye = [0.4, 2.4, 7.0]
look_at = [0, 1.5, 0]
up = [0, 1, 0]
fov = 45

[[object]]
name = "floor"
shape = "plane"
center = [0, 0, 0]
size = [12, 12]
material = "floor"
)";

ProjectionDesc preset(const std::string& name, const std::string& p) {
    ProjectionDesc d;
    d.name = name;
    d.preset = p;
    return d;
}

}  // namespace

const std::vector<BenchProjection>& benchProjections() {
    static const std::vector<BenchProjection> list = [] {
        std::vector<BenchProjection> v;
        v.push_back({"perspective", preset("perspective", "perspective"), false});
        v.push_back({"spherical", preset("spherical", "spherical"), false});
        v.push_back({"inverse", preset("inverse", "inverse"), false});
        ProjectionDesc blend = preset("n-blend", "perspective");
        blend.n = std::array<double, 4>{1, 0, -1, -1};
        v.push_back({"n-blend", blend, false});
        ProjectionDesc curved = preset("curved-C", "perspective");
        curved.center = std::array<Vec2, 4>{Vec2(0, 0), Vec2(0.3, 0), Vec2(0.9, 0.4), Vec2(1.8, 1.0)};
        v.push_back({"curved-C", curved, false});
        // Bent rays on a curved surface (docs/projection.md): the same n blend and curved C on
        // the spherical preset's sphere.
        ProjectionDesc sphereBlend = preset("sphere-n-blend", "spherical");
        sphereBlend.n = blend.n;
        v.push_back({"sphere-n-blend", sphereBlend, false});
        ProjectionDesc sphereCurved = preset("sphere-curved-C", "spherical");
        sphereCurved.center = curved.center;
        v.push_back({"sphere-curved-C", sphereCurved, false});
        ProjectionDesc bez = preset("bezier", "perspective");
        SurfaceDesc s;
        s.kind = "bezier";
        s.depths = std::array<std::array<double, 4>, 4>{{{1.2, 1.0, 1.0, 1.2},
                                                         {1.0, 0.8, 0.8, 1.0},
                                                         {1.0, 0.8, 0.8, 1.0},
                                                         {1.2, 1.0, 1.0, 1.2}}};
        bez.surface = s;
        v.push_back({"bezier", bez, true});
        // Everything bent at once on the same Bezier surface: the n blend, the
        // curved C, and a skew about the depth of look_at (pivot 1 L).
        ProjectionDesc bezBent = bez;
        bezBent.name = "bezier-bent";
        bezBent.n = blend.n;
        bezBent.center = curved.center;
        bezBent.skew = Vec3(0.2, 0.1, 1.0);
        bezBent.skewPivot = 1.0;
        v.push_back({"bezier-bent", bezBent, true});
        return v;
    }();
    return list;
}

const std::vector<std::string>& benchSceneNames() {
    static const std::vector<std::string> names = {"still-life", "sphere-grid", "workshop", "knot"};
    return names;
}

TriangleMesh makeTorusKnot(int p, int q, double tube, double scale, const Vec3& center,
                           long triangles) {
    // V around the tube, U along the curve, U/V about 16 (the curve is much longer
    // than the tube's girth), 2 U V triangles.
    const long half = std::max(triangles / 2, 128L);
    const int V = std::max(8, int(std::lround(std::sqrt(double(half) / 16.0))));
    const int U = std::max(16, int((half + V - 1) / V));
    auto curve = [&](double t) {
        const double r = 2.0 + std::cos(q * t);
        return Vec3(r * std::cos(p * t), r * std::sin(p * t), -std::sin(q * t));
    };
    TriangleMesh m;
    m.positions.reserve(size_t(U) * V);
    m.normals.reserve(size_t(U) * V);
    for (int i = 0; i < U; ++i) {
        const double t = 2.0 * kPi * i / U, h = 1e-4;
        const Vec3 c = curve(t);
        const Vec3 T = glm::normalize(curve(t + h) - curve(t - h));
        // The tangent always has an x-y part (r >= 1, p >= 1), so this frame is
        // continuous and closes up after one turn.
        const Vec3 N = glm::normalize(glm::cross(T, Vec3(0, 0, 1)));
        const Vec3 B = glm::cross(N, T);
        for (int j = 0; j < V; ++j) {
            const double a = 2.0 * kPi * j / V;
            const Vec3 n = std::cos(a) * N + std::sin(a) * B;
            m.positions.push_back(center + scale * (c + tube * n));
            m.normals.push_back(n);
        }
    }
    m.triangles.reserve(size_t(2) * U * V);
    auto id = [&](int i, int j) { return uint32_t((i % U) * V + (j % V)); };
    for (int i = 0; i < U; ++i) {
        for (int j = 0; j < V; ++j) {
            const uint32_t a = id(i, j), b = id(i + 1, j), c = id(i + 1, j + 1), d = id(i, j + 1);
            // Along T then around (N -> B): (b - a) x (d - a) points along n, outward.
            m.triangles.push_back({a, b, c});
            m.triangles.push_back({a, c, d});
        }
    }
    return m;
}

Scene makeBenchScene(const std::string& name, int width, int height, long knotTriangles) {
    const char* body = nullptr;
    if (name == "still-life") body = kStillLife;
    else if (name == "sphere-grid") body = kSphereGrid;
    else if (name == "workshop") body = kWorkshop;
    else if (name == "knot") body = kKnot;
    else throw InputError("bench: unknown scene '" + name + "'");
    const std::string text = "[image]\nwidth = " + std::to_string(width) + "\nheight = " +
                             std::to_string(height) +
                             "\nspp = 1\nbackground = [0.90, 0.91, 0.93]\n" + body + kCommon +
                             // The cross-check rasters at tol 0.001, far finer than a picture
                             // needs: the sphere grid makes about 90 triangles a pixel there,
                             // past the default budget of 16 (docs/limits.md).
                             "\n[limits]\nmax_triangles_per_pixel = 128\n";
    Scene scene = parseScene(text, "bench:" + name, ".");
    if (name == "knot") {
        Object knot;
        knot.name = "knot";
        knot.shape = "mesh";
        for (size_t m = 0; m < scene.materials.size(); ++m)
            if (scene.materials[m].name == "gold") knot.material = int(m);
        knot.geometry = makeTorusKnot(2, 3, 0.38, 0.55, Vec3(0, 1.55, 0), knotTriangles);
        knot.loc.file = "bench:knot";
        scene.objects.push_back(std::move(knot));
    }
    return scene;
}

ProjectionDesc projectionFor(const Scene& scene, const BenchProjection& proj) {
    ProjectionDesc d = proj.desc;
    if (proj.bezierRelative) {
        const double L = glm::length(scene.camera.lookAt - scene.camera.eye);
        if (d.surface && d.surface->depths)
            for (auto& row : *d.surface->depths)
                for (double& v : row) v *= L;
        if (d.skewPivot) *d.skewPivot *= L;
    }
    return d;
}

long sceneTriangles(const Scene& scene) {
    long n = 0;
    for (const Object& o : scene.objects)
        if (const auto* m = std::get_if<TriangleMesh>(&o.geometry))
            n += long(m->triangles.size()) * o.instances();
    return n;
}

long sceneSpheres(const Scene& scene) {
    long n = 0;
    for (const Object& o : scene.objects)
        if (std::holds_alternative<Sphere>(o.geometry)) n += o.instances();
    return n;
}

}  // namespace cz
