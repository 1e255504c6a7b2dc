// `cezanne bench` (issue 6): the speed-against-error sweep of the ray tracer and
// the forward rasterizer on the bench scenes and projections, the baseline ratios
// (each projection against perspective; cezanne's primary visibility against a
// bare Embree packet loop), and scaling with pixels, triangles and subsets.
// Every section writes one CSV into the output folder; results/plot.py draws them.
//
//   sweep.csv        scene x projection x {trace, raster} x tol: time, chords per
//                    ray, segments per pixel, triangles, error against the reference
//   crosscheck.csv   the reference (render at tol 0.001) against raster at its
//                    finest tol
//   baseline.csv     each projection's time over perspective's (tol 0.05), wall
//                    clock and process CPU
//   embree.csv       cezanne's visibility against bare rtcIntersect16/8/1 loops
//                    (wall clock, and CPU against the bare16 ones)
//   scaling_pixels.csv, scaling_triangles.csv, scaling_subsets.csv
//   machine.csv      CPU, threads, Embree version, resolution of each section
#pragma once

#include <filesystem>
#include <string>
#include <vector>

namespace cz {

struct BenchOptions {
    std::filesystem::path out = "results/bench";
    bool quick = false;      // small images, fewer tols and sizes: under a minute
    bool raster = true;      // false: the raster columns are left out
    bool quiet = false;      // no line per run
    std::vector<std::string> sections;  // empty: all (sweep baseline embree pixels triangles subsets)
    std::vector<std::string> scenes;    // empty: all bench scenes
    std::vector<std::string> projections;  // sweep and baseline: only these (and perspective); empty: all
    int width = 0, height = 0;          // 0: by mode (full 320x240, quick 160x120)
    long knotTriangles = 0;             // the knot scene's mesh; 0: full 1M, quick 200k
    bool tilePlans = true;              // false: every warped ray plans its own slabs
    bool chordStreams = true;           // false: every ray walks (RenderSettings::chordStreams)
    bool occupancy = true;              // false: no chord is culled by the occupancy grid
    int planBlock = 0;                  // pixels a side of a shared plan; 0: RenderSettings' default
};

// Runs the chosen sections; returns 0. Throws RenderError when a CSV cannot be
// written and InputError for an unknown scene or section.
int runBench(const BenchOptions& options);

}  // namespace cz
