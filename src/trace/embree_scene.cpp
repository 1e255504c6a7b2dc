// Building the prototype, subset and world scenes, and the two ray queries.
#include "cezanne/trace/embree_scene.h"

#include "cezanne/common/error.h"

#include <atomic>
#include <cstring>

namespace cz {
namespace {

bool memoryMonitor(void* ptr, ssize_t bytes, bool /*post*/) {
    auto* counter = static_cast<std::atomic<size_t>*>(ptr);
    if (bytes >= 0) counter->fetch_add(size_t(bytes));
    else counter->fetch_sub(size_t(-bytes));
    return true;
}

// Embree calls this from C code: record the message, never throw through it.
void errorHandler(void* user, RTCError code, const char* str) {
    auto* message = static_cast<std::string*>(user);
    if (code != RTC_ERROR_NONE && message->empty()) message->assign(str ? str : "error");
}

}  // namespace

EmbreeScene::EmbreeScene(const ResolvedScene& rs)
    : rs_(rs), memory_(std::make_unique<std::atomic<size_t>>(0)) {
    device_ = rtcNewDevice(nullptr);
    if (!device_) throw RenderError("Embree: cannot create a device");
    rtcSetDeviceErrorFunction(device_, errorHandler, &error_);
    rtcSetDeviceMemoryMonitorFunction(device_, memoryMonitor, memory_.get());

    const Scene& scene = *rs.scene;
    const CameraFrame& cam = rs.camera;
    prototypes_.resize(scene.objects.size());
    for (size_t id = 0; id < scene.objects.size(); ++id) {
        const Object& obj = scene.objects[id];
        Prototype& proto = prototypes_[id];
        proto.scene = rtcNewScene(device_);
        rtcSetSceneFlags(proto.scene, RTC_SCENE_FLAG_ROBUST);
        RTCGeometry geom;
        if (const auto* s = std::get_if<Sphere>(&obj.geometry)) {
            // Exact spheres: Embree sphere points (x, y, z, r).
            proto.sphere = true;
            geom = rtcNewGeometry(device_, RTC_GEOMETRY_TYPE_SPHERE_POINT);
            auto* v = static_cast<float*>(rtcSetNewGeometryBuffer(
                geom, RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT4, 4 * sizeof(float), 1));
            const Vec3 c = cam.toEye(s->center);
            v[0] = float(c.x), v[1] = float(c.y), v[2] = float(c.z), v[3] = float(s->radius);
            proto.vertices = v;
        } else {
            const TriangleMesh& mesh = std::get<TriangleMesh>(obj.geometry);
            geom = rtcNewGeometry(device_, RTC_GEOMETRY_TYPE_TRIANGLE);
            auto* v = static_cast<float*>(rtcSetNewGeometryBuffer(
                geom, RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT3, 3 * sizeof(float),
                mesh.positions.size()));
            for (size_t k = 0; k < mesh.positions.size(); ++k) {
                const Vec3 p = cam.toEye(mesh.positions[k]);
                v[3 * k] = float(p.x), v[3 * k + 1] = float(p.y), v[3 * k + 2] = float(p.z);
            }
            auto* idx = static_cast<uint32_t*>(rtcSetNewGeometryBuffer(
                geom, RTC_BUFFER_TYPE_INDEX, 0, RTC_FORMAT_UINT3, 3 * sizeof(uint32_t),
                mesh.triangles.size()));
            std::memcpy(idx, mesh.triangles.data(), mesh.triangles.size() * 3 * sizeof(uint32_t));
            proto.vertices = v;
            proto.indices = idx;
            proto.triangleCount = mesh.triangles.size();
            if (mesh.normals.size() == mesh.positions.size()) {
                proto.normals.reserve(mesh.normals.size());
                for (const Vec3& n : mesh.normals) proto.normals.push_back(cam.directionToEye(n));
                proto.triangles = mesh.triangles;
            }
        }
        rtcCommitGeometry(geom);
        rtcAttachGeometry(proto.scene, geom);
        rtcReleaseGeometry(geom);
        rtcCommitScene(proto.scene);
    }

    // One top-level scene per subset, instancing the prototypes: geometry is
    // shared between subsets, never copied.
    subsets_.resize(rs.projections.size());
    std::vector<std::vector<int>> members(rs.projections.size());
    std::vector<int> all;
    for (size_t id = 0; id < scene.objects.size(); ++id) {
        members[size_t(scene.objects[id].projection)].push_back(int(id));
        all.push_back(int(id));
    }
    for (size_t p = 0; p < subsets_.size(); ++p) {
        subsets_[p].scene = buildTop(members[p], subsets_[p].instances);
        if (!members[p].empty()) {
            RTCBounds b;
            rtcGetSceneBounds(subsets_[p].scene, &b);
            // Padded by a float ulp or so: Embree's boxes are in floats.
            const Vec3 lo(b.lower_x, b.lower_y, b.lower_z), hi(b.upper_x, b.upper_y, b.upper_z);
            const Vec3 pad = 1e-6 * (glm::abs(lo) + glm::abs(hi)) + 1e-30;
            subsets_[p].bounds = {lo - pad, hi + pad};
        }
        for (int id : members[p]) {
            const auto r = objectDepthRange(scene.objects[size_t(id)], cam);
            subsets_[p].depth[0] = std::min(subsets_[p].depth[0], r[0]);
            subsets_[p].depth[1] = std::max(subsets_[p].depth[1], r[1]);
        }
    }
    for (Subset& sub : subsets_) buildSphereProxy(sub), buildCells(sub);
    world_.scene = buildTop(all, world_.instances);
    if (!error_.empty()) throw RenderError("Embree: " + error_);
}

RTCScene EmbreeScene::buildTop(const std::vector<int>& objects, std::vector<InstanceInfo>& infos) {
    RTCScene top = rtcNewScene(device_);
    const Scene& scene = *rs_.scene;
    for (int id : objects) {
        const Object& obj = scene.objects[size_t(id)];
        for (int copy = 0; copy < obj.instances(); ++copy) {
            const Vec3 offset = rs_.camera.directionToEye(obj.instanceOffset(copy));
            RTCGeometry inst = rtcNewGeometry(device_, RTC_GEOMETRY_TYPE_INSTANCE);
            rtcSetGeometryInstancedScene(inst, prototypes_[size_t(id)].scene);
            // Column-major 3x4: identity rotation, translation by the copy's offset.
            const float xfm[12] = {1, 0, 0, 0, 1, 0, 0, 0, 1,
                                   float(offset.x), float(offset.y), float(offset.z)};
            rtcSetGeometryTransform(inst, 0, RTC_FORMAT_FLOAT3X4_COLUMN_MAJOR, xfm);
            rtcCommitGeometry(inst);
            const unsigned gid = rtcAttachGeometry(top, inst);
            rtcReleaseGeometry(inst);
            if (infos.size() <= gid) infos.resize(gid + 1);
            infos[gid] = {id, copy, offset};
        }
    }
    rtcCommitScene(top);
    return top;
}

// Embree's point queries do not visit sphere points: a user geometry of the
// subset's sphere copies, bounds only, answers them instead.
void EmbreeScene::buildSphereProxy(Subset& sub) {
    for (const InstanceInfo& info : sub.instances) {
        const Prototype& proto = prototypes_[size_t(info.objectId)];
        if (!proto.sphere) continue;
        const float* v = proto.vertices;
        sub.spheres.push_back({Vec3(v[0], v[1], v[2]) + info.offset, double(v[3])});
    }
    if (sub.spheres.empty()) return;
    sub.sphereProxy = rtcNewScene(device_);
    RTCGeometry geom = rtcNewGeometry(device_, RTC_GEOMETRY_TYPE_USER);
    rtcSetGeometryUserPrimitiveCount(geom, unsigned(sub.spheres.size()));
    rtcSetGeometryUserData(geom, &sub);
    rtcSetGeometryBoundsFunction(
        geom,
        [](const RTCBoundsFunctionArguments* args) {
            const auto* s = static_cast<const Subset*>(args->geometryUserPtr);
            const auto& sp = s->spheres[args->primID];
            const double pad = sp.radius * (1.0 + 1e-6) + 1e-6 * glm::length(sp.center);
            args->bounds_o->lower_x = float(sp.center.x - pad);
            args->bounds_o->lower_y = float(sp.center.y - pad);
            args->bounds_o->lower_z = float(sp.center.z - pad);
            args->bounds_o->upper_x = float(sp.center.x + pad);
            args->bounds_o->upper_y = float(sp.center.y + pad);
            args->bounds_o->upper_z = float(sp.center.z + pad);
        },
        nullptr);
    rtcCommitGeometry(geom);
    rtcAttachGeometry(sub.sphereProxy, geom);
    rtcReleaseGeometry(geom);
    rtcCommitScene(sub.sphereProxy);
}

void EmbreeScene::buildCells(Subset& sub) {
    if (sub.instances.empty()) return;
    sub.cells = OccupancyGrid(sub.bounds[0], sub.bounds[1]);
    for (const InstanceInfo& info : sub.instances) {
        const Prototype& proto = prototypes_[size_t(info.objectId)];
        if (!proto.sphere) {
            sub.cells.addMesh(proto.vertices, proto.indices, proto.triangleCount, info.offset);
        }
    }
    for (const Sphere& sp : sub.spheres) sub.cells.addSphere(sp.center, sp.radius);
    sub.cells.finish();
}

EmbreeScene::~EmbreeScene() {
    for (auto& s : subsets_) {
        if (s.scene) rtcReleaseScene(s.scene);
        if (s.sphereProxy) rtcReleaseScene(s.sphereProxy);
    }
    if (world_.scene) rtcReleaseScene(world_.scene);
    for (auto& p : prototypes_)
        if (p.scene) rtcReleaseScene(p.scene);
    if (device_) rtcReleaseDevice(device_);
}

bool EmbreeScene::finishHit(const RTCRayHit& rh, const Subset& s, SegmentHit& hit) const {
    if (rh.hit.geomID == RTC_INVALID_GEOMETRY_ID) return false;
    const InstanceInfo& info = s.instances[rh.hit.instID[0]];
    hit.t = rh.ray.tfar;
    hit.objectId = info.objectId;
    hit.instanceId = info.instanceId;
    hit.primId = rh.hit.primID, hit.u = rh.hit.u, hit.v = rh.hit.v;
    // The interpolated vertex normal where the mesh has them, else (or where
    // they cancel) the geometric one.
    const Prototype& proto = prototypes_[size_t(info.objectId)];
    if (!proto.normals.empty()) {
        const auto& tri = proto.triangles[rh.hit.primID];
        const double u = rh.hit.u, v = rh.hit.v;
        const Vec3 n = (1.0 - u - v) * proto.normals[tri[0]] + u * proto.normals[tri[1]] +
                       v * proto.normals[tri[2]];
        const double len = glm::length(n);
        if (len > 0.0) {
            hit.normal = n / len;
            return true;
        }
    }
    hit.normal = glm::normalize(Vec3(rh.hit.Ng_x, rh.hit.Ng_y, rh.hit.Ng_z));
    return true;
}

void EmbreeScene::intersectStream(int p, RTCRayHit* rays, size_t count) const {
    const Subset& s = p < 0 ? world_ : subsets_[size_t(p)];
    RTCIntersectContext ctx;
    rtcInitIntersectContext(&ctx);
    ctx.flags = RTC_INTERSECT_CONTEXT_FLAG_COHERENT;
    rtcIntersect1M(s.scene, &ctx, rays, unsigned(count), sizeof(RTCRayHit));
}

bool EmbreeScene::intersect(int p, const Vec3& org, const Vec3& dir, float tnear, float tfar,
                            SegmentHit& hit) const {
    const Subset& s = p < 0 ? world_ : subsets_[size_t(p)];
    RTCIntersectContext ctx;
    rtcInitIntersectContext(&ctx);
    RTCRayHit rh;
    setSegment(rh, org, dir, tfar);
    rh.ray.tnear = tnear;
    rtcIntersect1(s.scene, &ctx, &rh);
    return finishHit(rh, s, hit);
}

namespace {

// The point of triangle abc closest to p (Ericson, Real-Time Collision Detection 5.1.5).
Vec3 closestOnTriangle(const Vec3& p, const Vec3& a, const Vec3& b, const Vec3& c) {
    const Vec3 ab = b - a, ac = c - a, ap = p - a;
    const double d1 = glm::dot(ab, ap), d2 = glm::dot(ac, ap);
    if (d1 <= 0.0 && d2 <= 0.0) return a;
    const Vec3 bp = p - b;
    const double d3 = glm::dot(ab, bp), d4 = glm::dot(ac, bp);
    if (d3 >= 0.0 && d4 <= d3) return b;
    const double vc = d1 * d4 - d3 * d2;
    if (vc <= 0.0 && d1 >= 0.0 && d3 <= 0.0) return a + d1 / (d1 - d3) * ab;
    const Vec3 cp = p - c;
    const double d5 = glm::dot(ab, cp), d6 = glm::dot(ac, cp);
    if (d6 >= 0.0 && d5 <= d6) return c;
    const double vb = d5 * d2 - d1 * d6;
    if (vb <= 0.0 && d2 >= 0.0 && d6 <= 0.0) return a + d2 / (d2 - d6) * ac;
    const double va = d3 * d6 - d5 * d4;
    if (va <= 0.0 && d4 - d3 >= 0.0 && d5 - d6 >= 0.0) return b + (d4 - d3) / ((d4 - d3) + (d5 - d6)) * (c - b);
    const double denom = 1.0 / (va + vb + vc);
    return a + ab * (vb * denom) + ac * (vc * denom);
}

}  // namespace

struct PointQueryAccess {
    const EmbreeScene* scene;
    const EmbreeScene::Subset* subset;
    Vec3 center;
    double radius2;
    bool found = false;
    Vec3 witness{0.0};  // a point of the geometry within the ball, once found

    static bool callback(RTCPointQueryFunctionArguments* args) {
        auto* self = static_cast<PointQueryAccess*>(args->userPtr);
        if (self->found) return false;
        double d2;
        Vec3 q;  // the closest point of the primitive
        if (args->context->instStackSize == 0) {
            // A sphere of the subset's proxy scene: distance to its surface (objects
            // are surfaces, so a ball wholly inside a sphere is empty too).
            const auto& sp = self->subset->spheres[args->primID];
            const Vec3 v = self->center - sp.center;
            const double len = glm::length(v);
            const double d = std::abs(len - sp.radius);
            d2 = d * d;
            q = sp.center + sp.radius * (len > 0.0 ? v / len : Vec3(1.0, 0.0, 0.0));
        } else {
            const InstanceInfo& info = self->subset->instances[args->context->instID[0]];
            const auto& proto = self->scene->prototypes_[size_t(info.objectId)];
            if (proto.sphere) return false;  // answered by the proxy scene
            const Vec3 p = self->center - info.offset;  // copies are translations
            const float* v = proto.vertices;
            const uint32_t* t = proto.indices + 3 * size_t(args->primID);
            auto vert = [&](uint32_t k) { return Vec3(v[3 * k], v[3 * k + 1], v[3 * k + 2]); };
            const Vec3 c = closestOnTriangle(p, vert(t[0]), vert(t[1]), vert(t[2]));
            d2 = glm::dot(p - c, p - c);
            q = c + info.offset;
        }
        if (d2 > self->radius2) return false;
        self->found = true;
        self->witness = q;
        args->query->radius = 0.0f;  // shrink the search: nothing more to learn
        return true;
    }
};

bool EmbreeScene::anyWithin(int p, const Vec3& center, double radius, Vec3* witness) const {
    const Subset& s = subsets_[size_t(p)];
    PointQueryAccess access{this, &s, center, radius * radius};
    RTCPointQuery q;
    q.x = float(center.x), q.y = float(center.y), q.z = float(center.z);
    q.time = 0.0f;
    // Embree's float boxes: pad so that the exact test above decides.
    q.radius = float(radius * (1.0 + 1e-5) + 1e-6 * glm::length(center));
    RTCPointQueryContext ctx;
    rtcInitPointQueryContext(&ctx);
    rtcPointQuery(s.scene, &q, &ctx, &PointQueryAccess::callback, &access);
    if (!access.found && s.sphereProxy) {
        rtcInitPointQueryContext(&ctx);
        rtcPointQuery(s.sphereProxy, &q, &ctx, &PointQueryAccess::callback, &access);
    }
    if (access.found && witness) *witness = access.witness;
    return access.found;
}

bool EmbreeScene::occluded(const Vec3& org, const Vec3& dir, float tnear, float tfar) const {
    RTCIntersectContext ctx;
    rtcInitIntersectContext(&ctx);
    RTCRay ray;
    ray.org_x = float(org.x), ray.org_y = float(org.y), ray.org_z = float(org.z);
    ray.dir_x = float(dir.x), ray.dir_y = float(dir.y), ray.dir_z = float(dir.z);
    ray.tnear = tnear;
    ray.tfar = tfar;
    ray.time = 0.0f;
    ray.mask = 0xFFFFFFFFu;
    ray.id = 0;
    ray.flags = 0;
    rtcOccluded1(world_.scene, &ctx, &ray);
    return ray.tfar < 0.0f;  // Embree sets tfar = -inf when occluded
}

void EmbreeScene::setShadowRay(RTCRay& ray, const Vec3& org, const Vec3& dir, float tfar) {
    ray.org_x = float(org.x), ray.org_y = float(org.y), ray.org_z = float(org.z);
    ray.dir_x = float(dir.x), ray.dir_y = float(dir.y), ray.dir_z = float(dir.z);
    ray.tnear = 0.0f;
    ray.tfar = tfar;
    ray.time = 0.0f;
    ray.mask = 0xFFFFFFFFu;
    ray.id = 0;
    ray.flags = 0;
}

void EmbreeScene::occludedBatch(RTCRay* rays, size_t count) const {
    if (count == 0) return;
    RTCIntersectContext ctx;
    rtcInitIntersectContext(&ctx);
    // No RTC_INTERSECT_CONTEXT_FLAG_COHERENT. With it, Embree 3.13.5 as built for
    // AVX-512 can loop forever on a stream whose rays lie in more than one octant:
    // its 16-lane coherent occlusion packet stores its lane mask in 16 bits of a
    // 64-bit stack slot and reads all 64 back, so stale bytes become lanes that never
    // finish (docs/lighting.md has the evidence and a reproduction). The hint made
    // the shadows no faster here anyway.
    rtcOccluded1M(world_.scene, &ctx, rays, unsigned(count), sizeof(RTCRay));
}

}  // namespace cz
