// Inertial fitting of projection subsets. Not built yet (issue 4): every subset
// keeps the identity placement and a scene that asks for fitting is told so.
#include "cezanne/composite/fit.h"

namespace cz {

void fitProjections(ResolvedScene& rs) {
    for (size_t p = 1; p < rs.projections.size(); ++p) {
        if (rs.projections[p].fit && rs.projections[p].objectCount > 0)
            rs.warnings.push_back("projection '" + rs.projections[p].model.name +
                                  "': inertial fitting is not implemented yet; drawn unfitted");
    }
}

}  // namespace cz
