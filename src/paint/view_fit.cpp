// Fitting the view of a render: three 4x4 least-squares solves over its hit pixels.
#include "cezanne/paint/view_fit.h"

#include <algorithm>
#include <cmath>
#include <vector>

namespace cz {

namespace {

struct Sample {
    glm::dvec4 q;  // (P - centre) / scale, 1
    double z, u, v;
};

// Solves A x = b for symmetric A; false when A is near singular.
bool solve4(const glm::dmat4& a, const glm::dvec4& b, glm::dvec4& x) {
    double scale = 0;
    for (int k = 0; k < 4; ++k) scale = std::max(scale, std::fabs(a[k][k]));
    const double det = glm::determinant(a);
    if (!(scale > 0) || !(std::fabs(det) > 1e-12 * std::pow(scale, 4))) return false;
    x = glm::inverse(a) * b;
    return std::isfinite(x.x) && std::isfinite(x.y) && std::isfinite(x.z) && std::isfinite(x.w);
}

}  // namespace

ViewFit fitView(const Image& img) {
    ViewFit fit;
    auto hit = [](const Pixel& p) {
        return std::isfinite(p.z) && std::isfinite(p.px) && std::isfinite(p.py) &&
               std::isfinite(p.pz);
    };
    size_t hits = 0;
    glm::dvec3 centre(0);
    for (const Pixel& p : img.pixels)
        if (hit(p)) {
            ++hits;
            centre += glm::dvec3(p.px, p.py, p.pz);
        }
    if (hits < 16) return fit;
    centre /= double(hits);
    // About 40000 samples on a regular grid are plenty, and keep this cheap at 4K.
    const int stride = std::max(1, int(std::sqrt(double(hits) / 40000.0)));
    std::vector<Sample> samples;
    double spread = 0;
    for (int j = 0; j < img.height; j += stride)
        for (int i = 0; i < img.width; i += stride) {
            const Pixel& p = img.at(i, j);
            if (!hit(p)) continue;
            const glm::dvec3 d = glm::dvec3(p.px, p.py, p.pz) - centre;
            spread += glm::dot(d, d);
            samples.push_back({glm::dvec4(d, 1.0), double(p.z), i + 0.5, j + 0.5});
        }
    if (samples.size() < 16) return fit;
    const double scale = std::sqrt(spread / double(samples.size()));
    if (!(scale > 0)) return fit;
    glm::dmat4 a(0.0);
    glm::dvec4 bz(0.0), bu(0.0), bv(0.0);
    double zz = 0;
    for (Sample& s : samples) {
        s.q = glm::dvec4(glm::dvec3(s.q) / scale, 1.0);
        a += glm::outerProduct(s.q, s.q);
        bz += s.z * s.q;
        bu += s.u * s.z * s.q;
        bv += s.v * s.z * s.q;
        zz += s.z * s.z;
    }
    glm::dvec4 m3, m1, m2;
    if (!solve4(a, bz, m3)) return fit;  // P on one plane or line: no axis from it
    double zErr = 0;
    for (const Sample& s : samples) zErr += std::pow(glm::dot(m3, s.q) - s.z, 2);
    const glm::dvec3 f = glm::dvec3(m3) / scale;
    if (!(glm::length(f) > 0) || std::sqrt(zErr / zz) > 1e-3) return fit;
    fit.hasAxis = true;
    fit.axis = glm::normalize(f);

    if (!solve4(a, bu, m1) || !solve4(a, bv, m2)) return fit;
    double err = 0;
    for (const Sample& s : samples) {
        const double z = glm::dot(m3, s.q);
        err += std::pow(glm::dot(m1, s.q) / z - s.u, 2) + std::pow(glm::dot(m2, s.q) / z - s.v, 2);
    }
    fit.pixelRms = std::sqrt(err / double(samples.size()));
    // E projects nowhere: all three rows vanish there, M3x3 q = -m_4.
    const glm::dmat3 m(glm::dvec3(m1.x, m2.x, m3.x), glm::dvec3(m1.y, m2.y, m3.y),
                       glm::dvec3(m1.z, m2.z, m3.z));
    if (!(std::fabs(glm::determinant(m)) > 1e-12) || !(fit.pixelRms < 0.5)) return fit;
    const glm::dvec3 q = glm::inverse(m) * -glm::dvec3(m1.w, m2.w, m3.w);
    fit.eye = centre + scale * q;
    fit.hasEye = std::isfinite(fit.eye.x) && std::isfinite(fit.eye.y) && std::isfinite(fit.eye.z);
    return fit;
}

}  // namespace cz
