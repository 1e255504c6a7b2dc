// Materials read from a glTF mesh file: with file_material = true the base colour
// factor, or the base colour texture in its place, reach the object; its UVs come
// through; and a scene material still wins.
#include "cezanne/scene/parse.h"
#include "test_dir.h"

#include <gtest/gtest.h>

#include <cstdint>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include <unistd.h>

using namespace cz;

namespace {

std::filesystem::path tempDir() { return testDir("mesh-material-test"); }

template <class T>
void append(std::vector<char>& out, const std::vector<T>& values) {
    const size_t at = out.size();
    out.resize(at + values.size() * sizeof(T));
    std::memcpy(out.data() + at, values.data(), values.size() * sizeof(T));
}

// A unit quad in z = 0 (two triangles) as glTF 2.0 with an external buffer, UVs
// equal to x and y, and one material: a base colour factor and, if `textured`, a
// base colour texture.
void writeGltfQuad(const std::filesystem::path& dir, bool textured) {
    const std::vector<float> positions = {0, 0, 0, 1, 0, 0, 1, 1, 0, 0, 1, 0};
    const std::vector<float> uvs = {0, 0, 1, 0, 1, 1, 0, 1};
    const std::vector<uint16_t> indices = {0, 1, 2, 0, 2, 3};
    std::vector<char> bin;
    append(bin, positions);  // bytes 0..47
    append(bin, uvs);        // bytes 48..79
    append(bin, indices);    // bytes 80..91
    std::ofstream(dir / "quad.bin", std::ios::binary).write(bin.data(), std::streamsize(bin.size()));
    std::ofstream(dir / "skin.png", std::ios::binary) << "not read by the parser";
    std::ofstream(dir / "quad.gltf") << std::string(R"({
  "asset": {"version": "2.0"},
  "scene": 0,
  "scenes": [{"nodes": [0]}],
  "nodes": [{"mesh": 0}],
  "meshes": [{"primitives": [{"attributes": {"POSITION": 0, "TEXCOORD_0": 1}, "indices": 2, "material": 0}]}],
  "materials": [{"name": "skin", "pbrMetallicRoughness": {"baseColorFactor": [0.2, 0.4, 0.6, 1.0])" +
                                            std::string(textured ? R"(, "baseColorTexture": {"index": 0})" : "") +
                                            R"(}}],
  "textures": [{"source": 0}],
  "images": [{"uri": "skin.png"}],
  "buffers": [{"uri": "quad.bin", "byteLength": 92}],
  "bufferViews": [{"buffer": 0, "byteOffset": 0, "byteLength": 48},
                  {"buffer": 0, "byteOffset": 48, "byteLength": 32},
                  {"buffer": 0, "byteOffset": 80, "byteLength": 12}],
  "accessors": [{"bufferView": 0, "componentType": 5126, "count": 4, "type": "VEC3",
                 "min": [0, 0, 0], "max": [1, 1, 0]},
                {"bufferView": 1, "componentType": 5126, "count": 4, "type": "VEC2"},
                {"bufferView": 2, "componentType": 5123, "count": 6, "type": "SCALAR"}]
})");
}

}  // namespace

TEST(MeshMaterial, GltfBaseColourAndTexture) {
    const auto dir = tempDir();
    const std::string object = "[camera]\n[[object]]\nname = \"q\"\nshape = \"mesh\"\nfile = \"quad.gltf\"\n";

    // The base colour factor alone.
    writeGltfQuad(dir, false);
    const Scene grey = parseScene(object, "s.toml", dir);  // without file_material: the default grey
    EXPECT_EQ(grey.objects[0].material, -1);
    EXPECT_TRUE(grey.materials.empty());
    const Scene plain = parseScene(object + "file_material = true\n", "s.toml", dir);
    const Object& obj = plain.objects[0];
    const TriangleMesh& m = std::get<TriangleMesh>(obj.geometry);
    EXPECT_EQ(m.triangles.size(), 2u);
    ASSERT_EQ(m.uvs.size(), m.positions.size());
    // glTF puts the texture's origin at the top left and cezanne (as OBJ) at the
    // bottom left: the import flips v, so the file's v = y arrives as 1 - y.
    for (size_t k = 0; k < m.positions.size(); ++k) {
        EXPECT_NEAR(m.uvs[k].x, m.positions[k].x, 1e-6) << k;
        EXPECT_NEAR(m.uvs[k].y, 1.0 - m.positions[k].y, 1e-6) << k;
    }
    ASSERT_GE(obj.material, 0);
    const Material& flat = plain.materials[size_t(obj.material)];
    EXPECT_NEAR(flat.color.r, 0.2, 1e-6);
    EXPECT_NEAR(flat.color.g, 0.4, 1e-6);
    EXPECT_NEAR(flat.color.b, 0.6, 1e-6);
    EXPECT_TRUE(flat.texture.empty());

    // With a base colour texture, the texture's colour is the material's (the
    // factor is not multiplied in: docs/textures.md).
    writeGltfQuad(dir, true);
    const Scene textured = parseScene(object + "file_material = true\n", "s.toml", dir);
    ASSERT_GE(textured.objects[0].material, 0);
    const Material& tex = textured.materials[size_t(textured.objects[0].material)];
    EXPECT_EQ(std::filesystem::weakly_canonical(tex.texture), std::filesystem::weakly_canonical(dir / "skin.png"));
    EXPECT_EQ(tex.color, Vec3(1.0));

    // A material named in the scene wins over the file's.
    const Scene own = parseScene("[camera]\n[[material]]\nname = \"red\"\ncolor = [1, 0, 0]\n"
                                 "[[object]]\nshape = \"mesh\"\nfile = \"quad.gltf\"\nmaterial = \"red\"\n"
                                 "file_material = true\n",
                                 "s.toml", dir);
    ASSERT_EQ(own.materials.size(), 1u);
    EXPECT_EQ(own.materials[0].name, "red");
    EXPECT_TRUE(own.materials[0].texture.empty());
    std::filesystem::remove_all(dir);
}
