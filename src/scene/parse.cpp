// The TOML scene file (docs/outputs.md) into a validated Scene (docs/limits.md). Each table has its
// own reader; a TableReader wraps one TOML table, checks each value it hands out and
// remembers which keys were read, so the keys nobody asked for can be warned about.
#include "cezanne/scene/parse.h"
#include "cezanne/scene/parse_table.h"

#include "cezanne/image/render_input.h"
#include "cezanne/scene/mesh_file.h"
#include "cezanne/scene/shapes.h"

#include <toml++/toml.h>

#include <algorithm>
#include <climits>
#include <cmath>
#include <fstream>
#include <functional>
#include <initializer_list>
#include <map>
#include <set>
#include <sstream>
#include <unordered_map>
#include <unordered_set>

namespace cz {

namespace {

struct Context {
    std::string file;                   // as the user gave it, for messages
    std::filesystem::path baseDir;      // mesh paths are relative to this
    std::vector<std::string>& warnings;
    Limits limits;                      // from [limits], read first
    int64_t instances = 0;              // object copies read so far
    double geometryBytes = 0.0;         // estimated memory of the meshes read so far
};

std::string formatNumber(double v) {
    if (std::isnan(v)) return "nan";
    if (std::isinf(v)) return v > 0 ? "inf" : "-inf";
    std::ostringstream s;
    s.precision(12);
    s << v;
    return s.str();
}

// A short description of a value for "got ..." in messages.
std::string describe(const toml::node& n) {
    if (auto v = n.as_integer()) return std::to_string(v->get());
    if (auto v = n.as_floating_point()) return formatNumber(v->get());
    if (auto v = n.as_boolean()) return v->get() ? "true" : "false";
    if (auto v = n.as_string()) return "\"" + v->get() + "\"";
    if (auto a = n.as_array()) {
        if (a->size() > 6) return "an array of " + std::to_string(a->size());
        std::string out = "[";
        for (size_t i = 0; i < a->size(); ++i) out += (i ? ", " : "") + describe(*a->get(i));
        return out + "]";
    }
    if (n.is_table()) return "a table";
    return "a date or time";
}

bool isNumber(const toml::node& n) { return n.is_integer() || n.is_floating_point(); }
double toDouble(const toml::node& n) {
    if (auto v = n.as_integer()) return static_cast<double>(v->get());
    return n.as_floating_point()->get();
}

using NumberCheck = std::function<bool(double)>;
bool anyFinite(double) { return true; }

// One TOML table of the scene with its key path ("object[2]", "projection[0].surface").
class TableReader {
public:
    TableReader(Context& ctx, const toml::table& table, std::string path)
        : ctx_(ctx), table_(table), path_(std::move(path)) {}

    Context& context() const { return ctx_; }
    const std::string& path() const { return path_; }
    std::string keyPath(std::string_view key) const {
        return path_.empty() ? std::string(key) : path_ + "." + std::string(key);
    }
    SourceLoc loc() const { return locOf(table_); }
    SourceLoc locOf(const toml::node& n) const {
        return SourceLoc{ctx_.file, static_cast<int>(n.source().begin.line)};
    }
    // The line of `key` when given, else of the table.
    SourceLoc locOf(std::string_view key) const {
        const toml::node* n = table_.get(key);
        return n ? locOf(*n) : loc();
    }
    bool has(std::string_view key) const { return table_.contains(key); }

    // The value of `key`, marked as read; nullptr when absent.
    const toml::node* take(std::string_view key) {
        const toml::node* n = table_.get(key);
        if (n) used_.insert(std::string(key));
        return n;
    }

    [[noreturn]] void fail(std::string_view key, const std::string& message) const {
        throw InputError(locOf(key), keyPath(key), message);
    }
    [[noreturn]] void expected(std::string_view key, const toml::node& got,
                               const std::string& what) const {
        throw InputError(locOf(got), keyPath(key), "expected " + what + ", got " + describe(got));
    }
    void warn(std::string_view key, const std::string& message) {
        ctx_.warnings.push_back(formatLocation(locOf(key), "") + message);
    }
    // A known key that means nothing here (e.g. `radius` on a plane surface).
    void ignore(std::string_view key, const std::string& why) {
        if (!take(key)) return;
        warn(key, "key '" + keyPath(key) + "' " + why + " (ignored)");
    }

    std::optional<double> number(std::string_view key, const std::string& what = "a number",
                                 const NumberCheck& ok = anyFinite) {
        const toml::node* n = take(key);
        if (!n) return std::nullopt;
        if (!isNumber(*n)) expected(key, *n, what);
        const double v = toDouble(*n);
        if (!std::isfinite(v) || !ok(v)) expected(key, *n, what);
        return v;
    }

    std::optional<int64_t> integer(std::string_view key, const std::string& what,
                                   const std::function<bool(int64_t)>& ok) {
        const toml::node* n = take(key);
        if (!n) return std::nullopt;
        const auto* v = n->as_integer();
        if (!v || !ok(v->get())) expected(key, *n, what);
        return v->get();
    }

    std::optional<bool> boolean(std::string_view key) {
        const toml::node* n = take(key);
        if (!n) return std::nullopt;
        const auto* v = n->as_boolean();
        if (!v) expected(key, *n, "true or false");
        return v->get();
    }

    std::optional<std::string> string(std::string_view key) {
        const toml::node* n = take(key);
        if (!n) return std::nullopt;
        const auto* v = n->as_string();
        if (!v) expected(key, *n, "a string");
        return v->get();
    }

    std::optional<std::string> choice(std::string_view key,
                                      std::initializer_list<const char*> options) {
        const toml::node* n = take(key);
        if (!n) return std::nullopt;
        std::string list;
        for (const char* o : options) list += (list.empty() ? "" : " | ") + std::string(o);
        const auto* v = n->as_string();
        if (!v) expected(key, *n, "one of " + list);
        for (const char* o : options) {
            if (v->get() == o) return v->get();
        }
        expected(key, *n, "one of " + list);
    }

    // An array of exactly N finite numbers, each passing `ok`.
    template <size_t N>
    std::optional<std::array<double, N>> numbers(std::string_view key, const std::string& what,
                                                 const NumberCheck& ok = anyFinite) {
        const toml::node* n = take(key);
        if (!n) return std::nullopt;
        return numbersOf<N>(key, *n, what, ok);
    }
    template <size_t N>
    std::array<double, N> numbersOf(std::string_view key, const toml::node& n,
                                    const std::string& what,
                                    const NumberCheck& ok = anyFinite) const {
        const auto* a = n.as_array();
        if (!a || a->size() != N) expected(key, n, what);
        std::array<double, N> out{};
        for (size_t i = 0; i < N; ++i) {
            const toml::node& e = *a->get(i);
            if (!isNumber(e)) expected(key, n, what);
            out[i] = toDouble(e);
            if (!std::isfinite(out[i]) || !ok(out[i])) expected(key, n, what);
        }
        return out;
    }

    std::optional<Vec3> vec3(std::string_view key, const std::string& what = "[x, y, z] (3 numbers)",
                             const NumberCheck& ok = anyFinite) {
        auto a = numbers<3>(key, what, ok);
        if (!a) return std::nullopt;
        return Vec3((*a)[0], (*a)[1], (*a)[2]);
    }

    // A nested table (inline or not); an error when the key holds something else.
    const toml::table* table(std::string_view key) {
        const toml::node* n = take(key);
        if (!n) return nullptr;
        if (!n->is_table()) expected(key, *n, "a table");
        return n->as_table();
    }

    // Warns about every key that no reader took.
    void finish() {
        for (auto&& [k, v] : table_) {
            if (used_.count(std::string(k.str()))) continue;
            ctx_.warnings.push_back(formatLocation(locOf(v), "") + "unknown key '" +
                                    keyPath(k.str()) + "' (ignored)");
        }
    }

private:
    Context& ctx_;
    const toml::table& table_;
    std::string path_;
    std::set<std::string> used_;
};

const std::string kColor = "[r, g, b] (3 numbers >= 0)";
bool nonNegative(double v) { return v >= 0.0; }
bool positive(double v) { return v > 0.0; }
bool fitsInt(int64_t v) { return v >= INT_MIN && v <= INT_MAX; }
// Beyond this a point's squared length overflows in the camera and projection math.
constexpr double kMaxCoordinate = 1e100;

// ---------------------------------------------------------------------------------
// [limits]: where a scene raises (or lowers) the limits of docs/limits.md

Limits readLimits(TableReader& r) {
    Limits lim;
    const double physical = physicalMemoryBytes();
    const std::string gbWhat = physical > 0.0
                                   ? "a number of GiB > 0, at most the physical memory (" +
                                         formatNumber(physical / double(1 << 30)) + ")"
                                   : "a number of GiB > 0";
    if (auto v = r.number("max_memory_gb", gbWhat, [&](double g) {
            return g > 0.0 && (physical <= 0.0 || g * double(1 << 30) <= physical);
        })) {
        lim.maxMemoryBytes = *v * double(1 << 30);
        lim.memoryRaised = true;
    }
    if (auto v = r.integer("max_instances", "an integer in [1, " + std::to_string(INT_MAX) + "]",
                           [](int64_t n) { return n >= 1 && n <= INT_MAX; })) {
        lim.maxInstances = *v;
    }
    if (auto v = r.number("max_file_mb", "a number of MiB in (0, 1048576]",
                          [](double m) { return m > 0.0 && m <= 1048576.0; })) {
        lim.maxFileBytes = *v * double(1 << 20);
    }
    if (auto v = r.number("max_triangles_per_pixel", "a number in (0, 1000000]",
                          [](double n) { return n > 0.0 && n <= 1e6; })) {
        lim.maxTrianglesPerPixel = *v;
    }
    r.finish();
    return lim;
}

// ---------------------------------------------------------------------------------
// [image]

ImageDesc readImage(TableReader& r) {
    ImageDesc image;
    image.loc = r.locOf("width");  // a memory refusal points at the size
    auto positiveInt = [](int64_t v) { return v >= 1 && v <= INT_MAX; };
    if (auto v = r.integer("width", "an integer >= 1", positiveInt)) image.width = int(*v);
    if (auto v = r.integer("height", "an integer >= 1", positiveInt)) image.height = int(*v);
    if (auto v = r.integer("spp", "an integer >= 1", positiveInt)) image.spp = int(*v);
    if (auto v = r.vec3("background", kColor, nonNegative)) image.background = *v;
    if (auto v = r.integer("seed", "an integer >= 0", [](int64_t s) { return s >= 0; })) {
        image.seed = static_cast<uint64_t>(*v);
    }
    r.finish();
    return image;
}

// ---------------------------------------------------------------------------------
// [camera]

CameraDesc readCamera(TableReader& r) {
    CameraDesc cam;
    cam.loc = r.loc();
    if (auto v = r.vec3("eye")) cam.eye = *v;
    if (auto v = r.vec3("look_at")) cam.lookAt = *v;
    if (auto v = r.vec3("up")) cam.up = *v;
    if (auto v = r.number("fov", "a number in (0, 180)",
                          [](double f) { return f > 0.0 && f < 180.0; })) {
        cam.fov = *v;
    }
    cam.nearClip = r.number("near_clip", "a number > 0", positive);
    if (const toml::node* n = r.take("depth_range")) {
        const std::string what = "[z_near, z_far] with 0 <= z_near <= z_far";
        auto d = r.numbersOf<2>("depth_range", *n, what, nonNegative);
        if (d[0] > d[1]) r.expected("depth_range", *n, what);
        cam.depthRange = d;
    }
    r.finish();
    if (cam.nearClip && cam.depthRange && *cam.nearClip >= (*cam.depthRange)[1]) {
        r.fail("near_clip", formatNumber(*cam.nearClip) + " lies beyond the depth range (z_far = " +
                                formatNumber((*cam.depthRange)[1]) +
                                "), so every pixel would be clipped: expected a near_clip below it");
    }

    // Coordinates so large that the view direction overflows (1e308 - 0 is fine, its
    // length is not) would be blamed on `up` below: name the point instead.
    for (auto [key, p] : {std::pair{"eye", cam.eye}, std::pair{"look_at", cam.lookAt}}) {
        const double m = std::max({std::abs(p.x), std::abs(p.y), std::abs(p.z)});
        if (m > kMaxCoordinate) {
            r.fail(key, "expected coordinates of magnitude at most " + formatNumber(kMaxCoordinate) +
                            ", got [" + formatNumber(p.x) + ", " + formatNumber(p.y) + ", " +
                            formatNumber(p.z) + "]");
        }
    }

    // docs/projection.md: the view needs a direction and an up that is not along it.
    const Vec3 forward = cam.lookAt - cam.eye;
    if (glm::length(forward) == 0.0) {
        r.fail("look_at", "look_at equals eye: expected a point other than the eye");
    }
    const double upLen = glm::length(cam.up);
    if (upLen == 0.0) r.fail("up", "expected a non-zero vector, got [0, 0, 0]");
    const double sine = glm::length(glm::cross(glm::normalize(forward), cam.up / upLen));
    if (sine < 1e-9) {
        r.fail("up", "up is parallel to the view direction (look_at - eye): expected a "
                     "vector not along it");
    }
    return cam;
}

// ---------------------------------------------------------------------------------
// [[material]], [[light]]

// Why an image file cannot be a texture before it is decoded (missing, a folder,
// unreadable), or "".
std::string textureFileRefusal(const std::filesystem::path& path) {
    std::error_code ec;
    if (!std::filesystem::exists(path, ec)) return "'" + path.string() + "' not found";
    if (std::filesystem::is_directory(path, ec)) return "'" + path.string() + "' is a directory";
    std::ifstream in(path, std::ios::binary);
    char byte;
    if (!in.good() || !in.read(&byte, 1)) return "'" + path.string() + "' cannot be read";
    return "";
}

Material readMaterial(TableReader& r) {
    Material m;
    const toml::node* nameNode = r.take("name");
    if (!nameNode) r.fail("name", "required, missing: expected a name (a string)");
    if (!nameNode->is_string() || nameNode->as_string()->get().empty()) {
        r.expected("name", *nameNode, "a non-empty string");
    }
    m.name = nameNode->as_string()->get();
    if (auto v = r.vec3("color", kColor, nonNegative)) m.color = *v;
    if (auto v = r.number("specular", "a number >= 0", nonNegative)) m.specular = *v;
    if (auto v = r.number("shininess", "a number >= 0", nonNegative)) m.shininess = *v;
    if (auto v = r.number("mirror", "a number in [0, 1]",
                          [](double x) { return x >= 0.0 && x <= 1.0; })) {
        m.mirror = *v;
    }
    if (const toml::node* t = r.take("texture")) {
        if (!t->is_string() || t->as_string()->get().empty()) r.expected("texture", *t, "an image file path (string)");
        std::filesystem::path path(t->as_string()->get());
        if (path.is_relative()) path = r.context().baseDir / path;
        if (const std::string why = textureFileRefusal(path); !why.empty())
            r.fail("texture", "expected a readable image file, " + why);
        if (std::string why = fileSizeRefusal(path, r.context().limits.maxFileBytes, "max_file_mb in [limits]");
            !why.empty())
            r.fail("texture", "expected a smaller image file: " + why);
        m.texture = path;
        m.textureLoc = r.locOf(*t);
        m.textureKey = r.keyPath("texture");
    }
    if (auto v = r.numbers<2>("uv_scale", "[su, sv], 2 numbers > 0", positive)) m.uvScale = Vec2((*v)[0], (*v)[1]);
    r.finish();
    return m;
}

// An environment map: an EXR read through the render-input checks (size before
// allocation, no NaN or infinity), its colour kept, negative values refused.
std::shared_ptr<const EnvironmentImage> readEnvironmentMap(TableReader& r) {
    const toml::node* file = r.take("map");
    if (!file) r.fail("map", "required for an environment light, missing: expected a path to a .exr file");
    if (!file->is_string() || file->as_string()->get().empty()) r.expected("map", *file, "a path to a .exr file");
    const std::string name = file->as_string()->get();
    std::filesystem::path path(name);
    std::string ext = path.extension().string();
    std::transform(ext.begin(), ext.end(), ext.begin(), [](unsigned char c) { return char(std::tolower(c)); });
    if (ext != ".exr") r.expected("map", *file, "a lat-long .exr file");
    if (path.is_relative()) path = r.context().baseDir / path;
    std::error_code ec;
    if (!std::filesystem::is_regular_file(path, ec)) r.fail("map", "cannot read '" + path.string() + "': no such file");
    LoadedRender img;
    try {
        img = readRenderInput(path, r.context().limits);
    } catch (const InputError& e) {
        r.fail("map", std::string(e.what()));
    }
    auto map = std::make_shared<EnvironmentImage>();
    map->file = name;
    map->width = img.image.width, map->height = img.image.height;
    if (map->width < 1 || map->height < 1) r.fail("map", "'" + name + "' has no pixels: expected a lat-long image");
    map->rgb.resize(size_t(map->width) * size_t(map->height) * 3);
    for (size_t k = 0; k < img.image.pixels.size(); ++k) {
        const Pixel& px = img.image.pixels[k];
        if (!(px.r >= 0.0f && px.g >= 0.0f && px.b >= 0.0f)) {
            r.fail("map", "'" + name + "' has a negative colour at pixel (" + std::to_string(k % size_t(map->width)) +
                              ", " + std::to_string(k / size_t(map->width)) + "): expected radiance >= 0");
        }
        map->rgb[3 * k] = px.r, map->rgb[3 * k + 1] = px.g, map->rgb[3 * k + 2] = px.b;
    }
    return map;
}

Light readLight(TableReader& r) {
    Light l;
    const std::string type =
        r.choice("type", {"point", "directional", "ambient", "rect", "disk", "sphere", "environment"})
            .value_or("point");
    l.type = type == "directional"   ? LightType::Directional
             : type == "ambient"     ? LightType::Ambient
             : type == "rect"        ? LightType::Rect
             : type == "disk"        ? LightType::Disk
             : type == "sphere"      ? LightType::Sphere
             : type == "environment" ? LightType::Environment
                                     : LightType::Point;
    const bool area = isAreaLight(l.type);
    const bool env = l.type == LightType::Environment;
    auto nonZero = [&](const char* key, Vec3 v) {
        if (glm::length(v) == 0.0) r.fail(key, "expected a non-zero vector, got [0, 0, 0]");
        return glm::normalize(v);
    };
    if (l.type == LightType::Point || area) {
        if (auto v = r.vec3("position")) {
            if (std::max({std::abs(v->x), std::abs(v->y), std::abs(v->z)}) > kMaxCoordinate)
                r.fail("position", "expected coordinates of magnitude at most " + formatNumber(kMaxCoordinate));
            l.position = *v;
        }
    } else {
        r.ignore("position", "applies to point and area lights only");
    }
    if (l.type == LightType::Directional || l.type == LightType::Rect || l.type == LightType::Disk) {
        if (auto v = r.vec3("direction")) l.direction = nonZero("direction", *v);
    } else {
        r.ignore("direction", "applies to directional, rect and disk lights only");
    }
    if (l.type == LightType::Rect) {
        if (auto v = r.numbers<2>("size", "[width, height] (2 numbers > 0)", positive)) {
            l.size = Vec2((*v)[0], (*v)[1]);
            if (std::max(l.size.x, l.size.y) > kMaxCoordinate)
                r.fail("size", "expected sizes of at most " + formatNumber(kMaxCoordinate));
        }
        if (auto v = r.vec3("up")) l.up = nonZero("up", *v);
        if (glm::length(glm::cross(l.up, l.direction)) < 1e-9) {
            r.fail(r.has("up") ? "up" : "direction",
                   "up is parallel to the light's direction: expected an up that is not along it");
        }
    } else {
        r.ignore("size", "applies to rect lights only");
        r.ignore("up", "applies to rect lights only");
    }
    if (l.type == LightType::Disk || l.type == LightType::Sphere) {
        if (auto v = r.number("radius", "a number > 0", [](double x) { return x > 0.0 && x <= kMaxCoordinate; }))
            l.radius = *v;
    } else {
        r.ignore("radius", "applies to disk and sphere lights only");
    }
    const bool sampled = area || env || l.type == LightType::Ambient;
    if (sampled) {
        if (auto v = r.integer("samples", "an integer in [1, 1024]", [](int64_t n) { return n >= 1 && n <= 1024; }))
            l.samples = int(*v);
    } else {
        r.ignore("samples", "applies to area, environment and ambient lights only");
    }
    if (l.type == LightType::Ambient) {
        if (auto v = r.number("occlusion_distance", "a number >= 0 (0: no ambient occlusion)",
                              [](double x) { return x >= 0.0 && x <= kMaxCoordinate; }))
            l.occlusionDistance = *v;
    } else {
        r.ignore("occlusion_distance", "applies to ambient lights only");
    }
    if (env) {
        l.map = readEnvironmentMap(r);
        if (auto v = r.number("rotation", "a number of degrees")) l.rotation = *v;
        if (auto v = r.boolean("visible")) l.visible = *v;
    } else {
        r.ignore("map", "applies to environment lights only");
        r.ignore("rotation", "applies to environment lights only");
        r.ignore("visible", "applies to environment lights only");
    }
    if (auto v = r.vec3("color", kColor, nonNegative)) l.color = *v;
    if (auto v = r.number("intensity", "a number >= 0", nonNegative)) l.intensity = *v;
    if (l.type == LightType::Ambient) {
        r.ignore("shadows", "does not apply to ambient light (see occlusion_distance)");
    } else if (auto v = r.boolean("shadows")) {
        l.shadows = *v;
    }
    r.finish();
    return l;
}

// ---------------------------------------------------------------------------------
// [render]

RenderDesc readRenderTable(TableReader& r) {
    RenderDesc d;
    const std::string f = r.choice("filter", {"box", "gaussian", "blackman-harris"}).value_or("box");
    d.filter = f == "gaussian" ? FilterType::Gaussian : f == "blackman-harris" ? FilterType::BlackmanHarris
                                                                               : FilterType::Box;
    d.filterRadius = d.filter == FilterType::Box ? 0.5 : d.filter == FilterType::Gaussian ? 1.5 : 2.0;
    if (d.filter == FilterType::Box) {
        r.ignore("filter_radius", "applies to the gaussian and blackman-harris filters only (the box is one pixel)");
    } else if (auto v = r.number("filter_radius", "a number of pixels in [0.5, 8]",
                                 [](double x) { return x >= 0.5 && x <= 8.0; })) {
        d.filterRadius = *v;
    }
    r.finish();
    return d;
}

// ---------------------------------------------------------------------------------
// [[projection]] and its surface

SurfaceDesc readSurface(TableReader& r) {
    SurfaceDesc s;
    auto kind = r.choice("kind", {"plane", "sphere", "cylinder", "bezier"});
    if (!kind) r.fail("kind", "required, missing: expected one of plane | sphere | cylinder | bezier");
    s.kind = *kind;
    const std::string notFor = "does not apply to a " + s.kind + " surface";
    if (s.kind == "plane") {
        s.distance = r.number("distance", "a number > 0", positive);
    } else {
        r.ignore("distance", notFor);
    }
    if (s.kind == "sphere" || s.kind == "cylinder") {
        s.radius = r.number("radius", "a number > 0", positive);
    } else {
        r.ignore("radius", notFor);
    }
    if (s.kind == "bezier") {
        if (const toml::node* n = r.take("depths")) {
            const std::string what = "4 rows of 4 numbers > 0";
            const auto* rows = n->as_array();
            if (!rows || rows->size() != 4) r.expected("depths", *n, what);
            std::array<std::array<double, 4>, 4> d{};
            for (size_t i = 0; i < 4; ++i) {
                // A bad row is reported with the whole value: it says which rule broke.
                const toml::node& row = *rows->get(i);
                const auto* a = row.as_array();
                if (!a || a->size() != 4) r.expected("depths", *n, what);
                for (size_t j = 0; j < 4; ++j) {
                    const toml::node& e = *a->get(j);
                    if (!isNumber(e) || !std::isfinite(toDouble(e)) || toDouble(e) <= 0.0) {
                        r.expected("depths", *n, what);
                    }
                    d[i][j] = toDouble(e);
                }
            }
            s.depths = d;
        }
    } else {
        r.ignore("depths", notFor);
    }
    r.finish();
    return s;
}

// fit, fit_margin, fit_offset, fit_rotate, fit_scale (docs/fitting.md). The default
// projection is never fitted, and fit = false draws unfitted: manual keys there
// are warned about, not applied.
void readFit(TableReader& r, ProjectionDesc& p, size_t index) {
    FitControls& c = p.fitControls;
    if (const toml::node* n = r.take("fit")) {
        const std::string what = "true, false or \"translate\"";
        if (const auto* b = n->as_boolean()) {
            p.fit = b->get();
        } else if (const auto* s = n->as_string(); s && s->get() == "translate") {
            c.translateOnly = true;
        } else {
            r.expected("fit", *n, what);
        }
    }
    if (auto v = r.number("fit_margin", "a number in [0, 10] (a fraction of the window a side)",
                          [](double m) { return m >= 0.0 && m <= 10.0; }))
        c.margin = *v;
    if (auto v = r.numbers<2>("fit_offset", "[dx, dy] (2 numbers, screen units)"))
        c.offset = Vec2((*v)[0], (*v)[1]);
    if (auto v = r.number("fit_rotate", "a number of degrees")) c.rotate = *v;
    if (auto v = r.number("fit_scale", "a number > 0", positive)) c.scale = *v;
    const bool given = r.has("fit_margin") || c.manual();
    if (index == 0 && (given || c.translateOnly)) {
        r.warn("fit", "projection \"" + p.name + "\" is the default projection, which is never "
                      "fitted: its fit keys are ignored");
    } else if (!p.fit && given) {
        r.warn("fit", "projection \"" + p.name + "\" has fit = false: fit_margin, fit_offset, "
                      "fit_rotate and fit_scale are ignored");
    }
}

ProjectionDesc readProjection(TableReader& r, size_t index) {
    ProjectionDesc p;
    p.loc = r.loc();
    p.name = "projection" + std::to_string(index);
    if (const toml::node* n = r.take("name")) {
        if (!n->is_string() || n->as_string()->get().empty()) {
            r.expected("name", *n, "a non-empty string");
        }
        p.name = n->as_string()->get();
    }
    p.preset = r.choice("preset", {"perspective", "orthographic", "inverse", "accelerated",
                                   "oblique", "spherical", "cylindrical"});
    if (const toml::node* n = r.take("n")) {
        const std::string what = "a number or an array of 4 numbers";
        if (isNumber(*n)) {
            const double v = toDouble(*n);
            if (!std::isfinite(v)) r.expected("n", *n, what);
            p.n = std::array<double, 4>{v, v, v, v};
        } else {
            p.n = r.numbersOf<4>("n", *n, what);
        }
    }
    if (const toml::node* n = r.take("center")) {
        const std::string what = "[x, y] or an array of 4 [x, y]";
        const auto* a = n->as_array();
        if (!a) r.expected("center", *n, what);
        std::array<Vec2, 4> c{};
        if (a->size() == 2 && isNumber(*a->get(0))) {
            const auto xy = r.numbersOf<2>("center", *n, what);
            c.fill(Vec2(xy[0], xy[1]));
        } else {
            if (a->size() != 4) r.expected("center", *n, what);
            for (size_t i = 0; i < 4; ++i) {
                const toml::node& e = *a->get(i);
                if (!e.is_array()) r.expected("center", *n, what);
                const auto xy = r.numbersOf<2>("center", e, what);
                c[i] = Vec2(xy[0], xy[1]);
            }
        }
        p.center = c;
    }
    if (const toml::node* n = r.take("skew")) {
        const auto k = r.numbersOf<3>("skew", *n, "[Kx, Ky, Kz] with Kz > 0");
        if (k[2] <= 0.0) r.expected("skew", *n, "[Kx, Ky, Kz] with Kz > 0");
        p.skew = Vec3(k[0], k[1], k[2]);
    }
    p.skewPivot = r.number("skew_pivot");
    if (const toml::table* t = r.table("surface")) {
        TableReader sr(r.context(), *t, r.keyPath("surface"));
        p.surface = readSurface(sr);
    }
    if (const toml::node* n = r.take("window")) {
        const std::string what = "[xmin, xmax, ymin, ymax] with xmin < xmax and ymin < ymax";
        const auto w = r.numbersOf<4>("window", *n, what);
        if (!(w[0] < w[1]) || !(w[2] < w[3])) r.expected("window", *n, what);
        p.window = w;
    }
    readFit(r, p, index);
    if (auto v = r.integer("layer", "an integer", fitsInt)) p.layer = int(*v);
    r.finish();
    return p;
}

// ---------------------------------------------------------------------------------
// [[object]]: transform, repeat, shape

Transform readTransform(TableReader& r) {
    Transform t;
    if (auto v = r.vec3("translate")) t.translate = *v;
    if (const toml::node* n = r.take("rotate")) {
        const std::string what = "[axis_x, axis_y, axis_z, degrees] with a non-zero axis";
        const auto a = r.numbersOf<4>("rotate", *n, what);
        t.axis = Vec3(a[0], a[1], a[2]);
        if (glm::length(t.axis) == 0.0) r.expected("rotate", *n, what);
        t.degrees = a[3];
    }
    if (const toml::node* n = r.take("scale")) {
        const std::string what = "a non-zero number or [sx, sy, sz], each non-zero";
        auto nonZero = [](double v) { return v != 0.0; };
        if (isNumber(*n)) {
            const double s = toDouble(*n);
            if (!std::isfinite(s) || s == 0.0) r.expected("scale", *n, what);
            t.scale = Vec3(s);
        } else {
            const auto s = r.numbersOf<3>("scale", *n, what, nonZero);
            t.scale = Vec3(s[0], s[1], s[2]);
        }
    }
    return t;
}

void readRepeat(TableReader& r, Object& obj) {
    const toml::table* t = r.table("repeat");
    if (!t) return;
    TableReader rr(r.context(), *t, r.keyPath("repeat"));
    if (const toml::node* n = rr.take("count")) {
        const std::string what = "[cx, cy, cz], integers >= 1";
        const auto* a = n->as_array();
        if (!a || a->size() != 3) rr.expected("count", *n, what);
        for (size_t i = 0; i < 3; ++i) {
            const auto* v = a->get(i)->as_integer();
            if (!v || v->get() < 1 || v->get() > INT_MAX) rr.expected("count", *n, what);
            obj.repeatCount[i] = int(v->get());
        }
        // Checked before anything is allocated for the copies: [1000, 1000, 1000]
        // would otherwise build a billion Embree instances until memory ran out.
        const Limits& lim = r.context().limits;
        const double total = double(obj.repeatCount[0]) * obj.repeatCount[1] * obj.repeatCount[2];
        const double before = double(r.context().instances);
        if (total + before > double(lim.maxInstances)) {
            std::string msg = "[" + std::to_string(obj.repeatCount[0]) + ", " +
                              std::to_string(obj.repeatCount[1]) + ", " +
                              std::to_string(obj.repeatCount[2]) + "] makes " +
                              formatNumber(total) + " copies";
            if (before > 0) msg += ", " + formatNumber(before + total) + " with the objects before it";
            rr.fail("count", msg + ": expected at most max_instances = " +
                                 std::to_string(lim.maxInstances) +
                                 " in all (a scene may raise it in [limits])");
        }
    }
    if (auto v = rr.vec3("step")) obj.repeatStep = *v;
    rr.finish();
}

int readSegments(TableReader& r) {
    return int(r.integer("segments", "an integer in [3, 65536]",
                         [](int64_t s) { return s >= 3 && s <= 65536; })
                   .value_or(kDefaultSegments));
}

double readPositive(TableReader& r, std::string_view key, double fallback) {
    return r.number(key, "a number > 0", positive).value_or(fallback);
}

Geometry readGeometry(TableReader& r, const std::string& shape, const Transform& t,
                      MeshGroups* groups = nullptr) {
    const Mat4 m = t.matrix();
    auto finishMesh = [&](TriangleMesh mesh) -> Geometry {
        transformMesh(mesh, m);
        return mesh;
    };
    // Only the shapes that have a center read it: on a box or mesh it is unknown.
    const bool hasCenter = shape != "box" && shape != "mesh";
    const Vec3 center = hasCenter ? r.vec3("center").value_or(Vec3(0.0)) : Vec3(0.0);

    if (shape == "sphere") {
        const Sphere s{center, readPositive(r, "radius", 1.0)};
        const int segments = readSegments(r);  // only used when it becomes an ellipsoid
        if (t.isSimilarity()) return transformSphere(s, t);
        // segments x segments / 2 quads: 65536 segments would be 4e9 triangles.
        const double triangles = 2.0 * segments * std::max(2, segments / 2);
        const double bytes = triangles * kBytesPerTriangle;
        const Limits& lim = r.context().limits;
        if (lim.maxMemoryBytes > 0.0 && r.context().geometryBytes + bytes > lim.maxMemoryBytes) {
            r.fail("segments", std::to_string(segments) + " segments make an ellipsoid of " +
                                   formatNumber(triangles) + " triangles, about " +
                                   formatBytes(bytes) + ": more than " + memoryLimitText(lim) +
                                   "; expected fewer segments");
        }
        return finishMesh(makeUvSphere(s.center, s.radius, segments));
    }
    if (shape == "box") {
        const Vec3 lo = r.vec3("min").value_or(Vec3(-1.0));
        const Vec3 hi = r.vec3("max").value_or(Vec3(1.0));
        if (!(lo.x < hi.x && lo.y < hi.y && lo.z < hi.z)) {
            const std::string key = r.has("max") ? "max" : "min";
            r.fail(key, "expected min < max in every axis, got min = [" + formatNumber(lo.x) +
                            ", " + formatNumber(lo.y) + ", " + formatNumber(lo.z) +
                            "], max = [" + formatNumber(hi.x) + ", " + formatNumber(hi.y) +
                            ", " + formatNumber(hi.z) + "]");
        }
        return finishMesh(makeBox(lo, hi));
    }
    if (shape == "plane") {
        const auto size = r.numbers<2>("size", "[sx, sz], 2 numbers > 0", positive);
        const Vec2 sz = size ? Vec2((*size)[0], (*size)[1]) : Vec2(2.0, 2.0);
        return finishMesh(makePlane(center, sz));
    }
    if (shape == "disk") {
        const double radius = readPositive(r, "radius", 1.0);
        return finishMesh(makeDisk(center, radius, readSegments(r)));
    }
    if (shape == "cylinder" || shape == "cone") {
        const double radius = readPositive(r, "radius", 1.0);
        const double height = readPositive(r, "height", 2.0);
        const int segments = readSegments(r);
        return finishMesh(shape == "cylinder" ? makeCylinder(center, radius, height, segments)
                                              : makeCone(center, radius, height, segments));
    }
    // mesh
    const toml::node* file = r.take("file");
    if (!file) r.fail("file", "required for shape \"mesh\", missing: expected a path (string)");
    if (!file->is_string() || file->as_string()->get().empty()) {
        r.expected("file", *file, "a path (string)");
    }
    std::filesystem::path path(file->as_string()->get());
    if (path.is_relative()) path = r.context().baseDir / path;
    if (std::string why = fileSizeRefusal(path, r.context().limits.maxFileBytes,
                                          "max_file_mb in [limits]");
        !why.empty()) {
        r.fail("file", "expected a smaller mesh file: " + why);
    }
    return finishMesh(loadMeshFile(path, r.locOf(*file), r.keyPath("file"), groups));
}

// Name -> index of the materials and projections read so far: hashed, so a scene
// of 150k objects is not checked name against name (that took minutes).
using NameIndex = std::unordered_map<std::string, int>;

int findByName(const NameIndex& index, const std::string& name) {
    const auto it = index.find(name);
    return it == index.end() ? -1 : it->second;
}

std::string namesOf(const auto& items) {
    std::string out;
    for (const auto& it : items) out += (out.empty() ? "\"" : ", \"") + it.name + "\"";
    return out.empty() ? "none defined" : out;
}

// The triangles of `mesh` whose label is `value`, with only the vertices they use.
TriangleMesh meshPart(const TriangleMesh& mesh, const std::vector<int>& label, int value) {
    TriangleMesh part;
    std::vector<uint32_t> remap(mesh.positions.size(), UINT32_MAX);
    const bool smooth = mesh.normals.size() == mesh.positions.size();
    for (size_t t = 0; t < mesh.triangles.size(); ++t) {
        if (label[t] != value) continue;
        std::array<uint32_t, 3> tri{};
        for (size_t k = 0; k < 3; ++k) {
            const uint32_t v = mesh.triangles[t][k];
            if (remap[v] == UINT32_MAX) {
                remap[v] = uint32_t(part.positions.size());
                part.positions.push_back(mesh.positions[v]);
                if (smooth) part.normals.push_back(mesh.normals[v]);
                if (!mesh.uvs.empty()) part.uvs.push_back(mesh.uvs[v]);
            }
            tri[k] = remap[v];
        }
        part.triangles.push_back(tri);
    }
    part.fileMaterial = mesh.fileMaterial;
    return part;
}

// projection_groups = { "group or material name" = "projection" } on a mesh
// object: each triangle of a named OBJ group (assimp's mesh name) or, failing
// that, of a named material goes to that projection; the rest stay in the
// object's own. The object keeps the part with the lowest projection index;
// each other part becomes an object "NAME:PROJECTION" in `parts`.
void splitByGroups(TableReader& r, const toml::table& table, const MeshGroups& groups, Object& obj,
                   const Scene& scene, const NameIndex& projections, std::vector<Object>& parts) {
    const std::string key = "projection_groups";
    const TriangleMesh& mesh = std::get<TriangleMesh>(obj.geometry);
    std::map<std::string, int> byName, byMaterial;  // part name -> projection
    for (auto&& [k, v] : table) {
        const std::string name(k.str());
        const std::string path = r.keyPath(key) + ".\"" + name + "\"";
        const auto* str = v.as_string();
        if (!str) throw InputError(r.locOf(v), path, "expected the name of a [[projection]], got " + describe(v));
        const int proj = findByName(projections, str->get());
        if (proj < 0)
            throw InputError(r.locOf(v), path, "expected the name of a [[projection]] (" +
                                                   namesOf(scene.projections) + "), got \"" + str->get() + "\"");
        const bool isGroup = std::find(groups.names.begin(), groups.names.end(), name) != groups.names.end();
        const bool isMaterial =
            std::find(groups.materials.begin(), groups.materials.end(), name) != groups.materials.end();
        if (!isGroup && !isMaterial) {
            std::set<std::string> known(groups.names.begin(), groups.names.end());
            known.insert(groups.materials.begin(), groups.materials.end());
            std::string list;
            for (const std::string& g : known) list += (list.empty() ? "\"" : ", \"") + g + "\"";
            throw InputError(r.locOf(v), path, "expected the name of a group or material of the mesh file (" + list +
                                                   "), got \"" + name + "\"");
        }
        (isGroup ? byName : byMaterial)[name] = proj;
    }
    std::vector<int> label(mesh.triangles.size(), obj.projection);
    for (size_t t = 0; t < label.size(); ++t) {
        const uint32_t part = groups.part[t];
        if (auto it = byName.find(groups.names[part]); it != byName.end()) label[t] = it->second;
        else if (auto m = byMaterial.find(groups.materials[part]); m != byMaterial.end()) label[t] = m->second;
    }
    std::set<int> used(label.begin(), label.end());
    const TriangleMesh whole = mesh;
    bool first = true;
    for (int proj : used) {
        if (first) {
            obj.projection = proj;
            obj.geometry = meshPart(whole, label, proj);
            first = false;
            continue;
        }
        Object part = obj;
        part.name = obj.name + ":" + scene.projections[size_t(proj)].name;
        part.projection = proj;
        part.geometry = meshPart(whole, label, proj);
        parts.push_back(std::move(part));
    }
}

Object readObject(TableReader& r, size_t index, const Scene& scene, const NameIndex& materials,
                  const NameIndex& projections, std::vector<Object>& parts) {
    Object obj;
    obj.loc = r.loc();
    obj.name = "object" + std::to_string(index);
    if (const toml::node* n = r.take("name")) {
        if (!n->is_string() || n->as_string()->get().empty()) {
            r.expected("name", *n, "a non-empty string");
        }
        obj.name = n->as_string()->get();
    }
    auto shape = r.choice("shape", {"sphere", "box", "plane", "cylinder", "cone", "disk", "mesh"});
    if (!shape) r.fail("shape", "required, missing: expected one of sphere | box | plane | "
                                "cylinder | cone | disk | mesh");
    obj.shape = *shape;
    if (auto name = r.string("material")) {
        obj.material = findByName(materials, *name);
        if (obj.material < 0) {
            r.fail("material", "expected the name of a [[material]] (" +
                                   namesOf(scene.materials) + "), got \"" + *name + "\"");
        }
    }
    if (auto name = r.string("projection")) {
        obj.projection = findByName(projections, *name);
        if (obj.projection < 0) {
            r.fail("projection", "expected the name of a [[projection]] (" +
                                     namesOf(scene.projections) + "), got \"" + *name + "\"");
        }
    }
    const Transform t = readTransform(r);
    readRepeat(r, obj);
    const toml::table* groupTable = r.table("projection_groups");
    if (groupTable && obj.shape != "mesh")
        r.fail("projection_groups", "applies to shape = \"mesh\" only: expected no projection_groups on a " +
                                        obj.shape);
    // file_material = true: a mesh object without `material` takes its file's own
    // (MTL or glTF); off by default, so such an object stays the default grey.
    const std::optional<bool> fileMaterial = r.boolean("file_material");
    if (fileMaterial && obj.shape != "mesh")
        r.fail("file_material", "applies to shape = \"mesh\" only: expected no file_material on a " + obj.shape);
    MeshGroups groups;
    obj.geometry = readGeometry(r, obj.shape, t, groupTable ? &groups : nullptr);
    if (auto* mesh = std::get_if<TriangleMesh>(&obj.geometry); mesh && !fileMaterial.value_or(false))
        mesh->fileMaterial.reset();
    const size_t partsBefore = parts.size();
    if (groupTable) splitByGroups(r, *groupTable, groups, obj, scene, projections, parts);
    r.context().instances += obj.instances();
    if (const auto* mesh = std::get_if<TriangleMesh>(&obj.geometry))
        r.context().geometryBytes += double(mesh->triangles.size()) * kBytesPerTriangle;
    for (size_t k = partsBefore; k < parts.size(); ++k) {
        const Object& part = parts[k];
        r.context().instances += part.instances();
        r.context().geometryBytes +=
            double(std::get<TriangleMesh>(part.geometry).triangles.size()) * kBytesPerTriangle;
    }
    r.finish();
    return obj;
}

// ---------------------------------------------------------------------------------
// The file

// [[name]]: each entry read by `read`, with its path "name[i]".
template <class F>
void forEachEntry(Context& ctx, const toml::table& root, const char* name, F&& read) {
    const toml::node* n = root.get(name);
    if (!n) return;
    const auto* a = n->as_array();
    bool ok = a != nullptr;
    for (size_t i = 0; ok && i < a->size(); ++i) ok = a->get(i)->is_table();
    if (!ok) {
        throw InputError(SourceLoc{ctx.file, int(n->source().begin.line)}, name,
                         std::string("expected an array of tables ([[") + name + "]]), got " +
                             describe(*n));
    }
    for (size_t i = 0; i < a->size(); ++i) {
        TableReader r(ctx, *a->get(i)->as_table(), std::string(name) + "[" + std::to_string(i) + "]");
        read(r, i);
    }
}

const toml::table* rootTable(const toml::table& root, Context& ctx, const char* name) {
    const toml::node* n = root.get(name);
    if (!n) return nullptr;
    if (!n->is_table()) {
        throw InputError(SourceLoc{ctx.file, int(n->source().begin.line)}, name,
                         std::string("expected a table ([") + name + "]), got " + describe(*n));
    }
    return n->as_table();
}

Scene readScene(const toml::table& root, Context& ctx) {
    Scene scene;
    // [limits] first: the readers below check against it.
    if (const toml::table* t = rootTable(root, ctx, "limits")) {
        TableReader r(ctx, *t, "limits");
        ctx.limits = readLimits(r);
    }
    scene.limits = ctx.limits;
    scene.image.loc = SourceLoc{ctx.file, 0};
    if (const toml::table* t = rootTable(root, ctx, "image")) {
        TableReader r(ctx, *t, "image");
        scene.image = readImage(r);
    }
    const toml::table* cam = rootTable(root, ctx, "camera");
    if (!cam) {
        throw InputError(SourceLoc{ctx.file, 0}, "camera",
                         "required, missing: expected a [camera] table");
    }
    {
        TableReader r(ctx, *cam, "camera");
        scene.camera = readCamera(r);
    }

    // Materials and projections first: objects refer to them by name wherever
    // they stand in the file.
    NameIndex materials, projections;
    forEachEntry(ctx, root, "material", [&](TableReader& r, size_t) {
        Material m = readMaterial(r);
        if (!materials.emplace(m.name, int(scene.materials.size())).second) {
            r.fail("name", "duplicate material name \"" + m.name + "\": expected a unique name");
        }
        scene.materials.push_back(std::move(m));
    });
    forEachEntry(ctx, root, "projection", [&](TableReader& r, size_t i) {
        ProjectionDesc p = readProjection(r, i);
        if (!projections.emplace(p.name, int(scene.projections.size())).second) {
            r.fail("name", "duplicate projection name \"" + p.name + "\": expected a unique name");
        }
        scene.projections.push_back(std::move(p));
    });
    if (scene.projections.empty()) {
        ProjectionDesc p;
        p.name = "default";
        p.preset = "perspective";
        p.loc = SourceLoc{ctx.file, 0};
        projections.emplace(p.name, 0);
        scene.projections.push_back(std::move(p));
    }
    bool environment = false;
    forEachEntry(ctx, root, "light", [&](TableReader& r, size_t) {
        scene.lights.push_back(readLight(r));
        if (scene.lights.back().type != LightType::Environment) return;
        if (environment) r.fail("type", "a second environment light: expected at most one per scene");
        environment = true;
    });
    // Parts of meshes split by projection_groups follow the file's objects, so
    // those keep their indices (objectId).
    std::vector<Object> parts;
    std::unordered_set<std::string> objectNames;
    forEachEntry(ctx, root, "object", [&](TableReader& r, size_t i) {
        Object obj = readObject(r, i, scene, materials, projections, parts);
        if (ctx.instances > ctx.limits.maxInstances) {
            throw InputError(r.loc(), r.path(),
                             "the objects so far make " + std::to_string(ctx.instances) +
                                 " copies: expected at most max_instances = " +
                                 std::to_string(ctx.limits.maxInstances) +
                                 " (a scene may raise it in [limits])");
        }
        if (!objectNames.insert(obj.name).second) {
            r.warn("name", "duplicate object name \"" + obj.name + "\"");
        }
        // A mesh file's own material where the scene names none (docs/textures.md).
        const auto* mesh = std::get_if<TriangleMesh>(&obj.geometry);
        if (obj.material < 0 && mesh && mesh->fileMaterial) {
            const TriangleMesh::FileMaterial& fm = *mesh->fileMaterial;
            Material m;
            m.name = obj.name + ":" + (fm.name.empty() ? "file" : fm.name);
            m.color = fm.color;
            if (!fm.texture.empty()) {
                if (const std::string why = textureFileRefusal(fm.texture); why.empty()) {
                    m.texture = fm.texture;
                    m.textureLoc = r.locOf("file");
                    m.textureKey = r.keyPath("file");
                    m.color = Vec3(1.0);  // the texture's colour, as the file means it
                } else {
                    r.warn("file", "the mesh file's texture " + why + ": its material's colour is used instead");
                }
            }
            obj.material = int(scene.materials.size());
            for (Object& part : parts)
                if (part.name.rfind(obj.name + ":", 0) == 0 && part.material < 0) part.material = obj.material;
            scene.materials.push_back(std::move(m));
        }
        scene.objects.push_back(std::move(obj));
    });
    for (Object& part : parts) scene.objects.push_back(std::move(part));

    if (const toml::table* t = rootTable(root, ctx, "render")) {
        TableReader r(ctx, *t, "render");
        scene.render = readRenderTable(r);
    }
    static const std::set<std::string> known = {"image", "camera", "material", "light", "render",
                                                "object", "projection", "limits"};
    for (auto&& [k, v] : root) {
        if (known.count(std::string(k.str()))) continue;
        ctx.warnings.push_back(formatLocation(SourceLoc{ctx.file, int(v.source().begin.line)}, "") +
                               "unknown key '" + std::string(k.str()) + "' (ignored)");
    }

    if (scene.projections.size() > 1) {
        std::vector<bool> used(scene.projections.size(), false);
        for (const Object& o : scene.objects) used[o.projection] = true;
        for (size_t i = 0; i < used.size(); ++i) {
            if (used[i]) continue;
            const ProjectionDesc& p = scene.projections[i];
            ctx.warnings.push_back(formatLocation(p.loc, "") + "projection \"" + p.name +
                                   "\" is not used by any object");
        }
    }
    return scene;
}

// ---------------------------------------------------------------------------------
// Nesting, checked on the raw text before toml++ sees it: its parser recurses once a
// level, and a 100 KB header [t.t.t. ...] overflowed the stack (SIGSEGV). Tables,
// arrays, inline tables and dotted keys all count; strings and comments are skipped.

struct DeepNesting {
    int line = 0;
    std::string what;
};

std::optional<DeepNesting> findDeepNesting(std::string_view s) {
    struct Frame {
        char type;  // '[' array or '{' inline table
        int depth;  // the depth of the values inside it
    };
    std::vector<Frame> stack;  // never deeper than kMaxNesting + 1: we return first
    int line = 1;
    int headerDepth = 0;   // segments of the last [table] header
    bool keyPos = true;    // where a key may start
    int keySegs = 1;       // segments of the key being read
    int valueDepth = 0;    // depth of the value after the last '='
    const size_t n = s.size();
    size_t i = 0;
    // Skips the string starting at i; false when it never ends (toml++ says so).
    auto skipString = [&]() -> bool {
        const char q = s[i];
        const bool triple = i + 2 < n && s[i + 1] == q && s[i + 2] == q;
        i += triple ? 3 : 1;
        while (i < n) {
            const char c = s[i];
            if (c == '\\' && q == '"') {
                i += 2;
                continue;
            }
            if (c == '\n') {
                if (!triple) return false;
                ++line;
            }
            if (c == q && (!triple || (i + 2 < n && s[i + 1] == q && s[i + 2] == q))) {
                i += triple ? 3 : 1;
                // A closing """" or """"" keeps the extra quotes in the string.
                while (triple && i < n && s[i] == q) ++i;
                return true;
            }
            ++i;
        }
        return false;
    };
    auto deep = [&](int depth, const char* what) -> std::optional<DeepNesting> {
        if (depth <= kMaxNesting) return std::nullopt;
        return DeepNesting{line, std::string(what) + " nested " + std::to_string(depth) +
                                     " levels deep: expected at most " +
                                     std::to_string(kMaxNesting)};
    };
    while (i < n) {
        const char c = s[i];
        if (c == '\n') {
            ++line, ++i;
            if (stack.empty()) keyPos = true, keySegs = 1;
            continue;
        }
        if (c == '#') {
            while (i < n && s[i] != '\n') ++i;
            continue;
        }
        if (c == '"' || c == '\'') {
            if (!skipString()) return std::nullopt;
            continue;
        }
        if (stack.empty() && keyPos && c == '[') {  // [table] or [[array of tables]]
            int segs = 1;
            ++i;
            while (i < n && s[i] != ']' && s[i] != '\n') {
                if (s[i] == '"' || s[i] == '\'') {
                    if (!skipString()) return std::nullopt;
                    continue;
                }
                if (s[i] == '.') ++segs;
                ++i;
            }
            if (auto d = deep(segs, "a table header")) return d;
            headerDepth = segs;
            keyPos = false;
            continue;
        }
        if (keyPos) {
            if (c == '.') {
                if (auto d = deep(++keySegs, "a dotted key")) return d;
            } else if (c == '=') {
                valueDepth = (stack.empty() ? headerDepth : stack.back().depth) + keySegs;
                if (auto d = deep(valueDepth, "a dotted key")) return d;
                keyPos = false;
            } else if (c == '}' && !stack.empty()) {  // {} or a trailing comma
                stack.pop_back();
                keyPos = false;
            }
            ++i;
            continue;
        }
        if (c == '[' || c == '{') {
            const int depth =
                (!stack.empty() && stack.back().type == '[' ? stack.back().depth : valueDepth) + 1;
            if (auto d = deep(depth, c == '[' ? "an array" : "an inline table")) return d;
            stack.push_back({c, depth});
            if (c == '{') keyPos = true, keySegs = 1;
        } else if ((c == ']' || c == '}') && !stack.empty()) {
            stack.pop_back();
        } else if (c == ',' && !stack.empty() && stack.back().type == '{') {
            keyPos = true, keySegs = 1;
        }
        ++i;
    }
    return std::nullopt;
}

}  // namespace

void checkMemory(const Scene& scene, const std::string& override) {
    const Limits& lim = scene.limits;
    if (!(lim.maxMemoryBytes > 0.0)) return;  // physical memory unknown
    const ImageDesc& im = scene.image;
    const double image = double(im.width) * double(im.height) *
                         (kBytesPerPixel + kBytesPerSample * double(im.spp));
    double instances = 0.0, geometry = 0.0;
    size_t mostCopies = 0, mostTriangles = 0;
    double maxCopies = -1.0, maxTriangles = -1.0;
    for (size_t i = 0; i < scene.objects.size(); ++i) {
        const Object& o = scene.objects[i];
        const double copies = double(o.instances());
        instances += copies * kBytesPerInstance;
        if (copies > maxCopies) maxCopies = copies, mostCopies = i;
        if (const auto* m = std::get_if<TriangleMesh>(&o.geometry)) {
            const double t = double(m->triangles.size());
            geometry += t * kBytesPerTriangle;
            if (t > maxTriangles) maxTriangles = t, mostTriangles = i;
        }
    }
    const double total = image + instances + geometry;
    if (total <= lim.maxMemoryBytes) return;
    const std::string need = "about " + formatBytes(total) + " (image " + formatBytes(image) +
                             ", geometry " + formatBytes(geometry) + ", copies " +
                             formatBytes(instances) + "), more than " + memoryLimitText(lim);
    const std::string size = std::to_string(im.width) + " x " + std::to_string(im.height) +
                             " pixels at " + std::to_string(im.spp) + " spp";
    if (image >= geometry && image >= instances) {
        if (!override.empty())
            throw InputError(override + ": " + size + " need " + need + ": expected a smaller image");
        throw InputError(im.loc, "image.width", size + " need " + need + ": expected a smaller image");
    }
    if (instances >= geometry) {
        const Object& o = scene.objects[mostCopies];
        throw InputError(o.loc, "object[" + std::to_string(mostCopies) + "]",
                         std::to_string(o.instances()) + " copies (the most of any object): the scene needs " +
                             need + ": expected fewer copies");
    }
    const Object& o = scene.objects[mostTriangles];
    throw InputError(o.loc, "object[" + std::to_string(mostTriangles) + "]",
                     formatNumber(maxTriangles) + " triangles (the most of any object): the scene needs " +
                         need + ": expected fewer triangles");
}

namespace {

// The nesting and size checks come before toml++ parses: it recurses per level.
toml::table parseToml(const std::string& text, const std::string& displayName) {
    if (text.size() > kMaxSceneFileBytes) {
        throw InputError(SourceLoc{displayName, 0}, "",
                         "expected a scene file of at most " +
                             formatBytes(double(kMaxSceneFileBytes)) + ", this one is larger");
    }
    if (auto deep = findDeepNesting(text)) {
        throw InputError(SourceLoc{displayName, deep->line}, "", deep->what);
    }
    try {
        return toml::parse(text, displayName);
    } catch (const toml::parse_error& e) {
        throw InputError(SourceLoc{displayName, int(e.source().begin.line)}, "",
                         "TOML syntax error: " + std::string(e.description()));
    }
}

std::string readSceneText(const std::filesystem::path& file) {
    const std::string name = file.string();
    std::error_code ec;
    if (!std::filesystem::exists(file, ec)) {
        throw InputError(SourceLoc{name, 0}, "", "scene file not found");
    }
    std::ifstream in(file, std::ios::binary);
    if (!in || std::filesystem::is_directory(file, ec)) {
        throw InputError(SourceLoc{name, 0}, "", "scene file cannot be read");
    }
    // Read at most one byte past the limit: /dev/zero or a 10 GB file is refused
    // without being read whole (a pipe, as from <(...), still works).
    std::string text;
    char buf[1 << 16];
    while (in && text.size() <= kMaxSceneFileBytes) {
        in.read(buf, sizeof buf);
        text.append(buf, size_t(in.gcount()));
    }
    return text;
}

}  // namespace

Scene parseSceneTable(const toml::table& root, const std::string& displayName,
                      const std::filesystem::path& baseDir) {
    std::vector<std::string> warnings;
    Context ctx{displayName, baseDir.empty() ? std::filesystem::path(".") : baseDir, warnings,
                Limits{}};
    Scene scene = readScene(root, ctx);
    scene.warnings = std::move(warnings);
    scene.file = displayName;
    checkMemory(scene);
    return scene;
}

Scene parseScene(const std::string& text, const std::string& displayName,
                 const std::filesystem::path& baseDir) {
    return parseSceneTable(parseToml(text, displayName), displayName, baseDir);
}

toml::table loadSceneTable(const std::filesystem::path& file) {
    return parseToml(readSceneText(file), file.string());
}

Scene loadScene(const std::filesystem::path& file) {
    Scene scene = parseScene(readSceneText(file), file.string(), file.parent_path());
    scene.file = file;
    return scene;
}

}  // namespace cz
