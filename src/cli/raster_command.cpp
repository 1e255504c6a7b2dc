// cezanne raster: the forward mapping (docs/projection.md) into an EXR (the render's channels,
// residual aside) and a PNG.
#include "cezanne/cli/command.h"
#include "cezanne/cli/validators.h"
#include "cezanne/cli/scene_setup.h"
#include "cezanne/image/exr.h"
#include "cezanne/raster/raster.h"

#include <cstdio>

namespace cz {

Command addRasterCommand(CLI::App& app) {
    struct Options {
        std::string scene;
        std::string output;
        double tol = 0.05;
        bool gouraud = false;
        uint64_t seed = 0;
        bool noCryptomatte = false;
        SceneOverrides overrides;
    };
    auto opt = std::make_shared<Options>();
    Command cmd =
        makeCommand(app.add_subcommand("raster", "forward-warp rasterizer (the thesis's mapping)"));
    CLI::App* sub = cmd.app;
    sub->add_option("scene", opt->scene, "scene file (TOML)")->required();
    sub->add_option("-o,--output", opt->output,
                    "output EXR (default results/<scene>-raster.exr); a PNG goes beside it");
    sub->add_option("--tol", opt->tol, "tessellation tolerance in pixels (default 0.05)")
        ->check(positiveNumber());
    sub->add_flag("--gouraud", opt->gouraud, "light the vertices and interpolate colour");
    sub->add_option("--seed", opt->seed,
                    "sample position seed (default: the scene's [image] seed)")
        ->check(seedValue());
    sub->add_flag("--no-cryptomatte", opt->noCryptomatte,
                  "leave the CryptoObject00..02 layers out of the EXR");
    addSceneOverrides(sub, opt->overrides);

    cmd.run = [opt, common = cmd.common, sub]() -> int {
        const std::filesystem::path out = opt->output.empty() ? defaultOutput(opt->scene, "-raster")
                                                              : std::filesystem::path(opt->output);
        requireExtension(out, ".exr", "-o");  // before the work, not after
        auto loaded = loadAndResolve(opt->scene, opt->overrides);
        const ResolvedScene& rs = loaded->resolved;
        printWarnings(rs.warnings, common->quiet);

        RasterSettings settings;
        settings.tol = opt->tol;
        settings.gouraud = opt->gouraud;
        settings.seed = sub->count("--seed") ? opt->seed : loaded->scene.image.seed;
        settings.quiet = common->quiet;
        settings.cryptomatte = !opt->noCryptomatte;
        RasterStats stats;  // the Embree scene answers the shading's shadow and mirror rays
        const Image image = rasterImage(rs, *loaded->embree, settings, &stats);

        RenderMetadata meta = renderMetadata(opt->scene, rs, opt->tol);
        if (opt->noCryptomatte) meta.crypto = {};
        meta.hasResidual = false;
        meta.extra.push_back({"cezanne:renderer", opt->gouraud ? "raster-gouraud" : "raster"});
        writeRender(out, image, meta);

        if (!common->quiet) {
            std::printf("%s: %dx%d, %d spp, %.3f s (tessellation %.3f s)\n", out.string().c_str(),
                        rs.width, rs.height, rs.spp, stats.seconds, stats.tessellateSeconds);
            std::printf("  %ld triangles after tessellation (tol %.4g px; about %.3g estimated before), %ld vertices\n",
                        stats.triangles, opt->tol, stats.estimatedTriangles, stats.vertices);
            if (stats.culledTriangles)
                std::printf("  %ld triangles left out off the image\n", stats.culledTriangles);
            if (stats.offSheetTriangles)
                std::printf("  %ld triangles dropped beyond a fold, %ld pixels flagged\n",
                            stats.offSheetTriangles, stats.foldPixels);
        }
        return 0;
    };
    return cmd;
}

}  // namespace cz
