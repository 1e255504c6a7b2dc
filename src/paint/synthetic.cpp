// An analytic test render: rays from a pinhole camera at the origin against two
// spheres and a checkered ground, with every G-buffer channel filled as the ray
// tracer fills it (docs/outputs.md), so the painterly pass can be tested without files.
#include "cezanne/paint/synthetic.h"

#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>
#include <glm/glm.hpp>
#include <optional>

namespace cz {

namespace {

struct Hit {
    double t;
    glm::dvec3 n;
    int id;
    glm::dvec3 color;
};

std::optional<Hit> sphere(const glm::dvec3& dir, const glm::dvec3& c, double r, int id,
                          const glm::dvec3& color) {
    // |t d - c|^2 = r^2 with |d| = 1 and the eye at the origin.
    const double b = glm::dot(dir, c), disc = b * b - (glm::dot(c, c) - r * r);
    if (disc < 0) return std::nullopt;
    const double t = b - std::sqrt(disc);
    if (t <= 0) return std::nullopt;
    return Hit{t, glm::normalize(t * dir - c), id, color};
}

}  // namespace

LoadedRender makeSyntheticRender(const SyntheticScene& sc) {
    LoadedRender out;
    out.image = Image(sc.width, sc.height);
    out.present.fill(true);
    out.meta.scene = "synthetic";
    out.meta.hasResidual = true;

    const double tanB = std::tan(25.0 * 3.14159265358979 / 180);  // 50 degrees vertical
    const double aspect = double(sc.width) / sc.height;
    const double pitch = sc.pitchDegrees * 3.14159265358979 / 180;
    const glm::dvec3 forward(0, -std::sin(pitch), -std::cos(pitch));
    const glm::dvec3 up(0, std::cos(pitch), -std::sin(pitch));
    const glm::dvec3 right(1, 0, 0);
    const glm::dvec3 light = glm::normalize(glm::dvec3(0.5, 1.0, 0.6));
    float zNear = INFINITY, zFar = 0;

    tbb::parallel_for(0, sc.height, [&](int j) {
        for (int i = 0; i < sc.width; ++i) {
            const double x = (2 * (i + 0.5) / sc.width - 1) * tanB * aspect;
            const double y = (1 - 2 * (j + 0.5) / sc.height) * tanB;
            const glm::dvec3 dir = glm::normalize(forward + x * right + y * up);
            std::optional<Hit> best;
            auto consider = [&](const std::optional<Hit>& h) {
                if (h && (!best || h->t < best->t)) best = h;
            };
            if (sc.spheres) {
                consider(sphere(dir, {-0.9, -0.1, -4.0}, 0.9, 0, {0.8, 0.15, 0.1}));
                consider(sphere(dir, {1.4, 0.4, -9.0}, 1.6, 1, {0.1, 0.3, 0.8}));
            }
            if (sc.ground && dir.y < -1e-6) {
                const double t = -1.0 / dir.y;  // the plane y = -1
                const glm::dvec3 p = t * dir;
                if (p.z > -40 && p.z < -0.5) {
                    const bool odd = (int(std::floor(p.x)) + int(std::floor(p.z))) & 1;
                    consider(Hit{t,
                                 {0, 1, 0},
                                 2,
                                 odd ? glm::dvec3(0.75, 0.65, 0.4) : glm::dvec3(0.06, 0.2, 0.04)});
                }
            }
            Pixel& px = out.image.at(i, j);
            if (!best) {
                const double s = 0.5 + 0.5 * y / tanB;
                px.r = float(0.45 + 0.3 * s);
                px.g = float(0.6 + 0.25 * s);
                px.b = float(0.85 + 0.1 * s);
                continue;  // a = 0, z = inf, ids -1: Pixel's defaults
            }
            const glm::dvec3 p = best->t * dir;
            const double shade = 0.25 + 0.75 * std::max(0.0, glm::dot(best->n, light));
            px.r = float(best->color.r * shade);
            px.g = float(best->color.g * shade);
            px.b = float(best->color.b * shade);
            px.a = 1;
            px.z = float(glm::dot(p, forward));
            px.px = float(p.x);
            px.py = float(p.y);
            px.pz = float(p.z);
            px.nx = float(best->n.x);
            px.ny = float(best->n.y);
            px.nz = float(best->n.z);
            px.objectId = float(best->id);
            px.instanceId = 0;
            px.projectionId = 0;
        }
    });
    for (const Pixel& px : out.image.pixels)
        if (std::isfinite(px.z)) {
            zNear = std::min(zNear, px.z);
            zFar = std::max(zFar, px.z);
        }
    out.meta.window = {float(-tanB * aspect), float(tanB * aspect), float(-tanB), float(tanB)};
    out.meta.depthRange = {zNear, zFar};
    return out;
}

}  // namespace cz
