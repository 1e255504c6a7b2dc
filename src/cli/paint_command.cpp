// cezanne paint: placeholder until its stage lands (prints an error, exit 1).
#include "cezanne/cli/command.h"
#include "cezanne/common/error.h"

namespace cz {

Command addPaintCommand(CLI::App& app) {
    Command cmd = makeCommand(app.add_subcommand("paint", "paint (not built yet)"));
    cmd.run = [] () -> int { throw RenderError("'paint' is not built yet"); };
    return cmd;
}

}  // namespace cz
