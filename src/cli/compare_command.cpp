// cezanne compare: placeholder until its stage lands (prints an error, exit 1).
#include "cezanne/cli/command.h"
#include "cezanne/common/error.h"

namespace cz {

Command addCompareCommand(CLI::App& app) {
    Command cmd = makeCommand(app.add_subcommand("compare", "compare (not built yet)"));
    cmd.run = [] () -> int { throw RenderError("'compare' is not built yet"); };
    return cmd;
}

}  // namespace cz
