// Resolution (docs/projection.md): from the scene as written to the values every stage uses:
// the camera frame and half angles, the depth range, near_clip, the window, and
// each projection with its preset and defaults applied.
#pragma once

#include "cezanne/projection/projection.h"
#include "cezanne/scene/scene.h"

#include <string>
#include <vector>

namespace cz {

// Eye space of docs/projection.md: x right, y up, z depth in front of the eye.
struct CameraFrame {
    Vec3 eye{0.0}, right{1, 0, 0}, up{0, 1, 0}, forward{0, 0, -1};
    double halfA = 0.5;  // A: horizontal half angle, radians
    double halfB = 0.5;  // B: vertical half angle, radians
    double lookAtDepth = 1.0;  // L = |look_at - eye|

    Vec3 toEye(const Vec3& w) const {
        const Vec3 d = w - eye;
        return {glm::dot(d, right), glm::dot(d, up), glm::dot(d, forward)};
    }
    Vec3 directionToEye(const Vec3& d) const {
        return {glm::dot(d, right), glm::dot(d, up), glm::dot(d, forward)};
    }
    Vec3 toWorld(const Vec3& p) const { return eye + p.x * right + p.y * up + p.z * forward; }
    Vec3 directionToWorld(const Vec3& d) const { return d.x * right + d.y * up + d.z * forward; }
};

// The screen window and the pixel convention of docs/projection.md.
struct Window {
    double xmin = -1, xmax = 1, ymin = -1, ymax = 1;

    // Screen point of image position (px, py) in pixels, py from the top; the
    // center of pixel (i, j) is (i + 0.5, j + 0.5).
    Vec2 screenPoint(double px, double py, int width, int height) const {
        return {xmin + px / width * (xmax - xmin), ymax - py / height * (ymax - ymin)};
    }
    // Inverse of screenPoint.
    Vec2 imagePoint(const Vec2& X, int width, int height) const {
        return {(X.x - xmin) / (xmax - xmin) * width, (ymax - X.y) / (ymax - ymin) * height};
    }
    // Screen offset -> pixels (per axis, for windows whose aspect differs).
    double pixels(const Vec2& dX, int width, int height) const {
        const double px = dX.x * width / (xmax - xmin), py = dX.y * height / (ymax - ymin);
        return std::sqrt(px * px + py * py);
    }
};

// X_d = c_d + k R (X_i - c_i): how a subset's own picture is placed in the
// default projection's picture (docs/fitting.md). Identity unless fitted.
struct Similarity {
    Vec2 ci{0.0}, cd{0.0};
    Mat2 R{1.0};
    double k = 1.0;
    bool degenerate = false;  // isotropic region: no unique axes, R = I

    Vec2 apply(const Vec2& Xi) const { return cd + k * (R * (Xi - ci)); }
    Vec2 invert(const Vec2& Xd) const { return ci + glm::transpose(R) * (Xd - cd) / k; }
    // Whether apply and invert give X back as it is (to the sign of a zero).
    bool identity() const { return ci == Vec2(0.0) && cd == Vec2(0.0) && R == Mat2(1.0) && k == 1.0; }
};

struct ResolvedProjection {
    Projection model;    // n, C, surface, skew, pivot, depth range
    bool fit = true;
    FitControls fitControls;  // mode, fit_margin and the manual adjustment
    int layer = 0;
    Similarity placement;  // identity for the default projection and fit = false
    int objectCount = 0;   // objects in this subset
};

struct ResolvedScene {
    const Scene* scene = nullptr;
    int width = 640, height = 480, spp = 1;
    CameraFrame camera;
    double zNear = 0.0, zFar = 1.0;  // depth range (docs/projection.md)
    double nearClip = 1e-4;
    Window window;
    std::vector<ResolvedProjection> projections;
    std::vector<std::string> warnings;  // the scene's and resolution's
};

// Throws InputError for values only known to be bad after resolution.
ResolvedScene resolveScene(const Scene& scene);

// Eye-depth range [min, max] of one object's copies (all instances).
std::array<double, 2> objectDepthRange(const Object& object, const CameraFrame& camera);

// Half angles (A, B) for a field of view on the shorter axis (docs/projection.md).
std::array<double, 2> halfAngles(double fovDegrees, int width, int height);

// The window of docs/projection.md for a projection without one: the bounding box of the
// surface points over the field of view, widened to the image aspect.
Window surfaceWindow(const Surface& surface, double halfA, double halfB, int width, int height);

}  // namespace cz
