// The options shared by every subcommand.
#include "cezanne/cli/command.h"
#include "cezanne/cli/validators.h"

namespace cz {

Command makeCommand(CLI::App* sub) {
    Command cmd;
    cmd.app = sub;
    cmd.common = std::make_shared<CommonOptions>();
    sub->add_option("--threads", cmd.common->threads, "worker threads (default: all cores)")
        ->check(integerIn(0, 65536));
    sub->add_flag("--quiet", cmd.common->quiet, "no progress bar and no summary");
    return cmd;
}

}  // namespace cz
