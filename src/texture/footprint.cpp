// Surface UVs at a hit and the pixel footprint along the warped ray (docs/textures.md).
#include "cezanne/texture/footprint.h"

#include <algorithm>
#include <cmath>

namespace cz {
namespace {

// x = a e1 + b e2 with x . e1 = r1 and x . e2 = r2, x in the plane of e1, e2;
// false where they are parallel.
bool solveInPlane(const Vec3& e1, const Vec3& e2, double r1, double r2, double* a, double* b) {
    const double g11 = glm::dot(e1, e1), g12 = glm::dot(e1, e2), g22 = glm::dot(e2, e2);
    const double det = g11 * g22 - g12 * g12;
    if (!(std::abs(det) > 1e-300) || !(det > 1e-14 * g11 * g22)) return false;
    *a = (g22 * r1 - g12 * r2) / det;
    *b = (g11 * r2 - g12 * r1) / det;
    return true;
}

}  // namespace

bool parseFootprintMode(const std::string& name, FootprintMode* mode) {
    if (name == "true") *mode = FootprintMode::True;
    else if (name == "pinhole") *mode = FootprintMode::Pinhole;
    else if (name == "none") *mode = FootprintMode::None;
    else return false;
    return true;
}

SurfaceUv meshUv(const TriangleMesh& mesh, uint32_t tri, double b1, double b2, const CameraFrame& camera) {
    SurfaceUv out;
    if (mesh.uvs.size() != mesh.positions.size() || tri >= mesh.triangles.size()) return out;
    const auto& t = mesh.triangles[tri];
    const Vec2 uv0 = mesh.uvs[t[0]], uv1 = mesh.uvs[t[1]], uv2 = mesh.uvs[t[2]];
    out.uv = (1.0 - b1 - b2) * uv0 + b1 * uv1 + b2 * uv2;
    // uv is affine on the triangle: its gradient in the triangle's plane meets the
    // UV differences along the two edges.
    const Vec3 e1 = camera.directionToEye(mesh.positions[t[1]] - mesh.positions[t[0]]);
    const Vec3 e2 = camera.directionToEye(mesh.positions[t[2]] - mesh.positions[t[0]]);
    const Vec2 d1 = uv1 - uv0, d2 = uv2 - uv0;
    double a, b;
    if (solveInPlane(e1, e2, d1.x, d2.x, &a, &b)) out.gradU = a * e1 + b * e2;
    if (solveInPlane(e1, e2, d1.y, d2.y, &a, &b)) out.gradV = a * e1 + b * e2;
    return out;
}

SurfaceUv sphereUv(const Vec3& eyeNormal, double radius, const CameraFrame& camera) {
    SurfaceUv out;
    const Vec3 w = camera.directionToWorld(eyeNormal);
    const double phi = std::atan2(-w.z, w.x);
    const double theta = std::acos(std::clamp(w.y, -1.0, 1.0));
    double u = phi / (2.0 * kPi);
    if (u < 0.0) u += 1.0;
    out.uv = Vec2(u, 1.0 - theta / kPi);
    const double st = std::sin(theta), ct = std::cos(theta), sp = std::sin(phi), cp = std::cos(phi);
    // dp/dphi = r sin(theta) e_phi, dp/dtheta = r e_theta.
    const Vec3 ePhi(-sp, 0.0, -cp), eTheta(ct * cp, -st, -ct * sp);
    if (st > 1e-12 && radius > 0.0) out.gradU = camera.directionToEye(ePhi / (2.0 * kPi * radius * st));
    if (radius > 0.0) out.gradV = camera.directionToEye(-eTheta / (kPi * radius));
    return out;
}

SurfaceUv hitUv(const ResolvedScene& rs, const SegmentHit& hit) {
    if (hit.objectId < 0) return {};
    const Object& obj = rs.scene->objects[size_t(hit.objectId)];
    if (const auto* s = std::get_if<Sphere>(&obj.geometry)) return sphereUv(hit.normal, s->radius, rs.camera);
    return meshUv(std::get<TriangleMesh>(obj.geometry), hit.primId, hit.u, hit.v, rs.camera);
}

SurfaceUv pointUv(const ResolvedScene& rs, int objectId, int instanceId, uint32_t tri, const Vec3& p,
                  const Vec3& eyeNormal) {
    if (objectId < 0) return {};
    const Object& obj = rs.scene->objects[size_t(objectId)];
    if (const auto* s = std::get_if<Sphere>(&obj.geometry)) return sphereUv(eyeNormal, s->radius, rs.camera);
    const TriangleMesh& mesh = std::get<TriangleMesh>(obj.geometry);
    if (tri >= mesh.triangles.size()) return {};
    const auto& t = mesh.triangles[tri];
    const Vec3 offset = obj.instanceOffset(instanceId);
    const Vec3 p0 = rs.camera.toEye(mesh.positions[t[0]] + offset);
    const Vec3 e1 = rs.camera.toEye(mesh.positions[t[1]] + offset) - p0;
    const Vec3 e2 = rs.camera.toEye(mesh.positions[t[2]] + offset) - p0;
    const Vec3 d = p - p0;
    double b1 = 0.0, b2 = 0.0;
    solveInPlane(e1, e2, glm::dot(d, e1), glm::dot(d, e2), &b1, &b2);
    return meshUv(mesh, tri, b1, b2, rs.camera);
}

std::array<Vec3, 2> pixelGradient(const Projection& model, const Similarity& placement,
                                  const PixelMetric& metric, const Vec3& p) {
    const Vec2 s = model.skew(p);
    const Mat2 J = model.jacobian(s, p.z);
    // dT/dz with s held: n(z) and C(z) change with depth (a central difference of
    // T itself; s = skew(p) is kept by unskew).
    const double h = 1e-5 * std::max(std::abs(p.z), 1e-12);
    const double za = std::max(p.z - h, 0.5 * p.z), zb = p.z + h;
    const Vec2 dTdz = (model.forward(model.unskew(s, zb)) - model.forward(model.unskew(s, za))) / (zb - za);
    // ds/dp = [I | -(Kx, Ky) / Kz].
    const Vec2 dsdz(-model.K.x / model.K.z, -model.K.y / model.K.z);
    // Subset screen -> default screen (the placement) -> pixels (y down).
    const Mat2 toPixels = Mat2(metric.scale.x, 0.0, 0.0, -metric.scale.y) * (placement.k * placement.R);
    const Vec2 cx = toPixels * (J * Vec2(1.0, 0.0));
    const Vec2 cy = toPixels * (J * Vec2(0.0, 1.0));
    const Vec2 cz = toPixels * (J * dsdz + dTdz);
    return {Vec3(cx.x, cy.x, cz.x), Vec3(cx.y, cy.y, cz.y)};
}

void pointDerivatives(const std::array<Vec3, 2>& gradient, const Vec3& normal, Vec3* dpdx, Vec3* dpdy) {
    *dpdx = *dpdy = Vec3(0.0);
    const double len = glm::length(normal);
    if (!(len > 0.0)) return;
    const Vec3 n = normal / len;
    const Vec3 axis = std::abs(n.x) < 0.6 ? Vec3(1, 0, 0) : Vec3(0, 1, 0);
    const Vec3 t1 = glm::normalize(glm::cross(n, axis)), t2 = glm::cross(n, t1);
    // M = d pixel / d (a, b) for p + a t1 + b t2; its inverse maps pixels back.
    const double a = glm::dot(gradient[0], t1), b = glm::dot(gradient[0], t2);
    const double c = glm::dot(gradient[1], t1), d = glm::dot(gradient[1], t2);
    const double det = a * d - b * c;
    const double scale = std::max({std::abs(a), std::abs(b), std::abs(c), std::abs(d)});
    if (!std::isfinite(det) || !(std::abs(det) > 1e-12 * scale * scale)) return;  // edge-on
    const Vec3 x = (d * t1 - c * t2) / det, y = (-b * t1 + a * t2) / det;
    if (!isFinite(x) || !isFinite(y)) return;
    *dpdx = x, *dpdy = y;
}

Footprints::Footprints(const ResolvedScene& rs, FootprintMode mode)
    : rs_(rs), mode_(mode), metric_(rs.window, rs.width, rs.height) {
    // The pinhole camera of the scene's field of view: the perspective preset.
    const double L = rs.camera.lookAtDepth;
    pinhole_.n = {-1.0, -1.0, -1.0, -1.0};
    pinhole_.surface = PlaneSurface{L};
    pinhole_.zNear = rs.zNear, pinhole_.zFar = rs.zFar;
    pinholeMetric_ = PixelMetric(surfaceWindow(pinhole_.surface, rs.camera.halfA, rs.camera.halfB, rs.width, rs.height),
                                 rs.width, rs.height);
    const Scene& sc = *rs.scene;
    textured_.assign(sc.objects.size(), 0);
    for (size_t k = 0; k < sc.objects.size(); ++k) {
        const int m = sc.objects[k].material;
        textured_[k] = m >= 0 && !sc.materials[size_t(m)].texture.empty();
    }
}

void Footprints::fill(ShadePoint& sp, const SurfaceUv& su, int projection) const {
    const int m = rs_.scene->objects[size_t(sp.objectId)].material;
    const Vec2 scale = m >= 0 ? rs_.scene->materials[size_t(m)].uvScale : Vec2(1.0);
    sp.uv = su.uv * scale;
    sp.dpdx = sp.dpdy = Vec3(0.0);
    sp.duvdx = sp.duvdy = Vec2(0.0);
    if (mode_ == FootprintMode::None) return;
    const std::array<Vec3, 2> g =
        mode_ == FootprintMode::True
            ? pixelGradient(rs_.projections[size_t(projection)].model, rs_.projections[size_t(projection)].placement,
                            metric_, sp.p)
            : pixelGradient(pinhole_, Similarity{}, pinholeMetric_, sp.p);
    pointDerivatives(g, sp.normal, &sp.dpdx, &sp.dpdy);
    sp.duvdx = Vec2(glm::dot(su.gradU, sp.dpdx), glm::dot(su.gradV, sp.dpdx)) * scale;
    sp.duvdy = Vec2(glm::dot(su.gradU, sp.dpdy), glm::dot(su.gradV, sp.dpdy)) * scale;
    if (!isFinite(sp.duvdx) || !isFinite(sp.duvdy)) sp.duvdx = sp.duvdy = Vec2(0.0);
}

}  // namespace cz
