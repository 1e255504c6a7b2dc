// cezanne check: placeholder until its stage lands (prints an error, exit 1).
#include "cezanne/cli/command.h"
#include "cezanne/common/error.h"

namespace cz {

Command addCheckCommand(CLI::App& app) {
    Command cmd = makeCommand(app.add_subcommand("check", "check (not built yet)"));
    cmd.run = [] () -> int { throw RenderError("'check' is not built yet"); };
    return cmd;
}

}  // namespace cz
