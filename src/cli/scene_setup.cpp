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
                                            const SceneOverrides& overrides, bool fit) {
    return resolveLoaded(loadScene(file), overrides, fit);
}

std::unique_ptr<LoadedScene> resolveLoaded(Scene scene, const SceneOverrides& overrides,
                                          bool fit) {
    auto loaded = std::make_unique<LoadedScene>();
    loaded->scene = std::move(scene);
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
    if (fit) fitProjections(loaded->resolved, *loaded->embree);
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
    if (rs.scene)
        for (const Object& obj : rs.scene->objects) {  // the CryptoObject layer's names
            meta.crypto.objects.push_back(obj.name);
            meta.crypto.copies.push_back(obj.instances());
        }
    return meta;
}

std::array<RenderMetadata, 2> stmapMetadata(const std::string& sceneFile, const ResolvedScene& rs,
                                            const Stmap& map) {
    RenderMetadata meta = renderMetadata(sceneFile, rs, 0.0);
    meta.extra.clear();  // no tolerance: nothing is traced
    meta.hasResidual = false;
    const PlateDesc& p = map.plate;
    meta.extra.push_back({"cezanne:stmap:plateFov", std::to_string(p.fov)});
    meta.extra.push_back({"cezanne:stmap:overscan", std::to_string(p.overscan)});
    meta.extra.push_back({"cezanne:stmap:plateRenderFov", std::to_string(p.renderFov)});
    meta.extra.push_back({"cezanne:stmap:plateSize",
                          std::to_string(p.width) + " " + std::to_string(p.height)});
    meta.extra.push_back({"cezanne:stmap:projection", rs.projections[size_t(map.projection)].model.name});
    std::array<RenderMetadata, 2> out{meta, meta};
    out[0].extra.push_back({"cezanne:stmap:map", "output pixel -> plate (s, t) in R, G"});
    out[1].extra.push_back({"cezanne:stmap:map", "plate pixel -> output (s, t) in R, G"});
    return out;
}

std::filesystem::path defaultOutput(const std::filesystem::path& sceneFile, const std::string& suffix) {
    return std::filesystem::path("results") / (sceneFile.stem().string() + suffix + ".exr");
}

}  // namespace cz
