// The scene as the file describes it (docs/outputs.md), after parsing and validation but
// before resolution: geometry is already in world space, projections are still the
// user's raw parameters (presets and defaults are applied by scene/resolve.h).
#pragma once

#include "cezanne/common/error.h"
#include "cezanne/common/limits.h"
#include "cezanne/common/math.h"

#include <array>
#include <cstdint>
#include <filesystem>
#include <memory>
#include <optional>
#include <string>
#include <variant>
#include <vector>

namespace cz {

struct ImageDesc {
    int width = 640;                  // pixels
    int height = 480;                 // pixels
    int spp = 1;                      // samples per pixel, stratified
    Vec3 background{0.0, 0.0, 0.0};   // linear RGB of pixels that hit nothing
    uint64_t seed = 0;                // seeds the sample jitter (cezanne extension)
    SourceLoc loc;                    // of `width` (else [image], else the file)
};

struct CameraDesc {
    Vec3 eye{0.0, 0.0, 0.0};
    Vec3 lookAt{0.0, 0.0, -1.0};
    Vec3 up{0.0, 1.0, 0.0};
    double fov = 90.0;                               // degrees, spans the shorter axis
    std::optional<double> nearClip;                  // default 1e-4 * z_far
    std::optional<std::array<double, 2>> depthRange; // default: the geometry's
    SourceLoc loc;                                   // of the [camera] table
};

struct Material {
    std::string name;
    Vec3 color{0.8, 0.8, 0.8};  // diffuse albedo, linear
    double specular = 0.0;      // Blinn-Phong weight
    double shininess = 32.0;    // Blinn-Phong exponent
    double mirror = 0.0;        // 0..1 mirror reflection weight
    // A colour texture (docs/textures.md): the image's colour replaces `color`.
    // `texture` is the path as resolved (relative paths from the scene file's
    // folder, or from a mesh file's for its own materials); empty: none.
    std::filesystem::path texture;
    Vec2 uvScale{1.0, 1.0};     // uv_scale: texture repeats across the surface's UVs
    SourceLoc textureLoc;       // of `texture`, for errors found when it is decoded
    std::string textureKey;     // its key path, for those errors
};

// Point, directional and ambient lights; the area lights (rect, disk, sphere), whose
// soft shadows come from `samples` stratified shadow rays; and a lat-long
// environment map, a light and the background (docs/lighting.md).
enum class LightType { Point, Directional, Ambient, Rect, Disk, Sphere, Environment };

inline bool isAreaLight(LightType t) {
    return t == LightType::Rect || t == LightType::Disk || t == LightType::Sphere;
}

// A lat-long (equirectangular) map of linear RGB: row 0 at the top (world +y), the
// middle column toward world -z, a quarter further right toward +x.
struct EnvironmentImage {
    std::string file;          // as the scene names it, for messages
    int width = 0, height = 0;
    std::vector<float> rgb;    // width * height * 3, row-major, finite and >= 0
};

struct Light {
    LightType type = LightType::Point;
    Vec3 position{0.0, 0.0, 0.0};    // point lights; the center of an area light
    Vec3 direction{0.0, -1.0, 0.0};  // directional lights: the direction light travels;
                                     // rect and disk: the direction they face (emit toward)
    Vec3 up{0.0, 1.0, 0.0};          // rect: the direction of its height, projected
    Vec2 size{1.0, 1.0};             // rect: width and height
    double radius = 0.5;             // disk and sphere
    int samples = 16;                // shadow rays (area, environment) or occlusion rays (ambient)
    double occlusionDistance = 0.0;  // ambient: > 0 turns on ambient occlusion within it
    double rotation = 0.0;           // environment: degrees about world +y
    bool visible = true;             // environment: also the background
    std::shared_ptr<const EnvironmentImage> map;  // environment
    Vec3 color{1.0, 1.0, 1.0};
    double intensity = 1.0;
    bool shadows = true;
};

// The pixel filter: each sample's offset in its pixel is drawn from it (weight 1).
enum class FilterType { Box, Gaussian, BlackmanHarris };

struct RenderDesc {
    FilterType filter = FilterType::Box;
    double filterRadius = 0.5;  // pixels; box: half the pixel (the default)
};

// A triangle mesh in world space. Normals are per vertex (smooth shading) when
// `normals` has one entry per position, else the faces are flat.
// `uvs`, where not empty, has one texture coordinate per position.
struct TriangleMesh {
    std::vector<Vec3> positions;
    std::vector<Vec3> normals;
    std::vector<std::array<uint32_t, 3>> triangles;
    std::vector<Vec2> uvs;
    // The mesh file's own material (its first mesh's: MTL Kd and map_Kd, glTF base
    // colour and texture), used where the scene gives the object none.
    struct FileMaterial {
        std::string name;
        Vec3 color{0.8};
        std::filesystem::path texture;  // absolute, or empty
    };
    std::optional<FileMaterial> fileMaterial;
};

// An exact sphere in world space (the object's transform was a similarity).
struct Sphere {
    Vec3 center{0.0, 0.0, 0.0};
    double radius = 1.0;
};

using Geometry = std::variant<Sphere, TriangleMesh>;

struct Object {
    std::string name;
    std::string shape;            // "sphere", "box", ... as in the file
    int material = -1;            // index into Scene::materials; -1: default grey diffuse
    int projection = 0;           // index into Scene::projections (0: the default one)
    Geometry geometry;            // copy (0, 0, 0), world space, transform applied
    std::array<int, 3> repeatCount{1, 1, 1};
    Vec3 repeatStep{0.0, 0.0, 0.0};  // world-space offset between copies
    SourceLoc loc;                // of the [[object]] table

    int instances() const { return repeatCount[0] * repeatCount[1] * repeatCount[2]; }
    // instanceId = ix + count_x (iy + count_y iz) (docs/outputs.md) -> world offset of that copy.
    Vec3 instanceOffset(int instanceId) const {
        const int ix = instanceId % repeatCount[0];
        const int iy = (instanceId / repeatCount[0]) % repeatCount[1];
        const int iz = instanceId / (repeatCount[0] * repeatCount[1]);
        return Vec3(ix * repeatStep.x, iy * repeatStep.y, iz * repeatStep.z);
    }
};

// Projection surface parameters as written; missing values come from the preset
// or from L, the depth of look_at (scene/resolve.h).
struct SurfaceDesc {
    std::string kind;                 // plane | sphere | cylinder | bezier
    std::optional<double> distance;   // plane
    std::optional<double> radius;     // sphere, cylinder
    std::optional<std::array<std::array<double, 4>, 4>> depths;  // bezier, depths[row][col], row 0 = top
};

// How a fitted projection's subset is placed (docs/fitting.md): the mode and the manual
// adjustment applied after the fit.
struct FitControls {
    bool translateOnly = false;  // fit = "translate": R = I, k = 1, centroids only
    double margin = 0.0;         // fit_margin: the window enlarged by this fraction a side
    Vec2 offset{0.0, 0.0};       // fit_offset, screen units, added to c_d
    double rotate = 0.0;         // fit_rotate, degrees counter-clockwise, multiplies R
    double scale = 1.0;          // fit_scale, multiplies k

    bool manual() const { return offset != Vec2(0.0) || rotate != 0.0 || scale != 1.0; }
};

struct ProjectionDesc {
    std::string name;
    std::optional<std::string> preset;
    std::optional<std::array<double, 4>> n;        // n_0 (near) .. n_3 (far)
    std::optional<std::array<Vec2, 4>> center;     // C_0 .. C_3, screen units
    std::optional<Vec3> skew;                      // K, Kz > 0
    std::optional<double> skewPivot;               // z_k
    std::optional<SurfaceDesc> surface;
    std::optional<std::array<double, 4>> window;   // xmin, xmax, ymin, ymax
    bool fit = true;                               // false: drawn unfitted
    FitControls fitControls;
    int layer = 0;
    SourceLoc loc;                                 // of the [[projection]] table
};

struct Scene {
    std::filesystem::path file;       // the scene file as given
    ImageDesc image;
    CameraDesc camera;
    std::vector<Material> materials;
    std::vector<Light> lights;
    RenderDesc render;                        // [render]
    std::vector<Object> objects;
    std::vector<ProjectionDesc> projections;  // never empty after loading
    std::vector<std::string> warnings;        // unknown keys and the like
    Limits limits;                            // defaults, raised by [limits]
};

}  // namespace cz
