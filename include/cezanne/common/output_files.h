// A command's output files as one set: each written to a temporary beside it, then
// all renamed together; a failure, a full disk or SIGINT/SIGTERM leaves the earlier
// files as they were and no temporary behind.
#pragma once

#include <filesystem>
#include <functional>
#include <string>
#include <string_view>
#include <vector>

namespace cz {

class OutputSet {
public:
    OutputSet() = default;
    OutputSet(const OutputSet&) = delete;
    OutputSet& operator=(const OutputSet&) = delete;
    // Removes the temporaries of a set that was not committed.
    ~OutputSet();

    // Writes `bytes` to a fresh temporary beside `final` (creating the folder).
    // Throws RenderError naming `final` (disk full, no permission, ...).
    void stage(const std::filesystem::path& final, std::string_view bytes);
    // Lets `write` fill the temporary path itself (it must create the file there).
    void stageWith(const std::filesystem::path& final,
                   const std::function<void(const std::filesystem::path& temporary)>& write);

    // Renames every temporary onto its final name. If one rename fails, the files
    // renamed before it get their earlier contents back (or go, where there were
    // none), so the set is there whole or not at all; throws RenderError. A
    // SIGINT/SIGTERM arriving meanwhile waits until the set is whole or undone.
    void commit();

    const std::vector<std::filesystem::path>& finals() const { return finals_; }

private:
    std::vector<std::filesystem::path> finals_, temps_;
    std::vector<int> slots_;  // the signal handler's registry entries of temps_
    void discard();
};

// SIGINT and SIGTERM: remove every registered temporary, print one line and exit
// with 130 or 143. SIGXFSZ is ignored so a file size limit (`ulimit -f`) shows as a
// write error (exit 1) rather than killing the process. Call once, early in main.
void installSignalCleanup();

// A temporary name beside `final`: same folder (the rename is atomic), hidden, unique
// per process and call.
std::filesystem::path temporaryFor(const std::filesystem::path& final, const char* tag = "tmp");

// One file as a set of one: `bytes` to a temporary beside `path`, then renamed
// (the old file stays whole until the new one is). Throws RenderError.
void writeFileAtomic(const std::filesystem::path& path, std::string_view bytes);

// Creates the folder `file` goes in if it is missing; throws RenderError.
void makeFolderFor(const std::filesystem::path& file);

}  // namespace cz
