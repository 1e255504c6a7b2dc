// One editing session of `cezanne edit`: the scene as a TOML document, its
// history (undo, redo), edits validated by the scene parser, and a render worker
// that always renders the latest version (older work is cancelled between tiles),
// first as a quick preview, then refined to the scene's own settings.
#pragma once

#include "cezanne/image/pixel.h"

#include <nlohmann/json.hpp>

#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <filesystem>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <thread>
#include <vector>

namespace cz {

// A request the session refuses: `status` 400 (malformed or invalid), 404, 409.
struct EditRefused {
    int status = 400;
    std::string message;
};

// Where the worker's time for one frame went (milliseconds) and what it reused.
// The scene build and fit of a version are counted in its first frame only.
struct FrameTiming {
    double resolve = 0.0;  // resolving the version at the stage's resolution
    double embree = 0.0;   // building the Embree scene (0 when the geometry was kept)
    double fit = 0.0;      // fitting the subsets whose fit inputs changed
    double trace = 0.0;    // tracing and shading (or reshading)
    double encode = 0.0;   // the view's pixels and PNG encoding
    bool embreeKept = false;  // the Embree scene of an earlier version was used
    int fitsKept = 0, fitsMade = 0;  // fitted subsets reused, fitted anew
};

// {resolve_ms, embree_ms, fit_ms, trace_ms, encode_ms, embree_kept, fits_kept, fits_made}
nlohmann::json timingJson(const FrameTiming& timing);

// One picture of the visualization window.
struct EditFrame {
    uint64_t seq = 0;       // frames published so far, this one included
    uint64_t version = 0;   // the scene version it shows
    int stage = 0;          // 0: the quick preview; the last is the scene's own settings
    bool final = false;     // at the scene's own resolution and samples
    bool reshaded = false;  // made from the cached shading inputs, not traced again
    std::string view;       // traced, raster, paint, z, residual, flags, ids
    int width = 0, height = 0;
    double renderSeconds = 0.0;  // render (or reshade) of this frame, encoding excluded
    FrameTiming timing;
    std::vector<uint8_t> rgb;  // the view's 8-bit pixels, row by row from the top
    // The picture as PNG, encoded on first request (the page takes the raw pixels).
    const std::string& png() const;

private:
    mutable std::once_flag pngOnce_;
    mutable std::string png_;
};

struct SessionStats {
    uint64_t edits = 0;      // accepted edits, undo and redo included
    uint64_t refused = 0;    // edits refused as invalid
    uint64_t renders = 0;    // renders begun
    uint64_t cancelled = 0;  // renders dropped because a newer version came
    uint64_t reshades = 0;   // final frames made by reshading
    uint64_t embreeBuilds = 0, embreeKept = 0;  // versions that built / kept the Embree scene
    uint64_t fitsMade = 0, fitsKept = 0;        // subset fits computed / reused
};

class EditSession {
public:
    struct Options {
        double tol = 0.05;          // as `cezanne render`'s default
        bool previews = true;       // false: render only the final frame
        bool reuse = true;          // false: every version built from scratch (for measuring)
        std::optional<uint64_t> seed;  // default: the scene's [image] seed
    };
    // Loads and validates `sceneFile` (throws InputError) and starts the worker.
    // `initial` edits (the command line's --width and the like) go into the
    // document before anything renders.
    EditSession(const std::filesystem::path& sceneFile, const Options& options,
                const nlohmann::json& initial = nlohmann::json::object());
    ~EditSession();
    EditSession(const EditSession&) = delete;
    EditSession& operator=(const EditSession&) = delete;

    // The document as JSON, with the resolved values the windows draw.
    nlohmann::json sceneJson() const;
    // Applies {"set": {"a.b.0.c": value, ...}} (null removes a key; with
    // "merge": true it replaces the last undo step instead of adding one). Returns the new
    // version; throws EditRefused (400 with the parser's message) and leaves the
    // scene and its picture as they were.
    uint64_t edit(const nlohmann::json& body);
    uint64_t undo();  // throws EditRefused 409 when there is nothing to undo
    uint64_t redo();
    // traced | raster | paint | z | residual | flags | ids; re-renders.
    void setView(const std::string& view);
    // Writes the current document to the scene's own file (empty name) or to a new
    // file `name` in its folder, atomically. Returns the path written.
    std::filesystem::path save(const std::string& name);
    // The latest frame; waits up to `wait` for one of version >= `version`, newer
    // than frame `afterSeq` (and final, if asked). Null before the first frame.
    std::shared_ptr<const EditFrame> frame(uint64_t version, bool final, uint64_t afterSeq,
                                           std::chrono::milliseconds wait) const;
    // The warped scene as JSON for the transform window (coarse tessellation).
    nlohmann::json warpJson() const;
    nlohmann::json statusJson() const;
    SessionStats stats() const;
    uint64_t version() const;
    std::string documentText() const;
    // The last final traced picture, all channels (the save round trip's reference).
    std::optional<Image> lastFinalImage(uint64_t* version = nullptr) const;
    // Holds the worker before its next render (tests of latest-wins), and lets it go.
    void hold(bool on);

private:
    struct Impl;
    std::unique_ptr<Impl> impl_;
};

}  // namespace cz
