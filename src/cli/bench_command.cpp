// cezanne bench: the speed-against-error sweep, baseline ratios and scaling of
// issue 6, written as CSVs into results/bench/ (results/plot.py draws them).
#include "cezanne/bench/bench.h"
#include "cezanne/cli/command.h"
#include "cezanne/cli/validators.h"

#include <cstdio>

namespace cz {

Command addBenchCommand(CLI::App& app) {
    struct Options {
        std::string out;
        bool quick = false;
        bool noRaster = false;
        bool noTilePlans = false;
        bool noChordStreams = false;
        bool noOccupancy = false;
        int planBlock = 0;
        std::vector<std::string> sections, scenes, projections;
        int width = 0, height = 0;
        long knot = 0;
    };
    auto opt = std::make_shared<Options>();
    Command cmd = makeCommand(app.add_subcommand(
        "bench", "speed against error: ray tracer and raster on procedural scenes (CSV)"));
    CLI::App* sub = cmd.app;
    sub->add_option("--out", opt->out,
                    "output folder (default results/bench, or results/bench/quick with --quick)");
    sub->add_flag("--quick", opt->quick, "reduced sweep: 160x120, tol 1, 0.1, 0.01 (under a minute)");
    sub->add_flag("--no-raster", opt->noRaster, "leave out the rasterizer's runs");
    sub->add_flag("--no-tile-plans", opt->noTilePlans,
                  "every warped ray plans its own slabs, and no subset is culled per tile (the ablation of tile sharing)");
    sub->add_flag("--no-chord-streams", opt->noChordStreams,
                  "every warped ray walks, none takes the lean path (the ablation of chord streams)");
    sub->add_flag("--no-occupancy", opt->noOccupancy,
                  "chords and slabs through empty cells are traced too (the ablation of the occupancy grid)");
    sub->add_option("--plan-block", opt->planBlock,
                    "pixels a side of a block of rays that share a slab plan (default: the renderer's; at most the 16-pixel tile)")
        ->check(integerIn(1, 16));
    sub->add_option("--sections", opt->sections,
                    "only these: triangles sweep baseline embree pixels subsets (default: all), or hitloss (run from the repository: its scenes/)")
        ->delimiter(',');
    sub->add_option("--scenes", opt->scenes,
                    "only these: still-life sphere-grid workshop knot (default: all)")
        ->delimiter(',');
    sub->add_option("--projections", opt->projections,
                    "sweep and baseline: only these projections, with perspective, the baseline's base (default: all)")
        ->delimiter(',');
    sub->add_option("--width", opt->width, "sweep image width (default 320, quick 160)")
        ->check(positiveInt());
    sub->add_option("--height", opt->height, "sweep image height (default 240, quick 120)")
        ->check(positiveInt());
    sub->add_option("--knot-triangles", opt->knot, "triangles of the knot scene (default 1000000, quick 200000)")
        ->check(integerIn(1000, 50'000'000));

    cmd.run = [opt, common = cmd.common]() -> int {
        BenchOptions o;
        o.quick = opt->quick;
        o.out = opt->out.empty() ? (opt->quick ? "results/bench/quick" : "results/bench") : opt->out;
        o.raster = !opt->noRaster;
        o.tilePlans = !opt->noTilePlans;
        o.chordStreams = !opt->noChordStreams;
        o.occupancy = !opt->noOccupancy;
        o.planBlock = opt->planBlock;
        o.quiet = common->quiet;
        o.sections = opt->sections;
        o.scenes = opt->scenes;
        o.projections = opt->projections;
        o.width = opt->width;
        o.height = opt->height;
        o.knotTriangles = opt->knot;
        const int rc = runBench(o);
        if (!o.quiet) std::printf("bench: CSVs in %s\n", o.out.string().c_str());
        return rc;
    };
    return cmd;
}

}  // namespace cz
