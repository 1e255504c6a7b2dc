// The painting parameters as command-line options, shared by `paint` and
// `render --paint`.
#include <CLI/CLI.hpp>
#include "cezanne/cli/validators.h"
#include <sstream>

#include "cezanne/paint/params.h"

namespace cz {

namespace {

std::vector<double> parseRadii(const std::string& text) {
    std::vector<double> radii;
    std::stringstream in(text);
    std::string item;
    while (std::getline(in, item, ',')) {
        try {
            size_t used = 0;
            radii.push_back(std::stod(item, &used));
            if (used != item.size()) throw std::invalid_argument(item);
        } catch (const std::exception&) {
            throw CLI::ValidationError("--radii",
                                       "expected numbers separated by commas, got '" + text + "'");
        }
    }
    if (radii.empty()) throw CLI::ValidationError("--radii", "expected at least one radius");
    return radii;
}

}  // namespace

void addPaintOptions(CLI::App* sub, PaintParams& p) {
    const std::string g = "Painting";
    // Callbacks run in the order options were added, not the order given, so the
    // style goes first and every other option given overrides it.
    sub->add_option_function<std::string>(
           "--style", [&p](const std::string& s) { applyStyle(p, s); },
           "painting style (default impressionist)")
        ->check(CLI::IsMember(styleNames()))
        ->group(g);
    sub->add_option("--seed", p.seed, "seed of every random choice")->check(seedValue())->group(g);
    sub->add_flag("--clip-ids,!--no-clip-ids", p.clipIds,
                  "strokes stop at object boundaries (default on)")
        ->group(g);
    sub->add_option("--threshold", p.threshold, "T: area error (0..255) that calls a stroke")
        ->check(nonNegativeNumber())
        ->group(g);
    sub->add_option_function<std::string>(
           "--radii", [&p](const std::string& s) { p.radii = parseRadii(s); },
           "brush radii, coarse to fine, e.g. 8,4,2")
        ->group(g);
    sub->add_option("--curvature", p.curvature, "f_c: curvature filter in (0, 1]")
        ->check(numberIn(0, Bound::Open, 1, Bound::Closed))
        ->group(g);
    sub->add_option("--blur-factor", p.blurFactor, "f_sigma: reference blur = f_sigma * R")
        ->check(numberIn(0, Bound::Closed, 8, Bound::Closed))
        ->group(g);
    sub->add_option("--opacity", p.opacity, "a: stroke opacity in (0, 1]")
        ->check(numberIn(0, Bound::Open, 1, Bound::Closed))
        ->group(g);
    sub->add_option("--grid", p.gridFactor, "f_g: grid step = f_g * R")
        ->check(numberIn(0, Bound::Open, 4, Bound::Closed))
        ->group(g);
    sub->add_option("--min-length", p.minLength, "control points before a stroke may stop")
        ->check(integerIn(0, 1000))
        ->group(g);
    sub->add_option("--max-length", p.maxLength, "control points at most (0: dabs)")
        ->check(integerIn(0, 1000))
        ->group(g);
    sub->add_option("--jitter-h", p.jitterH, "hue jitter (turns)")
        ->check(numberIn(0, Bound::Closed, 2, Bound::Closed))
        ->group(g);
    sub->add_option("--jitter-s", p.jitterS, "saturation jitter")
        ->check(numberIn(0, Bound::Closed, 2, Bound::Closed))
        ->group(g);
    sub->add_option("--jitter-v", p.jitterV, "value jitter")
        ->check(numberIn(0, Bound::Closed, 2, Bound::Closed))
        ->group(g);
    sub->add_option("--jitter-r", p.jitterR, "red jitter")
        ->check(numberIn(0, Bound::Closed, 2, Bound::Closed))
        ->group(g);
    sub->add_option("--jitter-g", p.jitterG, "green jitter")
        ->check(numberIn(0, Bound::Closed, 2, Bound::Closed))
        ->group(g);
    sub->add_option("--jitter-b", p.jitterB, "blue jitter")
        ->check(numberIn(0, Bound::Closed, 2, Bound::Closed))
        ->group(g);
    sub->add_option("--depth-scale", p.depthScale, "brush radius x (1 + this * normalized depth)")
        ->check(numberIn(0, Bound::Closed, 16, Bound::Closed))
        ->group(g);
    sub->add_option("--normal-threshold", p.normalThreshold,
                    "luminance gradient (0..255 per pixel) below which the normal orients")
        ->check(nonNegativeNumber())
        ->group(g);
    sub->add_option("--order-jitter", p.orderJitter,
                    "jitter of the back-to-front order, in normalized depth")
        ->check(numberIn(0, Bound::Closed, 1, Bound::Closed))
        ->group(g);
    sub->add_flag("--layer-error", p.blurredLayerError,
                  "also report each layer's error after a blur of R_min (slower)")
        ->group(g);
}

}  // namespace cz
