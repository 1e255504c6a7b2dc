// Command-line number checks with the scene file's rules and readable messages:
// "--tol: expected a number > 0, got 'nan'", "--width: 'abc' is not a number". They
// replace CLI11's range checks, which let NaN through and print the largest double
// in full.
#pragma once

#include <CLI/CLI.hpp>

#include <cstdint>

namespace cz {

enum class Bound { Open, Closed, None };

// A finite number in the interval given by lo and hi and how each end counts
// (Bound::None: no bound on that side).
CLI::Validator numberIn(double lo, Bound loKind, double hi, Bound hiKind);

inline CLI::Validator positiveNumber() { return numberIn(0, Bound::Open, 0, Bound::None); }
inline CLI::Validator nonNegativeNumber() { return numberIn(0, Bound::Closed, 0, Bound::None); }

// An integer (no fraction, no exponent) in [lo, hi].
CLI::Validator integerIn(int64_t lo, int64_t hi);

inline CLI::Validator positiveInt() { return integerIn(1, INT32_MAX); }
// A seed, the range the scene file's [image] seed takes.
inline CLI::Validator seedValue() { return integerIn(0, INT64_MAX); }

// What a CLI11 parse error becomes on stderr: one line after "cezanne: error: ",
// naming the word that was not a command where that was the fault.
std::string parseErrorMessage(const CLI::ParseError& e, const CLI::App& app, int argc,
                              char** argv);

}  // namespace cz
