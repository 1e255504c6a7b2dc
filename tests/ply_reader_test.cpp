// cezanne's PLY reader: the three formats read alike, what a mesh uses is kept, and
// every malformed file is refused with its reason before anything is allocated for it.
#include "cezanne/scene/mesh_file.h"
#include "cezanne/scene/ply_reader.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <string>
#include <vector>

namespace cz {
namespace {

const char* const kTetraHeader =
    "element vertex 4\nproperty float x\nproperty float y\nproperty float z\n"
    "element face 4\nproperty list uchar int vertex_indices\nend_header\n";
const float kTetra[4][3] = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {0, 0, 1}};
const int kTetraFaces[4][3] = {{0, 2, 1}, {0, 1, 3}, {0, 3, 2}, {1, 2, 3}};

template <typename T>
void put(std::string& s, T v, bool bigEndian) {
    char b[sizeof(T)];
    std::memcpy(b, &v, sizeof(T));
    if (bigEndian) std::reverse(b, b + sizeof(T));
    s.append(b, sizeof(T));
}

std::string tetra(const std::string& format) {
    std::string s = "ply\nformat " + format + " 1.0\ncomment a tetrahedron\n" + kTetraHeader;
    const bool be = format == "binary_big_endian";
    for (const auto& v : kTetra)
        for (float c : v) {
            if (format == "ascii") s += std::to_string(c) + ' ';
            else put(s, c, be);
        }
    for (const auto& f : kTetraFaces) {
        if (format == "ascii") {
            s += "\n3 " + std::to_string(f[0]) + ' ' + std::to_string(f[1]) + ' ' + std::to_string(f[2]);
        } else {
            put(s, uint8_t(3), be);
            for (int i : f) put(s, int32_t(i), be);
        }
    }
    return s;
}

std::string refusal(const std::string& bytes) {
    try {
        readPly(bytes);
    } catch (const PlyError& e) {
        return e.what();
    }
    return "(read)";
}

TEST(PlyReader, AsciiAndBothBinariesReadTheSameMesh) {
    for (const char* format : {"ascii", "binary_little_endian", "binary_big_endian"}) {
        const PlyMesh m = readPly(tetra(format));
        ASSERT_EQ(m.positions.size(), 12u) << format;
        for (int v = 0; v < 4; ++v)
            for (int c = 0; c < 3; ++c) EXPECT_EQ(m.positions[size_t(3 * v + c)], kTetra[v][c]) << format;
        ASSERT_EQ(m.faceStart, (std::vector<uint32_t>{0, 3, 6, 9, 12})) << format;
        for (int f = 0; f < 4; ++f)
            for (int k = 0; k < 3; ++k) EXPECT_EQ(m.indices[size_t(3 * f + k)], uint32_t(kTetraFaces[f][k]));
        EXPECT_TRUE(m.normals.empty());
        EXPECT_TRUE(m.uvs.empty());
    }
}

TEST(PlyReader, KeepsNormalsAndUvsSkipsTheRestAndPointsAndLines) {
    const PlyMesh m = readPly(
        "ply\r\nformat ascii 1.0\r\nelement vertex 3\r\nproperty double x\r\nproperty double y\r\n"
        "property double z\r\nproperty float nx\r\nproperty float ny\r\nproperty float nz\r\n"
        "property uchar red\r\nproperty float s\r\nproperty float t\r\n"
        "property list uchar float junk\r\n"
        "element edge 1\r\nproperty int vertex1\r\nproperty int vertex2\r\n"
        "element face 3\r\nproperty uchar flags\r\nproperty list uchar uint vertex_index\r\nend_header\r\n"
        "0 0 0  0 0 1  255  0 0  2 9 9\r\n"
        "1 0 0  0 0 1  7  1 0  0\r\n"
        "+0 1e0 0  0 0 1  7  0 1  1 -1.5\r\n"
        "0 1\r\n"
        "1 3 0 1 2\r\n 1 2 0 1\r\n1 1 2\r\n");
    EXPECT_EQ(m.positions, (std::vector<float>{0, 0, 0, 1, 0, 0, 0, 1, 0}));
    EXPECT_EQ(m.normals, (std::vector<float>{0, 0, 1, 0, 0, 1, 0, 0, 1}));
    EXPECT_EQ(m.uvs, (std::vector<float>{0, 0, 1, 0, 0, 1}));
    EXPECT_EQ(m.faceStart, (std::vector<uint32_t>{0, 3}));  // the line and the point are left out
    EXPECT_EQ(m.indices, (std::vector<uint32_t>{0, 1, 2}));
}

TEST(PlyReader, RefusesMalformedFilesWithTheReason) {
    const std::string ascii = "ply\nformat ascii 1.0\n";
    const std::string le = "ply\nformat binary_little_endian 1.0\n";
    const std::string xyz = "property float x\nproperty float y\nproperty float z\n";
    const std::string faces = "element face 1\nproperty list uchar int vertex_indices\nend_header\n";
    struct Case {
        std::string bytes, expected;
    };
    std::string hugeList = le + "element vertex 3\n" + xyz + faces;
    for (int i = 0; i < 9; ++i) put(hugeList, 0.0f, false);
    put(hugeList, uint8_t(200), false);  // 200 indices, 4 bytes each, in 12 bytes
    hugeList += std::string(12, '\0');
    std::string negativeCount = le + "element vertex 3\n" + xyz +
                                "element face 1\nproperty list int int vertex_indices\nend_header\n";
    for (int i = 0; i < 9; ++i) put(negativeCount, 0.0f, false);
    put(negativeCount, int32_t(-5), false);
    negativeCount += std::string(16, '\0');
    const Case cases[] = {
        {"plyply\n", "start with a line 'ply'"},
        {"ply\nformat ascii 1.0\nelement vertex 3\n", "'end_header' line"},
        {ascii + "element vertex 3\n" + xyz + "element face 1\nproperty list uchar int vertex_indicesend_header\n",
         "'end_header' line"},
        {ascii + "element vertex 3\nproperty float x y\n" + faces, "line 4: expected one property name"},
        {ascii + "element vertex 3\nproperty quad x\n" + faces, "line 4: expected 'property TYPE NAME'"},
        {ascii + "element vertex 3\nproperty list float int x\n" + faces, "an integer COUNT_TYPE"},
        {ascii + "element vertex 1.5\n" + xyz + faces, "line 3: expected 'element NAME COUNT'"},
        {ascii + "element vertex 5000000000\n" + xyz + faces, "line 3: expected 'element NAME COUNT'"},
        {ascii + "element vertex 3\n" + xyz + "element vertex 3\n" + faces, "a second element 'vertex'"},
        {ascii + "element vertex 3\n" + xyz + "property float x\n" + faces, "a second property 'x'"},
        {ascii + "property float x\n" + faces, "a property before any element"},
        {ascii + "elemant vertex 3\n" + faces, "line 3: expected format, element"},
        {"ply\nelement vertex 0\n" + xyz + faces, "with a format line"},
        {ascii + "element vertex 4000000000\n" + xyz + faces + "0 0 0\n", "need at least 2.4e+10 bytes"},
        {ascii + "element vertex 3\n" + xyz + "element junk 4000000000\n" + faces + "0 0 0\n",
         "element 'junk' has 4000000000 items but no properties"},
        {ascii + "element vertex 3\nproperty float x\nproperty float y\n" + faces + "0 0\n0 0\n0 0\n3 0 1 2",
         "expected an element 'vertex' with properties x, y and z"},
        {ascii + "element vertex 3\n" + xyz + "end_header\n0 0 0\n1 0 0\n0 1 0\n",
         "expected an element 'face' with an integer list property vertex_indices"},
        {ascii + "element vertex 3\n" + xyz + faces + "0 0 0\n1 0 0\n0 1 0\n3 0 1 3",
         "face 0 names vertex 3: expected an index from 0 to 2"},
        {ascii + "element vertex 3\n" + xyz + faces + "0 0 0\n1 0 0\n0 1 0\n3 0 -1 2",
         "face 0 names vertex -1"},
        {ascii + "element vertex 3\n" + xyz + faces + "0 0 0\n1 nan 0\n0 1 0\n3 0 1 2",
         "vertex 1 has NaN or inf coordinates"},
        {ascii + "element vertex 3\n" + xyz + faces + "0 0 0\n1 1e39 0\n0 1 0\n3 0 1 2",
         "element 'vertex' item 1 property 'y' is '1e39': expected a number"},
        {ascii + "element vertex 3\n" + xyz + faces + "0 0 0\n1 0x 0\n0 1 0\n3 0 1 2",
         "element 'vertex' item 1 property 'y' is '0x': expected a number"},
        {ascii + "element vertex 3\n" + xyz + faces + "0 0 0\n1 0 0\n0 1 0\n300 0 1 2",
         "property 'vertex_indices''s count is '300': expected an integer in the range of its type"},
        {ascii + "element vertex 3\n" + xyz + faces + "0 0 0\n1 0 0\n0 1 0\n3 0 1        \n",
         "the data ends inside element 'face' item 0 property 'vertex_indices'"},
        {hugeList, "property 'vertex_indices' is a list of 200 values: expected a count >= 0 that the data holds"},
        {negativeCount, "is a list of -5 values"},
    };
    for (const Case& c : cases) {
        const std::string got = refusal(c.bytes);
        EXPECT_NE(got.find(c.expected), std::string::npos) << "got: " << got << "\nexpected: " << c.expected;
    }
}

TEST(PlyReader, MeshesLoadThroughTheCheckedImport) {
    // A quad: assimp's post-processing triangulates it and gives it normals.
    const std::string quad =
        "ply\nformat ascii 1.0\nelement vertex 4\nproperty float x\nproperty float y\nproperty float z\n"
        "element face 1\nproperty list uchar int vertex_indices\nend_header\n"
        "0 0 0\n1 0 0\n1 1 0\n0 1 0\n4 0 1 2 3\n";
    const TriangleMesh m = loadMeshMemory(quad.data(), quad.size(), "ply", "quad.ply", SourceLoc{"s.toml", 3}, "file");
    EXPECT_EQ(m.triangles.size(), 2u);
    EXPECT_EQ(m.positions.size(), 4u);
    for (const Vec3& n : m.normals) EXPECT_NEAR(std::abs(n.z), 1.0, 1e-6);
    // A file that starts "ply" is read as PLY whatever its name.
    const TriangleMesh same = loadMeshMemory(quad.data(), quad.size(), "obj", "quad.obj", SourceLoc{}, "file");
    EXPECT_EQ(same.triangles.size(), 2u);
    // Refusals name the scene's line and key, and the file.
    const std::string bad = quad.substr(0, quad.size() - 8) + "0 1 9\n";
    try {
        loadMeshMemory(bad.data(), bad.size(), "ply", "quad.ply", SourceLoc{"s.toml", 3}, "file");
        ADD_FAILURE() << "no InputError";
    } catch (const InputError& e) {
        EXPECT_STREQ(e.what(), "s.toml:3: key 'file': 'quad.ply': face 0 names vertex 9: expected an index from 0 to 3");
    }
    // Polygons are triangulated by assimp in time that grows with their squared size:
    // a 300-gon loads, one of 10002 vertices is refused before the triangulation.
    auto polygon = [](int n) {
        std::string s = "ply\nformat ascii 1.0\nelement vertex " + std::to_string(n) +
                        "\nproperty float x\nproperty float y\nproperty float z\n"
                        "element face 1\nproperty list ushort int vertex_indices\nend_header\n";
        for (int k = 0; k < n; ++k)
        {
            s += std::to_string(std::cos(6.283185307 * k / n));
            s += ' ';
            s += std::to_string(std::sin(6.283185307 * k / n));
            s += " 0\n";
        }
        s += std::to_string(n);
        for (int k = 0; k < n; ++k) {
            s += ' ';  // appended apart: " " + to_string trips GCC 12's false -Wrestrict
            s += std::to_string(k);
        }
        return s + "\n";
    };
    const std::string disk = polygon(300);
    EXPECT_EQ(loadMeshMemory(disk.data(), disk.size(), "ply", "disk.ply", SourceLoc{}, "file").triangles.size(), 298u);
    const std::string huge = polygon(10002);
    try {
        loadMeshMemory(huge.data(), huge.size(), "ply", "huge.ply", SourceLoc{}, "file");
        ADD_FAILURE() << "no InputError";
    } catch (const InputError& e) {
        EXPECT_NE(std::string(e.what()).find("face 0 has 10002 vertices"), std::string::npos) << e.what();
    }
    // Only points and lines: no triangle.
    const std::string lines = quad.substr(0, quad.size() - 10) + "2 0 1\n";
    EXPECT_THROW(loadMeshMemory(lines.data(), lines.size(), "ply", "l.ply", SourceLoc{}, "file"), InputError);
}

}  // namespace
}  // namespace cz
