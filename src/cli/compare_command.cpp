// cezanne compare A.exr B.exr: the metrics of docs/outputs.md as a table or JSON, an optional
// diff picture, and exit code 1 when a --fail-* threshold is exceeded.
#include "cezanne/cli/command.h"
#include "cezanne/cli/validators.h"
#include "cezanne/common/error.h"
#include "cezanne/image/compare.h"
#include "cezanne/image/exr.h"
#include "cezanne/image/render_input.h"

#include <cstdio>
#include <filesystem>
#include <string>

namespace cz {

namespace {

struct CompareOptions {
    std::string a, b;
    std::string diff;
    bool json = false;
    double failId = 0, failDepth = 0, failRmse = 0;
    CLI::Option* failIdOpt = nullptr;
    CLI::Option* failDepthOpt = nullptr;
    CLI::Option* failRmseOpt = nullptr;
};

bool sameFile(const std::filesystem::path& x, const std::filesystem::path& y) {
    std::error_code ec;
    return std::filesystem::exists(x, ec) && std::filesystem::equivalent(x, y, ec);
}

void printTable(const CompareOptions& o, const CompareResult& r,
                const std::vector<std::string>& failures) {
    std::printf("%s vs %s (%d x %d)\n", o.a.c_str(), o.b.c_str(), r.width, r.height);
    std::printf("  id mismatch      %.6g  (%zu pixels, %.1f%% near silhouettes)\n", r.idMismatch,
                r.idMismatchPixels, 100.0 * r.idMismatchNearSilhouette);
    std::printf("  depth rel err    mean %.3g  max %.3g  (%zu pixels)\n", r.depthRelErr.mean,
                r.depthRelErr.max, r.depthRelErr.count);
    std::printf("  colour RMSE      %.6g\n", r.colorRmse);
    std::printf("  PSNR             %.4g dB\n", r.psnr);
    const std::optional<ErrorStats>* res[2] = {&r.residualA, &r.residualB};
    for (int k = 0; k < 2; ++k)
        if (*res[k])
            std::printf("  residual %s       mean %.3g  max %.3g px\n", k ? "B" : "A",
                        (*res[k])->mean, (*res[k])->max);
    if (failures.empty()) {
        std::printf("  result           pass\n");
    } else {
        for (const auto& f : failures) std::printf("  FAIL             %s\n", f.c_str());
    }
}

}  // namespace

Command addCompareCommand(CLI::App& app) {
    auto* sub = app.add_subcommand("compare", "metrics between two renders (docs/outputs.md)");
    Command cmd = makeCommand(sub);
    auto o = std::make_shared<CompareOptions>();
    sub->add_option("A", o->a, "first render (EXR); depth errors are relative to its Z")
        ->required();
    sub->add_option("B", o->b, "second render (EXR)")->required();
    sub->add_option("--diff", o->diff, "write a PNG of where they differ");
    sub->add_flag("--json", o->json, "print the metrics as one JSON object");
    o->failIdOpt = sub->add_option("--fail-id-mismatch", o->failId,
                                   "exit 1 if the id mismatch fraction exceeds F")
                       ->check(nonNegativeNumber());
    o->failDepthOpt = sub->add_option("--fail-depth-rel", o->failDepth,
                                      "exit 1 if the largest relative depth error exceeds F")
                          ->check(nonNegativeNumber());
    o->failRmseOpt = sub->add_option("--fail-rmse", o->failRmse,
                                     "exit 1 if the colour RMSE exceeds F")
                         ->check(nonNegativeNumber());

    auto common = cmd.common;
    cmd.run = [o, common]() -> int {
        if (!o->diff.empty()) requireExtension(o->diff, ".png", "--diff");
        if (!o->diff.empty() && (sameFile(o->diff, o->a) || sameFile(o->diff, o->b)))
            throw InputError("--diff '" + o->diff + "' would overwrite an input");
        const LoadedRender a = readRenderInput(o->a);
        const LoadedRender b = readRenderInput(o->b);
        const CompareResult r = compareRenders(a, b, common->threads, o->a, o->b);

        CompareThresholds t;
        if (o->failIdOpt->count()) t.idMismatch = o->failId;
        if (o->failDepthOpt->count()) t.depthRel = o->failDepth;
        if (o->failRmseOpt->count()) t.rmse = o->failRmse;
        const std::vector<std::string> failures = failedThresholds(r, t);

        if (!o->diff.empty()) writePng(o->diff, compareDiffImage(a, b));
        if (o->json) {
            std::printf("%s\n", compareJson(r, failures).c_str());
        } else if (!common->quiet) {
            printTable(*o, r, failures);
        }
        return failures.empty() ? 0 : 1;
    };
    return cmd;
}

}  // namespace cz
