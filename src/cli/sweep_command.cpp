// cezanne sweep: every combination of a few scene parameters rendered into a
// labelled contact sheet (PNG), with the cells' EXRs on --keep, written as one set.
#include "cezanne/cli/validators.h"
#include "cezanne/cli/sweep.h"
#include "cezanne/distrib/mpi.h"

#include "cezanne/cli/command.h"
#include "cezanne/common/output_files.h"
#include "cezanne/common/progress.h"
#include "cezanne/image/exr.h"
#include "cezanne/scene/parse_table.h"
#include "cezanne/scene/resolve.h"

#include <optional>
#include <span>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <map>

namespace cz {
namespace {

[[noreturn]] void badParam(const std::string& file, const std::string& key, const std::string& message) {
    throw InputError(SourceLoc{file, 0}, "--param " + key, message);
}

// One dotted segment: a name and its [i] indices.
struct Segment {
    std::string name;
    std::vector<size_t> index;
};

std::vector<Segment> splitKey(const std::string& file, const std::string& key) {
    std::vector<Segment> out;
    size_t pos = 0;
    while (pos <= key.size()) {
        size_t dot = key.find('.', pos);
        if (dot == std::string::npos) dot = key.size();
        const std::string part = key.substr(pos, dot - pos);
        Segment seg;
        const size_t br = part.find('[');
        seg.name = part.substr(0, br);
        for (size_t at = br; at != std::string::npos && at < part.size();) {
            const size_t close = part.find(']', at);
            size_t i = 0;
            const char* b = part.data() + at + 1;
            const char* e = close == std::string::npos ? b : part.data() + close;
            const auto r = std::from_chars(b, e, i);
            if (close == std::string::npos || r.ptr != e || b == e)
                badParam(file, key, "expected NAME or NAME[i] between the dots, got \"" + part + "\"");
            seg.index.push_back(i);
            at = close + 1;
            if (at < part.size() && part[at] != '[')
                badParam(file, key, "expected NAME or NAME[i] between the dots, got \"" + part + "\"");
        }
        if (seg.name.empty()) badParam(file, key, "expected a dotted path such as camera.fov, got an empty part");
        out.push_back(std::move(seg));
        pos = dot + 1;
    }
    return out;
}

// A value as written on the command line: true/false, an integer, a number, or a string.
void setValue(toml::table& t, const std::string& name, const std::string& v) {
    if (v == "true" || v == "false") {
        t.insert_or_assign(name, v == "true");
        return;
    }
    int64_t i = 0;
    if (auto r = std::from_chars(v.data(), v.data() + v.size(), i); r.ptr == v.data() + v.size() && !v.empty()) {
        t.insert_or_assign(name, i);
        return;
    }
    char* end = nullptr;
    const double d = std::strtod(v.c_str(), &end);
    if (!v.empty() && end == v.c_str() + v.size()) {
        t.insert_or_assign(name, d);
        return;
    }
    std::string s = v;
    if (s.size() >= 2 && s.front() == '"' && s.back() == '"') s = s.substr(1, s.size() - 2);
    t.insert_or_assign(name, s);
}
void setValue(toml::array& a, size_t i, const std::string& v) {
    toml::table tmp;
    setValue(tmp, "v", v);
    a.replace(a.begin() + std::ptrdiff_t(i), std::move(*tmp.get("v")));
}

// What a projection's n and C resolve to, for indexing one that the file gives
// as one value or not at all: (n, C) by projection name.
using ResolvedNC = std::map<std::string, std::pair<std::array<double, 4>, std::array<Vec2, 4>>>;

// Sets `value` at the dotted `key` of `root`.
void applyParam(toml::table& root, const std::string& file, const std::string& key, const std::string& value,
                const ResolvedNC& resolved) {
    const std::vector<Segment> segs = splitKey(file, key);
    toml::table* cur = &root;
    std::string where;  // the path so far, for messages
    for (size_t s = 0; s < segs.size(); ++s) {
        const Segment& seg = segs[s];
        const bool last = s + 1 == segs.size();
        where += (where.empty() ? "" : ".") + seg.name;
        toml::node* child = cur->get(seg.name);
        if (last && seg.index.empty()) {
            if (child && (child->is_table() || child->is_array_of_tables()))
                badParam(file, key, "'" + where + "' is a table: expected a path to a value inside it");
            setValue(*cur, seg.name, value);
            return;
        }
        if (child && child->is_array_of_tables()) {
            toml::array& arr = *child->as_array();
            toml::table* elem = nullptr;
            if (!seg.index.empty()) {
                if (seg.index.size() > 1 || seg.index[0] >= arr.size())
                    badParam(file, key, "'" + where + "' has " + std::to_string(arr.size()) + " entries");
                elem = arr.get(seg.index[0])->as_table();
            } else {
                if (last) badParam(file, key, "'" + where + "' is a list of tables: expected " + where + ".NAME.KEY");
                const std::string& pick = segs[++s].name;
                std::string names;
                for (auto& e : arr) {
                    const auto* t = e.as_table();
                    const auto n = t ? (*t)["name"].value<std::string>() : std::nullopt;
                    if (n) names += (names.empty() ? "\"" : ", \"") + *n + "\"";
                    if (n && *n == pick) elem = const_cast<toml::table*>(t);
                }
                if (!elem) badParam(file, key, "no [[" + where + "]] named \"" + pick + "\" (" + names + ")");
                if (s + 1 == segs.size())
                    badParam(file, key, "expected a key inside [[" + where + "]] \"" + pick + "\"");
                if (!segs[s].index.empty()) badParam(file, key, "a name selects one entry: no [i] after it");
                where += "." + pick;
            }
            cur = elem;
            continue;
        }
        if (seg.index.empty()) {  // a table on the way (created when absent)
            if (!child) child = &cur->insert_or_assign(seg.name, toml::table{}).first->second;
            if (!child->is_table()) badParam(file, key, "'" + where + "' is not a table");
            cur = child->as_table();
            continue;
        }
        // An indexed array. A projection's n and center, given as one value or
        // not at all, become their four resolved values first.
        const auto name = (*cur)["name"].value<std::string>();
        const auto nc = name ? resolved.find(*name) : resolved.end();
        if (nc != resolved.end() && (seg.name == "n" || seg.name == "center")) {
            const bool one = child && (seg.name == "n" ? !child->is_array()
                                                       : child->is_array() && child->as_array()->size() == 2 &&
                                                             !child->as_array()->get(0)->is_array());
            if (!child || one) {
                toml::array a;
                for (size_t k = 0; k < 4; ++k) {
                    if (seg.name == "n") a.push_back(nc->second.first[k]);
                    else a.push_back(toml::array{nc->second.second[k].x, nc->second.second[k].y});
                }
                child = &cur->insert_or_assign(seg.name, std::move(a)).first->second;
            }
        }
        if (!child) badParam(file, key, "the scene has no '" + where + "' to index: give it in the scene file");
        toml::node* node = child;
        for (size_t k = 0; k < seg.index.size(); ++k) {
            toml::array* a = node->as_array();
            if (!a) badParam(file, key, "'" + where + "' is not an array");
            const size_t i = seg.index[k];
            if (i >= a->size())
                badParam(file, key, "index " + std::to_string(i) + " is past the end of '" + where + "' (" +
                                        std::to_string(a->size()) + " entries)");
            where.append("[").append(std::to_string(i)).append("]");
            if (last && k + 1 == seg.index.size()) {
                if (a->get(i)->is_array() || a->get(i)->is_table())
                    badParam(file, key, "'" + where + "' holds an array or table: expected a path to one value");
                setValue(*a, i, value);
                return;
            }
            node = a->get(i);
        }
        if (!node->is_table()) badParam(file, key, "'" + where + "' is not a table");
        cur = node->as_table();
    }
}

// Whether an unknown-key warning ("unknown key 'camera.fovv'") is about the key
// whose last part is `last` (fov does not name fovv).
bool names(const std::string& warning, const std::string& last) {
    return warning.find("." + last + "'") != std::string::npos || warning.find("'" + last + "'") != std::string::npos;
}

size_t unknownKeys(const std::vector<std::string>& warnings) {
    size_t n = 0;
    for (const std::string& w : warnings) n += w.find("unknown key") != std::string::npos;
    return n;
}

}  // namespace

SweepParam parseSweepParam(const std::string& arg) {
    const size_t eq = arg.find('=');
    if (eq == std::string::npos || eq == 0 || eq + 1 == arg.size())
        throw InputError(SourceLoc{}, "--param", "expected KEY=v1,v2,..., got \"" + arg + "\"");
    SweepParam p;
    p.key = arg.substr(0, eq);
    if (const size_t colon = p.key.find(':'); colon != std::string::npos) {  // LABEL:KEYS
        p.label = p.key.substr(0, colon);
        p.key = p.key.substr(colon + 1);
        if (p.label.empty() || p.key.empty())
            throw InputError(SourceLoc{}, "--param", "expected LABEL:KEY=... with a label and a key, got \"" + arg + "\"");
    }
    for (size_t pos = 0;;) {
        const size_t comma = p.key.find(',', pos);
        p.keys.push_back(p.key.substr(pos, comma == std::string::npos ? std::string::npos : comma - pos));
        if (p.keys.back().empty())
            throw InputError(SourceLoc{}, "--param", "expected KEY=... or KEY1,KEY2,...=... with no empty key, got \"" + arg + "\"");
        if (comma == std::string::npos) break;
        pos = comma + 1;
    }
    const std::string list = arg.substr(eq + 1);
    size_t pos = 0;
    for (;;) {
        const size_t comma = list.find(',', pos);
        const std::string v = list.substr(pos, comma == std::string::npos ? std::string::npos : comma - pos);
        if (v.empty()) throw InputError(SourceLoc{}, "--param " + p.key, "expected v1,v2,... with no empty value, got \"" + list + "\"");
        p.values.push_back(v);
        if (comma == std::string::npos) break;
        pos = comma + 1;
    }
    return p;
}

Sweep::Sweep(const std::filesystem::path& sceneFile, std::vector<SweepParam> params, SceneOverrides overrides)
    : file_(sceneFile), base_(loadSceneTable(sceneFile)), params_(std::move(params)), overrides_(overrides) {
    const std::string name = file_.string();
    if (params_.empty()) throw InputError(SourceLoc{name, 0}, "--param", "expected at least one --param KEY=v1,v2,...");
    cells_ = 1;
    for (const SweepParam& p : params_) {
        cells_ *= p.values.size();
        if (cells_ > 4096) throw InputError(SourceLoc{name, 0}, "--param", "expected at most 4096 cells in all");
    }
    // The base scene, and what its projections' n and C resolve to.
    const Scene baseScene = parseSceneTable(base_, name, file_.parent_path());
    const ResolvedScene rs = resolveScene(baseScene);
    for (const ResolvedProjection& rp : rs.projections) nc_[rp.model.name] = {rp.model.n, rp.model.C};
    const size_t known = unknownKeys(baseScene.warnings);
    for (size_t c = 0; c < cells_; ++c) {
        const Scene scene = parseSceneTable(table(c), name, file_.parent_path());
        if (unknownKeys(scene.warnings) > known) {
            for (const SweepParam& p : params_)  // name the parameter that is no scene key
                for (const std::string& key : p.keys)
                    for (const std::string& w : scene.warnings)
                        if (w.find("unknown key") != std::string::npos &&
                            std::find(baseScene.warnings.begin(), baseScene.warnings.end(), w) ==
                                baseScene.warnings.end() &&
                            names(w, splitKey(name, key).back().name))
                            badParam(name, key, "not a key the scene reads (" + w.substr(w.find("unknown key")) + ")");
            badParam(name, params_.front().key, "not a key the scene reads");
        }
        (void)resolveScene(scene);  // values only known to be bad once resolved
    }
}

std::vector<size_t> Sweep::choice(size_t cell) const {
    std::vector<size_t> out;
    for (const SweepParam& p : params_) {
        out.push_back(cell % p.values.size());
        cell /= p.values.size();
    }
    return out;
}

std::vector<std::string> Sweep::label(size_t cell) const {
    std::vector<std::string> out;
    const auto ch = choice(cell);
    for (size_t k = 0; k < params_.size(); ++k)
        out.push_back((params_[k].label.empty() ? params_[k].key : params_[k].label) + "=" + params_[k].values[ch[k]]);
    return out;
}

int Sweep::columns() const { return int(params_.front().values.size()); }
int Sweep::rows() const { return int(cells_ / params_.front().values.size()); }

toml::table Sweep::table(size_t cell) const {
    toml::table t = base_;
    const auto ch = choice(cell);
    for (size_t k = 0; k < params_.size(); ++k)
        for (const std::string& key : params_[k].keys) applyParam(t, file_.string(), key, params_[k].values[ch[k]], nc_);
    return t;
}

std::unique_ptr<LoadedScene> Sweep::load(size_t cell) const {
    Scene scene = parseSceneTable(table(cell), file_.string(), file_.parent_path());
    scene.file = file_;
    return resolveLoaded(std::move(scene), overrides_);
}

Image Sweep::render(size_t cell, RenderSettings settings, bool useSceneSeed, RenderStats* stats) const {
    const auto loaded = load(cell);
    if (useSceneSeed) settings.seed = loaded->scene.image.seed;
    return renderImage(loaded->resolved, *loaded->embree, settings, stats);
}

namespace {

// A 5x7 font for ASCII 32..126: five columns a glyph, bit 0 the top row.
constexpr uint8_t kFont[95][5] = {
    {0x00, 0x00, 0x00, 0x00, 0x00}, {0x00, 0x00, 0x5F, 0x00, 0x00}, {0x00, 0x07, 0x00, 0x07, 0x00},
    {0x14, 0x7F, 0x14, 0x7F, 0x14}, {0x24, 0x2A, 0x7F, 0x2A, 0x12}, {0x23, 0x13, 0x08, 0x64, 0x62},
    {0x36, 0x49, 0x55, 0x22, 0x50}, {0x00, 0x05, 0x03, 0x00, 0x00}, {0x00, 0x1C, 0x22, 0x41, 0x00},
    {0x00, 0x41, 0x22, 0x1C, 0x00}, {0x08, 0x2A, 0x1C, 0x2A, 0x08}, {0x08, 0x08, 0x3E, 0x08, 0x08},
    {0x00, 0x50, 0x30, 0x00, 0x00}, {0x08, 0x08, 0x08, 0x08, 0x08}, {0x00, 0x60, 0x60, 0x00, 0x00},
    {0x20, 0x10, 0x08, 0x04, 0x02}, {0x3E, 0x51, 0x49, 0x45, 0x3E}, {0x00, 0x42, 0x7F, 0x40, 0x00},
    {0x42, 0x61, 0x51, 0x49, 0x46}, {0x21, 0x41, 0x45, 0x4B, 0x31}, {0x18, 0x14, 0x12, 0x7F, 0x10},
    {0x27, 0x45, 0x45, 0x45, 0x39}, {0x3C, 0x4A, 0x49, 0x49, 0x30}, {0x01, 0x71, 0x09, 0x05, 0x03},
    {0x36, 0x49, 0x49, 0x49, 0x36}, {0x06, 0x49, 0x49, 0x29, 0x1E}, {0x00, 0x36, 0x36, 0x00, 0x00},
    {0x00, 0x56, 0x36, 0x00, 0x00}, {0x08, 0x14, 0x22, 0x41, 0x00}, {0x14, 0x14, 0x14, 0x14, 0x14},
    {0x00, 0x41, 0x22, 0x14, 0x08}, {0x02, 0x01, 0x51, 0x09, 0x06}, {0x32, 0x49, 0x79, 0x41, 0x3E},
    {0x7E, 0x11, 0x11, 0x11, 0x7E}, {0x7F, 0x49, 0x49, 0x49, 0x36}, {0x3E, 0x41, 0x41, 0x41, 0x22},
    {0x7F, 0x41, 0x41, 0x22, 0x1C}, {0x7F, 0x49, 0x49, 0x49, 0x41}, {0x7F, 0x09, 0x09, 0x01, 0x01},
    {0x3E, 0x41, 0x41, 0x51, 0x32}, {0x7F, 0x08, 0x08, 0x08, 0x7F}, {0x00, 0x41, 0x7F, 0x41, 0x00},
    {0x20, 0x40, 0x41, 0x3F, 0x01}, {0x7F, 0x08, 0x14, 0x22, 0x41}, {0x7F, 0x40, 0x40, 0x40, 0x40},
    {0x7F, 0x02, 0x04, 0x02, 0x7F}, {0x7F, 0x04, 0x08, 0x10, 0x7F}, {0x3E, 0x41, 0x41, 0x41, 0x3E},
    {0x7F, 0x09, 0x09, 0x09, 0x06}, {0x3E, 0x41, 0x51, 0x21, 0x5E}, {0x7F, 0x09, 0x19, 0x29, 0x46},
    {0x46, 0x49, 0x49, 0x49, 0x31}, {0x01, 0x01, 0x7F, 0x01, 0x01}, {0x3F, 0x40, 0x40, 0x40, 0x3F},
    {0x1F, 0x20, 0x40, 0x20, 0x1F}, {0x7F, 0x20, 0x18, 0x20, 0x7F}, {0x63, 0x14, 0x08, 0x14, 0x63},
    {0x03, 0x04, 0x78, 0x04, 0x03}, {0x61, 0x51, 0x49, 0x45, 0x43}, {0x00, 0x7F, 0x41, 0x41, 0x00},
    {0x02, 0x04, 0x08, 0x10, 0x20}, {0x00, 0x41, 0x41, 0x7F, 0x00}, {0x04, 0x02, 0x01, 0x02, 0x04},
    {0x40, 0x40, 0x40, 0x40, 0x40}, {0x00, 0x01, 0x02, 0x04, 0x00}, {0x20, 0x54, 0x54, 0x54, 0x78},
    {0x7F, 0x48, 0x44, 0x44, 0x38}, {0x38, 0x44, 0x44, 0x44, 0x20}, {0x38, 0x44, 0x44, 0x48, 0x7F},
    {0x38, 0x54, 0x54, 0x54, 0x18}, {0x08, 0x7E, 0x09, 0x01, 0x02}, {0x08, 0x14, 0x54, 0x54, 0x3C},
    {0x7F, 0x08, 0x04, 0x04, 0x78}, {0x00, 0x44, 0x7D, 0x40, 0x00}, {0x20, 0x40, 0x44, 0x3D, 0x00},
    {0x00, 0x7F, 0x10, 0x28, 0x44}, {0x00, 0x41, 0x7F, 0x40, 0x00}, {0x7C, 0x04, 0x18, 0x04, 0x78},
    {0x7C, 0x08, 0x04, 0x04, 0x78}, {0x38, 0x44, 0x44, 0x44, 0x38}, {0x7C, 0x14, 0x14, 0x14, 0x08},
    {0x08, 0x14, 0x14, 0x18, 0x7C}, {0x7C, 0x08, 0x04, 0x04, 0x08}, {0x48, 0x54, 0x54, 0x54, 0x20},
    {0x04, 0x3F, 0x44, 0x40, 0x20}, {0x3C, 0x40, 0x40, 0x20, 0x7C}, {0x1C, 0x20, 0x40, 0x20, 0x1C},
    {0x3C, 0x40, 0x30, 0x40, 0x3C}, {0x44, 0x28, 0x10, 0x28, 0x44}, {0x0C, 0x50, 0x50, 0x50, 0x3C},
    {0x44, 0x64, 0x54, 0x4C, 0x44}, {0x00, 0x08, 0x36, 0x41, 0x00}, {0x00, 0x00, 0x7F, 0x00, 0x00},
    {0x00, 0x41, 0x36, 0x08, 0x00}, {0x02, 0x01, 0x02, 0x04, 0x02},
};

constexpr int kLineHeight = 10;  // 7 rows and a gap
constexpr int kGap = 6;          // between slots

}  // namespace

void drawText(Image& image, int x, int y, const std::string& text, const Vec3& color) {
    for (size_t c = 0; c < text.size(); ++c) {
        const unsigned ch = static_cast<unsigned char>(text[c]);
        const uint8_t* glyph = kFont[(ch >= 32 && ch < 127 ? ch : '?') - 32];
        for (int col = 0; col < 5; ++col)
            for (int row = 0; row < 7; ++row) {
                if (!(glyph[col] >> row & 1)) continue;
                const int i = x + int(c) * 6 + col, j = y + row;
                if (i < 0 || j < 0 || i >= image.width || j >= image.height) continue;
                Pixel& p = image.at(i, j);
                p.r = float(color.r), p.g = float(color.g), p.b = float(color.b), p.a = 1.0f;
            }
    }
}

Image contactSheet(const Sweep& sweep, const std::vector<Image>& cells) {
    int cw = 0, ch = 0;
    for (const Image& c : cells) cw = std::max(cw, c.width), ch = std::max(ch, c.height);
    const int band = 4 + kLineHeight * int(sweep.params().size());
    const int slotW = cw + kGap, slotH = band + ch + kGap;
    const int cols = sweep.columns(), rows = sweep.rows();
    Image sheet(kGap + cols * slotW, kGap + rows * slotH);
    for (Pixel& p : sheet.pixels) p.r = p.g = p.b = p.a = 1.0f;
    for (size_t k = 0; k < cells.size(); ++k) {
        const int x0 = kGap + int(k % size_t(cols)) * slotW, y0 = kGap + int(k / size_t(cols)) * slotH;
        const auto lines = sweep.label(k);
        for (size_t l = 0; l < lines.size(); ++l) {
            // Long labels keep their end (the value), cut at the front.
            const size_t fit = size_t(std::max(2, cw / 6));
            const std::string& full = lines[l];
            std::string text;
            if (full.size() > fit) text.push_back('~');
            text.append(full, full.size() > fit ? full.size() - fit + 1 : 0, std::string::npos);
            drawText(sheet, x0, y0 + 2 + kLineHeight * int(l), text, Vec3(0.0));
        }
        const Image& c = cells[k];
        for (int j = 0; j < c.height; ++j)
            for (int i = 0; i < c.width; ++i) {
                const Pixel& s = c.at(i, j);
                Pixel& d = sheet.at(x0 + i, y0 + band + j);
                d.r = s.r, d.g = s.g, d.b = s.b, d.a = 1.0f;
            }
    }
    return sheet;
}

Command addSweepCommand(CLI::App& app) {
    struct Options {
        std::string scene;
        std::vector<std::string> params;
        std::string output;
        bool keep = false;
        bool mpi = false;
        double tol = 0.05;
        uint64_t seed = 0;
        SceneOverrides overrides;
    };
    auto opt = std::make_shared<Options>();
    Command cmd = makeCommand(app.add_subcommand(
        "sweep", "render a scene at every combination of parameter values into a labelled contact sheet"));
    CLI::App* sub = cmd.app;
    sub->add_option("scene", opt->scene, "scene file (TOML)")->required();
    sub->add_option("--param", opt->params,
                    "KEY=v1,v2,...: a dotted path into the scene file (camera.fov, projection.NAME.n[0]) and "
                    "its values; KEY1,KEY2=... sets several keys together, LABEL:KEY=... names it on the "
                    "sheet; repeat for a grid of every combination")
        ->required();
    sub->add_option("-o,--output", opt->output, "contact sheet PNG (default results/<scene>-sweep.png)");
    sub->add_flag("--keep", opt->keep, "also write each cell's EXR beside the sheet (OUT-<i>.exr)");
    sub->add_option("--tol", opt->tol, "chord and residual tolerance in pixels (default 0.05)")
        ->check(positiveNumber());
    sub->add_option("--seed", opt->seed, "sample jitter seed (default: each cell's [image] seed)")
        ->check(seedValue());
    sub->add_flag("--mpi", opt->mpi,
                  "share the cells out over the ranks of `mpirun -np N`, whole renders each (rank 0 "
                  "writes; docs/mpi.md)");
    addSceneOverrides(sub, opt->overrides);

    cmd.run = [opt, common = cmd.common, sub]() -> int {
        std::optional<MpiSession> mpi;
        if (opt->mpi) mpi.emplace();
        std::vector<SweepParam> params;
        for (const std::string& p : opt->params) params.push_back(parseSweepParam(p));
        const std::filesystem::path out = opt->output.empty()
                                              ? std::filesystem::path("results") /
                                                    (std::filesystem::path(opt->scene).stem().string() + "-sweep.png")
                                              : std::filesystem::path(opt->output);
        if (out.extension() != ".png")
            throw InputError(SourceLoc{}, "-o", "expected a .png path for the contact sheet, got '" + out.string() + "'");
        const Sweep sweep(opt->scene, std::move(params), opt->overrides);  // every cell checked

        RenderSettings settings;
        settings.ray.tol = opt->tol;
        settings.quiet = true;  // one bar for the whole sweep
        settings.seed = opt->seed;
        const bool sceneSeed = !sub->count("--seed");
        std::vector<Image> cells(sweep.size());
        std::vector<std::unique_ptr<LoadedScene>> kept;
        Progress progress("sweep", long(sweep.size()), common->quiet || (mpi && !mpi->root()));
        if (mpi) {  // whole cells over the ranks; rank 0 keeps them and writes
            distributeJobs(
                *mpi, int(sweep.size()),
                [&](int cell) { return packImage(sweep.render(size_t(cell), settings, sceneSeed)); },
                [&](int cell, std::span<const std::byte> bytes) {
                    cells[size_t(cell)] = unpackImage(bytes);
                    progress.advance();
                });
            if (!mpi->root()) return 0;
        } else {
            for (size_t i = 0; i < sweep.size(); ++i) {
                cells[i] = sweep.render(i, settings, sceneSeed);
                progress.advance();
            }
        }
        progress.finish();
        // The kept EXRs (each with its PNG) and the sheet go in as one set: a
        // failure on any of them leaves every earlier file as it was.
        OutputSet outputs;
        if (opt->keep) {
            for (size_t i = 0; i < sweep.size(); ++i) {
                const auto loaded = sweep.load(i);  // for the header's window and depth range
                RenderMetadata meta = renderMetadata(opt->scene, loaded->resolved, opt->tol);
                std::string label;
                for (const std::string& l : sweep.label(i)) label += (label.empty() ? "" : " ") + l;
                meta.extra.push_back({"cezanne:sweep", label});
                std::filesystem::path exr = out;
                exr.replace_filename(out.stem().string() + "-" + std::to_string(i) + ".exr");
                stageRender(outputs, exr, cells[i], meta);
            }
        }
        stagePng(outputs, out, contactSheet(sweep, cells));
        outputs.commit();
        if (!common->quiet) {
            std::printf("%s: %zu cells (%d x %d)\n", out.string().c_str(), sweep.size(), sweep.columns(), sweep.rows());
            if (opt->keep)
                for (size_t i = 0; i < sweep.size(); ++i) {
                    std::string label;
                    for (const std::string& l : sweep.label(i)) label += " " + l;
                    std::printf("  %s-%zu.exr:%s\n", out.stem().string().c_str(), i, label.c_str());
                }
        }
        return 0;
    };
    return cmd;
}

}  // namespace cz
