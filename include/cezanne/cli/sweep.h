// cezanne sweep: one scene rendered at every combination of a few parameter
// values (dotted paths into the scene file), as cells of a labelled contact
// sheet. Rendering cell i is one call, so the cells can be shared out.
#pragma once

#include "cezanne/cli/scene_setup.h"
#include "cezanne/image/pixel.h"
#include "cezanne/trace/render.h"

#include <toml++/toml.h>

#include <array>
#include <filesystem>
#include <map>
#include <string>
#include <vector>

namespace cz {

// One --param KEY=v1,v2,...: KEY is a dotted path into the scene's TOML, e.g.
// camera.fov, image.spp, projection.NAME.n[0] (an array of tables is entered
// by an element's name or by [index]). KEY1,KEY2,...=v1,v2,... sets every one
// of the keys to the same value (the inner control depths of a surface, the
// far control points of C). LABEL:KEYS=... names the parameter in the sheet's
// labels instead of its keys.
struct SweepParam {
    std::string label;                // empty: the labels show `key`
    std::string key;                  // as written, with its commas
    std::vector<std::string> keys;    // key split at its commas
    std::vector<std::string> values;  // as written
};

// Parses "[LABEL:]KEY[,KEY...]=v1,v2,..."; a malformed one is an
// InputError naming --param.
SweepParam parseSweepParam(const std::string& arg);

class Sweep {
public:
    // Reads the scene and checks every cell's scene (paths, values, the scene
    // readers' own checks) before anything is rendered; throws InputError.
    Sweep(const std::filesystem::path& sceneFile, std::vector<SweepParam> params, SceneOverrides overrides);

    size_t size() const { return cells_; }
    const std::vector<SweepParam>& params() const { return params_; }
    // Which value of each parameter cell i takes (the first parameter fastest).
    std::vector<size_t> choice(size_t cell) const;
    // "KEY=value" (or "LABEL=value") for each parameter of cell i.
    std::vector<std::string> label(size_t cell) const;
    // The sheet's grid: columns follow the first parameter, rows the others.
    int columns() const;
    int rows() const;

    // Cell i's scene file as a TOML table, its scene, and its loaded scene.
    toml::table table(size_t cell) const;
    std::unique_ptr<LoadedScene> load(size_t cell) const;
    // Renders cell i (settings.seed: the scene's when useSceneSeed).
    Image render(size_t cell, RenderSettings settings, bool useSceneSeed, RenderStats* stats = nullptr) const;

private:
    std::filesystem::path file_;
    toml::table base_;
    std::vector<SweepParam> params_;
    SceneOverrides overrides_;
    size_t cells_ = 0;
    // Each projection's resolved n and C, by name (for indexing one written as
    // one value or left to its preset).
    std::map<std::string, std::pair<std::array<double, 4>, std::array<Vec2, 4>>> nc_;
};

// The contact sheet: each cell's colour under a band with its label lines, in
// sweep.columns() x sweep.rows() slots (cells of different sizes sit top-left).
Image contactSheet(const Sweep& sweep, const std::vector<Image>& cells);

// Draws `text` in a 5x7 bitmap font (6 px a character) with its top-left at
// (x, y), clipped to the image, in `color` (linear RGB).
void drawText(Image& image, int x, int y, const std::string& text, const Vec3& color);

}  // namespace cz
