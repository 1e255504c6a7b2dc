// The command line's number checks and its parse error messages.
#include "cezanne/cli/validators.h"

#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstdlib>

namespace cz {

namespace {

std::string num(double v) {
    char buf[32];
    std::snprintf(buf, sizeof buf, "%.6g", v);
    return buf;
}

std::string inQuotes(const std::string& s) {
    std::string out = "'";
    out += s.size() > 40 ? s.substr(0, 40) + "..." : s;
    out += "'";
    return out;
}

std::string intervalText(double lo, Bound loKind, double hi, Bound hiKind) {
    if (loKind == Bound::None && hiKind == Bound::None) return "a number";
    if (hiKind == Bound::None) return std::string("a number ") + (loKind == Bound::Open ? "> " : ">= ") + num(lo);
    if (loKind == Bound::None) return std::string("a number ") + (hiKind == Bound::Open ? "< " : "<= ") + num(hi);
    return std::string("a number in ") + (loKind == Bound::Open ? "(" : "[") + num(lo) + ", " +
           num(hi) + (hiKind == Bound::Open ? ")" : "]");
}

}  // namespace

CLI::Validator numberIn(double lo, Bound loKind, double hi, Bound hiKind) {
    const std::string what = intervalText(lo, loKind, hi, hiKind);
    return CLI::Validator(
        [=](std::string& text) -> std::string {
            const char* s = text.c_str();
            char* end = nullptr;
            errno = 0;
            const double v = std::strtod(s, &end);
            if (text.empty() || end == s || *end != '\0')
                return inQuotes(text) + " is not a number: expected " + what;
            if (!std::isfinite(v) || errno == ERANGE)
                return "expected " + what + " (finite), got " + inQuotes(text);
            const bool below = loKind == Bound::Open ? !(v > lo) : loKind == Bound::Closed && v < lo;
            const bool above = hiKind == Bound::Open ? !(v < hi) : hiKind == Bound::Closed && v > hi;
            if (below || above) return "expected " + what + ", got " + inQuotes(text);
            return "";
        },
        what);
}

CLI::Validator integerIn(int64_t lo, int64_t hi) {
    const std::string what = hi == INT64_MAX || hi == INT32_MAX
                                 ? "an integer >= " + std::to_string(lo)
                                 : "an integer in [" + std::to_string(lo) + ", " +
                                       std::to_string(hi) + "]";
    return CLI::Validator(
        [=](std::string& text) -> std::string {
            const char* s = text.c_str();
            char* end = nullptr;
            errno = 0;
            const long long v = std::strtoll(s, &end, 10);
            if (text.empty() || end == s || *end != '\0') {
                char* fend = nullptr;
                std::strtod(s, &fend);
                const bool isNumber = !text.empty() && fend != s && *fend == '\0';
                return inQuotes(text) + (isNumber ? " is not an integer" : " is not a number") +
                       ": expected " + what;
            }
            if (errno == ERANGE || v < lo || v > hi) {
                std::string range = what;
                const bool tooLarge = v > hi || (errno == ERANGE && v > 0);
                if (tooLarge && (hi == INT64_MAX || hi == INT32_MAX))
                    range += " and at most " + std::to_string(hi);
                return "expected " + range + ", got " + inQuotes(text);
            }
            return "";
        },
        what);
}

std::string parseErrorMessage(const CLI::ParseError& e, const CLI::App& app, int argc,
                              char** argv) {
    // `cezanne foo`: CLI11 says only that a subcommand is required.
    std::string commands;
    bool known = false;
    for (const CLI::App* sub : app.get_subcommands([](const CLI::App*) { return true; })) {
        commands += (commands.empty() ? "" : ", ") + sub->get_name();
        if (argc > 1 && sub->get_name() == argv[1]) known = true;
    }
    if (argc > 1 && !known && argv[1][0] != '-')
        return "unknown command " + inQuotes(argv[1]) + ": expected one of " + commands;
    if (argc <= 1) return "expected a command: one of " + commands;
    std::string msg = e.what();
    // CLI11 appends "Run with --help ..." on some errors: keep one line.
    for (char& c : msg)
        if (c == '\n') c = ' ';
    while (!msg.empty() && msg.back() == ' ') msg.pop_back();
    return msg;
}

}  // namespace cz
