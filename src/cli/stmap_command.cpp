// cezanne stmap: the STMap from a projection's picture to a perspective plate from the
// same eye (OUT.exr) and its inverse (OUT.inverse.exr), for compositors.
#include "cezanne/cli/validators.h"
#include "cezanne/cli/command.h"
#include "cezanne/cli/scene_setup.h"
#include "cezanne/common/error.h"
#include "cezanne/composite/stmap.h"
#include "cezanne/image/exr.h"

#include <cstdio>
#include <string>

namespace cz {

namespace {

// OUT.inverse.exr beside OUT.exr.
std::filesystem::path stmapInversePath(const std::filesystem::path& out) {
    std::filesystem::path inv = out;
    return inv.replace_extension(".inverse.exr");
}

}  // namespace

Command addStmapCommand(CLI::App& app) {
    struct Options {
        std::string scene;
        std::string output;
        std::optional<double> plateFov;
        double overscan = 1.0;
        SceneOverrides overrides;
    };
    auto opt = std::make_shared<Options>();
    Command cmd = makeCommand(app.add_subcommand(
        "stmap", "STMap from the projection's picture to a perspective plate (and back)"));
    CLI::App* sub = cmd.app;
    sub->add_option("scene", opt->scene, "scene file (TOML)")->required();
    sub->add_option("-o,--output", opt->output,
                    "the map EXR (default results/<scene>-stmap.exr); the inverse map goes to "
                    "OUT.inverse.exr, PNG previews beside both");
    sub->add_option("--plate-fov", opt->plateFov,
                    "field of view of the perspective plate, degrees on the shorter axis "
                    "(default: the scene's fov)")
        ->check(numberIn(0, Bound::Open, 180, Bound::Open));
    sub->add_option("--overscan", opt->overscan,
                    "the plate spans F times the plate fov's extent, with F times the pixels "
                    "(default 1)")
        ->check(positiveNumber());
    sub->add_option("--width", opt->overrides.width, "map width in pixels (overrides [image])")
        ->check(positiveInt());
    sub->add_option("--height", opt->overrides.height, "map height in pixels (overrides [image])")
        ->check(positiveInt());

    cmd.run = [opt, common = cmd.common]() -> int {
        auto loaded = loadAndResolve(opt->scene, opt->overrides);
        const ResolvedScene& rs = loaded->resolved;
        printWarnings(rs.warnings, common->quiet);
        const std::filesystem::path out = opt->output.empty() ? defaultOutput(opt->scene, "-stmap")
                                                              : std::filesystem::path(opt->output);
        const std::filesystem::path inverseOut = stmapInversePath(out);
        if (inverseOut == out)
            throw InputError("output '" + out.string() +
                             "': the map must not end in .inverse.exr (its inverse goes there)");

        StmapSettings settings;
        settings.plateFov = opt->plateFov;
        settings.overscan = opt->overscan;
        const Stmap map = makeStmap(rs, settings);

        const auto [forwardMeta, inverseMeta] = stmapMetadata(opt->scene, rs, map);
        writeRender(out, map.forward, forwardMeta);
        writeRender(inverseOut, map.inverse, inverseMeta);

        const PlateDesc& p = map.plate;
        if (!common->quiet) {
            std::printf("%s: %dx%d map of projection '%s' to a %dx%d plate, fov %.6g deg "
                        "(plate fov %.6g, overscan %.4g)\n",
                        out.string().c_str(), rs.width, rs.height,
                        rs.projections[size_t(map.projection)].model.name.c_str(), p.width,
                        p.height, p.renderFov, p.fov, p.overscan);
            std::printf("%s: %dx%d inverse map\n", inverseOut.string().c_str(), p.width, p.height);
            if (map.forwardUndefined || map.inverseUndefined)
                std::printf("  undefined (A = 0): %ld map pixels, %ld inverse pixels\n",
                            map.forwardUndefined, map.inverseUndefined);
        }
        return 0;
    };
    return cmd;
}

}  // namespace cz
