// How subcommands plug into the one `cezanne` executable: each file in src/cli/
// adds its subcommand to the app and returns what to run when it is chosen.
#pragma once

#include <CLI/CLI.hpp>

#include <functional>
#include <memory>

namespace cz {

// Options every subcommand takes (docs/outputs.md).
struct CommonOptions {
    int threads = 0;     // 0: all cores
    bool quiet = false;  // no progress, no summary
};

struct Command {
    CLI::App* app = nullptr;
    std::shared_ptr<CommonOptions> common;
    // Returns the exit code; throws InputError (-> 2) or RenderError (-> 1).
    std::function<int()> run;
};

// Adds --threads and --quiet to `sub` and returns a Command with them bound.
Command makeCommand(CLI::App* sub);

Command addRenderCommand(CLI::App& app);
Command addRasterCommand(CLI::App& app);
Command addCompareCommand(CLI::App& app);
Command addPaintCommand(CLI::App& app);
Command addCheckCommand(CLI::App& app);
Command addBenchCommand(CLI::App& app);
Command addStmapCommand(CLI::App& app);
Command addSweepCommand(CLI::App& app);
Command addWarpCommand(CLI::App& app);  // src/cli/warp_command.cpp
Command addEditCommand(CLI::App& app);  // src/cli/edit_command.cpp

}  // namespace cz
