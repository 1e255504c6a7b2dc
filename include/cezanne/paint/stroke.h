// A brush stroke (Hertzmann 1998): control points of a uniform cubic B-spline
// swept by a round brush, and the Bezier form both the rasterizer and the SVG
// writer use.
#pragma once

#include <array>
#include <cstdint>
#include <glm/glm.hpp>
#include <vector>

namespace cz {

struct Stroke {
    // Control points in pixel coordinates: pixel (i, j) covers [i, i+1) x [j, j+1),
    // row 0 on top. One point is a round dab.
    std::vector<glm::vec2> points;
    float radius = 1;              // brush radius in pixels
    std::array<float, 3> color{};  // sRGB in [0, 1], jitter applied
    float opacity = 1;
    int layer = 0;            // index into PaintParams::radii
    int objectId = -1;        // objectId at the seed pixel
    float depth = 0;          // normalized eye depth at the seed, 0 near .. 1 far
    std::uint32_t index = 0;  // grid cell (or gap-fill number) within the layer
};

using Bezier = std::array<glm::vec2, 4>;

// The stroke's spline as cubic Bezier segments. The end control points are
// tripled so the curve starts and ends on them; a dab gives one degenerate segment.
std::vector<Bezier> strokeBeziers(const Stroke& s);

// The curve as a polyline within `tolerance` pixels of it: each Bezier cut into as
// many chords as Wang's bound asks, then runs of nearly collinear chords merged.
std::vector<glm::vec2> strokePolyline(const Stroke& s, float tolerance);

}  // namespace cz
