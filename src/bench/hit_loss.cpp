// The hit-loss table: default-tol renders against a fine-tol reference, pixel by pixel.
#include "cezanne/bench/hit_loss.h"

#include "cezanne/cli/scene_setup.h"
#include "cezanne/common/error.h"
#include "cezanne/scene/parse.h"

#include <algorithm>
#include <cstdio>

namespace cz {
namespace {

bool sameObject(const Pixel& a, const Pixel& b) {
    return a.objectId == b.objectId && a.instanceId == b.instanceId;
}

}  // namespace

HitLoss compareHits(const Image& image, const Image& reference) {
    if (image.width != reference.width || image.height != reference.height)
        throw RenderError("hit loss: the render and its reference differ in size");
    HitLoss h;
    h.width = image.width, h.height = image.height;
    const int W = image.width, H = image.height;
    for (int j = 0; j < H; ++j)
        for (int i = 0; i < W; ++i) {
            const Pixel& r = reference.pixels[size_t(j) * size_t(W) + size_t(i)];
            const Pixel& p = image.pixels[size_t(j) * size_t(W) + size_t(i)];
            const bool refHit = r.objectId >= 0, hit = p.objectId >= 0;
            h.refHits += refHit, h.hits += hit;
            if (refHit == hit && (!hit || sameObject(r, p))) continue;
            bool interior = true;
            for (int dj = -1; dj <= 1 && interior; ++dj)
                for (int di = -1; di <= 1 && interior; ++di) {
                    const int a = i + di, b = j + dj;
                    if (a < 0 || b < 0 || a >= W || b >= H) continue;
                    interior = sameObject(reference.pixels[size_t(b) * size_t(W) + size_t(a)], r);
                }
            long& slot = refHit && !hit   ? (interior ? h.lostInterior : h.lostSilhouette)
                         : !refHit && hit ? (interior ? h.gainedInterior : h.gainedSilhouette)
                                          : (interior ? h.otherInterior : h.otherSilhouette);
            ++slot;
        }
    return h;
}

HitLoss hitLoss(const std::filesystem::path& sceneFile, int width, int height, const RenderSettings& settings,
                double refTol) {
    SceneOverrides o;
    if (width > 0) o.width = width;
    if (height > 0) o.height = height;
    if (width < 0 || height < 0) {
        const Scene scene = loadScene(sceneFile);
        if (width < 0) o.width = -width * scene.image.width;
        if (height < 0) o.height = -height * scene.image.height;
    }
    o.spp = 1;
    const auto loaded = loadAndResolve(sceneFile, o);
    RenderSettings set = settings;
    set.quiet = true;
    set.shade = false;
    set.cryptomatte = false;
    const Image image = renderImage(loaded->resolved, *loaded->embree, set, nullptr);
    set.ray.tol = refTol;
    const Image reference = renderImage(loaded->resolved, *loaded->embree, set, nullptr);
    HitLoss h = compareHits(image, reference);
    h.scene = sceneFile.generic_string();
    h.tol = settings.ray.tol, h.refTol = refTol;
    return h;
}

std::vector<HitLoss> hitLossTable(const std::filesystem::path& root, const RenderSettings& settings,
                                  double refTol, bool quiet) {
    std::vector<std::pair<std::filesystem::path, std::array<int, 2>>> runs;
    // The default scene at the three sizes, and at 480x360 and 640x480: at a
    // few pixels a scene, lost against gained is noise; twice and four times
    // the counts tell a bias from it.
    for (const std::array<int, 2> size : {std::array{160, 120}, std::array{240, 180}, std::array{320, 240},
                                          std::array{480, 360}, std::array{640, 480}})
        runs.push_back({root / "scenes/default.toml", size});
    const std::filesystem::path validation = root / "scenes/validation";
    if (!std::filesystem::is_directory(validation))
        throw InputError("bench: hitloss: " + validation.string() + ": no such folder (run from the repository)");
    std::vector<std::filesystem::path> files;
    for (const auto& e : std::filesystem::directory_iterator(validation))
        if (e.path().extension() == ".toml") files.push_back(e.path());
    std::sort(files.begin(), files.end());
    for (const auto& f : files) runs.push_back({f, {0, 0}});
    // And each validation scene at twice its size (negative: a multiple of it).
    for (const auto& f : files) runs.push_back({f, {-2, -2}});
    std::vector<HitLoss> rows;
    for (const auto& [file, size] : runs) {
        HitLoss h = hitLoss(file, size[0], size[1], settings, refTol);
        h.scene = std::filesystem::relative(file, root).generic_string();
        if (!quiet)
            std::printf("hitloss: %-36s %dx%d hits %ld ref %ld lost %ld/%ld gained %ld/%ld other %ld/%ld "
                        "(interior/silhouette)\n",
                        h.scene.c_str(), h.width, h.height, h.hits, h.refHits, h.lostInterior, h.lostSilhouette,
                        h.gainedInterior, h.gainedSilhouette, h.otherInterior, h.otherSilhouette),
                std::fflush(stdout);
        rows.push_back(h);
    }
    return rows;
}

}  // namespace cz
