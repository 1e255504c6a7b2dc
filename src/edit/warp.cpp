// The warped scene: tessellation through T, and its PLY and OBJ files.
#include "cezanne/edit/warp.h"
#include "cezanne/common/output_files.h"

#include "cezanne/common/error.h"
#include "cezanne/raster/tessellate.h"

#include <tbb/parallel_for.h>

#include <atomic>
#include <cstdio>
#include <fstream>
#include <sstream>
#include <unistd.h>

namespace cz {

namespace fs = std::filesystem;

Vec3 warpPoint(const ResolvedProjection& rp, const Vec3& eyePoint) {
    // ScreenMap::pixel without the last step to pixels: one T, one placement.
    const Vec2 X = rp.placement.apply(rp.model.forward(eyePoint));
    return {X.x, X.y, eyePoint.z};
}

std::vector<WarpedPiece> warpScene(const ResolvedScene& rs, double tol) {
    const Scene& sc = *rs.scene;
    std::vector<WarpedPiece> pieces;
    for (int id = 0; id < int(sc.objects.size()); ++id)
        for (int copy = 0; copy < sc.objects[size_t(id)].instances(); ++copy) {
            WarpedPiece piece;
            piece.objectId = id, piece.instanceId = copy, piece.projection = sc.objects[size_t(id)].projection;
            pieces.push_back(std::move(piece));
        }
    TessellationSettings ts;
    ts.tol = tol;
    ts.nearClip = rs.nearClip;
    tbb::parallel_for(size_t(0), pieces.size(), [&](size_t k) {
        WarpedPiece& piece = pieces[k];
        const ResolvedProjection& rp = rs.projections[size_t(piece.projection)];
        const ScreenMap map{&rp.model, rp.placement, rs.window, rs.width, rs.height};
        const BaseMesh base = eyeSpaceMesh(sc.objects[size_t(piece.objectId)], piece.instanceId, rs.camera);
        const Tessellation mesh = tessellate(base, map, ts);
        std::vector<uint32_t> remap(mesh.vertices.size(), UINT32_MAX);
        for (const RasterTriangle& t : mesh.triangles) {
            std::array<uint32_t, 3> out{};
            for (int c = 0; c < 3; ++c) {
                uint32_t& r = remap[t.v[size_t(c)]];
                if (r == UINT32_MAX) {
                    r = uint32_t(piece.vertices.size());
                    piece.vertices.push_back(warpPoint(rp, mesh.vertices[t.v[size_t(c)]].p));
                }
                out[size_t(c)] = r;
            }
            piece.triangles.push_back(out);
        }
    });
    return pieces;
}


namespace {

// Shortest text that reads back to the same double.
void put(std::ostringstream& out, double v) {
    char buf[32];
    std::snprintf(buf, sizeof buf, "%.17g", v);
    out << buf;
}

}  // namespace

void writeWarpedPly(const fs::path& path, const ResolvedScene& rs, const std::vector<WarpedPiece>& pieces) {
    size_t nv = 0, nf = 0;
    for (const WarpedPiece& p : pieces) nv += p.vertices.size(), nf += p.triangles.size();
    std::ostringstream out;
    out << "ply\nformat ascii 1.0\n";
    out << "comment cezanne warp: x y = screen point of T, z = eye depth\n";
    for (size_t o = 0; o < rs.scene->objects.size(); ++o)
        out << "comment objectId " << o << " " << rs.scene->objects[o].name << "\n";
    out << "element vertex " << nv << "\nproperty double x\nproperty double y\nproperty double z\n"
        << "property int objectId\nproperty int instanceId\nproperty int projectionId\n"
        << "element face " << nf << "\nproperty list uchar int vertex_indices\nend_header\n";
    for (const WarpedPiece& p : pieces)
        for (const Vec3& v : p.vertices) {
            put(out, v.x), out << ' ', put(out, v.y), out << ' ', put(out, v.z);
            out << ' ' << p.objectId << ' ' << p.instanceId << ' ' << p.projection << '\n';
        }
    size_t base = 0;
    for (const WarpedPiece& p : pieces) {
        for (const auto& t : p.triangles)
            out << "3 " << base + t[0] << ' ' << base + t[1] << ' ' << base + t[2] << '\n';
        base += p.vertices.size();
    }
    writeFileAtomic(path, out.str());
}

void writeWarpedObj(const fs::path& path, const ResolvedScene& rs, const std::vector<WarpedPiece>& pieces) {
    std::ostringstream out;
    out << "# cezanne warp: x y = screen point of T, z = eye depth\n";
    size_t base = 1;  // OBJ indices are 1-based
    for (const WarpedPiece& p : pieces) {
        const Object& obj = rs.scene->objects[size_t(p.objectId)];
        std::string name = obj.name.empty() ? "object" + std::to_string(p.objectId) : obj.name;
        for (char& c : name)
            if (c == ' ' || c == '\t') c = '_';
        out << "o " << name << "\n";
        out << "g " << name << " objectId_" << p.objectId << " instance_" << p.instanceId
            << " projection_" << p.projection << "\n";
        for (const Vec3& v : p.vertices) {
            out << "v ";
            put(out, v.x), out << ' ', put(out, v.y), out << ' ', put(out, v.z);
            out << '\n';
        }
        for (const auto& t : p.triangles)
            out << "f " << base + t[0] << ' ' << base + t[1] << ' ' << base + t[2] << '\n';
        base += p.vertices.size();
    }
    writeFileAtomic(path, out.str());
}

}  // namespace cz
