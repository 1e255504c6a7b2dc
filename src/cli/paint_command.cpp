// cezanne paint: the painterly pass (docs/outputs.md) from a render's EXR to a painting,
// written as OUT.png with OUT.exr beside it, and optionally the strokes as SVG.
#include <cstdio>
#include <filesystem>
#include <memory>
#include <string>

#include "cezanne/cli/command.h"
#include "cezanne/common/error.h"
#include "cezanne/common/progress.h"
#include "cezanne/image/exr.h"
#include "cezanne/image/render_input.h"
#include "cezanne/paint/painter.h"
#include "cezanne/paint/params.h"
#include "cezanne/paint/svg.h"

namespace cz {

namespace {

namespace fs = std::filesystem;

struct PaintArgs {
    std::string input;
    std::string output;   // OUT.png; empty: IN with .paint.png
    std::string strokes;  // OUT.svg; empty: none
    PaintParams params;
};

bool samePath(const fs::path& a, const fs::path& b) {
    std::error_code ec;
    if (fs::exists(a, ec) && fs::exists(b, ec)) return fs::equivalent(a, b, ec);
    return fs::weakly_canonical(a, ec) == fs::weakly_canonical(b, ec);
}

// The painting's stem: OUT without its .png ending, so OUT.png and OUT.exr are
// written side by side. Any other -o is refused (exit 2).
fs::path outputStem(const PaintArgs& args) {
    fs::path out = args.output.empty() ? fs::path(args.input) : fs::path(args.output);
    if (args.output.empty()) return out.replace_extension(".paint");
    requireExtension(out, ".png", "-o");
    return out.replace_extension();
}

int runPaint(const PaintArgs& args, const CommonOptions& common) {
    const fs::path input(args.input);
    const fs::path stem = outputStem(args);
    const fs::path png = fs::path(stem).concat(".png"), exr = fs::path(stem).concat(".exr");
    for (const fs::path& out : {png, exr})
        if (samePath(out, input))
            throw InputError("output '" + out.string() + "' is the input '" + args.input +
                             "'; choose another -o");
    if (!args.strokes.empty() && samePath(args.strokes, input))
        throw InputError("--strokes '" + args.strokes + "' is the input; choose another path");

    if (!args.strokes.empty()) requireExtension(args.strokes, ".svg", "--strokes");
    validateParams(args.params);  // cheap, so before the input is read
    const LoadedRender in = readRenderInput(input);

    Progress progress("paint", long(args.params.radii.size()), common.quiet);
    const PaintResult result = paintRender(in, args.params, &progress);
    progress.finish();

    RenderMetadata meta = in.meta;
    meta.hasResidual = in.has("residual");
    meta.extra.push_back({"cezanne:paint:style", args.params.style});
    meta.extra.push_back({"cezanne:paint:seed", std::to_string(args.params.seed)});
    meta.extra.push_back({"cezanne:paint:source", args.input});
    // The painting's PNG and EXR (and the strokes) go in as one set. The EXR is
    // staged first, then the PNG, as writeRender would.
    OutputSet outputs;
    stageRender(outputs, exr, result.painting, meta);
    if (!args.strokes.empty())
        outputs.stage(args.strokes, strokesSvg(result, in.image.width, in.image.height));
    outputs.commit();

    for (const std::string& w : result.warnings)
        std::fprintf(stderr, "cezanne: warning: %s\n", w.c_str());
    if (!common.quiet) {
        const PaintStats& s = result.stats;
        for (size_t l = 0; l < s.strokesPerLayer.size(); ++l)
            std::printf("layer %zu (R=%g): %d strokes%s, error %.1f\n", l, args.params.radii[l],
                        s.strokesPerLayer[l],
                        s.gapFillStrokes[l] > 0
                            ? (" (" + std::to_string(s.gapFillStrokes[l]) + " gap fill)").c_str()
                            : "",
                        s.layerError[l]);
        if (!s.layerBlurredError.empty()) {
            std::printf("blurred error by layer:");
            for (double e : s.layerBlurredError) std::printf(" %.2f", e);
            std::printf("\n");
        }
        std::printf("wrote %s and %s%s%s\n", png.string().c_str(), exr.string().c_str(),
                    args.strokes.empty() ? "" : " and ", args.strokes.c_str());
    }
    return 0;
}

}  // namespace

Command addPaintCommand(CLI::App& app) {
    CLI::App* sub = app.add_subcommand("paint", "paint a render with brush strokes (docs/outputs.md)");
    Command cmd = makeCommand(sub);
    auto args = std::make_shared<PaintArgs>();
    sub->add_option("input", args->input, "the render to paint (EXR)")->required();
    sub->add_option("-o,--output", args->output,
                    "the painting, OUT.png with OUT.exr beside it (default IN.paint.png)");
    sub->add_option("--strokes", args->strokes, "also write the strokes as SVG paths");
    addPaintOptions(sub, args->params);
    auto common = cmd.common;
    cmd.run = [args, common]() -> int { return runPaint(*args, *common); };
    return cmd;
}

}  // namespace cz
