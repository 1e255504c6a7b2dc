// The editor's HTTP API (cpp-httplib) over an EditSession; see docs/editor.md.
#include "cezanne/edit/server.h"

#include "cezanne/common/error.h"
#include "cezanne/edit/web_assets.h"

#include <httplib.h>

#include <algorithm>
#include <chrono>
#include <random>
#include <thread>

namespace cz {

using nlohmann::json;

std::string randomToken() {
    std::random_device rd;
    static const char* hex = "0123456789abcdef";
    std::string t;
    for (int i = 0; i < 4; ++i) {
        const uint32_t v = rd();
        for (int k = 0; k < 8; ++k) t += hex[(v >> (4 * k)) & 15u];
    }
    return t;
}

namespace {

// Compares in time independent of where the strings differ.
bool sameToken(const std::string& a, const std::string& b) {
    if (a.size() != b.size()) return false;
    unsigned diff = 0;
    for (size_t i = 0; i < a.size(); ++i) diff |= unsigned(a[i] ^ b[i]);
    return diff == 0;
}

void sendJson(httplib::Response& res, const json& j, int status = 200) {
    res.status = status;
    res.set_content(j.dump(), "application/json");
}

void sendError(httplib::Response& res, int status, const std::string& message) {
    sendJson(res, {{"error", message}, {"message", "cezanne: error: " + message}}, status);
}

// The deepest nesting of arrays and objects in a JSON text (strings skipped), read
// before the parser, which would spend seconds and hundreds of MB on a body of
// nested brackets.
int jsonDepth(const std::string& body) {
    int depth = 0, deepest = 0;
    bool inString = false;
    for (size_t k = 0; k < body.size(); ++k) {
        const char c = body[k];
        if (inString) {
            if (c == '\\') ++k;
            else if (c == '"') inString = false;
        } else if (c == '"') {
            inString = true;
        } else if (c == '[' || c == '{') {
            deepest = std::max(deepest, ++depth);
        } else if (c == ']' || c == '}') {
            --depth;
        }
    }
    return deepest;
}
constexpr int kMaxJsonDepth = 32;  // an edit is a few levels deep

json parseBody(const httplib::Request& req) {
    if (req.body.empty()) return json::object();
    if (const int d = jsonDepth(req.body); d > kMaxJsonDepth)
        throw EditRefused{400, "request body: nested " + std::to_string(d) + " deep: expected at most " +
                                   std::to_string(kMaxJsonDepth) + " levels of arrays and objects"};
    try {
        return json::parse(req.body);
    } catch (const json::exception& e) {
        throw EditRefused{400, std::string("request body: not JSON: ") + e.what()};
    }
}

uint64_t numberParam(const httplib::Request& req, const char* key, uint64_t fallback) {
    if (!req.has_param(key)) return fallback;
    const std::string v = req.get_param_value(key);
    if (v.empty() || v.size() > 19 || v.find_first_not_of("0123456789") != std::string::npos)
        throw EditRefused{400, std::string("query ") + key + ": expected a non-negative integer"};
    return std::stoull(v);
}

}  // namespace

struct EditServer::Impl {
    EditSession& session;
    std::string token;
    httplib::Server server;
    std::thread thread;

    Impl(EditSession& s, std::string t) : session(s), token(std::move(t)) {}

    // Runs `f`, turning refusals and bad input into 4xx answers.
    template <class F>
    void guarded(httplib::Response& res, F&& f) {
        try {
            f();
        } catch (const EditRefused& r) {
            sendError(res, r.status, r.message);
        } catch (const InputError& e) {
            sendError(res, 400, e.what());
        } catch (const json::exception& e) {
            sendError(res, 400, std::string("request: ") + e.what());
        }
    }

    void routes() {
        server.set_payload_max_length(4u << 20);
        server.set_read_timeout(5, 0);
        server.set_write_timeout(5, 0);
        server.set_pre_routing_handler([this](const httplib::Request& req, httplib::Response& res) {
            std::string given = req.get_header_value("X-Cezanne-Token");
            if (given.empty() && req.has_param("token")) given = req.get_param_value("token");
            if (!sameToken(given, token)) {
                sendError(res, 403, "missing or wrong token (use the URL `cezanne edit` printed)");
                return httplib::Server::HandlerResponse::Handled;
            }
            res.set_header("Cache-Control", "no-store");
            return httplib::Server::HandlerResponse::Unhandled;
        });
        server.set_exception_handler([](const httplib::Request&, httplib::Response& res, std::exception_ptr ep) {
            std::string what = "internal error";
            try {
                if (ep) std::rethrow_exception(ep);
            } catch (const std::exception& e) {
                what = e.what();
            } catch (...) {
            }
            sendError(res, 500, what);
        });

        server.Get("/", [](const httplib::Request&, httplib::Response& res) {
            // One page: the style and the script inlined, so no request goes without the token.
            std::string page(webAsset("index.html").value_or("missing page"));
            const auto inlineAt = [&page](const std::string& mark, const std::string& open, std::string_view body,
                                          const std::string& close) {
                const size_t at = page.find(mark);
                if (at != std::string::npos) page.replace(at, mark.size(), open + std::string(body) + close);
            };
            inlineAt("<!--STYLE-->", "<style>\n", webAsset("style.css").value_or(""), "</style>");
            inlineAt("<!--SCRIPT-->", "<script>\n", webAsset("app.js").value_or(""), "</script>");
            res.set_header("Content-Security-Policy",
                           "default-src 'self'; img-src 'self' blob: data:; style-src 'unsafe-inline'; "
                           "script-src 'unsafe-inline'; connect-src 'self'");
            res.set_content(page, "text/html; charset=utf-8");
        });
        server.Get("/api/scene", [this](const httplib::Request&, httplib::Response& res) {
            guarded(res, [&] { sendJson(res, session.sceneJson()); });
        });
        server.Get("/api/status", [this](const httplib::Request&, httplib::Response& res) {
            guarded(res, [&] { sendJson(res, session.statusJson()); });
        });
        server.Post("/api/edit", [this](const httplib::Request& req, httplib::Response& res) {
            guarded(res, [&] {
                const auto t0 = std::chrono::steady_clock::now();
                const uint64_t version = session.edit(parseBody(req));
                // The edit applied and validated (parsed and resolved as `cezanne check` would).
                const double ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
                sendJson(res, {{"version", version}, {"validate_ms", ms}});
            });
        });
        server.Post("/api/undo", [this](const httplib::Request&, httplib::Response& res) {
            guarded(res, [&] { sendJson(res, {{"version", session.undo()}}); });
        });
        server.Post("/api/redo", [this](const httplib::Request&, httplib::Response& res) {
            guarded(res, [&] { sendJson(res, {{"version", session.redo()}}); });
        });
        server.Post("/api/view", [this](const httplib::Request& req, httplib::Response& res) {
            guarded(res, [&] {
                const json body = parseBody(req);
                if (!body.contains("view") || !body["view"].is_string())
                    throw EditRefused{400, "expected {\"view\": \"traced\" | \"raster\" | ...}"};
                session.setView(body["view"].get<std::string>());
                sendJson(res, {{"version", session.version()}});
            });
        });
        server.Post("/api/save", [this](const httplib::Request& req, httplib::Response& res) {
            guarded(res, [&] {
                const json body = parseBody(req);
                std::string name;
                if (body.contains("file")) {
                    if (!body["file"].is_string()) throw EditRefused{400, "file: expected a string"};
                    name = body["file"].get<std::string>();
                }
                sendJson(res, {{"path", session.save(name).string()}});
            });
        });
        server.Get("/api/warp", [this](const httplib::Request&, httplib::Response& res) {
            guarded(res, [&] { sendJson(res, session.warpJson()); });
        });
        server.Get("/api/frame", [this](const httplib::Request& req, httplib::Response& res) {
            guarded(res, [&] {
                const uint64_t after = numberParam(req, "version", 0);
                const uint64_t waitMs = std::min<uint64_t>(numberParam(req, "wait", 0), 10000);
                const bool wantFinal = req.has_param("final") && req.get_param_value("final") == "1";
                const uint64_t afterSeq = numberParam(req, "seq", 0);
                const auto f = session.frame(after, wantFinal, afterSeq, std::chrono::milliseconds(waitMs));
                if (!f) {  // none yet: no content (not an error a browser would log)
                    res.status = 204;
                    return;
                }
                res.set_header("X-Cezanne-Seq", std::to_string(f->seq));
                res.set_header("X-Cezanne-Version", std::to_string(f->version));
                res.set_header("X-Cezanne-Stage", std::to_string(f->stage));
                res.set_header("X-Cezanne-Final", f->final ? "1" : "0");
                res.set_header("X-Cezanne-Reshaded", f->reshaded ? "1" : "0");
                res.set_header("X-Cezanne-View", f->view);
                res.set_header("X-Cezanne-Render-Ms", std::to_string(f->renderSeconds * 1000.0));
                res.set_header("X-Cezanne-Timing", timingJson(f->timing).dump());
                res.set_header("X-Cezanne-Width", std::to_string(f->width));
                res.set_header("X-Cezanne-Height", std::to_string(f->height));
                if (req.has_param("format") && req.get_param_value("format") == "rgb") {
                    // Raw 8-bit RGB, row by row from the top: nothing to encode or decode.
                    res.set_content(reinterpret_cast<const char*>(f->rgb.data()), f->rgb.size(),
                                    "application/octet-stream");
                } else {
                    res.set_content(f->png(), "image/png");
                }
            });
        });
    }
};

EditServer::EditServer(EditSession& session, std::string token)
    : impl_(std::make_unique<Impl>(session, std::move(token))) {
    impl_->routes();
}

EditServer::~EditServer() { stop(); }

int EditServer::bind(const std::string& host, int port) {
    if (port < 0 || port > 65535) throw InputError(SourceLoc{}, "--port", "expected 0 .. 65535");
    if (port == 0) {
        const int p = impl_->server.bind_to_any_port(host);
        if (p <= 0) throw InputError(SourceLoc{}, "--bind", "cannot listen on " + host);
        return p;
    }
    if (!impl_->server.bind_to_port(host, port))
        throw InputError(SourceLoc{}, "--port",
                         "cannot listen on " + host + ":" + std::to_string(port) + " (in use, or a bad address)");
    return port;
}

void EditServer::listen() { impl_->server.listen_after_bind(); }

void EditServer::start() {
    impl_->thread = std::thread([this] { impl_->server.listen_after_bind(); });
}

void EditServer::stop() {
    impl_->server.stop();
    if (impl_->thread.joinable()) impl_->thread.join();
}

const std::string& EditServer::token() const { return impl_->token; }

}  // namespace cz
