// Inertial fitting (SPEC 7, thesis 3.5.1): the similarity that places each
// fitted subset's own picture onto the default projection's picture.
//
// Each subset is imaged alone under its projection p_i and under p_d by the ray
// tracer itself (its id coverage, no shading), on a canvas enlarged until the
// covered region no longer touches the border, so the region is not cropped by
// the window; the moments are then taken over the covered pixels.
#pragma once

#include "cezanne/scene/resolve.h"
#include "cezanne/trace/embree_scene.h"

#include <vector>

namespace cz {

// A covered region of the screen plane, as the centers of covered cells of size
// cell.x by cell.y (screen units).
struct Region {
    std::vector<Vec2> points;
    Vec2 cell{1.0, 1.0};
    bool cropped = false;  // still touched the canvas border at the largest canvas
};

struct RegionMoments {
    double area = 0.0;
    Vec2 centroid{0.0};
    Mat2 second{0.0};      // central second moments [[Sxx, Sxy], [Sxy, Syy]]
    Mat2 axes{1.0};        // eigenvectors as columns, major first, det +1
    double l1 = 0.0, l2 = 0.0;  // eigenvalues, l1 >= l2
    double radius = 0.0;   // smallest enclosing circle of the cells' corners
    Vec2 circleCenter{0.0};
};

RegionMoments regionMoments(const Region& region);

// Smallest enclosing circle (Welzl, expected linear time; deterministic order).
struct Circle {
    Vec2 center{0.0};
    double radius = 0.0;
};
Circle smallestEnclosingCircle(std::vector<Vec2> points);

// R = T S^-1 (smaller rotation of the two sign choices), k = r_d / r_i, and
// the centroids; degenerate (R = I) when either region is nearly isotropic.
Similarity fitRegions(const RegionMoments& source, const RegionMoments& target);

// The region subset `subset` covers when traced alone under projection `proj`
// (identity placement), at about `resolution` cells across.
Region imageSubset(const ResolvedScene& rs, const EmbreeScene& scene, int subset,
                   const Projection& proj, int resolution = 320);

// Fills ResolvedProjection::placement for every projection after the first with
// fit = true and a non-empty subset (others keep the identity). Warnings go to
// rs.warnings.
void fitProjections(ResolvedScene& rs, const EmbreeScene& scene);

}  // namespace cz
