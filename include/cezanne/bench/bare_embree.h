// The "physical limit" of primary visibility: a bare Embree loop of straight
// perspective rays from the eye, in coherent 16-wide packets (rtcIntersect16),
// over a flat Embree scene of its own holding every triangle and exact sphere of
// every object copy in eye space. No warping, no instancing, no shading: what
// cezanne's `shade = false` render of the perspective preset is measured against.
#pragma once

#include "cezanne/image/pixel.h"
#include "cezanne/scene/resolve.h"
#include "cezanne/trace/embree_scene.h"

#include <embree3/rtcore.h>

#include <atomic>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

namespace cz {

struct BareTrace {
    double seconds = 0.0;
    long rays = 0, hits = 0;
    // Per pixel, row-major: objectId * 2^32 + instanceId of the first hit, -1 for none.
    std::vector<int64_t> ids;
};

class BareEmbreeScene {
public:
    // Flattens rs.scene's geometry into one scene (triangles in one geometry per
    // object, all copies of a sphere object in one sphere-point geometry).
    explicit BareEmbreeScene(const ResolvedScene& rs);
    ~BareEmbreeScene();
    BareEmbreeScene(const BareEmbreeScene&) = delete;
    BareEmbreeScene& operator=(const BareEmbreeScene&) = delete;

    // Primary visibility of every pixel center of rs (the default projection must
    // have straight rays through the eye: perspective, any surface, n = -1, C = 0),
    // for eye depths [z0, z1]. `packet` is 16, 8, 4 or 1 (rtcIntersect1). TBB over
    // 16x16 tiles, like the renderer. `over`: trace that scene instead of the
    // flat one (cezanne's own two-level subset scene, EmbreeScene::subsetScene),
    // for the same loop over another layout; then no ids are kept.
    BareTrace trace(int packet, double z0, double z1, bool keepIds, RTCScene over = nullptr) const;

    size_t memoryBytes() const;
    bool nativePacket16() const;

private:
    struct GeomInfo {
        int objectId = -1;
        bool sphere = false;
        long trianglesPerCopy = 0;
    };
    const ResolvedScene& rs_;
    RTCDevice device_ = nullptr;
    RTCScene scene_ = nullptr;
    std::vector<GeomInfo> geoms_;  // by geomID
    std::vector<Vec3> dirs_;       // per pixel: direction with z = 1 (eye space)
    std::unique_ptr<std::atomic<size_t>> memory_;
};

// The second bare baseline, the honest limit: the same rtcIntersect16 packets
// over cezanne's own two-level scene (EmbreeScene::subsetScene(0)), writing the
// G-buffer cezanne's visibility render (shade = false) writes, channel for
// channel, through the same writeGBuffer: coverage and color (1 for a hit, the
// background else), Z, P and N in world space (N the interpolated vertex normal,
// faced, from EmbreeScene::decode), the ids, and the residual |T(H) - X| in
// pixels, the cheapest correct way: T is the same along a straight warped ray,
// so it is that of the ray's point at z = 1, whose plane terms (a scaling)
// serve every pixel, as for cezanne's own near ends; the directions are the
// same terms' inverse. Same pixel centers (1 spp) and depth range as the render.
// Requires a central projection on a plane.
BareTrace traceBareGBuffer(const ResolvedScene& rs, const EmbreeScene& scene, double z0, double z1,
                           Image& out);

// Primary visibility through cezanne's own EmbreeScene (instanced subsets), one
// rtcIntersect1 per pixel along the same straight ray: separates the cost of the
// two-level scene and single rays from the warped-ray machinery.
BareTrace traceThroughEmbreeScene(const ResolvedScene& rs, const EmbreeScene& scene, double z0,
                                  double z1);

}  // namespace cz
