// Reading a scene from a TOML table already in memory (the sweep edits one
// table per cell); the same readers and checks as parse.h.
#pragma once

#include "cezanne/scene/scene.h"

#include <toml++/toml.h>

#include <filesystem>
#include <string>

namespace cz {

// As parseScene, from a parsed table. Values the caller put in have no source
// line; messages about them name the file and the key.
Scene parseSceneTable(const toml::table& root, const std::string& displayName,
                      const std::filesystem::path& baseDir);

// The TOML table of a scene file; a syntax error or a missing file is an InputError.
toml::table loadSceneTable(const std::filesystem::path& file);

}  // namespace cz
