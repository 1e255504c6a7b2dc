// libFuzzer harness: the editor's request bodies (POST /api/edit) through
// EditSession::edit as the server hands them over: the JSON parse, the key paths and
// values, then the scene parser's validation; an accepted edit is undone. The
// session's worker is held, so nothing renders.
#include "cezanne/common/error.h"
#include "cezanne/common/limits.h"
#include "cezanne/edit/session.h"

#include <unistd.h>

#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <string>

namespace {
cz::EditSession* session = nullptr;  // one for the whole run (its worker is a thread)
}

extern "C" int LLVMFuzzerInitialize(int*, char***) {
    cz::setDefaultMemoryLimit(256.0 * (1 << 20));
    const char* tmp = std::getenv("TMPDIR");
    // The scene's folder is the base of relative mesh paths an edit may name: an
    // empty folder of its own, so the harness reads no file of the machine by them.
    const std::filesystem::path dir =
        std::filesystem::path(tmp ? tmp : "/tmp") / ("cezanne-fuzz-edit-" + std::to_string(getpid()));
    std::filesystem::create_directories(dir);
    const std::filesystem::path scene = dir / "scene.toml";
    std::ofstream(scene) << "[image]\nwidth = 16\nheight = 12\nspp = 1\n[camera]\neye = [0, 0, 5]\n"
                            "[[material]]\nname = \"red\"\ncolor = [1, 0, 0]\n"
                            "[[object]]\nshape = \"sphere\"\nmaterial = \"red\"\n"
                            "[[object]]\nshape = \"box\"\ntranslate = [2, 0, 0]\n";
    cz::EditSession::Options options;
    options.previews = false;
    session = new cz::EditSession(scene, options);
    session->hold(true);
    return 0;
}

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
    const std::string body(reinterpret_cast<const char*>(data), size);
    // The harness keeps the 256 MiB limit: edits that raise it are skipped.
    if (body.find("max_memory_gb") != std::string::npos) return 0;
    try {
        // As the server's parseBody: an empty body is {}, anything else must be JSON.
        const nlohmann::json j = body.empty() ? nlohmann::json::object() : nlohmann::json::parse(body);
        session->edit(j);
        session->undo();
    } catch (const cz::EditRefused&) {
    } catch (const cz::InputError&) {
    } catch (const nlohmann::json::exception&) {
    }
    return 0;
}
