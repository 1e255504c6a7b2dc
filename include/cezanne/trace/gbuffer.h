// Resolving a pixel's samples into its Pixel, for the tracer and the raster
// alike: the colors averaged, the coverage, and the G-buffer of the sample
// nearest the pixel's center, moved to world space.
#pragma once

#include "cezanne/image/pixel.h"
#include "cezanne/scene/resolve.h"
#include "cezanne/trace/shade.h"

namespace cz {

// A pixel's samples, added one by one in sample order.
class PixelSamples {
public:
    // Sample `s` at `offset` in the pixel ([0, 1]^2) with its color; true where it
    // is the nearest the center so far (the first of equals): its G-buffer is the pixel's.
    bool add(int s, const Vec2& offset, const Vec3& color, bool hit) {
        addColor(color, hit);
        const double d = glm::length(offset - Vec2(0.5));
        if (!(d < bestDist_)) return false;
        bestDist_ = d, center_ = s;
        return true;
    }
    // Its color and coverage alone: for a caller that knows which is the center.
    void addColor(const Vec3& color, bool hit) {
        colorSum_ += color;
        covered_ += hit;
    }
    int center() const { return center_; }  // -1 before any sample
    // The color average and the coverage of `spp` samples into px.
    void writeColor(Pixel& px, int spp) const {
        const Vec3 c = colorSum_ / double(spp);
        px.r = float(c.r), px.g = float(c.g), px.b = float(c.b);
        px.a = float(covered_) / float(spp);
    }

private:
    Vec3 colorSum_{0.0};
    int covered_ = 0;
    double bestDist_ = kInf;
    int center_ = -1;
};

// The visible point that fills a pixel's G-buffer (eye space).
struct GBufferPoint {
    Vec3 p;         // position
    Vec3 normal;    // unit normal, any orientation
    Vec3 incoming;  // unit direction the ray arrived in (which side the normal faces)
    int objectId, instanceId, projection;
    double residual;  // |T(p) - X| in pixels (0 for the raster)
};

// z, P and N (world space, N facing the ray), the ids and the residual.
inline void writeGBuffer(Pixel& px, const CameraFrame& camera, const GBufferPoint& g) {
    const Vec3 w = camera.toWorld(g.p);
    const Vec3 n = camera.directionToWorld(facingNormal(g.normal, g.incoming));
    px.z = float(g.p.z);
    px.px = float(w.x), px.py = float(w.y), px.pz = float(w.z);
    px.nx = float(n.x), px.ny = float(n.y), px.nz = float(n.z);
    px.objectId = float(g.objectId);
    px.instanceId = float(g.instanceId);
    px.projectionId = float(g.projection);
    px.residual = float(g.residual);
}

}  // namespace cz
