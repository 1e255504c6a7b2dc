// The one error type for bad input (docs/limits.md): it names the file, the line, the key
// and what was expected, and the command line turns it into exit code 2.
#pragma once

#include <stdexcept>
#include <string>

namespace cz {

struct SourceLoc {
    std::string file;  // as the user gave it
    int line = 0;      // 1-based; 0 when unknown
};

class InputError : public std::runtime_error {
public:
    // Formats "FILE:LINE: KEY: MESSAGE" (parts that are empty are left out).
    InputError(const SourceLoc& loc, const std::string& key, const std::string& message);
    explicit InputError(const std::string& message) : std::runtime_error(message) {}
};

// A failure while rendering (exit code 1), not the user's input.
class RenderError : public std::runtime_error {
public:
    using std::runtime_error::runtime_error;
};

std::string formatLocation(const SourceLoc& loc, const std::string& key);

}  // namespace cz
