// Formatting of input errors: "file:line: key: message".
#include "cezanne/common/error.h"

namespace cz {

std::string formatLocation(const SourceLoc& loc, const std::string& key) {
    std::string out;
    if (!loc.file.empty()) {
        out += loc.file;
        // Appended piece by piece: ":" + std::to_string(...) trips GCC 12's
        // false -Wrestrict in the string concatenation (GCC bug 105329).
        if (loc.line > 0) {
            out += ':';
            out += std::to_string(loc.line);
        }
        out += ": ";
    }
    if (!key.empty()) out += "key '" + key + "': ";
    return out;
}

InputError::InputError(const SourceLoc& loc, const std::string& key, const std::string& message)
    : std::runtime_error(formatLocation(loc, key) + message) {}

}  // namespace cz
