// A counter-based random source for the painterly pass: every random number is a
// pure function of (seed, layer, stroke, stream), so output does not depend on
// threads or on the order work is done in.
#pragma once

#include <cstdint>

namespace cz {

// splitmix64's finalizer: a bijective mix of 64 bits.
inline std::uint64_t splitmix64(std::uint64_t x) {
    x += 0x9e3779b97f4a7c15ull;
    x = (x ^ (x >> 30)) * 0xbf58476d1ce4e5b9ull;
    x = (x ^ (x >> 27)) * 0x94d049bb133111ebull;
    return x ^ (x >> 31);
}

inline std::uint64_t strokeHash(std::uint64_t seed, std::uint64_t layer, std::uint64_t stroke,
                                std::uint64_t stream) {
    std::uint64_t h = splitmix64(seed);
    h = splitmix64(h ^ layer);
    h = splitmix64(h ^ stroke);
    return splitmix64(h ^ stream);
}

// Uniform in [0, 1).
inline double strokeUniform(std::uint64_t seed, std::uint64_t layer, std::uint64_t stroke,
                            std::uint64_t stream) {
    return double(strokeHash(seed, layer, stroke, stream) >> 11) * 0x1.0p-53;
}

}  // namespace cz
