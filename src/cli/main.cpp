// The `cezanne` executable: parses the command line, sets up threads and the FPU,
// runs the chosen subcommand and maps errors to exit codes (docs/outputs.md).
#include "cezanne/cli/command.h"
#include "cezanne/cli/validators.h"
#include "cezanne/common/error.h"
#include "cezanne/common/output_files.h"

#include <tbb/global_control.h>
#include <xmmintrin.h>
#include <pmmintrin.h>

#include <cstdio>
#include <exception>
#include <memory>
#include <thread>

int main(int argc, char** argv) {
    CLI::App app{"cezanne: a ray tracer for non-realistic projections"};
    app.require_subcommand(1);
    std::vector<cz::Command> commands = {
        cz::addRenderCommand(app), cz::addRasterCommand(app), cz::addCompareCommand(app),
        cz::addPaintCommand(app),  cz::addCheckCommand(app),  cz::addBenchCommand(app),
        cz::addStmapCommand(app), cz::addSweepCommand(app)};
    commands.push_back(cz::addWarpCommand(app));
    commands.push_back(cz::addEditCommand(app));

    try {
        app.parse(argc, argv);
    } catch (const CLI::ParseError& e) {
        if (e.get_exit_code() == 0) return app.exit(e);  // --help
        // Bad arguments are bad input: one line in the scene errors' style, exit 2.
        std::fprintf(stderr, "cezanne: error: %s\n", cz::parseErrorMessage(e, app, argc, argv).c_str());
        return 2;
    }

    // SIGINT/SIGTERM remove the temporaries of outputs being written and exit 130/143.
    cz::installSignalCleanup();

    // Embree wants flush-to-zero and denormals-are-zero, set before TBB starts its
    // workers (they inherit the control word).
    _MM_SET_FLUSH_ZERO_MODE(_MM_FLUSH_ZERO_ON);
    _MM_SET_DENORMALS_ZERO_MODE(_MM_DENORMALS_ZERO_ON);

    for (auto& cmd : commands) {
        if (!cmd.app || !cmd.app->parsed()) continue;
        const int threads = cmd.common->threads > 0
                                ? cmd.common->threads
                                : int(std::max(1u, std::thread::hardware_concurrency()));
        tbb::global_control control(tbb::global_control::max_allowed_parallelism, threads);
        const std::string name = cmd.app->get_name();
        try {
            return cmd.run();
        } catch (const cz::InputError& e) {
            std::fprintf(stderr, "cezanne: error: %s\n", e.what());
            return 2;
        } catch (const std::bad_alloc&) {
            std::fprintf(stderr, "cezanne: error: %s: out of memory\n", name.c_str());
            return 1;
        } catch (const std::exception& e) {
            std::fprintf(stderr, "cezanne: error: %s failed: %s\n", name.c_str(), e.what());
            return 1;
        }
    }
    return 2;
}
