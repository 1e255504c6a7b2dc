// The warped scene (the thesis's transform window): every object copy's
// tessellation (the rasterizer's) mapped through its projection's T and
// placement, with eye depth kept as the third axis; and writing it as PLY or OBJ.
#pragma once

#include "cezanne/scene/resolve.h"

#include <array>
#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

namespace cz {

// One object copy in warped space: (x', y') the screen point of T (after the
// subset's placement, in the default projection's screen units), z its eye depth.
struct WarpedPiece {
    int objectId = 0, instanceId = 0, projection = 0;
    std::vector<Vec3> vertices;
    std::vector<std::array<uint32_t, 3>> triangles;  // on the principal sheet only
};

// The point of warped space an eye point of subset `rp` goes to: the same T and
// placement as the rasterizer's ScreenMap, the depth kept.
Vec3 warpPoint(const ResolvedProjection& rp, const Vec3& eyePoint);

// Tessellates every object copy of `rs` at its resolution within `tol` pixels
// (raster/tessellate.h) and maps its vertices through warpPoint. Unused vertices
// (off the sheet) are dropped. Deterministic.
std::vector<WarpedPiece> warpScene(const ResolvedScene& rs, double tol);

// Binary-free text formats, so that any viewer opens them: PLY with per-vertex
// objectId, instanceId and projectionId; OBJ with one group per object copy
// named after the object. Written through a temporary and a rename.
void writeWarpedPly(const std::filesystem::path& path, const ResolvedScene& rs,
                    const std::vector<WarpedPiece>& pieces);
void writeWarpedObj(const std::filesystem::path& path, const ResolvedScene& rs,
                    const std::vector<WarpedPiece>& pieces);

}  // namespace cz
