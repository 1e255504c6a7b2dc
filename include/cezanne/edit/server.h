// The editor's HTTP server: the page and the JSON API over one EditSession,
// every request checked against a random token (403 without it).
#pragma once

#include "cezanne/edit/session.h"

#include <memory>
#include <string>

namespace cz {

// 32 hex digits from the system's random source.
std::string randomToken();

class EditServer {
public:
    EditServer(EditSession& session, std::string token);
    ~EditServer();  // stops the server if it runs
    // Binds `host`:`port` (0: any free port) and returns the port; throws InputError.
    int bind(const std::string& host, int port);
    // Serves until stop() (blocking); start() does it on a thread of its own.
    void listen();
    void start();
    void stop();
    const std::string& token() const;

private:
    struct Impl;
    std::unique_ptr<Impl> impl_;
};

}  // namespace cz
