// The tests' one way to render a scene given as TOML text: parsed, resolved,
// traced with the settings given (quiet), with the scene kept for the checks.
#pragma once

#include "cezanne/scene/parse.h"
#include "cezanne/scene/resolve.h"
#include "cezanne/trace/embree_scene.h"
#include "cezanne/trace/render.h"

#include <filesystem>
#include <memory>
#include <string>

namespace cz {

struct RenderedToml {
    Scene scene;
    ResolvedScene rs;
    Image image;
    RenderStats stats;
};

inline std::unique_ptr<RenderedToml> renderToml(const std::string& toml, RenderSettings settings,
                                                const std::filesystem::path& dir = ".") {
    auto r = std::make_unique<RenderedToml>();
    r->scene = parseScene(toml, "test.toml", dir);
    r->rs = resolveScene(r->scene);
    const EmbreeScene scene(r->rs);
    settings.quiet = true;
    r->image = renderImage(r->rs, scene, settings, &r->stats);
    return r;
}

}  // namespace cz
