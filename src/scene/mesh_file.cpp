// Mesh files through assimp: every mesh of the file, node transforms applied,
// merged into one triangle mesh with smooth normals.
#include "cezanne/scene/mesh_file.h"

#include <assimp/Importer.hpp>
#include <assimp/postprocess.h>
#include <assimp/scene.h>

#include <fstream>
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

}  // namespace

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
    if (!std::ifstream(file, std::ios::binary).good()) {
        throw InputError(loc, key, "expected a readable mesh file, '" + name + "' cannot be read");
    }

    Assimp::Importer importer;
    // Points and lines carry no surface: let assimp drop them.
    importer.SetPropertyInteger(AI_CONFIG_PP_SBP_REMOVE, aiPrimitiveType_POINT | aiPrimitiveType_LINE);
    // Pre-transforming joins meshes of one material unless told to keep them.
    if (groups) importer.SetPropertyBool(AI_CONFIG_PP_PTV_KEEP_HIERARCHY, true);
    const unsigned flags = aiProcess_Triangulate | aiProcess_JoinIdenticalVertices |
                           aiProcess_GenSmoothNormals | aiProcess_PreTransformVertices |
                           aiProcess_SortByPType;
    const aiScene* scene = importer.ReadFile(name, flags);
    if (scene == nullptr || (scene->mFlags & AI_SCENE_FLAGS_INCOMPLETE) != 0) {
        throw InputError(loc, key, "expected a mesh file assimp can load (OBJ, PLY, glTF), '" +
                                       name + "' failed: " + importer.GetErrorString());
    }

    TriangleMesh mesh;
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
    return mesh;
}

}  // namespace cz
