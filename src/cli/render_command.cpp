// cezanne render: placeholder until its stage lands (prints an error, exit 1).
#include "cezanne/cli/command.h"
#include "cezanne/common/error.h"

namespace cz {

Command addRenderCommand(CLI::App& app) {
    Command cmd = makeCommand(app.add_subcommand("render", "render (not built yet)"));
    cmd.run = [] () -> int { throw RenderError("'render' is not built yet"); };
    return cmd;
}

}  // namespace cz
