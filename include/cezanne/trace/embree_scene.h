// The Embree side of the tracer: one prototype scene per object (its geometry, in
// eye space, built once), instanced into one top-level scene per projection
// subset and into a world scene of everything (for shadow and mirror rays),
// with each subset's occupancy grid (trace/occupancy.h). Everything is built and
// committed before any ray is traced.
#pragma once

#include "cezanne/scene/resolve.h"
#include "cezanne/trace/occupancy.h"

#include <embree3/rtcore.h>

#include <atomic>
#include <memory>
#include <string>
#include <vector>

namespace cz {

// What a top-level instance is: which object, which copy.
struct InstanceInfo {
    int objectId = -1;
    int instanceId = -1;
    Vec3 offset{0.0};  // eye-space translation of this copy
};

// A straight-segment hit: t along org + t * dir, plus what was hit.
struct SegmentHit {
    float t = 0.0f;
    int objectId = -1, instanceId = -1;
    Vec3 normal{0.0};  // unit shading normal in eye space (not yet faced)
    uint32_t primId = 0;  // the triangle hit (meshes), for its UVs
    float u = 0.0f, v = 0.0f;  // Embree's barycentrics of vertices 1 and 2 there
};

class EmbreeScene {
public:
    // Builds the scenes for `rs` (geometry from rs.scene). Eye-space coordinates
    // keep float precision near the camera even for worlds far from the origin.
    explicit EmbreeScene(const ResolvedScene& rs);
    ~EmbreeScene();
    EmbreeScene(const EmbreeScene&) = delete;
    EmbreeScene& operator=(const EmbreeScene&) = delete;

    int subsetCount() const { return int(subsets_.size()); }
    // Eye-depth range of subset `p`'s geometry ([inf, -inf] when empty).
    std::array<double, 2> subsetDepthRange(int p) const { return subsets_[size_t(p)].depth; }
    bool subsetEmpty(int p) const { return subsets_[size_t(p)].instances.empty(); }
    // Eye-space bounding box of subset `p`'s geometry.
    std::array<Vec3, 2> subsetBounds(int p) const { return subsets_[size_t(p)].bounds; }
    // The cells of that box that its geometry may touch.
    const OccupancyGrid& subsetCells(int p) const { return subsets_[size_t(p)].cells; }

    // First hit of the segment org + t dir, t in [tnear, tfar], in subset `p`'s
    // scene (p = -1: the world scene).
    bool intersect(int p, const Vec3& org, const Vec3& dir, float tnear, float tfar,
                   SegmentHit& hit) const;
    // A coherent stream: fills rays[k] for a segment org + t dir (t in [0, tfar]);
    // intersectStream() traces them all in subset `p`; decode() reads one back.
    // Inline: through a call, its loads of org and dir just stored by the caller
    // stalled on store forwarding (7% of a perspective render's CPU).
    static void setSegment(RTCRayHit& rh, const Vec3& org, const Vec3& dir, float tfar) {
        rh.ray.org_x = float(org.x), rh.ray.org_y = float(org.y), rh.ray.org_z = float(org.z);
        rh.ray.dir_x = float(dir.x), rh.ray.dir_y = float(dir.y), rh.ray.dir_z = float(dir.z);
        rh.ray.tnear = 0.0f;
        rh.ray.tfar = tfar;  // overwritten on a hit: set for every segment
        rh.ray.time = 0.0f;
        rh.ray.mask = 0xFFFFFFFFu;  // masks are compiled in: all bits, or rays miss
        rh.ray.id = 0;
        rh.ray.flags = 0;
        rh.hit.geomID = RTC_INVALID_GEOMETRY_ID;
        rh.hit.instID[0] = RTC_INVALID_GEOMETRY_ID;
    }
    void intersectStream(int p, RTCRayHit* rays, size_t count) const;
    bool decode(int p, const RTCRayHit& ray, SegmentHit& hit) const {
        return finishHit(ray, p < 0 ? world_ : subsets_[size_t(p)], hit);
    }

    // Whether any geometry of subset `p` comes within `radius` of `center`
    // (an Embree point query with exact triangle and sphere distances); where it
    // does, `witness` gets such a point of the geometry.
    bool anyWithin(int p, const Vec3& center, double radius, Vec3* witness = nullptr) const;

    // Whether anything blocks org + t dir for t in [tnear, tfar] (world scene).
    bool occluded(const Vec3& org, const Vec3& dir, float tnear, float tfar) const;
    // A batch of shadow rays (one shading point's rays toward one light), traced
    // together in the world scene as one stream; a ray comes back with tfar = -inf where
    // it is blocked. setShadowRay fills one.
    static void setShadowRay(RTCRay& ray, const Vec3& org, const Vec3& dir, float tfar);
    void occludedBatch(RTCRay* rays, size_t count) const;

    // Subset p's top-level Embree scene (the bench's bare loops trace it too).
    RTCScene subsetScene(int p) const { return subsets_[size_t(p)].scene; }

    // Memory held by Embree (bytes), for the reports.
    size_t memoryBytes() const { return memory_->load(); }

private:
    struct Prototype {
        RTCScene scene = nullptr;
        bool sphere = false;
        std::vector<Vec3> normals;                    // eye space, per vertex (smooth)
        std::vector<std::array<uint32_t, 3>> triangles;
        const float* vertices = nullptr;  // Embree's buffer: float3 (mesh) or float4 (sphere)
        const uint32_t* indices = nullptr;
        size_t triangleCount = 0;
    };
    friend struct PointQueryAccess;
    struct Subset {
        RTCScene scene = nullptr;
        std::vector<InstanceInfo> instances;  // by instance geomID
        std::array<double, 2> depth{kInf, -kInf};
        std::array<Vec3, 2> bounds{Vec3(kInf), Vec3(-kInf)};
        std::vector<Sphere> spheres;      // eye space, every sphere copy
        RTCScene sphereProxy = nullptr;   // user geometry over `spheres`, point queries only
        OccupancyGrid cells;
    };
    void buildSphereProxy(Subset& sub);
    void buildCells(Subset& sub);
    RTCScene buildTop(const std::vector<int>& objects, std::vector<InstanceInfo>& infos);
    bool finishHit(const RTCRayHit& rh, const Subset& s, SegmentHit& hit) const;

    const ResolvedScene& rs_;
    RTCDevice device_ = nullptr;
    std::vector<Prototype> prototypes_;  // by objectId
    std::vector<Subset> subsets_;        // by projection index
    Subset world_;
    std::unique_ptr<std::atomic<size_t>> memory_;
    std::string error_;  // first Embree error, reported after building
};

}  // namespace cz
