// cezanne check: validate a scene and print every resolved value (docs/outputs.md), as a
// readable summary or, with --json, one JSON object.
#include "cezanne/cli/command.h"
#include "cezanne/cli/scene_setup.h"

#include <nlohmann/json.hpp>

#include <cstdio>
#include <iostream>

namespace cz {
namespace {

using nlohmann::json;

json vec(const Vec2& v) { return json::array({v.x, v.y}); }
json vec(const Vec3& v) { return json::array({v.x, v.y, v.z}); }

}  // namespace

json surfaceJson(const Surface& s) {
    json j;
    j["kind"] = surfaceKind(s);
    if (const auto* p = std::get_if<PlaneSurface>(&s)) j["distance"] = p->distance;
    if (const auto* p = std::get_if<SphereSurface>(&s)) j["radius"] = p->radius;
    if (const auto* p = std::get_if<CylinderSurface>(&s)) j["radius"] = p->radius;
    if (const auto* p = std::get_if<BezierSurface>(&s)) j["depths"] = p->depths;
    return j;
}

json resolvedJson(const LoadedScene& ls) {
    const ResolvedScene& rs = ls.resolved;
    json j;
    j["scene"] = ls.scene.file.string();
    j["image"] = {{"width", rs.width}, {"height", rs.height}, {"spp", rs.spp},
                  {"background", vec(ls.scene.image.background)}, {"seed", ls.scene.image.seed}};
    j["camera"] = {{"eye", vec(rs.camera.eye)},
                   {"right", vec(rs.camera.right)},
                   {"up", vec(rs.camera.up)},
                   {"forward", vec(rs.camera.forward)},
                   {"half_angles", {rs.camera.halfA, rs.camera.halfB}},
                   {"look_at_depth", rs.camera.lookAtDepth}};
    j["near_clip"] = rs.nearClip;
    j["depth_range"] = {rs.zNear, rs.zFar};
    j["window"] = {rs.window.xmin, rs.window.xmax, rs.window.ymin, rs.window.ymax};
    j["projections"] = json::array();
    for (const ResolvedProjection& rp : rs.projections) {
        const Projection& m = rp.model;
        json c = json::array();
        for (const Vec2& ci : m.C) c.push_back(vec(ci));
        const Similarity& f = rp.placement;
        const FitControls& fc = rp.fitControls;
        const bool fitted = rp.fit && &rp != &rs.projections.front();  // p_d is never fitted
        j["projections"].push_back({
            {"name", m.name},
            {"n", m.n},
            {"center", c},
            {"skew", vec(m.K)},
            {"skew_pivot", m.skewPivot},
            {"surface", surfaceJson(m.surface)},
            {"straight_rays", m.raysAreStraight()},
            {"fit",
             {{"enabled", rp.fit},
              {"mode", !fitted ? "off" : fc.translateOnly ? "translate" : "inertial"},
              {"c_i", vec(f.ci)},
              {"c_d", vec(f.cd)},
              {"R", {{f.R[0][0], f.R[1][0]}, {f.R[0][1], f.R[1][1]}}},
              {"k", f.k},
              {"degenerate", f.degenerate},
              {"margin", fc.margin},
              {"offset", vec(fc.offset)},
              {"rotate", fc.rotate},
              {"scale", fc.scale}}},
            {"layer", rp.layer},
            {"objects", rp.objectCount},
        });
    }
    j["objects"] = json::array();
    for (const Object& o : ls.scene.objects) {
        j["objects"].push_back({{"name", o.name},
                                {"shape", o.shape},
                                {"projection", rs.projections[size_t(o.projection)].model.name},
                                {"instances", o.instances()}});
    }
    j["warnings"] = rs.warnings;
    return j;
}

Command addCheckCommand(CLI::App& app) {
    struct Options {
        std::string scene;
        bool json = false;
        SceneOverrides overrides;
    };
    auto opt = std::make_shared<Options>();
    Command cmd = makeCommand(app.add_subcommand("check", "validate a scene and print its resolved values"));
    cmd.app->add_option("scene", opt->scene, "scene file (TOML)")->required();
    cmd.app->add_flag("--json", opt->json, "print one JSON object");
    addSceneOverrides(cmd.app, opt->overrides);
    cmd.run = [opt, common = cmd.common]() -> int {
        auto loaded = loadAndResolve(opt->scene, opt->overrides);
        const json j = resolvedJson(*loaded);
        if (opt->json) {
            std::cout << j.dump(2) << "\n";
            return 0;
        }
        printWarnings(loaded->resolved.warnings, common->quiet);
        const ResolvedScene& rs = loaded->resolved;
        std::printf("%s: ok\n", opt->scene.c_str());
        std::printf("  image %dx%d, %d spp; half angles A %.6g B %.6g rad\n", rs.width, rs.height,
                    rs.spp, rs.camera.halfA, rs.camera.halfB);
        std::printf("  depth range [%.6g, %.6g], near_clip %.6g\n", rs.zNear, rs.zFar, rs.nearClip);
        std::printf("  window [%.6g, %.6g] x [%.6g, %.6g]\n", rs.window.xmin, rs.window.xmax,
                    rs.window.ymin, rs.window.ymax);
        for (const auto& p : j["projections"])
            std::printf("  projection %s: %s\n", p["name"].get<std::string>().c_str(), p.dump().c_str());
        std::printf("  %zu objects\n", loaded->scene.objects.size());
        return 0;
    };
    return cmd;
}

}  // namespace cz
