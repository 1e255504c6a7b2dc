// The tests' one scratch folder helper: a folder of the system's temp dir named
// for the test and the process, so that parallel ctest processes never share one.
#pragma once

#include <filesystem>
#include <string>

#include <unistd.h>

namespace cz {

// temp/cz-<name>-<pid>, created; emptied first where `fresh`.
inline std::filesystem::path testDir(const std::string& name, bool fresh = false) {
    const auto dir = std::filesystem::temp_directory_path() / ("cz-" + name + "-" + std::to_string(::getpid()));
    if (fresh) std::filesystem::remove_all(dir);
    std::filesystem::create_directories(dir);
    return dir;
}

}  // namespace cz
