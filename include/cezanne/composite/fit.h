// Inertial fitting (SPEC 7, thesis 3.5.1): the similarity that places each
// fitted subset's own picture onto the default projection's picture.
#pragma once

#include "cezanne/scene/resolve.h"

namespace cz {

// Fills ResolvedProjection::placement for every projection after the first with
// fit = true (others keep the identity). Warnings go to rs.warnings.
void fitProjections(ResolvedScene& rs);

}  // namespace cz
