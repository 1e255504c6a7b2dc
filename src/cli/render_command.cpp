// cezanne render: ray-trace a scene into an EXR (all channels) and a PNG.
#include "cezanne/cli/command.h"
#include "cezanne/cli/validators.h"
#include "cezanne/cli/scene_setup.h"
#include "cezanne/distrib/mpi_render.h"
#include "cezanne/image/exr.h"
#include "cezanne/paint/painter.h"
#include "cezanne/paint/params.h"
#include "cezanne/trace/embree_scene.h"
#include "cezanne/trace/render.h"

#include <cstdio>
#include <optional>

namespace cz {

Command addRenderCommand(CLI::App& app) {
    struct Options {
        std::string scene;
        std::string output;
        double tol = 0.05;
        uint64_t seed = 0;
        bool paint = false;
        bool mpi = false;
        std::string paintStyle = "impressionist";
        bool noCryptomatte = false;
        std::string footprint = "true";
        SceneOverrides overrides;
    };
    auto opt = std::make_shared<Options>();
    Command cmd = makeCommand(app.add_subcommand("render", "ray-trace a scene (warped rays)"));
    CLI::App* sub = cmd.app;
    sub->add_option("scene", opt->scene, "scene file (TOML)")->required();
    sub->add_option("-o,--output", opt->output, "output EXR (default results/<scene>.exr); a PNG goes beside it");
    sub->add_option("--footprint", opt->footprint,
                    "what texture lookups are filtered by: true (the warped ray's footprint, default), "
                    "pinhole (a straight pinhole camera's) or none (docs/textures.md)")
        ->check(CLI::IsMember({"true", "pinhole", "none"}));
    sub->add_option("--tol", opt->tol, "chord and residual tolerance in pixels (default 0.05)")
        ->check(positiveNumber());
    sub->add_option("--seed", opt->seed, "sample jitter seed (default: the scene's [image] seed)")
        ->check(seedValue());
    sub->add_flag("--paint", opt->paint,
                  "also paint the render (docs/outputs.md): OUT.paint.png and OUT.paint.exr beside it");
    sub->add_option("--paint-style", opt->paintStyle,
                    "style of --paint (impressionist, expressionist, colorist-wash, pointillist; "
                    "`cezanne paint` takes every parameter)");
    sub->add_flag("--no-cryptomatte", opt->noCryptomatte,
                  "leave the CryptoObject00..02 layers out of the EXR");
    sub->add_flag("--mpi", opt->mpi,
                  "split the tiles over the ranks of `mpirun -np N` (rank 0 writes; docs/mpi.md)");
    addSceneOverrides(sub, opt->overrides);

    cmd.run = [opt, common = cmd.common, sub]() -> int {
        const std::filesystem::path out =
            opt->output.empty() ? defaultOutput(opt->scene, "") : std::filesystem::path(opt->output);
        requireExtension(out, ".exr", "-o");  // before the work, not after
        std::optional<MpiSession> mpi;
        if (opt->mpi) mpi.emplace();
        auto loaded = mpi ? mpiLoadAndResolve(*mpi, opt->scene, opt->overrides)
                          : loadAndResolve(opt->scene, opt->overrides);
        const ResolvedScene& rs = loaded->resolved;
        printWarnings(rs.warnings, common->quiet || (mpi && !mpi->root()));

        RenderSettings settings;
        settings.ray.tol = opt->tol;
        settings.seed = sub->count("--seed") ? opt->seed : loaded->scene.image.seed;
        settings.quiet = common->quiet;
        settings.cryptomatte = !opt->noCryptomatte;
        parseFootprintMode(opt->footprint, &settings.footprint);  // checked by IsMember
        RenderStats stats;
        MpiRenderReport mpiReport;
        const Image image = mpi ? mpiRenderImage(*mpi, rs, *loaded->embree, settings, &stats, &mpiReport)
                                : renderImage(rs, *loaded->embree, settings, &stats);
        if (mpi && !mpi->root()) return 0;  // rank 0 writes and paints

        RenderMetadata meta = renderMetadata(opt->scene, rs, opt->tol);
        if (opt->noCryptomatte) meta.crypto = {};
        PaintParams paintParams;
        if (opt->paint) {  // bad style: exit 2 before the render, not after
            applyStyle(paintParams, opt->paintStyle);
            paintParams.seed = settings.seed;
        }
        // The render's EXR and PNG, and the painting's, go in as one set.
        OutputSet outputs;
        stageRender(outputs, out, image, meta);
        if (opt->paint) {
            // The painting from the render in memory, as `cezanne paint OUT.exr` would.
            LoadedRender in;
            in.image = image;
            in.meta = meta;
            in.present.fill(true);
            const PaintResult painted = paintRender(in, paintParams);
            for (const std::string& w : painted.warnings)
                std::fprintf(stderr, "cezanne: warning: %s\n", w.c_str());
            std::filesystem::path paintOut = out;
            paintOut.replace_extension(".paint.exr");
            RenderMetadata paintMeta = meta;
            paintMeta.crypto = {};  // the painting's strokes are no object's
            paintMeta.extra.push_back({"cezanne:paint:style", paintParams.style});
            stageRender(outputs, paintOut, painted.painting, paintMeta);
        }
        outputs.commit();
        if (opt->paint && !common->quiet)
            std::printf("painted: %s\n", std::filesystem::path(out).replace_extension(".paint.exr").string().c_str());

        if (!common->quiet) {
            std::printf("%s: %dx%d, %d spp, %.3f s\n", out.string().c_str(), rs.width, rs.height,
                        rs.spp, stats.seconds);
            std::printf("  chords per ray %.4f (at most %d), segments per pixel %.4f\n",
                        stats.chordsPerRay(), stats.maxChords, stats.segmentsPerPixel());
            std::printf("  scene build %.3f s, fitting %.3f s, Embree memory %.2f MB, %zu subsets\n",
                        loaded->buildSeconds, loaded->fitSeconds,
                        double(loaded->embree->memoryBytes()) / (1024.0 * 1024.0), rs.projections.size());
            std::printf("  residual max %.4g px, mean %.4g px (tol %.4g) over %ld hit pixels\n",
                        stats.residualMax, stats.residualMean, opt->tol, stats.hits);
            if (stats.foldPixels || stats.unrefinedPixels || stats.noInversePixels)
                std::printf("  flags: %ld fold, %ld not refined to tol, %ld without inverse\n",
                            stats.foldPixels, stats.unrefinedPixels, stats.noInversePixels);
            if (stats.samples && (stats.shadowRays || stats.occlusionRays || stats.mirrorRays))
                std::printf("  straight rays per sample: %.3f shadow, %.3f occlusion, %.3f mirror\n",
                            double(stats.shadowRays) / double(stats.samples),
                            double(stats.occlusionRays) / double(stats.samples),
                            double(stats.mirrorRays) / double(stats.samples));
        }
        if (mpi) printMpiReport(*mpi, mpiReport, common->quiet);
        return 0;
    };
    return cmd;
}

}  // namespace cz
