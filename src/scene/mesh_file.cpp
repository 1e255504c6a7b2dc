// Mesh files through assimp: every mesh of the file, node transforms applied,
// merged into one triangle mesh with smooth normals.
#include "cezanne/scene/mesh_file.h"

#include <assimp/Importer.hpp>
#include <assimp/postprocess.h>
#include <assimp/scene.h>

#include <algorithm>
#include <cctype>
#include <cstring>
#include <stdexcept>
#include <fstream>
#include <sstream>
#include <system_error>

namespace cz {

namespace {

// Area-weighted face normals for vertices whose normal is missing or degenerate
// (assimp leaves NaN where a vertex only touches zero-area triangles).
void repairNormals(TriangleMesh& mesh) {
    std::vector<bool> bad(mesh.positions.size(), false);
    bool any = false;
    for (size_t i = 0; i < mesh.normals.size(); ++i) {
        const Vec3& n = mesh.normals[i];
        if (!isFinite(n) || glm::length(n) < 1e-12) bad[i] = any = true;
    }
    if (!any) return;
    std::vector<Vec3> sum(mesh.positions.size(), Vec3(0.0));
    for (const auto& t : mesh.triangles) {
        const Vec3 a = mesh.positions[t[0]], b = mesh.positions[t[1]], c = mesh.positions[t[2]];
        const Vec3 fn = glm::cross(b - a, c - a);
        for (uint32_t v : t) sum[v] += fn;
    }
    for (size_t i = 0; i < mesh.normals.size(); ++i) {
        if (!bad[i]) continue;
        const double len = glm::length(sum[i]);
        mesh.normals[i] = len > 0.0 ? sum[i] / len : Vec3(0.0, 1.0, 0.0);
    }
}

// A PLY header's element counts against the bytes that follow it: a 200-byte file
// that declares 4e9 vertices made assimp reserve for them all (std::bad_alloc, or
// minutes and gigabytes before "File corrupted"). `head` is the file's start (at
// least its header), `totalBytes` the whole file's size. Returns the refusal, or "".
std::string plyCountRefusal(std::string_view head, double totalBytes, bool named) {
    // assimp takes a file for PLY by its name or by a "ply" at its start ("plyply\n..."
    // sent its reader into an endless loop: fuzz_ply), so both are held to the format.
    if (!named && head.substr(0, 3) != "ply") return "";
    if (head.substr(0, 4) != "ply\n" && head.substr(0, 5) != "ply\r\n")
        return "expected a PLY file to start with a line 'ply'";
    // The header is checked whole, line by line, before assimp reads it: a header cut
    // short inside a property line made assimp's binary reader crash (fuzz_ply).
    // end_header on a line of its own: glued to a property name ("...indicesend_header")
    // it sent assimp's ASCII reader into an endless loop (fuzz_ply).
    size_t end = std::string_view::npos;
    for (size_t at = head.find("\nend_header"); at != std::string_view::npos;
         at = head.find("\nend_header", at + 1)) {
        const size_t after = at + 11;
        if (after == head.size() || head[after] == '\n' ||
            (head[after] == '\r' && after + 1 < head.size() && head[after + 1] == '\n')) {
            end = at + 1;
            break;
        }
    }
    if (end == std::string_view::npos)
        return "expected a PLY header that ends in an 'end_header' line within its first " +
               std::to_string(head.size()) + " bytes";
    const size_t newline = head.find('\n', end);
    const size_t dataStart = newline == std::string_view::npos ? head.size() : newline + 1;
    const double dataBytes = totalBytes - double(dataStart);
    std::istringstream header{std::string(head.substr(0, end))};
    bool binary = false, haveFormat = false, haveElement = false;
    double minBytes = 0.0;                    // the least the elements can take
    double count = 0.0, perElement = 0.0;     // the element being declared
    auto sizeOf = [](const std::string& t) -> double {
        if (t == "char" || t == "uchar" || t == "int8" || t == "uint8") return 1;
        if (t == "short" || t == "ushort" || t == "int16" || t == "uint16") return 2;
        if (t == "int" || t == "uint" || t == "int32" || t == "uint32" || t == "float" ||
            t == "float32")
            return 4;
        if (t == "double" || t == "float64") return 8;
        return 0;  // not a PLY type
    };
    auto close = [&]() { minBytes += count * perElement; };
    std::string line;
    int lineNo = 0;
    std::getline(header, line);  // "ply"
    ++lineNo;
    while (std::getline(header, line)) {
        ++lineNo;
        if (!line.empty() && line.back() == '\r') line.pop_back();
        std::istringstream words(line);
        std::string w, extra;
        words >> w;
        const std::string where = "PLY header line " + std::to_string(lineNo) + ": ";
        if (w.empty() || w == "comment" || w == "obj_info") continue;
        if (w == "format") {
            words >> w;
            if (w != "ascii" && w != "binary_little_endian" && w != "binary_big_endian")
                return where + "expected format ascii | binary_little_endian | binary_big_endian";
            binary = w != "ascii";
            haveFormat = true;
        } else if (w == "element") {
            close();
            std::string name;
            words >> name >> count;
            if (!words || !(count >= 0.0) || (words >> extra))
                return where + "expected 'element NAME COUNT'";
            perElement = 0.0;
            haveElement = true;
        } else if (w == "property") {
            if (!haveElement) return where + "a property before any element";
            std::string type, name;
            words >> type;
            double size = 0.0;
            if (type == "list") {
                std::string countType, itemType;
                words >> countType >> itemType;
                size = sizeOf(countType);
                if (size == 0.0 || sizeOf(itemType) == 0.0)
                    return where + "expected 'property list COUNT_TYPE ITEM_TYPE NAME' with PLY types";
            } else {
                size = sizeOf(type);
                if (size == 0.0) return where + "expected 'property TYPE NAME' with a PLY type";
            }
            words >> name;
            // One plain name and nothing after it: a garbled line made assimp allocate
            // 26 GB (fuzz_ply).
            const bool plain = !name.empty() && std::all_of(name.begin(), name.end(), [](char ch) {
                return std::isalnum(static_cast<unsigned char>(ch)) || ch == '_' || ch == '-' || ch == '.';
            });
            if (!words || !plain || (words >> extra))
                return where + "expected one property name (letters, digits, _) and nothing after it";
            // A list takes at least its count; a scalar its size, or "0 " in ASCII.
            perElement += binary ? size : 2.0;
        } else {
            return where + "expected format, element, property, comment or end_header";
        }
    }
    close();
    if (!haveFormat) return "expected a PLY header with a format line";
    if (minBytes <= dataBytes) return "";
    std::ostringstream msg;
    msg << "its header declares elements that need at least " << minBytes << " bytes, but "
        << dataBytes << " bytes follow it: expected counts that match the data";
    return msg.str();
}

// The merged triangle mesh of an assimp scene.
// With `groups`, each triangle's OBJ group (assimp's mesh name) and material too.
// The material of the first triangle mesh that has one: MTL Kd and map_Kd, glTF
// base colour and texture. Textures embedded in the file ("*0") are not read.
std::optional<TriangleMesh::FileMaterial> fileMaterial(const aiScene* scene, const std::filesystem::path& dir) {
    for (unsigned m = 0; m < scene->mNumMeshes; ++m) {
        const aiMesh* am = scene->mMeshes[m];
        if ((am->mPrimitiveTypes & aiPrimitiveType_TRIANGLE) == 0 || am->mMaterialIndex >= scene->mNumMaterials)
            continue;
        const aiMaterial* mat = scene->mMaterials[am->mMaterialIndex];
        TriangleMesh::FileMaterial fm;
        aiString name;
        mat->Get(AI_MATKEY_NAME, name);
        fm.name = name.C_Str();
        aiColor4D c;
        if (mat->Get(AI_MATKEY_BASE_COLOR, c) == AI_SUCCESS || mat->Get(AI_MATKEY_COLOR_DIFFUSE, c) == AI_SUCCESS) {
            const Vec3 col(c.r, c.g, c.b);
            if (isFinite(col) && col.r >= 0.0 && col.g >= 0.0 && col.b >= 0.0) fm.color = col;
        }
        aiString tex;
        if (mat->GetTexture(aiTextureType_BASE_COLOR, 0, &tex) == AI_SUCCESS ||
            mat->GetTexture(aiTextureType_DIFFUSE, 0, &tex) == AI_SUCCESS) {
            const std::string t = tex.C_Str();
            if (!t.empty() && t[0] != '*') {
                std::filesystem::path path(t);
                fm.texture = path.is_relative() ? dir / path : path;
            }
        }
        return fm;
    }
    return std::nullopt;
}

TriangleMesh convertScene(const aiScene* scene, const std::string& name, const SourceLoc& loc,
                          const std::string& key, MeshGroups* groups) {
    TriangleMesh mesh;
    bool anyUv = false;
    for (unsigned m = 0; m < scene->mNumMeshes; ++m) {
        const aiMesh* am = scene->mMeshes[m];
        if ((am->mPrimitiveTypes & aiPrimitiveType_TRIANGLE) != 0 && am->HasTextureCoords(0)) anyUv = true;
    }
    for (unsigned m = 0; m < scene->mNumMeshes; ++m) {
        const aiMesh* am = scene->mMeshes[m];
        if ((am->mPrimitiveTypes & aiPrimitiveType_TRIANGLE) == 0) continue;
        const uint32_t base = static_cast<uint32_t>(mesh.positions.size());
        const uint32_t part = groups ? uint32_t(groups->names.size()) : 0u;
        if (groups) {
            aiString material;
            if (am->mMaterialIndex < scene->mNumMaterials)
                scene->mMaterials[am->mMaterialIndex]->Get(AI_MATKEY_NAME, material);
            groups->names.emplace_back(am->mName.C_Str());
            groups->materials.emplace_back(material.C_Str());
        }
        for (unsigned v = 0; v < am->mNumVertices; ++v) {
            const aiVector3D& p = am->mVertices[v];
            const Vec3 pos(p.x, p.y, p.z);
            if (!isFinite(pos)) {
                throw InputError(loc, key, "expected finite vertex coordinates, '" + name +
                                           "' has NaN or inf (mesh " + std::to_string(m) +
                                           ", vertex " + std::to_string(v) + ")");
            }
            mesh.positions.push_back(pos);
            if (anyUv) {  // meshes without UVs among ones with them get (0, 0)
                Vec2 uv(0.0);
                if (am->HasTextureCoords(0)) uv = Vec2(am->mTextureCoords[0][v].x, am->mTextureCoords[0][v].y);
                mesh.uvs.push_back(isFinite(uv) ? uv : Vec2(0.0));
            }
            if (am->HasNormals()) {
                const aiVector3D& n = am->mNormals[v];
                mesh.normals.emplace_back(n.x, n.y, n.z);
            } else {
                mesh.normals.emplace_back(std::numeric_limits<double>::quiet_NaN());
            }
        }
        for (unsigned f = 0; f < am->mNumFaces; ++f) {
            const aiFace& face = am->mFaces[f];
            if (face.mNumIndices != 3) continue;
            mesh.triangles.push_back({base + face.mIndices[0], base + face.mIndices[1],
                                      base + face.mIndices[2]});
            if (groups) groups->part.push_back(part);
        }
    }
    if (mesh.triangles.empty()) {
        throw InputError(loc, key, "expected at least one triangle, '" + name + "' has none");
    }
    repairNormals(mesh);
    mesh.fileMaterial = fileMaterial(scene, std::filesystem::path(name).parent_path());
    return mesh;
}

constexpr unsigned kImportFlags = aiProcess_Triangulate | aiProcess_JoinIdenticalVertices |
                                  aiProcess_GenSmoothNormals | aiProcess_PreTransformVertices |
                                  aiProcess_SortByPType;

void configure(Assimp::Importer& importer, bool keepGroups) {
    // Points and lines carry no surface: let assimp drop them.
    importer.SetPropertyInteger(AI_CONFIG_PP_SBP_REMOVE, aiPrimitiveType_POINT | aiPrimitiveType_LINE);
    // Pre-transforming joins meshes of one material unless told to keep them.
    if (keepGroups) importer.SetPropertyBool(AI_CONFIG_PP_PTV_KEEP_HIERARCHY, true);
}

// What the importer read, checked before assimp's post-processing runs on it: a face
// index past the vertices would be read out of bounds there, and a mesh whose
// primitive types disagree with its faces trips an assertion that aborts the
// process (Debian's assimp keeps them; found by fuzz_ply). Fixes the primitive
// types; returns the refusal, or "".
std::string checkImported(aiScene* scene) {
    for (unsigned m = 0; m < scene->mNumMeshes; ++m) {
        aiMesh* am = scene->mMeshes[m];
        if (am == nullptr || (am->mNumVertices > 0 && am->mVertices == nullptr) ||
            (am->mNumFaces > 0 && am->mFaces == nullptr))
            return "mesh " + std::to_string(m) + " is incomplete";
        unsigned types = 0;
        for (unsigned f = 0; f < am->mNumFaces; ++f) {
            const aiFace& face = am->mFaces[f];
            if (face.mNumIndices == 0 || face.mIndices == nullptr)
                return "mesh " + std::to_string(m) + ", face " + std::to_string(f) + " has no vertices";
            for (unsigned k = 0; k < face.mNumIndices; ++k) {
                if (face.mIndices[k] >= am->mNumVertices)
                    return "mesh " + std::to_string(m) + ", face " + std::to_string(f) +
                           " names vertex " + std::to_string(face.mIndices[k]) + " of " +
                           std::to_string(am->mNumVertices);
            }
            types |= face.mNumIndices == 1   ? aiPrimitiveType_POINT
                     : face.mNumIndices == 2 ? aiPrimitiveType_LINE
                     : face.mNumIndices == 3 ? aiPrimitiveType_TRIANGLE
                                             : aiPrimitiveType_POLYGON;
        }
        am->mPrimitiveTypes = types;
    }
    return "";
}

// Checks the import, then post-processes it; the scene, or nullptr on failure.
const aiScene* postProcess(Assimp::Importer& importer) {
    aiScene* scene = const_cast<aiScene*>(importer.GetScene());
    if (scene == nullptr) return nullptr;
    const std::string why = checkImported(scene);
    if (!why.empty()) throw std::runtime_error(why);
    return importer.ApplyPostProcessing(kImportFlags);
}

// assimp's own failure in the scene's words; its std::bad_alloc means the file asked
// for more memory than there is.
[[noreturn]] void importFailed(const std::string& name, const SourceLoc& loc,
                               const std::string& key, const std::string& why) {
    if (why.find("bad_alloc") != std::string::npos)
        throw InputError(loc, key, "expected a mesh file that fits in memory, '" + name +
                                       "' asks for more than can be allocated");
    throw InputError(loc, key, "expected a mesh file assimp can load (OBJ, PLY, glTF), '" + name +
                                   "' failed: " + why);
}

// What the importer read (`scene`, null where it failed), checked, post-processed
// and converted; every failure as one InputError.
TriangleMesh finishImport(Assimp::Importer& importer, const aiScene* scene, const std::string& name,
                          const SourceLoc& loc, const std::string& key, MeshGroups* groups) {
    try {
        if (scene != nullptr) scene = postProcess(importer);
    } catch (const std::runtime_error& e) {
        importFailed(name, loc, key, e.what());
    }
    if (scene == nullptr || (scene->mFlags & AI_SCENE_FLAGS_INCOMPLETE) != 0)
        importFailed(name, loc, key, importer.GetErrorString());
    return convertScene(scene, name, loc, key, groups);
}

}  // namespace

TriangleMesh loadMeshMemory(const void* data, size_t size, const std::string& hint,
                            const std::string& name, const SourceLoc& loc, const std::string& key) {
    const std::string why =
        plyCountRefusal(std::string_view(static_cast<const char*>(data), size), double(size),
                        hint == "ply" || hint == "PLY");
    if (!why.empty()) throw InputError(loc, key, "'" + name + "': " + why);
    Assimp::Importer importer;
    configure(importer, false);
    // Read without post-processing, checked, then post-processed (postProcess).
    const aiScene* scene = importer.ReadFileFromMemory(data, size, 0, hint.c_str());
    return finishImport(importer, scene, name, loc, key, nullptr);
}

TriangleMesh loadMeshFile(const std::filesystem::path& file, const SourceLoc& loc,
                          const std::string& key, MeshGroups* groups) {
    const std::string name = file.string();
    std::error_code ec;
    if (!std::filesystem::exists(file, ec)) {
        throw InputError(loc, key, "expected an existing mesh file, '" + name + "' not found");
    }
    if (std::filesystem::is_directory(file, ec)) {
        throw InputError(loc, key, "expected a mesh file, '" + name + "' is a directory");
    }
    std::ifstream in(file, std::ios::binary);
    if (!in.good()) {
        throw InputError(loc, key, "expected a readable mesh file, '" + name + "' cannot be read");
    }
    // The PLY counts are checked on the header before assimp reserves for them.
    std::string head(64 << 10, '\0');
    in.read(head.data(), std::streamsize(head.size()));
    head.resize(size_t(in.gcount()));
    const auto total = std::filesystem::file_size(file, ec);
    std::string ext = file.extension().string();
    for (char& c : ext) c = char(std::tolower(static_cast<unsigned char>(c)));
    const std::string why = ec ? "" : plyCountRefusal(head, double(total), ext == ".ply");
    if (!why.empty()) throw InputError(loc, key, "'" + name + "': " + why);

    Assimp::Importer importer;
    configure(importer, groups != nullptr);
    const aiScene* scene = importer.ReadFile(name, 0);
    return finishImport(importer, scene, name, loc, key, groups);
}

}  // namespace cz
