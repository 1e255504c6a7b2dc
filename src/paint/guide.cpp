// G-buffer guidance for the painterly pass (Meier 1996): normalized depth,
// projected normals and object ids, with a warning for each missing channel.
#include "cezanne/paint/guide.h"

#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>
#include <cstring>

#include "cezanne/paint/params.h"

namespace cz {

bool hasChannel(const LoadedRender& in, const char* channel) {
    for (int c = 0; c < kPixelChannels; ++c)
        if (kChannelNames[c] == channel) return in.present[c];
    return false;
}

namespace {

glm::dvec3 position(const Pixel& p) { return {p.px, p.py, p.pz}; }

// dP along one image axis at a pixel, from neighbours on the same object only, so a
// silhouette does not tilt the normal.
glm::dvec3 axisDerivative(const Image& img, int i, int j, int di, int dj) {
    const Pixel& c = img.at(i, j);
    auto same = [&](int x, int y) {
        if (x < 0 || y < 0 || x >= img.width || y >= img.height) return false;
        const Pixel& q = img.at(x, y);
        return q.objectId == c.objectId && std::isfinite(q.z) && std::isfinite(q.px) &&
               std::isfinite(q.py) && std::isfinite(q.pz);
    };
    const bool fwd = same(i + di, j + dj), back = same(i - di, j - dj);
    if (fwd && back)
        return (position(img.at(i + di, j + dj)) - position(img.at(i - di, j - dj))) * 0.5;
    if (fwd) return position(img.at(i + di, j + dj)) - position(c);
    if (back) return position(c) - position(img.at(i - di, j - dj));
    return {0, 0, 0};
}

}  // namespace

Guide makeGuide(const LoadedRender& in, const PaintParams& p) {
    const Image& img = in.image;
    Guide g;
    g.width = img.width;
    g.height = img.height;
    const size_t n = img.pixels.size();

    g.hasIds = hasChannel(in, "objectId");
    g.ids.assign(n, 0);
    if (g.hasIds)
        for (size_t i = 0; i < n; ++i) g.ids[i] = int(std::lround(img.pixels[i].objectId));
    else if (p.clipIds)
        g.warnings.push_back("no objectId channel: strokes are not clipped at object edges");

    // Depth, normalized over the hit pixels: the render's depth range may be far
    // wider than what is seen.
    float zmin = INFINITY, zmax = -INFINITY;
    if (hasChannel(in, "Z"))
        for (const Pixel& px : img.pixels)
            if (std::isfinite(px.z)) {
                zmin = std::min(zmin, px.z);
                zmax = std::max(zmax, px.z);
            }
    g.hasDepth = zmin <= zmax;
    if (g.hasDepth) {
        g.depth.resize(n);
        const float span = zmax - zmin;
        for (size_t i = 0; i < n; ++i) {
            const float z = img.pixels[i].z;
            g.depth[i] = !std::isfinite(z) ? 1.0f : span > 0 ? (z - zmin) / span : 0.0f;
        }
    } else {
        g.warnings.push_back(
            "no Z channel (or no hit pixel): brush size does not follow depth, strokes are "
            "drawn in seeded random order");
    }

    g.hasNormals = hasChannel(in, "N.X") && hasChannel(in, "N.Y") && hasChannel(in, "N.Z");
    g.normalDir.assign(n, glm::vec2(0));
    g.normalTilt.assign(n, 0.0f);
    if (!g.hasNormals) {
        g.warnings.push_back("no N channel: strokes are oriented by the colour gradient only");
        return g;
    }
    const bool hasP = hasChannel(in, "P.X") && hasChannel(in, "P.Y") && hasChannel(in, "P.Z");
    if (!hasP)
        g.warnings.push_back("no P channel: normals are projected as if seen along -z (N.x, -N.y)");
    tbb::parallel_for(0, img.height, [&](int j) {
        for (int i = 0; i < img.width; ++i) {
            const Pixel& px = img.at(i, j);
            const glm::dvec3 N(px.nx, px.ny, px.nz);
            const double len = glm::length(N);
            if (!(len > 1e-9) || !std::isfinite(px.z)) continue;
            glm::dvec2 d(0);
            double tilt = 0;
            if (hasP) {
                // Least squares J d = N with J = [dP/di dP/dj]: the image direction
                // whose surface displacement best matches N.
                const glm::dvec3 ji = axisDerivative(img, i, j, 1, 0);
                const glm::dvec3 jj = axisDerivative(img, i, j, 0, 1);
                const double a = glm::dot(ji, ji), b = glm::dot(ji, jj), c = glm::dot(jj, jj);
                const double det = a * c - b * b;
                if (!(det > 1e-12 * a * c) || !(a > 0) || !(c > 0)) continue;
                const double ri = glm::dot(ji, N), rj = glm::dot(jj, N);
                d = glm::dvec2(c * ri - b * rj, a * rj - b * ri) / det;
                tilt = glm::length(ji * d.x + jj * d.y) / len;
            } else {
                d = glm::dvec2(px.nx, -px.ny);
                tilt = glm::length(d) / len;
            }
            const double dl = glm::length(d);
            if (!(dl > 0) || !std::isfinite(dl)) continue;
            const size_t k = size_t(j) * img.width + i;
            g.normalDir[k] = glm::vec2(d / dl);
            g.normalTilt[k] = float(std::min(1.0, tilt));
        }
    });
    return g;
}

}  // namespace cz
