// What `render`, `raster` and `check` share: loading a scene with the command
// line's overrides, resolving it, printing its warnings, and output paths.
#pragma once

#include "cezanne/cli/command.h"
#include "cezanne/composite/stmap.h"
#include "cezanne/image/exr.h"
#include "cezanne/scene/resolve.h"
#include "cezanne/scene/scene.h"
#include "cezanne/trace/embree_scene.h"

#include <nlohmann/json.hpp>

#include <filesystem>
#include <memory>
#include <optional>
#include <string>

namespace cz {

struct SceneOverrides {
    std::optional<int> width, height, spp;
};

// Adds --width, --height, --spp.
void addSceneOverrides(CLI::App* sub, SceneOverrides& o);

// A scene, its resolution and its Embree scenes, kept together (each refers to
// the one before).
struct LoadedScene {
    Scene scene;
    ResolvedScene resolved;
    std::unique_ptr<EmbreeScene> embree;
    double buildSeconds = 0.0;  // Embree scenes
    double fitSeconds = 0.0;    // inertial fitting
};

// Loads, applies the overrides, resolves, builds the Embree scenes and fits the
// projections (docs/fitting.md) unless `fit` is false (placements left identity); throws
// InputError.
std::unique_ptr<LoadedScene> loadAndResolve(const std::filesystem::path& file,
                                            const SceneOverrides& overrides, bool fit = true);
// The same from a scene already parsed (the Python module's scenes).
std::unique_ptr<LoadedScene> resolveLoaded(Scene scene, const SceneOverrides& overrides,
                                          bool fit = true);

// Every resolved value, the object `check --json` prints.
nlohmann::json resolvedJson(const LoadedScene& loaded);
// A projection surface as check --json prints it ({"kind", and its parameters}).
nlohmann::json surfaceJson(const Surface& surface);

// Prints warnings to stderr ("cezanne: warning: ...") unless quiet.
void printWarnings(const std::vector<std::string>& warnings, bool quiet);

// The EXR header of a render of `sceneFile`: scene path, window, depth range
// (docs/outputs.md) and the tolerance it was made with.
RenderMetadata renderMetadata(const std::string& sceneFile, const ResolvedScene& rs, double tol);

// The EXR headers of an STMap and of its inverse: the scene, window and depth
// range, the plate (fov, overscan, size, the fov to render it with), the
// projection and which way the map goes.
std::array<RenderMetadata, 2> stmapMetadata(const std::string& sceneFile, const ResolvedScene& rs,
                                            const Stmap& map);

// results/<scene stem><suffix>.exr, relative to the working directory.
std::filesystem::path defaultOutput(const std::filesystem::path& sceneFile, const std::string& suffix);

}  // namespace cz
