// The editing session: document, history, validation, and the latest-wins render
// worker with its progressive stages, the Embree scene and fits it keeps across
// edits, and shading reuse.
#include "cezanne/edit/session.h"
#include "cezanne/trace/plan_cache.h"

#include "cezanne/cli/scene_setup.h"
#include "cezanne/common/error.h"
#include "cezanne/composite/fit.h"
#include "cezanne/edit/frame_image.h"
#include "cezanne/edit/warp.h"
#include "cezanne/common/output_files.h"
#include "cezanne/paint/painter.h"
#include "cezanne/paint/params.h"
#include "cezanne/raster/raster.h"
#include "cezanne/scene/parse.h"
#include "cezanne/trace/render.h"
#include "cezanne/trace/shade.h"

#include <tbb/parallel_for.h>
#include <toml++/toml.h>

#include <atomic>
#include <fstream>
#include <set>
#include <sstream>

namespace cz {

namespace fs = std::filesystem;
using nlohmann::json;

namespace {

constexpr size_t kMaxHistory = 1000;   // versions kept for undo
constexpr size_t kMaxChanges = 1000;   // keys in one edit
constexpr size_t kMaxPathDepth = 8;
constexpr size_t kMaxKeyLength = 128;
constexpr int kMaxIndex = 100000;
constexpr size_t kMaxShadeInputs = size_t(1) << 22;  // samples kept for reshading (80 bytes each)
const std::set<std::string> kViews = {"traced", "raster", "paint", "z", "residual", "flags", "ids"};

[[noreturn]] void refuse(int status, const std::string& message) { throw EditRefused{status, message}; }

// The document as TOML text: what Save writes and what the parser validates, so
// that a refused edit names a line of the file Save would write.
std::string serialize(const toml::table& doc) {
    std::ostringstream out;
    out << "# Written by cezanne edit (comments of the original are not kept).\n";
    out << doc << "\n";
    return out.str();
}

// JSON value -> TOML, appended to `out` (not a template: one function for every
// nesting depth).
void pushJson(toml::array& out, const json& j, const std::string& where, int depth) {
    if (depth > 8) refuse(400, where + ": nested too deeply");
    if (j.is_boolean()) out.push_back(j.get<bool>());
    else if (j.is_number_integer() || j.is_number_unsigned()) {
        if (j.is_number_unsigned() && j.get<uint64_t>() > uint64_t(INT64_MAX)) refuse(400, where + ": integer too large");
        out.push_back(j.get<int64_t>());
    } else if (j.is_number_float()) {
        const double v = j.get<double>();
        if (!std::isfinite(v)) refuse(400, where + ": expected a finite number");
        out.push_back(v);
    } else if (j.is_string()) out.push_back(j.get<std::string>());
    else if (j.is_array()) {
        toml::array arr;
        for (const json& e : j) pushJson(arr, e, where, depth + 1);
        out.push_back(std::move(arr));
    } else if (j.is_object()) {
        toml::table t;
        for (auto it = j.begin(); it != j.end(); ++it) {
            toml::array one;
            pushJson(one, it.value(), where + "." + it.key(), depth + 1);
            t.insert_or_assign(it.key(), std::move(*one.get(0)));
        }
        out.push_back(std::move(t));
    } else refuse(400, where + ": expected a number, string, boolean, array or table");
}

// A one-element array holding the TOML of `j`.
toml::array tomlOf(const json& j, const std::string& where) {
    toml::array one;
    pushJson(one, j, where, 0);
    return one;
}

bool isIndex(const std::string& s, int* out) {
    if (s.empty() || s.size() > 6) return false;
    for (char c : s)
        if (c < '0' || c > '9') return false;
    *out = std::stoi(s);
    return *out <= kMaxIndex;
}

std::vector<std::string> splitPath(const std::string& path) {
    if (path.empty()) refuse(400, "empty key path");
    std::vector<std::string> parts;
    size_t start = 0;
    while (true) {
        const size_t dot = path.find('.', start);
        parts.push_back(path.substr(start, dot == std::string::npos ? std::string::npos : dot - start));
        if (parts.back().empty()) refuse(400, "key path '" + path + "': empty part");
        if (parts.back().size() > kMaxKeyLength) refuse(400, "key path '" + path + "': part too long");
        if (dot == std::string::npos) break;
        start = dot + 1;
    }
    if (parts.size() > kMaxPathDepth) refuse(400, "key path '" + path + "': too deep");
    return parts;
}

// Sets (or with null removes) `path` in `doc`, making the tables and arrays of
// tables on the way.
void applyChange(toml::table& doc, const std::string& path, const json& value) {
    const std::vector<std::string> parts = splitPath(path);
    toml::node* cur = &doc;
    for (size_t k = 0; k + 1 < parts.size(); ++k) {
        const std::string& key = parts[k];
        int nextIndex = 0;
        const bool nextIsIndex = isIndex(parts[k + 1], &nextIndex);
        if (toml::table* t = cur->as_table()) {
            toml::node* child = t->get(key);
            if (!child) {
                if (value.is_null()) return;  // removing what is not there
                if (nextIsIndex) t->insert_or_assign(key, toml::array{});
                else t->insert_or_assign(key, toml::table{});
                child = t->get(key);
            }
            cur = child;
        } else if (toml::array* a = cur->as_array()) {
            int index = 0;
            if (!isIndex(key, &index)) refuse(400, "key path '" + path + "': '" + key + "' is not an index");
            if (size_t(index) == a->size() && !value.is_null()) {
                if (nextIsIndex) a->push_back(toml::array{});
                else a->push_back(toml::table{});
            }
            if (size_t(index) >= a->size())
                refuse(400, "key path '" + path + "': index " + key + " past the end (" +
                                std::to_string(a->size()) + " entries)");
            cur = a->get(size_t(index));
        } else {
            refuse(400, "key path '" + path + "': '" + parts[k - 1] + "' is a value, not a table");
        }
    }
    const std::string& last = parts.back();
    if (toml::table* t = cur->as_table()) {
        if (value.is_null()) t->erase(last);
        else {
            toml::array one = tomlOf(value, path);
            t->insert_or_assign(last, std::move(*one.get(0)));
        }
    } else if (toml::array* a = cur->as_array()) {
        int index = 0;
        if (!isIndex(last, &index)) refuse(400, "key path '" + path + "': '" + last + "' is not an index");
        if (size_t(index) > a->size() || (value.is_null() && size_t(index) == a->size()))
            refuse(400, "key path '" + path + "': index " + last + " past the end");
        if (value.is_null()) {
            a->erase(a->begin() + index);
        } else {
            toml::array one = tomlOf(value, path);
            if (size_t(index) == a->size()) a->push_back(std::move(*one.get(0)));
            else a->replace(a->begin() + index, std::move(*one.get(0)));
        }
    } else {
        refuse(400, "key path '" + path + "': its parent is a value, not a table");
    }
}

// The document without what only shading reads: two versions equal here differ
// at most in materials and lights, so the traced geometry still holds.
toml::table geometryPart(const toml::table& doc) {
    toml::table t = doc;
    t.erase("material");
    t.erase("light");
    return t;
}

json vec(const Vec2& v) { return json::array({v.x, v.y}); }
json vec(const Vec3& v) { return json::array({v.x, v.y, v.z}); }


// n(z) and C(z) sampled over the depth range by the projection's own functions,
// for the function window to draw.
json curvesJson(const Projection& pm, double zNear, double zFar) {
    json z = json::array(), n = json::array(), cx = json::array(), cy = json::array();
    constexpr int kSamples = 64;
    for (int k = 0; k <= kSamples; ++k) {
        const double zk = zNear + (zFar - zNear) * k / kSamples;
        const Vec2 c = pm.centerAt(zk);
        z.push_back(zk), n.push_back(pm.nAt(zk)), cx.push_back(c.x), cy.push_back(c.y);
    }
    return {{"z", z}, {"n", n}, {"cx", cx}, {"cy", cy}};
}

// The surface seen from above (x, z over the horizontal field of view) and from
// the side (y, z over the vertical one), by the surface's own depth function.
json profileJson(const Surface& surface, double halfA, double halfB) {
    json top = json::array(), side = json::array();
    constexpr int kSamples = 32;
    for (int k = 0; k <= kSamples; ++k) {
        const double a = std::tan(-halfA + 2.0 * halfA * k / kSamples);
        const double zt = surfaceDepthAt(surface, Vec2(a, 0.0), 1.0);
        top.push_back({zt * a, zt});
        const double b = std::tan(-halfB + 2.0 * halfB * k / kSamples);
        const double zs = surfaceDepthAt(surface, Vec2(0.0, b), 1.0);
        side.push_back({zs * b, zs});
    }
    return {{"top", top}, {"side", side}};
}

// The Embree scene and what it was built from. It reads every object's shape,
// copies and subset, and the camera's eye frame (trace/embree_scene.cpp), nothing
// else: an edit that leaves those alone keeps it (sameGeometry).
struct GeometryCache {
    std::shared_ptr<const Scene> scene;
    std::unique_ptr<ResolvedScene> rs;  // the Embree scene holds a reference to it
    std::unique_ptr<EmbreeScene> embree;
};

// A version resolved at its own resolution with its subsets fitted, and the Embree
// scene it was fitted on: what its renders, its reshades and the transform window use.
struct Fitted {
    std::shared_ptr<const Scene> scene;
    ResolvedScene rs;  // rs.scene is scene.get()
    std::shared_ptr<const GeometryCache> geometry;
};

bool sameShape(const Geometry& a, const Geometry& b) {
    if (a.index() != b.index()) return false;
    if (const auto* s = std::get_if<Sphere>(&a)) {
        const Sphere& t = std::get<Sphere>(b);
        return s->center == t.center && s->radius == t.radius;
    }
    const TriangleMesh &m = std::get<TriangleMesh>(a), &n = std::get<TriangleMesh>(b);
    return m.positions == n.positions && m.normals == n.normals && m.triangles == n.triangles;
}

bool sameCopies(const Object& a, const Object& b) {
    return a.repeatCount == b.repeatCount && a.repeatStep == b.repeatStep && sameShape(a.geometry, b.geometry);
}

bool sameEyeFrame(const CameraFrame& a, const CameraFrame& b) {
    return a.eye == b.eye && a.right == b.right && a.up == b.up && a.forward == b.forward;
}

// Whether the Embree scene built for (a, ca) serves (b, cb) as well.
bool sameGeometry(const Scene& a, const CameraFrame& ca, const Scene& b, const CameraFrame& cb) {
    if (!sameEyeFrame(ca, cb) || a.objects.size() != b.objects.size() ||
        a.projections.size() != b.projections.size())
        return false;
    for (size_t i = 0; i < a.objects.size(); ++i)
        if (a.objects[i].projection != b.objects[i].projection || !sameCopies(a.objects[i], b.objects[i]))
            return false;
    return true;
}

// Whether subset `p` holds the same geometry in both (what its fit images).
bool sameSubset(const Scene& a, const CameraFrame& ca, const Scene& b, const CameraFrame& cb, int p) {
    if (!sameEyeFrame(ca, cb)) return false;
    size_t i = 0, j = 0;
    while (true) {
        while (i < a.objects.size() && a.objects[i].projection != p) ++i;
        while (j < b.objects.size() && b.objects[j].projection != p) ++j;
        if (i == a.objects.size() || j == b.objects.size()) return i == a.objects.size() && j == b.objects.size();
        if (!sameCopies(a.objects[i], b.objects[j])) return false;
        ++i, ++j;
    }
}

void put(std::string& key, double v) { key.append(reinterpret_cast<const char*>(&v), sizeof v); }
void put(std::string& key, const Vec2& v) { put(key, v.x), put(key, v.y); }
void put(std::string& key, const Vec3& v) { put(key, v.x), put(key, v.y), put(key, v.z); }

void putModel(std::string& key, const Projection& m) {
    for (double n : m.n) put(key, n);
    for (const Vec2& c : m.C) put(key, c);
    put(key, m.K), put(key, m.skewPivot), put(key, m.zNear), put(key, m.zFar);
    key += surfaceJson(m.surface).dump();
}

// Everything fitProjections reads for subset p (composite/fit.cpp) but the
// subset's geometry, which `geometryGeneration` stands for: the resolution, the
// camera, depth range, near clip and window, the default projection's and p's
// models, and p's fit controls. Two equal keys give the same placement.
std::string fitKey(const ResolvedScene& rs, size_t p, uint64_t geometryGeneration) {
    std::string key;
    put(key, double(rs.width)), put(key, double(rs.height)), put(key, double(geometryGeneration));
    const CameraFrame& c = rs.camera;
    put(key, c.eye), put(key, c.right), put(key, c.up), put(key, c.forward);
    put(key, c.halfA), put(key, c.halfB), put(key, c.lookAtDepth);
    put(key, rs.zNear), put(key, rs.zFar), put(key, rs.nearClip);
    put(key, rs.window.xmin), put(key, rs.window.xmax), put(key, rs.window.ymin), put(key, rs.window.ymax);
    const FitControls& f = rs.projections[p].fitControls;
    put(key, f.translateOnly ? 1.0 : 0.0), put(key, f.margin), put(key, f.offset), put(key, f.rotate),
        put(key, f.scale);
    putModel(key, rs.projections[0].model);
    putModel(key, rs.projections[p].model);
    return key;
}

}  // namespace

const std::string& EditFrame::png() const {
    std::call_once(pngOnce_, [this] { png_ = encodePng(rgb, width, height); });
    return png_;
}

json timingJson(const FrameTiming& t) {
    return {{"resolve_ms", t.resolve}, {"embree_ms", t.embree}, {"fit_ms", t.fit},
            {"trace_ms", t.trace},     {"encode_ms", t.encode}, {"embree_kept", t.embreeKept},
            {"fits_kept", t.fitsKept}, {"fits_made", t.fitsMade}};
}

namespace {

double msSince(std::chrono::steady_clock::time_point t0) {
    return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
}

// The scene resolved and fitted from scratch, with its own Embree scene (the
// transform window's fallback when the worker has not fitted this version yet).
std::shared_ptr<const Fitted> fitFresh(const std::shared_ptr<const Scene>& scene) {
    auto g = std::make_shared<GeometryCache>();
    g->scene = scene;
    g->rs = std::make_unique<ResolvedScene>(resolveScene(*scene));
    g->embree = std::make_unique<EmbreeScene>(*g->rs);
    auto f = std::make_shared<Fitted>();
    f->scene = scene;
    f->rs = *g->rs;
    fitProjections(f->rs, *g->embree);
    f->geometry = std::move(g);
    return f;
}

}  // namespace

struct EditSession::Impl {
    fs::path file;           // as given
    std::string displayName; // in messages
    Options options;

    mutable std::mutex mu;
    std::vector<toml::table> history;
    size_t current = 0;
    uint64_t version = 0;            // bumped by every accepted change and view switch
    std::shared_ptr<const Scene> scene;  // the current version, parsed
    std::string view = "traced";
    std::set<fs::path> created;      // new files this session saved (may be saved again)
    SessionStats stats;
    std::string lastError;           // of the worker

    // Worker.
    struct Job {
        uint64_t version = 0;
        toml::table doc;
        std::shared_ptr<const Scene> scene;
        std::string view;
    };
    std::optional<Job> pending;
    std::condition_variable workCv;
    std::atomic<bool> cancel{false};
    bool stop = false;
    bool held = false;
    std::thread worker;

    // Frames.
    mutable std::condition_variable frameCv;
    std::shared_ptr<const EditFrame> latest;
    uint64_t frameSeq = 0;

    // The last final traced render (worker's; read under mu).
    struct Final {
        uint64_t version = 0;
        toml::table doc;
        std::shared_ptr<const Fitted> fitted;
        std::vector<ShadePoint> inputs;
        Image image;
    };
    std::unique_ptr<Final> final;

    // What renders reuse across versions (the worker's alone; options.reuse false
    // keeps none of it): the Embree scene while the geometry stays, and each
    // subset's placement while its fitKey and its geometry stay. The tracer's
    // tile plans (trace/plan_cache.h), one cache for the half-size preview and one
    // for the full size, so the final frame plans nothing that the full-size
    // one-sample frame before it planned; each drops itself when the projection,
    // placement, resolution or Embree scene changes.
    PlanCache previewPlans, fullPlans;
    std::shared_ptr<const GeometryCache> geometry;
    std::vector<uint64_t> subsetGeneration;  // by subset: a new number when its geometry changes
    uint64_t generations = 0;
    std::vector<std::string> fitKeys;        // by projection: the key of the kept placement
    std::vector<Similarity> fitPlacements;
    std::shared_ptr<const Fitted> fitted;    // the latest version fitted (warpJson reads it under mu)

    // The warped scene of a version (transform window).
    mutable std::mutex warpMu;
    mutable uint64_t warpVersion = UINT64_MAX;
    mutable json warpCache;

    // Parses and resolves `doc` as `cezanne check` would the saved file.
    std::shared_ptr<const Scene> validate(const toml::table& doc) const {
        try {
            auto sc = std::make_shared<Scene>(parseScene(serialize(doc), displayName, file.parent_path()));
            sc->file = file;
            (void)resolveScene(*sc);
            return sc;
        } catch (const InputError& e) {
            throw EditRefused{400, e.what()};
        }
    }

    // With mu held: a new version of the document (or of the view) to render.
    uint64_t post() {
        ++version;
        pending = Job{version, history[current], scene, view};
        cancel.store(true, std::memory_order_relaxed);
        workCv.notify_all();
        return version;
    }

    void publish(const Job& job, int stage, bool isFinal, bool reshaded, const Image& image,
                 double zNear, double zFar, FrameTiming timing) {
        auto f = std::make_shared<EditFrame>();
        f->version = job.version, f->stage = stage, f->final = isFinal, f->reshaded = reshaded;
        f->view = job.view, f->width = image.width, f->height = image.height;
        f->renderSeconds = (timing.resolve + timing.embree + timing.fit + timing.trace) / 1000.0;
        const auto t0 = std::chrono::steady_clock::now();
        f->rgb = viewPixels(image, job.view, zNear, zFar, options.tol);
        timing.encode = msSince(t0);
        f->timing = timing;
        std::lock_guard lock(mu);
        f->seq = ++frameSeq;
        latest = std::move(f);
        frameCv.notify_all();
    }

    bool superseded(uint64_t v) {
        std::lock_guard lock(mu);
        return stop || (pending && pending->version > v);
    }

    RenderSettings renderSettings(const Scene& sc) const {
        RenderSettings s;
        s.ray.tol = options.tol;
        s.seed = options.seed ? *options.seed : sc.image.seed;
        s.quiet = true;
        s.cancel = &cancel;
        return s;
    }

    // `scene` resolved at its own resolution, on the kept Embree scene where its
    // geometry allows, with the kept placements applied where their inputs are
    // unchanged; t.fitsMade says how many subsets fitFull must still fit, and
    // `keys` gets the key of each fitted subset.
    std::shared_ptr<Fitted> prepare(const std::shared_ptr<const Scene>& scene, FrameTiming& t,
                                    std::vector<std::string>& keys) {
        auto f = std::make_shared<Fitted>();
        f->scene = scene;
        auto t0 = std::chrono::steady_clock::now();
        f->rs = resolveScene(*scene);
        t.resolve = msSince(t0);

        t0 = std::chrono::steady_clock::now();
        const size_t count = f->rs.projections.size();
        if (options.reuse && geometry &&
            sameGeometry(*geometry->scene, geometry->rs->camera, *scene, f->rs.camera)) {
            t.embreeKept = true;
        } else {
            auto g = std::make_shared<GeometryCache>();
            g->scene = scene;
            g->rs = std::make_unique<ResolvedScene>(f->rs);
            g->embree = std::make_unique<EmbreeScene>(*g->rs);
            previewPlans.clear(), fullPlans.clear();  // plans read the geometry's occupancy
            subsetGeneration.resize(count, 0);
            for (size_t p = 0; p < count; ++p)
                if (!options.reuse || !geometry ||
                    !sameSubset(*geometry->scene, geometry->rs->camera, *scene, f->rs.camera, int(p)))
                    subsetGeneration[p] = ++generations;
            geometry = std::move(g);
        }
        f->geometry = geometry;
        t.embree = msSince(t0);

        fitKeys.resize(count), fitPlacements.resize(count);
        keys.assign(count, std::string());
        for (size_t p = 1; p < count; ++p) {
            ResolvedProjection& rp = f->rs.projections[p];
            if (!rp.fit || geometry->embree->subsetEmpty(int(p))) continue;
            keys[p] = fitKey(f->rs, p, subsetGeneration[p]);
            if (options.reuse && keys[p] == fitKeys[p]) {
                rp.placement = fitPlacements[p];
                rp.fit = false;  // skipped by fitProjections, set back by fitFull
                ++t.fitsKept;
            } else {
                ++t.fitsMade;
            }
        }
        std::lock_guard lock(mu);
        ++(t.embreeKept ? stats.embreeKept : stats.embreeBuilds);
        stats.fitsKept += uint64_t(t.fitsKept), stats.fitsMade += uint64_t(t.fitsMade);
        return f;
    }

    // Fits at the version's own resolution the subsets prepare could not keep,
    // and keeps the placements for the versions after it.
    void fitFull(Fitted& f, std::vector<std::string>& keys, int fitsToMake, FrameTiming& t) {
        const auto t0 = std::chrono::steady_clock::now();
        if (fitsToMake > 0) fitProjections(f.rs, *f.geometry->embree);
        for (size_t p = 1; p < keys.size(); ++p) {
            if (keys[p].empty()) continue;
            f.rs.projections[p].fit = true;
            fitKeys[p] = std::move(keys[p]);
            fitPlacements[p] = f.rs.projections[p].placement;
        }
        t.fit += msSince(t0);
    }

    // Reshades the last final render for `job` if only materials and lights changed.
    bool tryReshade(const Job& job) {
        if (!options.reuse || job.view == "raster" || !final || !final->fitted || final->inputs.empty())
            return false;
        if (!(geometryPart(final->doc) == geometryPart(job.doc))) return false;
        if (job.scene->objects.size() != final->fitted->scene->objects.size()) return false;
        const auto t0 = std::chrono::steady_clock::now();
        // The same resolution, fit and geometry; the new version's materials and lights.
        auto f = std::make_shared<Fitted>(*final->fitted);
        f->scene = job.scene;
        f->rs.scene = job.scene.get();
        const Shader shader(f->rs, f->geometry->embree.get());
        Image image = final->image;  // lastFinalImage may be reading the old one
        const int W = image.width, spp = f->rs.spp;
        const uint64_t seed = renderSettings(*final->fitted->scene).seed;  // the traced render's
        // As renderImage's shading loop: the same inputs, the same sums.
        tbb::parallel_for(0, image.height, [&](int j) {
            for (int i = 0; i < W; ++i) {
                const ShadePoint* sp = &final->inputs[(size_t(j) * size_t(W) + size_t(i)) * size_t(spp)];
                Vec3 colorSum(0.0);
                for (int s = 0; s < spp; ++s) {
                    const ShadeSample at{uint32_t(j) * uint32_t(W) + uint32_t(i), uint32_t(s), uint32_t(spp), seed};
                    colorSum += sp[s].objectId >= 0        ? shader.shade(sp[s], at, nullptr)
                                : shader.backgroundVaries() ? shader.background(sp[s].incoming)
                                                            : shader.background();
                }
                const Vec3 c = colorSum / double(spp);
                Pixel& px = image.at(i, j);
                px.r = float(c.r), px.g = float(c.g), px.b = float(c.b);
            }
        });
        FrameTiming timing;
        timing.trace = msSince(t0);
        timing.embreeKept = true;
        {
            std::lock_guard lock(mu);
            final->version = job.version;
            final->doc = job.doc;
            final->image = image;
            final->fitted = f;
            fitted = f;
            ++stats.reshades;
        }
        publish(job, 0, true, true, job.view == "paint" ? paint(image, f->rs) : image, f->rs.zNear, f->rs.zFar,
                timing);
        return true;
    }

    Image paint(const Image& traced, const ResolvedScene& rs) const {
        LoadedRender in;
        in.image = traced;
        in.meta = renderMetadata(file.string(), rs, options.tol);
        in.present.fill(true);
        PaintParams params;
        params.seed = options.seed ? *options.seed : rs.scene->image.seed;
        return paintRender(in, params).painting;
    }

    // Renders `job` stage by stage until done or superseded. The version is
    // resolved and fitted once at its own resolution, and every stage takes that
    // placement; only a quick preview that would wait for a fit is fitted at its
    // own (coarser) resolution instead, the full fit following it.
    void run(const Job& job) {
        if (tryReshade(job)) return;
        const ImageDesc& img = job.scene->image;
        std::vector<std::array<int, 3>> stages;
        if (options.previews && img.width >= 64 && img.height >= 64)
            stages.push_back({img.width / 2, img.height / 2, 1});
        if (options.previews && img.spp > 1) stages.push_back({img.width, img.height, 1});
        stages.push_back({img.width, img.height, img.spp});
        FrameTiming setup;
        std::vector<std::string> keys;
        const std::shared_ptr<Fitted> f = prepare(job.scene, setup, keys);
        const EmbreeScene& embree = *f->geometry->embree;
        bool fullFit = false;  // f has every placement at its own resolution
        const auto finishFit = [&](FrameTiming& t) {
            fitFull(*f, keys, setup.fitsMade, t);
            fullFit = true;
            std::lock_guard lock(mu);
            fitted = f;
        };
        if (setup.fitsMade == 0 || stages[0][0] == img.width) finishFit(setup);
        for (size_t k = 0; k < stages.size(); ++k) {
            if (superseded(job.version)) return;
            const bool isFinal = k + 1 == stages.size();
            {
                std::lock_guard lock(mu);
                ++stats.renders;
            }
            FrameTiming timing = k == 0 ? setup : FrameTiming{};
            timing.embreeKept = k == 0 ? setup.embreeKept : true;
            auto t0 = std::chrono::steady_clock::now();
            double stageFit = 0.0;
            ResolvedScene rs;
            std::unique_ptr<Scene> resized;  // a preview's scene (rs.scene), at its resolution
            if (stages[k][0] == img.width && stages[k][1] == img.height) {
                if (!fullFit) {
                    FrameTiming ft;
                    finishFit(ft);
                    stageFit = ft.fit;
                }
                rs = f->rs;
                rs.spp = stages[k][2];
            } else {
                resized = std::make_unique<Scene>(*job.scene);
                resized->image.width = stages[k][0], resized->image.height = stages[k][1];
                resized->image.spp = stages[k][2];
                rs = resolveScene(*resized);
                for (size_t p = 0; p < rs.projections.size(); ++p)
                    rs.projections[p].placement = f->rs.projections[p].placement;
                if (!fullFit) {  // fit here the subsets still to fit, at this resolution
                    const auto tf = std::chrono::steady_clock::now();
                    std::vector<bool> fit(rs.projections.size());
                    for (size_t p = 0; p < rs.projections.size(); ++p) {
                        fit[p] = rs.projections[p].fit;
                        rs.projections[p].fit = f->rs.projections[p].fit;
                    }
                    fitProjections(rs, embree);
                    for (size_t p = 0; p < rs.projections.size(); ++p) rs.projections[p].fit = fit[p];
                    stageFit = msSince(tf);
                }
            }
            timing.resolve += msSince(t0) - stageFit;
            timing.fit += stageFit;
            t0 = std::chrono::steady_clock::now();
            Image image;
            std::vector<ShadePoint> inputs;
            if (job.view == "raster") {
                RasterSettings rset;
                rset.tol = options.tol, rset.quiet = true;
                rset.seed = options.seed ? *options.seed : job.scene->image.seed;
                image = rasterImage(rs, embree, rset, nullptr);
            } else {
                RenderSettings rset = renderSettings(*job.scene);
                if (options.reuse) rset.planCache = rs.width == img.width ? &fullPlans : &previewPlans;
                const size_t samples = size_t(rs.width) * size_t(rs.height) * size_t(rs.spp);
                if (isFinal && samples <= kMaxShadeInputs) {  // else material edits trace again
                    inputs.resize(samples);
                    rset.shadeInputs = &inputs;
                }
                image = renderImage(rs, embree, rset, nullptr);
            }
            timing.trace = msSince(t0);
            if (cancel.load() && superseded(job.version)) {
                std::lock_guard lock(mu);
                ++stats.cancelled;
                return;
            }
            Image shown;
            if (job.view == "paint") shown = paint(image, rs);
            if (isFinal && job.view != "raster") {
                auto fin = std::make_unique<Final>();
                fin->version = job.version, fin->doc = job.doc, fin->fitted = f;
                fin->inputs = std::move(inputs), fin->image = image;
                std::lock_guard lock(mu);
                final = std::move(fin);
            }
            publish(job, int(k), isFinal, false, job.view == "paint" ? shown : image, rs.zNear, rs.zFar, timing);
        }
    }

    void loop() {
        while (true) {
            Job job;
            {
                std::unique_lock lock(mu);
                workCv.wait(lock, [&] { return stop || (pending && !held); });
                if (stop) return;
                job = std::move(*pending);
                pending.reset();
                cancel.store(false);
            }
            try {
                run(job);
            } catch (const std::exception& e) {  // a render that fails leaves the last picture
                std::lock_guard lock(mu);
                lastError = e.what();
            }
        }
    }
};

EditSession::EditSession(const fs::path& sceneFile, const Options& options, const json& initial)
    : impl_(std::make_unique<Impl>()) {
    Impl& m = *impl_;
    m.file = sceneFile;
    m.displayName = sceneFile.string();
    m.options = options;
    (void)loadScene(sceneFile);  // the file's own messages, lines and all, for a bad scene
    toml::table doc;
    try {
        doc = toml::parse_file(sceneFile.string());
    } catch (const toml::parse_error& e) {
        throw InputError(SourceLoc{m.displayName, int(e.source().begin.line)}, "", std::string(e.description()));
    }
    if (initial.is_object())
        for (auto it = initial.begin(); it != initial.end(); ++it) {
            try {
                applyChange(doc, it.key(), it.value());
            } catch (const EditRefused& r) {
                throw InputError(r.message);
            }
        }
    m.history.push_back(doc);
    try {
        m.scene = m.validate(doc);
    } catch (const EditRefused& r) {
        throw InputError(r.message);
    }
    {
        std::lock_guard lock(m.mu);
        m.post();
    }
    m.worker = std::thread([&m] { m.loop(); });
}

EditSession::~EditSession() {
    {
        std::lock_guard lock(impl_->mu);
        impl_->stop = true;
        impl_->cancel.store(true);
        impl_->workCv.notify_all();
    }
    impl_->worker.join();
}

uint64_t EditSession::edit(const json& body) {
    Impl& m = *impl_;
    if (!body.is_object() || !body.contains("set") || !body["set"].is_object())
        refuse(400, "expected {\"set\": {\"key.path\": value, ...}}");
    const json& set = body["set"];
    if (set.empty()) refuse(400, "\"set\" names no key");
    if (set.size() > kMaxChanges) refuse(400, "too many keys in one edit (at most 1000)");
    toml::table doc;
    {
        std::lock_guard lock(m.mu);
        doc = m.history[m.current];
    }
    for (auto it = set.begin(); it != set.end(); ++it) applyChange(doc, it.key(), it.value());
    std::shared_ptr<const Scene> sc;
    try {
        sc = m.validate(doc);
    } catch (const EditRefused&) {
        std::lock_guard lock(m.mu);
        ++m.stats.refused;
        throw;
    }
    // "merge": true folds this edit into the last one (a drag is one undo step).
    const bool merge = body.contains("merge") && body["merge"].is_boolean() && body["merge"].get<bool>();
    std::lock_guard lock(m.mu);
    m.history.resize(m.current + 1);
    if (merge && m.current > 0) m.history.pop_back();
    m.history.push_back(std::move(doc));
    if (m.history.size() > kMaxHistory) m.history.erase(m.history.begin());
    m.current = m.history.size() - 1;
    m.scene = std::move(sc);
    ++m.stats.edits;
    return m.post();
}

uint64_t EditSession::undo() {
    Impl& m = *impl_;
    std::lock_guard lock(m.mu);
    if (m.current == 0) refuse(409, "nothing to undo");
    --m.current;
    m.scene = m.validate(m.history[m.current]);
    ++m.stats.edits;
    return m.post();
}

uint64_t EditSession::redo() {
    Impl& m = *impl_;
    std::lock_guard lock(m.mu);
    if (m.current + 1 >= m.history.size()) refuse(409, "nothing to redo");
    ++m.current;
    m.scene = m.validate(m.history[m.current]);
    ++m.stats.edits;
    return m.post();
}

void EditSession::setView(const std::string& view) {
    if (!kViews.count(view))
        refuse(400, "view: expected traced, raster, paint, z, residual, flags or ids, got '" + view + "'");
    std::lock_guard lock(impl_->mu);
    impl_->view = view;
    impl_->post();
}

fs::path EditSession::save(const std::string& name) {
    Impl& m = *impl_;
    fs::path target = m.file;
    if (!name.empty()) {
        bool ok = name.size() <= 200 && name.size() > 5 && name[0] != '.' &&
                  name.compare(name.size() - 5, 5, ".toml") == 0;
        for (char c : name)
            ok = ok && ((c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') ||
                        c == '.' || c == '-' || c == '_');
        if (!ok)
            refuse(400, "save: expected a plain file name ending in .toml (letters, digits, . - _), got '" +
                            name + "'");
        target = m.file.parent_path() / name;
    }
    std::string text;
    {
        std::lock_guard lock(m.mu);
        std::error_code ec;
        const bool own = fs::equivalent(target, m.file, ec);
        if (!own && fs::exists(target) && !m.created.count(target))
            refuse(409, "save: " + target.string() + " exists; saving writes the scene's own file or a new one");
        text = serialize(m.history[m.current]);
        m.created.insert(target);
    }
    writeFileAtomic(target, text);
    return target;
}

std::shared_ptr<const EditFrame> EditSession::frame(uint64_t version, bool wantFinal, uint64_t afterSeq,
                                                    std::chrono::milliseconds wait) const {
    const Impl& m = *impl_;
    std::unique_lock lock(m.mu);
    m.frameCv.wait_for(lock, wait, [&] {
        return m.latest && m.latest->version >= version && m.latest->seq > afterSeq &&
               (!wantFinal || m.latest->final);
    });
    return m.latest;
}

json EditSession::sceneJson() const {
    const Impl& m = *impl_;
    std::shared_ptr<const Scene> sc;
    json j;
    {
        std::lock_guard lock(m.mu);
        std::ostringstream doc;
        doc << toml::json_formatter{m.history[m.current]};
        j["document"] = json::parse(doc.str());
        j["version"] = m.version;
        j["can_undo"] = m.current > 0;
        j["can_redo"] = m.current + 1 < m.history.size();
        j["view"] = m.view;
        sc = m.scene;
    }
    j["file"] = m.displayName;
    const ResolvedScene rs = resolveScene(*sc);
    j["depth_range"] = {rs.zNear, rs.zFar};
    j["window"] = {rs.window.xmin, rs.window.xmax, rs.window.ymin, rs.window.ymax};
    j["image"] = {{"width", rs.width}, {"height", rs.height}, {"spp", rs.spp}};
    j["half_angles"] = {rs.camera.halfA, rs.camera.halfB};
    j["projections"] = json::array();
    for (size_t p = 0; p < rs.projections.size(); ++p) {
        const ResolvedProjection& rp = rs.projections[p];
        const Projection& pm = rp.model;
        json c = json::array();
        for (const Vec2& ci : pm.C) c.push_back(vec(ci));
        j["projections"].push_back({{"name", pm.name},
                                    {"preset", sc->projections[p].preset.value_or("")},
                                    {"n", pm.n},
                                    {"center", c},
                                    {"skew", vec(pm.K)},
                                    {"skew_pivot", pm.skewPivot},
                                    {"surface", surfaceJson(pm.surface)},
                                    {"fit", rp.fit},
                                    {"layer", rp.layer},
                                    {"objects", rp.objectCount},
                                    {"curves", curvesJson(pm, rs.zNear, rs.zFar)},
                                    {"profile", profileJson(pm.surface, rs.camera.halfA, rs.camera.halfB)}});
    }
    j["objects"] = json::array();
    for (const Object& o : sc->objects)
        j["objects"].push_back({{"name", o.name}, {"shape", o.shape}, {"projection", o.projection}});
    return j;
}

json EditSession::warpJson() const {
    const Impl& m = *impl_;
    std::shared_ptr<const Scene> sc;
    std::shared_ptr<const Fitted> f;  // the worker's fit of this version, when it has one
    uint64_t v;
    {
        std::lock_guard lock(m.mu);
        sc = m.scene, v = m.version;
        if (m.fitted && m.fitted->scene == sc) f = m.fitted;
    }
    std::lock_guard lock(m.warpMu);
    if (m.warpVersion == v) return m.warpCache;
    if (!f) f = fitFresh(sc);
    const ResolvedScene& rs = f->rs;
    // Coarse: a wireframe, not a picture. Coarser still while it is large.
    std::vector<WarpedPiece> pieces;
    for (double tol = 1.0; tol < 1e6; tol *= 4.0) {
        pieces = warpScene(rs, tol);
        size_t triangles = 0;
        for (const WarpedPiece& p : pieces) triangles += p.triangles.size();
        if (triangles <= 60000) break;
    }
    json j;
    j["depth_range"] = {rs.zNear, rs.zFar};
    j["window"] = {rs.window.xmin, rs.window.xmax, rs.window.ymin, rs.window.ymax};
    j["pieces"] = json::array();
    for (const WarpedPiece& p : pieces) {
        std::vector<float> vs;
        std::vector<uint32_t> ts;
        for (const Vec3& q : p.vertices) vs.push_back(float(q.x)), vs.push_back(float(q.y)), vs.push_back(float(q.z));
        for (const auto& t : p.triangles) ts.insert(ts.end(), t.begin(), t.end());
        j["pieces"].push_back({{"object", sc->objects[size_t(p.objectId)].name},
                               {"objectId", p.objectId},
                               {"instanceId", p.instanceId},
                               {"projection", p.projection},
                               {"vertices", vs},
                               {"triangles", ts}});
    }
    m.warpVersion = v;
    m.warpCache = j;
    return j;
}

SessionStats EditSession::stats() const {
    std::lock_guard lock(impl_->mu);
    return impl_->stats;
}

json EditSession::statusJson() const {
    const Impl& m = *impl_;
    std::lock_guard lock(m.mu);
    json j{{"version", m.version},
           {"edits", m.stats.edits},
           {"refused", m.stats.refused},
           {"renders", m.stats.renders},
           {"cancelled", m.stats.cancelled},
           {"reshades", m.stats.reshades},
           {"embree_builds", m.stats.embreeBuilds},
           {"embree_kept", m.stats.embreeKept},
           {"fits_made", m.stats.fitsMade},
           {"fits_kept", m.stats.fitsKept},
           {"error", m.lastError}};
    if (m.latest)
        j["frame"] = {{"seq", m.latest->seq}, {"version", m.latest->version}, {"stage", m.latest->stage},
                      {"final", m.latest->final}, {"reshaded", m.latest->reshaded},
                      {"width", m.latest->width}, {"height", m.latest->height},
                      {"render_seconds", m.latest->renderSeconds}, {"view", m.latest->view},
                      {"timing", timingJson(m.latest->timing)}};
    return j;
}

uint64_t EditSession::version() const {
    std::lock_guard lock(impl_->mu);
    return impl_->version;
}

std::string EditSession::documentText() const {
    std::lock_guard lock(impl_->mu);
    return serialize(impl_->history[impl_->current]);
}

std::optional<Image> EditSession::lastFinalImage(uint64_t* version) const {
    std::lock_guard lock(impl_->mu);
    if (!impl_->final) return std::nullopt;
    if (version) *version = impl_->final->version;
    return impl_->final->image;
}

void EditSession::hold(bool on) {
    std::lock_guard lock(impl_->mu);
    impl_->held = on;
    impl_->workCv.notify_all();
}

}  // namespace cz
