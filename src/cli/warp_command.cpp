// cezanne warp: the warped scene (every object through T, eye depth as the third
// axis) as a PLY or OBJ file, for Blender or MeshLab.
#include "cezanne/cli/validators.h"
#include "cezanne/cli/command.h"
#include "cezanne/cli/scene_setup.h"
#include "cezanne/common/error.h"
#include "cezanne/edit/warp.h"

#include <cstdio>

namespace cz {

Command addWarpCommand(CLI::App& app) {
    struct Options {
        std::string scene;
        std::string output;
        double tol = 0.05;
        SceneOverrides overrides;
    };
    auto opt = std::make_shared<Options>();
    Command cmd = makeCommand(app.add_subcommand(
        "warp", "write the warped scene (geometry through T, eye depth as z) as PLY or OBJ"));
    CLI::App* sub = cmd.app;
    sub->add_option("scene", opt->scene, "scene file (TOML)")->required();
    sub->add_option("-o,--output", opt->output, "output file, .ply or .obj")->required();
    sub->add_option("--tol", opt->tol, "tessellation tolerance in pixels of the scene's image (default 0.05)")
        ->check(positiveNumber());
    addSceneOverrides(sub, opt->overrides);
    cmd.run = [opt, common = cmd.common]() -> int {
        const std::filesystem::path out(opt->output);
        const std::string ext = out.extension().string();
        if (ext != ".ply" && ext != ".obj")
            throw InputError(SourceLoc{}, "--output",
                             "expected a file ending in .ply or .obj, got '" + opt->output + "'");
        std::error_code ec;
        if (std::filesystem::equivalent(out, opt->scene, ec))
            throw InputError(SourceLoc{}, "--output", "refusing to overwrite the scene file " + opt->scene);
        auto loaded = loadAndResolve(opt->scene, opt->overrides);
        const ResolvedScene& rs = loaded->resolved;
        printWarnings(rs.warnings, common->quiet);
        const std::vector<WarpedPiece> pieces = warpScene(rs, opt->tol);
        if (ext == ".ply") writeWarpedPly(out, rs, pieces);
        else writeWarpedObj(out, rs, pieces);
        if (!common->quiet) {
            size_t nv = 0, nf = 0;
            for (const WarpedPiece& p : pieces) nv += p.vertices.size(), nf += p.triangles.size();
            std::printf("%s: %zu object copies, %zu vertices, %zu triangles\n", out.string().c_str(),
                        pieces.size(), nv, nf);
        }
        return 0;
    };
    return cmd;
}

}  // namespace cz
