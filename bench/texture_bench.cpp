// The cost of a textured, filtered primary hit against an untextured one: the
// Spot scene (scenes/spot.toml: a textured cow on a textured floor, spherical
// projection) at 160 x 120, 4 spp, one thread, shaded, with its textures filtered
// by the true footprint, by none (unfiltered lookups), and with the textures taken
// off (the same geometry, lights and colours otherwise); each under the scene's own
// lights (an area light of 16 shadow rays and the sky, Gaussian pixel filter) and
// under one point light with a shadow and an ambient light (box filter), where a
// sample costs little but its primary hit and the lookup weighs most. The textures
// are opened by a warm-up render first, so each iteration is the render alone;
// items_per_second is samples per second. Then the lookup alone: cezanne's mip-map
// against OpenImageIO's TextureSystem (the plugin's reference) on the footprints of
// a grazing floor. Run from the repository root (it reads scenes/).
#include "cezanne/image/oiio_plugin.h"
#include "cezanne/scene/parse.h"
#include "cezanne/scene/resolve.h"
#include "cezanne/texture/mipmap.h"
#include "cezanne/trace/embree_scene.h"
#include "cezanne/trace/render.h"

#include <benchmark/benchmark.h>
#include <tbb/global_control.h>

#include <cmath>
#include <cstdint>
#include <random>
#include <stdexcept>

namespace {

enum class Variant { True, None, Untextured };
enum class Lights { Scene, Point };

void BM_SpotPrimaryHit(benchmark::State& state) {
    const auto variant = Variant(state.range(0));
    const auto lights = Lights(state.range(1));
    cz::Scene scene = cz::loadScene("scenes/spot.toml");
    scene.image.width = 160, scene.image.height = 120, scene.image.spp = 4;
    if (variant == Variant::Untextured)
        for (cz::Material& m : scene.materials) m.texture.clear();
    if (lights == Lights::Point) {
        cz::Light point, ambient;
        point.type = cz::LightType::Point;
        point.position = cz::Vec3(4, 7, 5);
        point.intensity = 0.85;
        ambient.type = cz::LightType::Ambient;
        ambient.color = cz::Vec3(0.25, 0.25, 0.27);
        ambient.shadows = false;
        scene.lights = {point, ambient};
        scene.render = cz::RenderDesc{};
    }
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
BENCHMARK(BM_SpotPrimaryHit)
    ->ArgNames({"true0_none1_flat2", "scene0_point1"})
    ->ArgsProduct({{0, 1, 2}, {0, 1}})
    ->Unit(benchmark::kMillisecond);

// A lookup: texture coordinates (t down) and their derivatives per pixel.
struct Lookup {
    float s, t, dsdx, dtdx, dsdy, dtdy;
};

// The lookups of a floor seen from 1.7 above it, 25 degrees down, 45 degrees of
// field, 160 x 120 pixels, 4 samples a pixel, `repeats` texture repeats a unit:
// isotropic near the eye, up to the probe limit and beyond toward the horizon.
std::vector<Lookup> floorLookups(double repeats) {
    std::vector<Lookup> out;
    std::mt19937 rng(1);
    std::uniform_real_distribution<double> jitter(0.0, 1.0);
    const int W = 160, H = 120;
    const double tanHalf = std::tan(22.5 * cz::kPi / 180.0), pitch = 25.0 * cz::kPi / 180.0, height = 1.7;
    auto hit = [&](double px, double py, double* x, double* z) {
        const double sx = (2.0 * px / W - 1.0) * tanHalf * W / H, sy = (1.0 - 2.0 * py / H) * tanHalf;
        const double dy = sy * std::cos(pitch) - std::sin(pitch), dz = -sy * std::sin(pitch) - std::cos(pitch);
        if (dy > -1e-3) return false;
        *x = sx * height / -dy, *z = dz * height / -dy;
        return std::abs(*x) < 12.0 && std::abs(*z) < 12.0;
    };
    for (int y = 0; y < H; ++y)
        for (int x = 0; x < W; ++x)
            for (int k = 0; k < 4; ++k) {
                const double px = x + jitter(rng), py = y + jitter(rng);
                double x0, z0, x1, z1, x2, z2;
                if (!hit(px, py, &x0, &z0) || !hit(px + 1, py, &x1, &z1) || !hit(px, py + 1, &x2, &z2)) continue;
                const double s = x0 * repeats, t = z0 * repeats;
                out.push_back({float(s - std::floor(s)), float(t - std::floor(t)), float((x1 - x0) * repeats),
                               float((z1 - z0) * repeats), float((x2 - x0) * repeats), float((z2 - z0) * repeats)});
            }
    return out;
}

// Spot's floor texture through cezanne's mip-map (0) or OpenImageIO's
// TextureSystem with the plugin's options (1: bilinear probes, at most 8).
void BM_TextureLookup(benchmark::State& state) {
    const std::string path = "scenes/textures/checker.png";
    const std::vector<Lookup> lookups = floorLookups(0.5);
    const cz::OiioApi& api = cz::oiio();
    cz::TextureImage image;
    std::string error;
    void* handle = nullptr;
    if (!api.textureImage(path, 0.0, true, &image, &error) || !api.textureOpen(path, 0.0, &handle, &error))
        throw std::runtime_error(error);
    const cz::MipMap map(image.width, image.height, image.rgb);
    float sum = 0.0f;
    for (auto _ : state) {
        for (const Lookup& l : lookups) {
            if (state.range(0) == 0) {
                const cz::Vec3 c = map.filtered(cz::Vec2(l.s, -l.t), cz::Vec2(l.dsdx, -l.dtdx), cz::Vec2(l.dsdy, -l.dtdy));
                sum += float(c.x);
            } else {
                float rgb[3];
                api.textureLookup(handle, l.s, l.t, l.dsdx, l.dtdx, l.dsdy, l.dtdy, rgb);
                sum += rgb[0];
            }
        }
        benchmark::DoNotOptimize(sum);
    }
    state.SetItemsProcessed(int64_t(lookups.size()) * int64_t(state.iterations()));  // lookups per second
}
BENCHMARK(BM_TextureLookup)->ArgName("cezanne0_oiio1")->DenseRange(0, 1)->Unit(benchmark::kMillisecond);

}  // namespace
