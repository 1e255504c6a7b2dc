// The parameters of the painterly pass (docs/outputs.md): Hertzmann 1998's layer and
// stroke parameters, Meier 1996's G-buffer guidance, and the named styles.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

namespace CLI {
class App;
}

namespace cz {

// Defaults are the impressionist style. Colours and the threshold are on
// Hertzmann's 0..255 scale: the pass works in sRGB, not in the render's linear
// light, so that T means what it means in the paper.
struct PaintParams {
    std::string style = "impressionist";
    double threshold = 100;              // T: area error (0..255) above which a cell gets a stroke
    std::vector<double> radii{8, 4, 2};  // R_i, brush radii in pixels, coarse to fine
    double curvature = 1.0;              // f_c: 1 follows the field, 0 goes straight
    double blurFactor = 0.5;             // f_sigma: reference blur sigma = f_sigma * R_i
    double opacity = 1.0;                // a: stroke opacity, (0, 1]
    double gridFactor = 1.0;             // f_g: grid step = f_g * R_i
    int minLength = 4;                   // control points a stroke grows before it may stop
    int maxLength = 16;                  // control points at most (0: round dabs)
    double jitterH = 0, jitterS = 0, jitterV = 0;  // colour jitter in HSV (hue in turns)
    double jitterR = 0, jitterG = 0, jitterB = 0;  // and in RGB, all on 0..1
    std::uint64_t seed = 1;  // everything random is a hash of (seed, layer, stroke)
    bool clipIds = true;     // strokes stop at, and do not paint across, objectId edges
    // Meier: radius = R_i * (1 + depthScale * zn), zn the eye depth normalized over
    // the hit pixels (background counts as farthest).
    double depthScale = 1.0;
    // Luminance gradient (0..255 per pixel) below which the projected normal, not
    // the colour, orients a stroke.
    double normalThreshold = 2.0;
    // Back-to-front order within a layer is by zn plus a seeded jitter of this
    // size (in units of the normalized depth range), so equal depths mix.
    double orderJitter = 0.05;
    // Also record each layer's error after a Gaussian blur of sigma R_min (one more
    // blur a layer, so off unless asked for).
    bool blurredLayerError = false;
};

// The style names applyStyle accepts.
const std::vector<std::string>& styleNames();

// Sets every parameter of the named style (and p.style); leaves seed, clipIds and
// the guidance parameters alone. Throws InputError for an unknown name.
void applyStyle(PaintParams& p, const std::string& style);

// Throws InputError naming the parameter when a value is out of range.
void validateParams(const PaintParams& p);

// Adds every parameter as an option of `sub` (shared by `paint` and
// `render --paint`). --style is applied before any other option, whatever the
// order on the command line, so `--style S --threshold 70` overrides S's T.
void addPaintOptions(CLI::App* sub, PaintParams& p);

}  // namespace cz
