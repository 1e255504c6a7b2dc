// Kensler's correlated multi-jittered patterns with hash-based permutations.
#include "cezanne/trace/sampler.h"

#include <cmath>

namespace cz {
namespace {

uint32_t permute(uint32_t i, uint32_t l, uint32_t p) {
    uint32_t w = l - 1;
    w |= w >> 1, w |= w >> 2, w |= w >> 4, w |= w >> 8, w |= w >> 16;
    do {
        i ^= p; i *= 0xe170893d; i ^= p >> 16; i ^= (i & w) >> 4; i ^= p >> 8; i *= 0x0929eb3f;
        i ^= p >> 23; i ^= (i & w) >> 1; i *= 1 | p >> 27; i *= 0x6935fa69; i ^= (i & w) >> 11;
        i *= 0x74dcb303; i ^= (i & w) >> 2; i *= 0x9e501cc3; i ^= (i & w) >> 2; i *= 0xc860a3df;
        i &= w; i ^= i >> 5;
    } while (i >= l);
    return (i + p) % l;
}

float randfloat(uint32_t i, uint32_t p) {
    i ^= p; i ^= i >> 17; i ^= i >> 10; i *= 0xb36534e5; i ^= i >> 12; i ^= i >> 21;
    i *= 0x93fc4795; i ^= 0xdf6e307f; i ^= i >> 17; i *= 1 | p >> 18;
    return float(i) * (1.0f / 4294967808.0f);
}

}  // namespace

Vec2 samplePosition(uint32_t s, uint32_t count, uint32_t pixel, uint64_t seed) {
    if (count <= 1) return {0.5, 0.5};
    const uint32_t p = uint32_t(pixel * 0x9e3779b9u) ^ uint32_t(seed) ^ uint32_t(seed >> 32) * 0x85ebca6bu;
    const uint32_t m = uint32_t(std::sqrt(double(count)));
    const uint32_t n = (count + m - 1) / m;
    s = permute(s, count, p * 0x51633e2d);
    const uint32_t sx = permute(s % m, m, p * 0x68bc21eb);
    const uint32_t sy = permute(s / m, n, p * 0x02e5be93);
    const float jx = randfloat(s, p * 0x967a889b);
    const float jy = randfloat(s, p * 0x368cc8b7);
    return {(sx + (sy + jx) / n) / m, (s + jy) / count};
}

}  // namespace cz
