// The run's limits: defaults from the machine, and their messages.
#include "cezanne/common/limits.h"

#include <unistd.h>

#include <cstdio>
#include <system_error>

namespace cz {

double physicalMemoryBytes() {
    const long pages = sysconf(_SC_PHYS_PAGES);
    const long pageSize = sysconf(_SC_PAGE_SIZE);
    if (pages <= 0 || pageSize <= 0) return 0.0;
    return static_cast<double>(pages) * static_cast<double>(pageSize);
}

namespace {
double defaultMemoryOverride = 0.0;
}  // namespace

void setDefaultMemoryLimit(double bytes) { defaultMemoryOverride = bytes; }

Limits::Limits()
    : maxMemoryBytes(defaultMemoryOverride > 0.0 ? defaultMemoryOverride
                                                 : 0.5 * physicalMemoryBytes()) {}

std::string formatBytes(double bytes) {
    char buf[64];
    if (bytes >= double(1 << 30)) {
        std::snprintf(buf, sizeof buf, "%.3g GiB", bytes / double(1 << 30));
    } else if (bytes >= double(1 << 20)) {
        std::snprintf(buf, sizeof buf, "%.3g MiB", bytes / double(1 << 20));
    } else {
        std::snprintf(buf, sizeof buf, "%.0f bytes", bytes);
    }
    return buf;
}

std::string memoryLimitText(const Limits& limits, bool scene) {
    char gb[32];
    std::snprintf(gb, sizeof gb, "%.3g", limits.maxMemoryBytes / double(1 << 30));
    if (limits.memoryRaised) return std::string("max_memory_gb = ") + gb + " (from [limits])";
    return std::string("max_memory_gb = ") + gb +
           (scene ? " (half the physical memory; a scene may raise it in [limits])"
                  : " (half the physical memory)");
}

std::string fileSizeRefusal(const std::filesystem::path& file, double maxBytes,
                            const std::string& limitName) {
    std::error_code ec;
    if (!std::filesystem::is_regular_file(file, ec)) return "";
    const auto size = std::filesystem::file_size(file, ec);
    if (ec || double(size) <= maxBytes) return "";
    // Appended piece by piece: "'" + string trips GCC 12's false -Wrestrict.
    std::string out = "'";
    out += file.string();
    out += "' is " + formatBytes(double(size)) + ", more than the limit of " + formatBytes(maxBytes);
    out += " (" + limitName + ")";
    return out;
}

}  // namespace cz
