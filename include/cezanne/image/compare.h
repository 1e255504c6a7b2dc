// Metrics between two renders of the same scene (docs/outputs.md "compare"): id mismatch,
// relative depth error where ids agree, colour RMSE and PSNR, residual statistics;
// their JSON form, the pass/fail thresholds and the picture of where they differ.
#pragma once

#include "cezanne/image/exr.h"

#include <cstddef>
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

namespace cz {

struct ErrorStats {
    double mean = 0;     // 0 when count is 0
    double max = 0;
    size_t count = 0;    // pixels the statistics are over
};

struct CompareResult {
    int width = 0, height = 0;
    // Pixels whose (objectId, instanceId) differ, as a count and a fraction of all.
    size_t idMismatchPixels = 0;
    double idMismatch = 0;
    // Of those, the ones near an id boundary in either image: a pixel is a boundary
    // pixel when one of its 8 neighbours has another id; a mismatched pixel is near
    // when it or one of its 8 neighbours is a boundary pixel, in A or in B. The share
    // is of the mismatched pixels (0 when none mismatch).
    size_t idMismatchNearSilhouettePixels = 0;
    double idMismatchNearSilhouette = 0;
    // |Z_a - Z_b| / Z_a over pixels whose ids agree, both Z finite and Z_a > 0.
    ErrorStats depthRelErr;
    // Over R, G, B, by OIIO::ImageBufAlgo::compare; psnr is +inf for equal colour.
    double colorRmse = 0;
    double psnr = 0;
    // The residual channel over pixels with objectId >= 0, for inputs that have one.
    std::optional<ErrorStats> residualA, residualB;
};

// Thresholds of `compare --fail-*`: a metric above its threshold fails (like
// `idiff -fail`). The depth threshold applies to the largest relative error.
struct CompareThresholds {
    std::optional<double> idMismatch;
    std::optional<double> depthRel;
    std::optional<double> rmse;
};

// Compares `a` with `b`. Sizes must match and both need objectId, instanceId and Z;
// otherwise throws InputError naming the file (nameA / nameB) and what is missing.
// `threads` bounds OIIO's threads (0: all cores).
CompareResult compareRenders(const LoadedRender& a, const LoadedRender& b, int threads = 0,
                             const std::string& nameA = "A", const std::string& nameB = "B");

// The thresholds exceeded, one line each ("id_mismatch 0.02 > 0.01"); empty: pass.
std::vector<std::string> failedThresholds(const CompareResult& r, const CompareThresholds& t);

// One JSON object: width, height, id_mismatch, id_mismatch_pixels,
// id_mismatch_near_silhouette, depth_rel_err {mean, max, pixels}, color_rmse, psnr,
// residual_a / residual_b {mean, max, pixels} when present, pass, failures [].
// Numbers that are not finite (psnr of equal images) are written as null.
std::string compareJson(const CompareResult& r, const std::vector<std::string>& failures);

// The picture of where `a` and `b` differ, in sRGB bytes: magenta where ids differ;
// where they agree on an object, the relative depth error on a log heat scale from
// black (1e-6 or less) through red to yellow (1e-2 or more), blue where only one
// depth is finite; dark grey where both are background. Returned as a linear Image
// for writePng. Sizes must match (checked by compareRenders).
Image compareDiffImage(const LoadedRender& a, const LoadedRender& b);

}  // namespace cz
