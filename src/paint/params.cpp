// The named painting styles (Hertzmann 1998, section 4) and the range checks of
// every painting parameter.
#include "cezanne/paint/params.h"

#include <cmath>
#include <sstream>

#include "cezanne/common/error.h"

namespace cz {

const std::vector<std::string>& styleNames() {
    static const std::vector<std::string> names = {"impressionist", "expressionist",
                                                   "colorist-wash", "pointillist"};
    return names;
}

void applyStyle(PaintParams& p, const std::string& style) {
    // Every style starts from the impressionist set and changes what the paper
    // changes, so switching styles never leaves another style's jitter behind.
    PaintParams s;
    s.seed = p.seed;
    s.clipIds = p.clipIds;
    s.depthScale = p.depthScale;
    s.normalThreshold = p.normalThreshold;
    s.orderJitter = p.orderJitter;
    if (style == "impressionist") {
        // the defaults
    } else if (style == "expressionist") {
        s.threshold = 50;
        s.curvature = 0.25;
        s.opacity = 0.7;
        s.minLength = 10;
        s.jitterV = 0.5;
    } else if (style == "colorist-wash" || style == "colorist" || style == "colorist_wash") {
        s.threshold = 200;
        s.opacity = 0.5;
        s.jitterR = s.jitterG = s.jitterB = 0.3;
    } else if (style == "pointillist") {
        s.radii = {4, 2};
        s.gridFactor = 0.5;
        s.minLength = 0;
        s.maxLength = 0;
        s.jitterV = 1.0;
        s.jitterH = 0.3;
    } else {
        std::ostringstream names;
        for (const auto& n : styleNames()) names << ' ' << n;
        throw InputError(SourceLoc{}, "style",
                         "unknown style '" + style + "' (expected one of:" + names.str() + ")");
    }
    s.style = style == "colorist" || style == "colorist_wash" ? "colorist-wash" : style;
    p = s;
}

namespace {

void require(bool ok, const std::string& key, const std::string& expected) {
    if (!ok) throw InputError(SourceLoc{}, key, "expected " + expected);
}

bool finite(double v) { return std::isfinite(v); }

}  // namespace

void validateParams(const PaintParams& p) {
    require(finite(p.threshold) && p.threshold >= 0, "threshold", "a number >= 0");
    require(!p.radii.empty(), "radii", "at least one brush radius");
    for (size_t i = 0; i < p.radii.size(); ++i) {
        require(finite(p.radii[i]) && p.radii[i] >= 0.5 && p.radii[i] <= 256, "radii",
                "radii in [0.5, 256] pixels");
        if (i > 0)
            require(p.radii[i] < p.radii[i - 1], "radii",
                    "radii from coarse to fine, each smaller than the one before");
    }
    require(finite(p.curvature) && p.curvature > 0 && p.curvature <= 1, "curvature",
            "f_c in (0, 1]");
    require(finite(p.blurFactor) && p.blurFactor >= 0 && p.blurFactor <= 8, "blur-factor",
            "f_sigma in [0, 8]");
    require(finite(p.opacity) && p.opacity > 0 && p.opacity <= 1, "opacity", "a in (0, 1]");
    require(finite(p.gridFactor) && p.gridFactor > 0 && p.gridFactor <= 4, "grid", "f_g in (0, 4]");
    require(p.minLength >= 0 && p.minLength <= 1000, "min-length", "an integer in [0, 1000]");
    require(p.maxLength >= 0 && p.maxLength <= 1000, "max-length", "an integer in [0, 1000]");
    require(p.minLength <= p.maxLength || p.maxLength == 0, "min-length",
            "min-length <= max-length");
    for (auto [v, key] : {std::pair{p.jitterH, "jitter-h"}, std::pair{p.jitterS, "jitter-s"},
                          std::pair{p.jitterV, "jitter-v"}, std::pair{p.jitterR, "jitter-r"},
                          std::pair{p.jitterG, "jitter-g"}, std::pair{p.jitterB, "jitter-b"}})
        require(finite(v) && v >= 0 && v <= 2, key, "a jitter in [0, 2]");
    require(finite(p.depthScale) && p.depthScale >= 0 && p.depthScale <= 16, "depth-scale",
            "a number in [0, 16]");
    require(finite(p.normalThreshold) && p.normalThreshold >= 0, "normal-threshold",
            "a number >= 0");
    require(finite(p.orderJitter) && p.orderJitter >= 0 && p.orderJitter <= 1, "order-jitter",
            "a number in [0, 1]");
}

}  // namespace cz
