// Uniform cubic B-splines of brush strokes, in Bezier form.
#include "cezanne/paint/stroke.h"

#include <algorithm>
#include <cmath>

namespace cz {

std::vector<Bezier> strokeBeziers(const Stroke& s) {
    std::vector<Bezier> out;
    if (s.points.empty()) return out;
    if (s.points.size() == 1) {
        out.push_back({s.points[0], s.points[0], s.points[0], s.points[0]});
        return out;
    }
    // Tripled end points make the uniform B-spline interpolate the ends.
    std::vector<glm::vec2> q;
    q.reserve(s.points.size() + 4);
    q.insert(q.end(), 2, s.points.front());
    q.insert(q.end(), s.points.begin(), s.points.end());
    q.insert(q.end(), 2, s.points.back());
    for (size_t k = 0; k + 3 < q.size(); ++k) {
        const glm::vec2 &q0 = q[k], &q1 = q[k + 1], &q2 = q[k + 2], &q3 = q[k + 3];
        out.push_back({(q0 + 4.0f * q1 + q2) / 6.0f, (2.0f * q1 + q2) / 3.0f,
                       (q1 + 2.0f * q2) / 3.0f, (q1 + 4.0f * q2 + q3) / 6.0f});
    }
    return out;
}

std::vector<glm::vec2> strokePolyline(const Stroke& s, float step) {
    std::vector<glm::vec2> poly;
    const auto beziers = strokeBeziers(s);
    if (beziers.empty()) return poly;
    poly.push_back(beziers[0][0]);
    step = std::max(step, 0.25f);
    for (const Bezier& b : beziers) {
        // The control polygon is at least as long as the curve.
        const float len =
            glm::length(b[1] - b[0]) + glm::length(b[2] - b[1]) + glm::length(b[3] - b[2]);
        if (len <= 1e-6f) continue;
        const int n = std::clamp(int(std::ceil(len / step)), 1, 64);
        for (int i = 1; i <= n; ++i) {
            const float t = float(i) / float(n), u = 1 - t;
            poly.push_back(u * u * u * b[0] + 3 * t * u * u * b[1] + 3 * t * t * u * b[2] +
                           t * t * t * b[3]);
        }
    }
    return poly;
}

}  // namespace cz
