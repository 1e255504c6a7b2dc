// cezanne bench: placeholder until its stage lands (prints an error, exit 1).
#include "cezanne/cli/command.h"
#include "cezanne/common/error.h"

namespace cz {

Command addBenchCommand(CLI::App& app) {
    Command cmd = makeCommand(app.add_subcommand("bench", "bench (not built yet)"));
    cmd.run = [] () -> int { throw RenderError("'bench' is not built yet"); };
    return cmd;
}

}  // namespace cz
