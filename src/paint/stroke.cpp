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

namespace {

float segmentDistance(glm::vec2 a, glm::vec2 b, glm::vec2 q) {
    const glm::vec2 ab = b - a;
    const float l2 = glm::dot(ab, ab);
    const float t = l2 > 0 ? std::clamp(glm::dot(q - a, ab) / l2, 0.0f, 1.0f) : 0.0f;
    return glm::length(q - a - t * ab);
}

}  // namespace

std::vector<glm::vec2> strokePolyline(const Stroke& s, float tolerance) {
    // A dab is its point (what the general case gives, without three vectors).
    if (s.points.size() == 1) return {s.points[0]};
    std::vector<glm::vec2> pts;
    const auto beziers = strokeBeziers(s);
    if (beziers.empty()) return pts;
    // Half the tolerance for the chords of each Bezier, half for merging them.
    const float tol = std::max(tolerance, 1e-3f) * 0.5f;
    pts.push_back(beziers[0][0]);
    for (const Bezier& b : beziers) {
        // Wang: m chords of a cubic stray at most (3/4) max|second difference| / m^2.
        const float d = std::max(glm::length(b[0] - 2.0f * b[1] + b[2]),
                                 glm::length(b[1] - 2.0f * b[2] + b[3]));
        const int m = std::clamp(int(std::ceil(std::sqrt(0.75f * d / tol))), 1, 256);
        for (int i = 1; i <= m; ++i) {
            const float t = float(i) / float(m), u = 1 - t;
            const glm::vec2 q =
                u * u * u * b[0] + 3 * t * u * u * b[1] + 3 * t * t * u * b[2] + t * t * t * b[3];
            if (q != pts.back()) pts.push_back(q);
        }
    }
    if (pts.size() <= 2) return pts;
    std::vector<glm::vec2> out{pts[0]};
    size_t anchor = 0;
    for (size_t i = 2; i < pts.size(); ++i) {
        bool fits = true;
        for (size_t k = anchor + 1; k < i && fits; ++k)
            fits = segmentDistance(pts[anchor], pts[i], pts[k]) <= tol;
        if (!fits) {
            out.push_back(pts[i - 1]);
            anchor = i - 1;
        }
    }
    out.push_back(pts.back());
    return out;
}

}  // namespace cz
