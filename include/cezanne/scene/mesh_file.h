// Loads a mesh file (OBJ, PLY, glTF/GLB and whatever else assimp reads) into one
// triangle mesh in the file's own coordinates, node transforms applied (SPEC 9, mesh).
#pragma once

#include "cezanne/common/error.h"
#include "cezanne/scene/scene.h"

#include <filesystem>
#include <string>

namespace cz {

// Every mesh of the file is merged into one TriangleMesh with one normal per vertex.
// A missing, unreadable, unloadable or empty file, or a vertex that is NaN or inf,
// is an InputError reported at `loc` under `key` (the scene's `file` key).
TriangleMesh loadMeshFile(const std::filesystem::path& file, const SourceLoc& loc,
                          const std::string& key);

}  // namespace cz
