// Formatting of input errors: "file:line: key: message".
#include "cezanne/common/error.h"

namespace cz {

std::string formatLocation(const SourceLoc& loc, const std::string& key) {
    std::string out;
    if (!loc.file.empty()) {
        out += loc.file;
        if (loc.line > 0) out += ":" + std::to_string(loc.line);
        out += ": ";
    }
    if (!key.empty()) out += "key '" + key + "': ";
    return out;
}

InputError::InputError(const SourceLoc& loc, const std::string& key, const std::string& message)
    : std::runtime_error(formatLocation(loc, key) + message) {}

}  // namespace cz
