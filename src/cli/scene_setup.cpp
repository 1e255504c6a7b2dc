// Loading and resolving a scene for a subcommand.
#include "cezanne/cli/scene_setup.h"
#include "cezanne/cli/validators.h"

#include "cezanne/composite/fit.h"
#include "cezanne/scene/parse.h"

#include <chrono>
#include <cstdio>

namespace cz {

void addSceneOverrides(CLI::App* sub, SceneOverrides& o) {
    sub->add_option("--width", o.width, "image width in pixels (overrides [image])")
        ->check(positiveInt());
    sub->add_option("--height", o.height, "image height in pixels (overrides [image])")
        ->check(positiveInt());
    sub->add_option("--spp", o.spp, "samples per pixel (overrides [image])")
        ->check(positiveInt());
}

std::unique_ptr<LoadedScene> loadAndResolve(const std::filesystem::path& file,
                                            const SceneOverrides& overrides) {
    auto loaded = std::make_unique<LoadedScene>();
    loaded->scene = loadScene(file);
    ImageDesc& img = loaded->scene.image;
    if (overrides.width) img.width = *overrides.width;
    if (overrides.height) img.height = *overrides.height;
    if (overrides.spp) img.spp = *overrides.spp;
    if (overrides.width || overrides.height || overrides.spp) {
        // The same memory check the scene's own values had, naming the options.
        std::string given;
        auto add = [&](const char* opt, const std::optional<int>& v) {
            if (!v) return;
            given += given.empty() ? "" : " ";
            given += std::string(opt) + " " + std::to_string(*v);
        };
        add("--width", overrides.width);
        add("--height", overrides.height);
        add("--spp", overrides.spp);
        checkMemory(loaded->scene, given);
    }
    loaded->resolved = resolveScene(loaded->scene);
    using Clock = std::chrono::steady_clock;
    const auto t0 = Clock::now();
    loaded->embree = std::make_unique<EmbreeScene>(loaded->resolved);
    const auto t1 = Clock::now();
    fitProjections(loaded->resolved, *loaded->embree);
    loaded->buildSeconds = std::chrono::duration<double>(t1 - t0).count();
    loaded->fitSeconds = std::chrono::duration<double>(Clock::now() - t1).count();
    return loaded;
}

void printWarnings(const std::vector<std::string>& warnings, bool quiet) {
    if (quiet) return;
    for (const std::string& w : warnings) std::fprintf(stderr, "cezanne: warning: %s\n", w.c_str());
}

RenderMetadata renderMetadata(const std::string& sceneFile, const ResolvedScene& rs, double tol) {
    RenderMetadata meta;
    meta.scene = sceneFile;
    meta.window = {float(rs.window.xmin), float(rs.window.xmax), float(rs.window.ymin),
                   float(rs.window.ymax)};
    meta.depthRange = {float(rs.zNear), float(rs.zFar)};
    meta.extra.push_back({"cezanne:tol", std::to_string(tol)});
    return meta;
}

std::filesystem::path defaultOutput(const std::filesystem::path& sceneFile, const std::string& suffix) {
    return std::filesystem::path("results") / (sceneFile.stem().string() + suffix + ".exr");
}

}  // namespace cz
