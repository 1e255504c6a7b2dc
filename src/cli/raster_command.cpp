// cezanne raster: placeholder until its stage lands (prints an error, exit 1).
#include "cezanne/cli/command.h"
#include "cezanne/common/error.h"

namespace cz {

Command addRasterCommand(CLI::App& app) {
    Command cmd = makeCommand(app.add_subcommand("raster", "raster (not built yet)"));
    cmd.run = [] () -> int { throw RenderError("'raster' is not built yet"); };
    return cmd;
}

}  // namespace cz
