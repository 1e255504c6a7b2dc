// Loads a mesh file (OBJ, PLY, glTF/GLB and whatever else assimp reads) into one
// triangle mesh in the file's own coordinates, node transforms applied (docs/outputs.md, mesh).
#pragma once

#include "cezanne/common/error.h"
#include "cezanne/scene/scene.h"

#include <filesystem>
#include <string>

namespace cz {

// The parts of a mesh file a triangle came from (OBJ groups and materials, as
// assimp names its meshes and their materials), for projection_groups.
struct MeshGroups {
    std::vector<std::string> names;      // per part: the assimp mesh's name (an OBJ group or object)
    std::vector<std::string> materials;  // per part: its material's name
    std::vector<uint32_t> part;          // per triangle: its part
};

// Every mesh of the file is merged into one TriangleMesh with one normal per vertex.
// With `groups`, meshes that share a material are kept apart and each triangle's
// part is recorded.
// A missing, unreadable, unloadable or empty file, or a vertex that is NaN or inf,
// is an InputError reported at `loc` under `key` (the scene's `file` key).
TriangleMesh loadMeshFile(const std::filesystem::path& file, const SourceLoc& loc,
                          const std::string& key, MeshGroups* groups = nullptr);

// The same from bytes in memory; `hint` is the format's extension ("obj", "ply"),
// `name` stands for the file in messages. A PLY header whose counts need more
// bytes than follow it is refused before anything is allocated for them.
TriangleMesh loadMeshMemory(const void* data, size_t size, const std::string& hint,
                            const std::string& name, const SourceLoc& loc, const std::string& key);

}  // namespace cz
