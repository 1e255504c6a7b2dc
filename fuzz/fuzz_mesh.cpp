// libFuzzer harness: mesh bytes through loadMeshMemory, the assimp path a scene's
// `file` key takes. Built once per format (CZ_MESH_HINT "obj" or "ply").
#include "cezanne/scene/mesh_file.h"

#include <cstddef>
#include <cstdint>

#ifndef CZ_MESH_HINT
#define CZ_MESH_HINT "obj"
#endif

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
    if (size == 0) return 0;  // assimp refuses an empty buffer by assertion
    try {
        const cz::TriangleMesh mesh = cz::loadMeshMemory(data, size, CZ_MESH_HINT, "fuzz." CZ_MESH_HINT,
                                                         cz::SourceLoc{"fuzz.toml", 1}, "object[0].file");
        // Every index must name a vertex: the renderer trusts them.
        for (const auto& t : mesh.triangles)
            for (uint32_t v : t)
                if (v >= mesh.positions.size()) __builtin_trap();
    } catch (const cz::InputError&) {
    }
    return 0;
}
