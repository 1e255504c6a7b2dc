// Mesh files through assimp: every mesh of the file, node transforms applied,
// merged into one triangle mesh with smooth normals.
#include "cezanne/scene/mesh_file.h"

#include "cezanne/scene/ply_reader.h"

#include <assimp/BaseImporter.h>
#include <assimp/Importer.hpp>
#include <assimp/importerdesc.h>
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

// PLY files are read by cezanne's own reader (ply_reader.h): assimp's crashed, hung
// and over-allocated on malformed ones (fuzz_ply). What it read is handed to assimp as
// the scene of this loader, so that the checks, post-processing (triangulation,
// smooth normals) and conversion after it are the ones every mesh file gets.
class PlyMeshImporter final : public Assimp::BaseImporter {
public:
    static constexpr const char* kExtension = "czply";  // the hint that picks this loader
    explicit PlyMeshImporter(PlyMesh mesh) : mesh_(std::move(mesh)) {}
    bool CanRead(const std::string& file, Assimp::IOSystem*, bool) const override {
        return file.size() > 6 && file.compare(file.size() - 6, 6, ".czply") == 0;
    }
    const aiImporterDesc* GetInfo() const override {
        static const aiImporterDesc desc = {"cezanne PLY", "", "", "", 0, 0, 0, 0, 0, kExtension};
        return &desc;
    }

protected:
    void InternReadFile(const std::string&, aiScene* scene, Assimp::IOSystem*) override {
        auto* am = new aiMesh();
        scene->mNumMeshes = 1;
        scene->mMeshes = new aiMesh*[1]{am};
        scene->mNumMaterials = 1;
        scene->mMaterials = new aiMaterial*[1]{new aiMaterial()};
        const aiString materialName("DefaultMaterial");
        scene->mMaterials[0]->AddProperty(&materialName, AI_MATKEY_NAME);
        scene->mRootNode = new aiNode();
        scene->mRootNode->mNumMeshes = 1;
        scene->mRootNode->mMeshes = new unsigned[1]{0};
        const size_t nv = mesh_.positions.size() / 3;
        am->mNumVertices = unsigned(nv);
        am->mVertices = new aiVector3D[nv];
        for (size_t v = 0; v < nv; ++v)
            am->mVertices[v] = {mesh_.positions[3 * v], mesh_.positions[3 * v + 1], mesh_.positions[3 * v + 2]};
        if (!mesh_.normals.empty()) {
            am->mNormals = new aiVector3D[nv];
            for (size_t v = 0; v < nv; ++v)
                am->mNormals[v] = {mesh_.normals[3 * v], mesh_.normals[3 * v + 1], mesh_.normals[3 * v + 2]};
        }
        if (!mesh_.uvs.empty()) {
            am->mNumUVComponents[0] = 2;
            am->mTextureCoords[0] = new aiVector3D[nv];
            for (size_t v = 0; v < nv; ++v) am->mTextureCoords[0][v] = {mesh_.uvs[2 * v], mesh_.uvs[2 * v + 1], 0.0f};
        }
        const size_t nf = mesh_.faceStart.size() - 1;
        am->mNumFaces = unsigned(nf);
        am->mFaces = new aiFace[nf];
        for (size_t f = 0; f < nf; ++f) {
            const uint32_t* first = mesh_.indices.data() + mesh_.faceStart[f];
            aiFace& face = am->mFaces[f];
            face.mNumIndices = mesh_.faceStart[f + 1] - mesh_.faceStart[f];
            face.mIndices = new unsigned[face.mNumIndices];
            std::copy(first, first + face.mNumIndices, face.mIndices);
        }
        mesh_ = PlyMesh{};  // the copy in the scene is the one kept
    }

private:
    PlyMesh mesh_;
};

// Reads PLY `bytes` with cezanne's reader and makes the result `importer`'s scene
// (nullptr where assimp failed). A refusal is an InputError naming `name`.
const aiScene* importPly(Assimp::Importer& importer, std::string_view bytes, const std::string& name,
                         const SourceLoc& loc, const std::string& key) {
    PlyMesh mesh;
    try {
        mesh = readPly(bytes);
    } catch (const PlyError& e) {
        throw InputError(loc, key, "'" + name + "': " + e.what());
    }
    if (mesh.faceStart.size() < 2)
        throw InputError(loc, key, "expected at least one triangle, '" + name + "' has none");
    importer.RegisterLoader(new PlyMeshImporter(std::move(mesh)));  // the importer owns it
    static const char kNothing = 0;  // the loader has the mesh; assimp wants bytes
    return importer.ReadFileFromMemory(&kNothing, 1, 0, PlyMeshImporter::kExtension);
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

constexpr double kMaxTriangulationWork = 1e8;

// What the importer read, checked before assimp's post-processing runs on it: a face
// index past the vertices would be read out of bounds there, and a mesh whose
// primitive types disagree with its faces trips an assertion that aborts the
// process (Debian's assimp keeps them; found by fuzz_ply). Fixes the primitive
// types; returns the refusal, or "".
std::string checkImported(aiScene* scene) {
    // assimp triangulates a polygon in time that grows with the square of its size: a
    // 20000-vertex face took 6 s (under ASan). The squares of the sizes of the
    // polygons past quads are held to kMaxTriangulationWork.
    double work = 0.0;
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
            if (face.mNumIndices > 4) {
                work += double(face.mNumIndices) * double(face.mNumIndices);
                if (work > kMaxTriangulationWork)
                    return "mesh " + std::to_string(m) + ", face " + std::to_string(f) + " has " +
                           std::to_string(face.mNumIndices) +
                           " vertices, and the polygons so far would take too long to triangulate "
                           "(their squared sizes add up to more than 1e8): expected smaller polygons";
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
    const std::string_view bytes(static_cast<const char*>(data), size);
    Assimp::Importer importer;
    configure(importer, false);
    // Read without post-processing, checked, then post-processed (postProcess).
    const aiScene* scene = looksLikePly(bytes, hint == "ply" || hint == "PLY")
                               ? importPly(importer, bytes, name, loc, key)
                               : importer.ReadFileFromMemory(data, size, 0, hint.c_str());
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
    // A device or pipe has no size to check and may never end (/dev/zero, a FIFO).
    if (!std::filesystem::is_regular_file(file, ec)) {
        throw InputError(loc, key, "expected a regular mesh file, '" + name + "' is a device, pipe or socket");
    }
    std::ifstream in(file, std::ios::binary);
    if (!in.good()) {
        throw InputError(loc, key, "expected a readable mesh file, '" + name + "' cannot be read");
    }
    // A PLY file is read whole by cezanne's reader (its size was checked against
    // max_file_mb before); other formats by assimp.
    std::string head(4, '\0');
    in.read(head.data(), std::streamsize(head.size()));
    head.resize(size_t(in.gcount()));
    std::string ext = file.extension().string();
    for (char& c : ext) c = char(std::tolower(static_cast<unsigned char>(c)));
    Assimp::Importer importer;
    configure(importer, groups != nullptr);
    const aiScene* scene = nullptr;
    if (looksLikePly(head, ext == ".ply")) {
        std::ostringstream all;
        all << head << in.rdbuf();
        scene = importPly(importer, all.view(), name, loc, key);
    } else {
        scene = importer.ReadFile(name, 0);
    }
    return finishImport(importer, scene, name, loc, key, groups);
}

}  // namespace cz
