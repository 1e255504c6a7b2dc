// Stratified sample positions inside a pixel: correlated multi-jittered sampling
// (Kensler 2013), stratified in 2D and in each axis for any count, and a pure
// function of (pixel, sample, seed), so the image does not depend on threads.
#pragma once

#include "cezanne/common/math.h"

#include <cstdint>

namespace cz {

// Offset in [0, 1)^2 of sample `s` of `count` in pixel `pixel`; one sample is the
// pixel center (0.5, 0.5) exactly (docs/projection.md).
Vec2 samplePosition(uint32_t s, uint32_t count, uint32_t pixel, uint64_t seed);

}  // namespace cz
