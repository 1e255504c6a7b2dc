// cezanne's own PLY reader: the header and every value checked, nothing allocated
// that the file's bytes do not hold (docs/limits.md, meshes).
#pragma once

#include <cstdint>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

namespace cz {

// What a PLY file holds that a mesh uses. Faces index `positions` (every index is
// checked against it); faces of fewer than 3 vertices are left out.
struct PlyMesh {
    std::vector<float> positions;   // x y z per vertex, all finite
    std::vector<float> normals;     // nx ny nz per vertex, or empty when the file has none
    std::vector<float> uvs;         // u v per vertex, or empty
    std::vector<uint32_t> faceStart;  // face f is indices[faceStart[f] .. faceStart[f + 1])
    std::vector<uint32_t> indices;
};

// Why a PLY file was refused: one line, without the file's name.
class PlyError : public std::runtime_error {
public:
    using std::runtime_error::runtime_error;
};

// Whether bytes starting with `head` are to be read as PLY: a file named .ply
// (`named`), or one that starts with "ply" whatever its name.
bool looksLikePly(std::string_view head, bool named);

// Reads a whole PLY file (ascii, binary_little_endian or binary_big_endian). Throws
// PlyError.
PlyMesh readPly(std::string_view bytes);

}  // namespace cz
