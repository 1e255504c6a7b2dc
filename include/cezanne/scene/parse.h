// Reads and validates a TOML scene file (docs/outputs.md). Each table has its own
// reader; the result has geometry in world space and raw projection parameters.
#pragma once

#include "cezanne/scene/scene.h"

#include <filesystem>
#include <string>

namespace cz {

// Throws InputError naming file, line, key and what was expected. Warnings
// (unknown keys, unused projections, ...) are collected in Scene::warnings.
Scene loadScene(const std::filesystem::path& file);

// Same, from TOML text; `displayName` is used in messages and mesh paths are
// resolved relative to `baseDir`.
Scene parseScene(const std::string& text, const std::string& displayName,
                 const std::filesystem::path& baseDir);

// Estimates the memory a render of `scene` needs (the image and its samples, the
// meshes, the object copies) and throws InputError when it is more than
// scene.limits allows. parseScene checks it; callers that change the image size
// afterwards (--width, --height, --spp) check again, naming `override` (the
// command-line options) in the message.
void checkMemory(const Scene& scene, const std::string& override = "");

}  // namespace cz
