// The bare Embree packet loop of bench/bare_embree.h: a flat eye-space scene and
// straight primary rays in 16-, 8- or 4-wide coherent packets, or single rays.
#include "cezanne/bench/bare_embree.h"

#include "cezanne/common/error.h"
#include "cezanne/trace/gbuffer.h"
#include "cezanne/trace/warped_ray.h"

#include <tbb/parallel_for.h>

#include <chrono>
#include <cstring>

namespace cz {
namespace {

bool countMemory(void* ptr, ssize_t bytes, bool /*post*/) {
    auto* counter = static_cast<std::atomic<size_t>*>(ptr);
    if (bytes >= 0) counter->fetch_add(size_t(bytes));
    else counter->fetch_sub(size_t(-bytes));
    return true;
}

constexpr int kTile = 16;

// Lane k of a packet: a ray from the eye along d over [tnear, tfar], no hit yet.
template <class RayHitN>
void setLane(RayHitN& rh, int k, const Vec3& d, float tnear, float tfar) {
    rh.ray.org_x[k] = rh.ray.org_y[k] = rh.ray.org_z[k] = 0.0f;
    rh.ray.dir_x[k] = float(d.x), rh.ray.dir_y[k] = float(d.y), rh.ray.dir_z[k] = float(d.z);
    rh.ray.tnear[k] = tnear, rh.ray.tfar[k] = tfar;
    rh.ray.time[k] = 0.0f;
    rh.ray.mask[k] = 0xFFFFFFFFu;
    rh.ray.id[k] = unsigned(k);
    rh.ray.flags[k] = 0;
    rh.hit.geomID[k] = RTC_INVALID_GEOMETRY_ID;
    rh.hit.instID[0][k] = RTC_INVALID_GEOMETRY_ID;
}

template <int N> struct Packet;
template <> struct Packet<4> {
    using Type = RTCRayHit4;
    static void intersect(const int* v, RTCScene s, RTCIntersectContext* c, Type* r) {
        rtcIntersect4(v, s, c, r);
    }
    static constexpr int w = 2, h = 2;
};
template <> struct Packet<8> {
    using Type = RTCRayHit8;
    static void intersect(const int* v, RTCScene s, RTCIntersectContext* c, Type* r) {
        rtcIntersect8(v, s, c, r);
    }
    static constexpr int w = 4, h = 2;
};
template <> struct Packet<16> {
    using Type = RTCRayHit16;
    static void intersect(const int* v, RTCScene s, RTCIntersectContext* c, Type* r) {
        rtcIntersect16(v, s, c, r);
    }
    static constexpr int w = 4, h = 4;
};

}  // namespace

BareEmbreeScene::BareEmbreeScene(const ResolvedScene& rs)
    : rs_(rs), memory_(std::make_unique<std::atomic<size_t>>(0)) {
    device_ = rtcNewDevice(nullptr);
    if (!device_) throw RenderError("Embree: cannot create a device");
    rtcSetDeviceMemoryMonitorFunction(device_, countMemory, memory_.get());
    scene_ = rtcNewScene(device_);
    const CameraFrame& cam = rs.camera;
    const Scene& scene = *rs.scene;
    for (size_t id = 0; id < scene.objects.size(); ++id) {
        const Object& obj = scene.objects[id];
        const int copies = obj.instances();
        RTCGeometry geom;
        GeomInfo info;
        info.objectId = int(id);
        if (const auto* s = std::get_if<Sphere>(&obj.geometry)) {
            info.sphere = true;
            geom = rtcNewGeometry(device_, RTC_GEOMETRY_TYPE_SPHERE_POINT);
            auto* v = static_cast<float*>(rtcSetNewGeometryBuffer(
                geom, RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT4, 4 * sizeof(float), size_t(copies)));
            for (int c = 0; c < copies; ++c) {
                const Vec3 e = cam.toEye(s->center + obj.instanceOffset(c));
                v[4 * c] = float(e.x), v[4 * c + 1] = float(e.y), v[4 * c + 2] = float(e.z);
                v[4 * c + 3] = float(s->radius);
            }
        } else {
            const TriangleMesh& mesh = std::get<TriangleMesh>(obj.geometry);
            const size_t nv = mesh.positions.size(), nt = mesh.triangles.size();
            info.trianglesPerCopy = long(nt);
            geom = rtcNewGeometry(device_, RTC_GEOMETRY_TYPE_TRIANGLE);
            auto* v = static_cast<float*>(rtcSetNewGeometryBuffer(
                geom, RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT3, 3 * sizeof(float), nv * copies));
            auto* idx = static_cast<uint32_t*>(rtcSetNewGeometryBuffer(
                geom, RTC_BUFFER_TYPE_INDEX, 0, RTC_FORMAT_UINT3, 3 * sizeof(uint32_t), nt * copies));
            for (int c = 0; c < copies; ++c) {
                const Vec3 off = obj.instanceOffset(c);
                float* vc = v + 3 * nv * size_t(c);
                for (size_t k = 0; k < nv; ++k) {
                    const Vec3 e = cam.toEye(mesh.positions[k] + off);
                    vc[3 * k] = float(e.x), vc[3 * k + 1] = float(e.y), vc[3 * k + 2] = float(e.z);
                }
                uint32_t* ic = idx + 3 * nt * size_t(c);
                const uint32_t base = uint32_t(nv * size_t(c));
                for (size_t k = 0; k < nt; ++k)
                    for (int e = 0; e < 3; ++e) ic[3 * k + e] = mesh.triangles[k][size_t(e)] + base;
            }
        }
        rtcCommitGeometry(geom);
        const unsigned gid = rtcAttachGeometry(scene_, geom);
        rtcReleaseGeometry(geom);
        if (geoms_.size() <= gid) geoms_.resize(gid + 1);
        geoms_[gid] = info;
    }
    rtcCommitScene(scene_);
    if (rtcGetDeviceError(device_) != RTC_ERROR_NONE) throw RenderError("Embree: bare scene build failed");

    // Directions of the pixel centers, as the default projection's inverse at z = 1
    // gives them: for a central projection every eye point of the pixel is a
    // multiple of it.
    const Projection& proj = rs.projections.at(0).model;
    if (!proj.raysAreStraight() || !proj.nConstant() || proj.n[0] != -1.0 || !proj.centerConstant() ||
        proj.C[0] != Vec2(0.0))
        throw RenderError("bare Embree loop: the default projection must be central (n = -1, C = 0)");
    dirs_.resize(size_t(rs.width) * rs.height, Vec3(0.0));
    for (int j = 0; j < rs.height; ++j)
        for (int i = 0; i < rs.width; ++i) {
            const Inverse inv =
                proj.inverse(rs.window.screenPoint(i + 0.5, j + 0.5, rs.width, rs.height), 1.0);
            dirs_[size_t(j) * rs.width + i] = inv.ok() ? inv.p : Vec3(0.0);
        }
}

BareEmbreeScene::~BareEmbreeScene() {
    if (scene_) rtcReleaseScene(scene_);
    if (device_) rtcReleaseDevice(device_);
}

size_t BareEmbreeScene::memoryBytes() const { return memory_->load(); }

bool BareEmbreeScene::nativePacket16() const {
    return rtcGetDeviceProperty(device_, RTC_DEVICE_PROPERTY_NATIVE_RAY16_SUPPORTED) != 0;
}

BareTrace BareEmbreeScene::trace(int packet, double z0, double z1, bool keepIds, RTCScene over) const {
    const RTCScene target = over ? over : scene_;
    if (over) keepIds = false;
    const int W = rs_.width, H = rs_.height;
    const int tilesX = (W + kTile - 1) / kTile, tilesY = (H + kTile - 1) / kTile;
    BareTrace out;
    if (keepIds) out.ids.assign(size_t(W) * H, -1);
    std::vector<long> tileHits(size_t(tilesX) * tilesY, 0);
    const float tnear = float(z0), tfar = float(z1);
    auto record = [&](int i, int j, unsigned geomID, unsigned primID, long& hits) {
        if (geomID == RTC_INVALID_GEOMETRY_ID) return;
        ++hits;
        if (!keepIds) return;
        const GeomInfo& g = geoms_[geomID];
        const long inst = g.sphere ? long(primID) : long(primID) / std::max(1L, g.trianglesPerCopy);
        out.ids[size_t(j) * W + i] = int64_t(g.objectId) * (int64_t(1) << 32) + inst;
    };

    auto runPackets = [&](auto tag) {
        using P = decltype(tag);
        constexpr int N = P::w * P::h;
        tbb::parallel_for(0, tilesX * tilesY, [&](int tile) {
            const int tx = tile % tilesX, ty = tile / tilesX;
            long hits = 0;
            RTCIntersectContext ctx;
            rtcInitIntersectContext(&ctx);
            ctx.flags = RTC_INTERSECT_CONTEXT_FLAG_COHERENT;
            alignas(64) typename P::Type rh;
            alignas(64) int valid[N];
            for (int by = ty * kTile; by < std::min(H, (ty + 1) * kTile); by += P::h)
                for (int bx = tx * kTile; bx < std::min(W, (tx + 1) * kTile); bx += P::w) {
                    for (int k = 0; k < N; ++k) {
                        const int i = bx + k % P::w, j = by + k / P::w;
                        const bool in = i < W && j < H;
                        valid[k] = in ? -1 : 0;
                        const Vec3 d = in ? dirs_[size_t(j) * W + i] : Vec3(0, 0, 1);
                        setLane(rh, k, d, tnear, tfar);
                    }
                    P::intersect(valid, target, &ctx, &rh);
                    for (int k = 0; k < N; ++k)
                        if (valid[k]) record(bx + k % P::w, by + k / P::w, rh.hit.geomID[k], rh.hit.primID[k], hits);
                }
            tileHits[size_t(tile)] = hits;
        });
    };

    const auto start = std::chrono::steady_clock::now();
    if (packet == 16) runPackets(Packet<16>{});
    else if (packet == 8) runPackets(Packet<8>{});
    else if (packet == 4) runPackets(Packet<4>{});
    else {
        tbb::parallel_for(0, tilesX * tilesY, [&](int tile) {
            const int tx = tile % tilesX, ty = tile / tilesX;
            long hits = 0;
            RTCIntersectContext ctx;
            rtcInitIntersectContext(&ctx);
            for (int j = ty * kTile; j < std::min(H, (ty + 1) * kTile); ++j)
                for (int i = tx * kTile; i < std::min(W, (tx + 1) * kTile); ++i) {
                    const Vec3 d = dirs_[size_t(j) * W + i];
                    RTCRayHit rh;
                    rh.ray.org_x = rh.ray.org_y = rh.ray.org_z = 0.0f;
                    rh.ray.dir_x = float(d.x), rh.ray.dir_y = float(d.y), rh.ray.dir_z = float(d.z);
                    rh.ray.tnear = tnear, rh.ray.tfar = tfar, rh.ray.time = 0.0f;
                    rh.ray.mask = 0xFFFFFFFFu, rh.ray.id = 0, rh.ray.flags = 0;
                    rh.hit.geomID = RTC_INVALID_GEOMETRY_ID;
                    rh.hit.instID[0] = RTC_INVALID_GEOMETRY_ID;
                    rtcIntersect1(target, &ctx, &rh);
                    record(i, j, rh.hit.geomID, rh.hit.primID, hits);
                }
            tileHits[size_t(tile)] = hits;
        });
    }
    out.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    out.rays = long(W) * H;
    for (long h : tileHits) out.hits += h;
    return out;
}

BareTrace traceBareGBuffer(const ResolvedScene& rs, const EmbreeScene& scene, double z0, double z1,
                           Image& out) {
    const int W = rs.width, H = rs.height;
    const Projection& proj = rs.projections.at(0).model;
    if (!proj.raysAreStraight() || !proj.nConstant() || proj.n[0] != -1.0 || !proj.centerConstant() ||
        proj.C[0] != Vec2(0.0) || !std::holds_alternative<PlaneSurface>(proj.surface))
        throw RenderError("bare G-buffer loop: the default projection must be central (n = -1, C = 0) on a plane");
    out = Image(W, H);
    // On a plane T at one depth is a scaling shared by every ray: its terms once
    // (at z = 1, where each pixel's direction is taken), as cezanne's near ends.
    const Projection::PlaneTerms terms = proj.planeTerms(1.0);
    const PixelMetric metric(rs.window, W, H);
    const Shader shader(rs, nullptr);  // its background only
    const Vec3 background = shader.background();
    const int tilesX = (W + kTile - 1) / kTile, tilesY = (H + kTile - 1) / kTile;
    std::vector<long> tileHits(size_t(tilesX) * tilesY, 0);
    const float tnear = float(z0), tfar = float(z1);
    const RTCScene target = scene.subsetScene(0);
    using P = Packet<16>;
    constexpr int N = P::w * P::h;
    const auto start = std::chrono::steady_clock::now();
    tbb::parallel_for(0, tilesX * tilesY, [&](int tile) {
        const int tx = tile % tilesX, ty = tile / tilesX;
        long hits = 0;
        RTCIntersectContext ctx;
        rtcInitIntersectContext(&ctx);
        ctx.flags = RTC_INTERSECT_CONTEXT_FLAG_COHERENT;
        alignas(64) P::Type rh;
        alignas(64) int valid[N];
        Vec2 X[N];
        Vec3 dir[N];
        for (int by = ty * kTile; by < std::min(H, (ty + 1) * kTile); by += P::h)
            for (int bx = tx * kTile; bx < std::min(W, (tx + 1) * kTile); bx += P::w) {
                for (int k = 0; k < N; ++k) {
                    const int i = bx + k % P::w, j = by + k / P::w;
                    const bool in = i < W && j < H;
                    // cezanne's sample at the pixel center, and its ray (z = 1 on it)
                    X[k] = metric.screenPoint(i + 0.5, j + 0.5);
                    valid[k] = in ? -1 : 0;
                    dir[k] = in ? proj.planeInverse(terms, X[k], 1.0) : Vec3(0, 0, 1);
                    setLane(rh, k, dir[k], tnear, tfar);
                }
                P::intersect(valid, target, &ctx, &rh);
                for (int k = 0; k < N; ++k) {
                    const int i = bx + k % P::w, j = by + k / P::w;
                    if (i >= W || j >= H) continue;
                    Pixel& px = out.pixels[size_t(j) * W + i];
                    // One lane as a single ray, for EmbreeScene's own decode.
                    RTCRayHit one;
                    one.ray.tfar = rh.ray.tfar[k];
                    one.hit.geomID = valid[k] ? rh.hit.geomID[k] : RTC_INVALID_GEOMETRY_ID;
                    one.hit.primID = rh.hit.primID[k];
                    one.hit.instID[0] = rh.hit.instID[0][k];
                    one.hit.u = rh.hit.u[k], one.hit.v = rh.hit.v[k];
                    one.hit.Ng_x = rh.hit.Ng_x[k], one.hit.Ng_y = rh.hit.Ng_y[k], one.hit.Ng_z = rh.hit.Ng_z[k];
                    SegmentHit hit;
                    const bool h = scene.decode(0, one, hit);
                    PixelSamples samples;
                    samples.add(0, Vec2(0.5), h ? Vec3(1.0) : background, h);
                    samples.writeColor(px, 1);
                    px.flags = 0.0f;
                    if (!h) continue;
                    ++hits;
                    const Vec3 p = double(hit.t) * dir[k];
                    // T is the same at every point of a straight warped ray: the
                    // residual of the hit is that of its direction's point.
                    writeGBuffer(px, rs.camera,
                                 {p, hit.normal, glm::normalize(dir[k]), hit.objectId, hit.instanceId, 0,
                                  metric.pixels(proj.planeForward(terms, dir[k]) - X[k])});
                }
            }
        tileHits[size_t(tile)] = hits;
    });
    BareTrace t;
    t.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    t.rays = long(W) * H;
    for (long h : tileHits) t.hits += h;
    return t;
}

BareTrace traceThroughEmbreeScene(const ResolvedScene& rs, const EmbreeScene& scene, double z0,
                                  double z1) {
    const int W = rs.width, H = rs.height;
    const Projection& proj = rs.projections.at(0).model;
    const int tilesX = (W + kTile - 1) / kTile, tilesY = (H + kTile - 1) / kTile;
    std::vector<long> tileHits(size_t(tilesX) * tilesY, 0);
    BareTrace out;
    const auto start = std::chrono::steady_clock::now();
    tbb::parallel_for(0, tilesX * tilesY, [&](int tile) {
        const int tx = tile % tilesX, ty = tile / tilesX;
        long hits = 0;
        for (int j = ty * kTile; j < std::min(H, (ty + 1) * kTile); ++j)
            for (int i = tx * kTile; i < std::min(W, (tx + 1) * kTile); ++i) {
                // The same chord cezanne traces for a straight ray: from depth z0 to z1.
                const Vec2 X = rs.window.screenPoint(i + 0.5, j + 0.5, W, H);
                const Inverse a = proj.inverse(X, z0), b = proj.inverse(X, z1);
                if (!a.ok() || !b.ok()) continue;
                SegmentHit hit;
                if (scene.intersect(0, a.p, b.p - a.p, 0.0f, 1.0f + 1e-5f, hit)) ++hits;
            }
        tileHits[size_t(tile)] = hits;
    });
    out.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    out.rays = long(W) * H;
    for (long h : tileHits) out.hits += h;
    return out;
}

}  // namespace cz
