// cezanne edit: the interactive editor, a local web server with the page and the
// JSON API (docs/editor.md); serves until interrupted.
#include "cezanne/cli/validators.h"
#include "cezanne/cli/command.h"
#include "cezanne/cli/scene_setup.h"
#include "cezanne/edit/server.h"
#include "cezanne/edit/session.h"

#include <csignal>
#include <cstdio>
#include <atomic>
#include <chrono>
#include <thread>

namespace cz {
namespace {

volatile std::sig_atomic_t gStopRequested = 0;
void onStopSignal(int) { gStopRequested = 1; }

}  // namespace

Command addEditCommand(CLI::App& app) {
    struct Options {
        std::string scene;
        int port = 8640;
        std::string bind = "127.0.0.1";
        double tol = 0.05;
        bool noPreviews = false;
        bool noReuse = false;
        SceneOverrides overrides;
    };
    auto opt = std::make_shared<Options>();
    Command cmd = makeCommand(app.add_subcommand("edit", "edit a scene live in the browser"));
    CLI::App* sub = cmd.app;
    sub->add_option("scene", opt->scene, "scene file (TOML)")->required();
    sub->add_option("--port", opt->port, "port to listen on (default 8640; 0: any free port)")
        ->check(integerIn(0, 65535));
    sub->add_option("--bind", opt->bind, "address to listen on (default 127.0.0.1, this machine only)");
    sub->add_option("--tol", opt->tol, "chord and residual tolerance in pixels (default 0.05)")
        ->check(positiveNumber());
    sub->add_flag("--no-previews", opt->noPreviews, "render only at the scene's own settings");
    sub->add_flag("--no-reuse", opt->noReuse,
                  "build, fit and trace every version from scratch (to measure what reuse saves)");
    addSceneOverrides(sub, opt->overrides);
    cmd.run = [opt, common = cmd.common]() -> int {
        nlohmann::json initial = nlohmann::json::object();  // written into the scene: Save keeps them
        if (opt->overrides.width) initial["image.width"] = *opt->overrides.width;
        if (opt->overrides.height) initial["image.height"] = *opt->overrides.height;
        if (opt->overrides.spp) initial["image.spp"] = *opt->overrides.spp;
        EditSession::Options so;
        so.tol = opt->tol;
        so.previews = !opt->noPreviews;
        so.reuse = !opt->noReuse;
        EditSession session(opt->scene, so, initial);
        EditServer server(session, randomToken());
        const int port = server.bind(opt->bind, opt->port);
        if (opt->bind != "127.0.0.1" && opt->bind != "localhost" && opt->bind != "::1" && !common->quiet)
            std::fprintf(stderr, "cezanne: warning: listening on %s: other machines can reach the editor "
                                 "(the token still guards it)\n", opt->bind.c_str());
        const std::string host = opt->bind.find(':') != std::string::npos ? "[" + opt->bind + "]" : opt->bind;
        std::printf("cezanne edit: http://%s:%d/?token=%s\n", host.c_str(), port, server.token().c_str());
        std::fflush(stdout);
        // Ctrl-C or SIGTERM: the handler only sets a flag; a watcher stops the server.
        struct sigaction sa {};
        sa.sa_handler = onStopSignal;
        sigemptyset(&sa.sa_mask);
        sigaction(SIGINT, &sa, nullptr);
        sigaction(SIGTERM, &sa, nullptr);
        std::atomic<bool> done{false};
        std::thread watcher([&server, &done] {
            while (!gStopRequested && !done) std::this_thread::sleep_for(std::chrono::milliseconds(50));
            server.stop();
        });
        server.listen();
        done = true;
        watcher.join();
        if (!common->quiet && gStopRequested) std::fprintf(stderr, "cezanne edit: stopped\n");
        return 0;
    };
    return cmd;
}

}  // namespace cz
