// Inertial fitting (docs/fitting.md, thesis 3.5.1): the similarity that places each
// fitted subset's own picture onto the default projection's picture.
//
// Each subset is imaged alone under its projection p_i and under p_d by the ray
// tracer itself (its id coverage, no shading), inside the window enlarged by
// fit_margin: the fit is made on what the viewer sees, not on parts that only
// exist far outside the picture. A coarse pass finds the region's box and a fine
// one images that box at the resolution the fit needs (no finer than a pixel).
// The moments are then taken over the covered cells, and the manual adjustment
// (fit_offset, fit_rotate, fit_scale) is applied last.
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

// The window enlarged by `margin` (a fraction of its width and height) on each side.
Window fitCanvas(const Window& window, double margin);

// The region subset `subset` covers inside `canvas` when traced alone under
// projection `proj` (identity placement): its box at about `resolution` cells
// across, cells no smaller than `minCell` (screen units).
Region imageSubset(const ResolvedScene& rs, const EmbreeScene& scene, int subset,
                   const Projection& proj, const Window& canvas, int resolution = 320,
                   double minCell = 0.0);

// Step 6 of the fit: fit_rotate multiplies R, fit_scale multiplies k, fit_offset
// is added to c_d.
Similarity adjustFit(Similarity fit, const FitControls& controls);

// The rotation by `degrees` counter-clockwise.
Mat2 rotation(double degrees);

// Fills ResolvedProjection::placement for every projection after the first with
// fit = true or "translate" and a non-empty subset (others keep the identity).
// Warnings (empty region, isotropic region) go to rs.warnings.
void fitProjections(ResolvedScene& rs, const EmbreeScene& scene);

}  // namespace cz
