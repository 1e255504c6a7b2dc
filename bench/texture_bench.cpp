// The cost of a textured, filtered primary hit against an untextured one: the
// Spot scene (scenes/spot.toml: a textured cow on a textured floor, spherical
// projection) at 160 x 120, 4 spp, one thread, shaded, with its textures filtered
// by the true footprint, by none (unfiltered lookups), and with the textures taken off (the same
// geometry, lights and colours otherwise). The textures are opened by a warm-up
// render first, so each iteration is the render alone; `ns_per_sample` is the
// render's time over its samples (items_per_second: samples per second, wall clock). Run from the repository root (it reads scenes/).
#include "cezanne/scene/parse.h"
#include "cezanne/scene/resolve.h"
#include "cezanne/trace/embree_scene.h"
#include "cezanne/trace/render.h"

#include <benchmark/benchmark.h>
#include <tbb/global_control.h>

#include <cstdint>

namespace {

enum class Variant { True, None, Untextured };

void BM_SpotPrimaryHit(benchmark::State& state) {
    const auto variant = Variant(state.range(0));
    cz::Scene scene = cz::loadScene("scenes/spot.toml");
    scene.image.width = 160, scene.image.height = 120, scene.image.spp = 4;
    if (variant == Variant::Untextured)
        for (cz::Material& m : scene.materials) m.texture.clear();
    const cz::ResolvedScene rs = cz::resolveScene(scene);
    const cz::EmbreeScene es(rs);
    cz::RenderSettings settings;
    settings.quiet = true;
    settings.footprint = variant == Variant::None ? cz::FootprintMode::None : cz::FootprintMode::True;
    tbb::global_control one(tbb::global_control::max_allowed_parallelism, 1);
    cz::renderImage(rs, es, settings, nullptr);  // warm-up: opens the textures
    for (auto _ : state) benchmark::DoNotOptimize(cz::renderImage(rs, es, settings, nullptr));
    const double samples = double(scene.image.width) * scene.image.height * scene.image.spp;
    state.SetItemsProcessed(int64_t(samples) * int64_t(state.iterations()));  // samples per second
}
BENCHMARK(BM_SpotPrimaryHit)->ArgName("true0_none1_flat2")->DenseRange(0, 2)->Unit(benchmark::kMillisecond)->UseRealTime();

}  // namespace
