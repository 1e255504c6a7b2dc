// The Python extension `cezanne._cezanne`: scenes from TOML text through the one
// parser, render/raster/paint/check/compare/stmap on them, and renders whose
// channels are numpy views of the render's own memory (no copy).
#include "cezanne/cli/scene_setup.h"
#include "cezanne/common/error.h"
#include "cezanne/image/compare.h"
#include "cezanne/image/exr.h"
#include "cezanne/paint/painter.h"
#include "cezanne/paint/params.h"
#include "cezanne/raster/raster.h"
#include "cezanne/scene/parse.h"
#include "cezanne/trace/render.h"

#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>
#include <pybind11/stl/filesystem.h>

#include <tbb/task_arena.h>
#include <toml++/toml.h>
#include <pmmintrin.h>
#include <xmmintrin.h>

#include <fstream>
#include <memory>
#include <optional>
#include <sstream>
#include <thread>

namespace py = pybind11;
namespace fs = std::filesystem;

namespace cz {
namespace {

// ---- TOML <-> Python -------------------------------------------------------------

py::object toPython(const toml::node& node) {
    if (const auto* t = node.as_table()) {
        py::dict d;
        for (const auto& [k, v] : *t) d[py::str(std::string(k.str()))] = toPython(v);
        return d;
    }
    if (const auto* a = node.as_array()) {
        py::list l;
        for (const auto& v : *a) l.append(toPython(v));
        return l;
    }
    if (const auto* v = node.as_string()) return py::str(v->get());
    if (const auto* v = node.as_integer()) return py::int_(v->get());
    if (const auto* v = node.as_floating_point()) return py::float_(v->get());
    if (const auto* v = node.as_boolean()) return py::bool_(v->get());
    std::ostringstream os;  // dates and times: the scene format has none, kept as text
    node.visit([&](const auto& n) { os << n; });
    return py::str(os.str());
}

toml::table toTomlTable(const py::dict& d, const std::string& prefix);
toml::array toTomlArray(const py::handle& seq, const std::string& path);

// One Python value as TOML, handed to `add` (an array's push_back or a table's
// insert). numpy scalars and arrays go through their tolist().
template <class Add>
void addValue(const py::handle& v, const std::string& path, Add&& add) {
    if (py::isinstance<py::bool_>(v)) {
        add(v.cast<bool>());
    } else if (py::isinstance<py::int_>(v)) {
        add(v.cast<int64_t>());
    } else if (py::isinstance<py::float_>(v)) {
        add(v.cast<double>());
    } else if (py::isinstance<py::str>(v)) {
        add(v.cast<std::string>());
    } else if (py::isinstance<py::dict>(v)) {
        add(toTomlTable(v.cast<py::dict>(), path + "."));
    } else if (py::isinstance<py::list>(v) || py::isinstance<py::tuple>(v)) {
        add(toTomlArray(v, path));
    } else if (py::hasattr(v, "tolist")) {
        addValue(v.attr("tolist")(), path, std::forward<Add>(add));
    } else {
        throw InputError(SourceLoc{}, path,
                         "a value of type " +
                             py::str(py::type::of(v).attr("__name__")).cast<std::string>() +
                             " has no TOML form (expected a number, string, bool, list or dict)");
    }
}

toml::array toTomlArray(const py::handle& seq, const std::string& path) {
    toml::array a;
    int i = 0;
    for (const auto& x : seq) {
        if (x.is_none()) throw InputError(SourceLoc{}, path, "None in a list (TOML has no null)");
        addValue(x, path + "[" + std::to_string(i++) + "]",
                 [&](auto&& value) { a.push_back(std::forward<decltype(value)>(value)); });
    }
    return a;
}

// None leaves the key out, so its default applies.
toml::table toTomlTable(const py::dict& d, const std::string& prefix) {
    toml::table t;
    for (const auto& [k, v] : d) {
        const std::string key = py::str(k).cast<std::string>();
        if (v.is_none()) continue;
        addValue(v, prefix + key, [&](auto&& value) {
            t.insert_or_assign(key, std::forward<decltype(value)>(value));
        });
    }
    return t;
}

// ---- renders ------------------------------------------------------------------------

// A render (or painting, or read EXR) shared with the numpy views of its channels.
struct PyRender {
    std::shared_ptr<Image> image;
    RenderMetadata meta;
    py::dict stats;
    std::vector<std::string> warnings;
};

py::array channelView(const PyRender& r, int channel, int count) {
    const Image& img = *r.image;
    auto* owner = new std::shared_ptr<Image>(r.image);
    py::capsule capsule(owner, [](void* p) { delete static_cast<std::shared_ptr<Image>*>(p); });
    float* base = reinterpret_cast<float*>(r.image->pixels.data()) + channel;
    const py::ssize_t px = sizeof(Pixel);
    std::vector<py::ssize_t> shape{img.height, img.width}, strides{img.width * px, px};
    if (count > 1) {
        shape.push_back(count);
        strides.push_back(sizeof(float));
    }
    return py::array_t<float>(shape, strides, base, capsule);
}

LoadedRender toLoaded(const PyRender& r) {
    LoadedRender in;
    in.image = *r.image;
    in.meta = r.meta;
    in.present.fill(true);
    in.present[14] = r.meta.hasResidual;
    return in;
}

PyRender fromLoaded(LoadedRender&& in) {
    PyRender r;
    r.image = std::make_shared<Image>(std::move(in.image));
    r.meta = std::move(in.meta);
    return r;
}

// Runs `f` as the command line would: flush-to-zero and denormals-are-zero (as
// Embree wants, restored afterwards for Python) in an arena of `threads` workers,
// which take the arena's floating-point settings, with the GIL released.
template <class F>
auto runNative(int threads, F&& f) {
    py::gil_scoped_release release;
    const unsigned csr = _mm_getcsr();
    _MM_SET_FLUSH_ZERO_MODE(_MM_FLUSH_ZERO_ON);
    _MM_SET_DENORMALS_ZERO_MODE(_MM_DENORMALS_ZERO_ON);
    struct Restore {
        unsigned csr;
        ~Restore() { _mm_setcsr(csr); }
    } restore{csr};
    const int n = threads > 0 ? threads : int(std::max(1u, std::thread::hardware_concurrency()));
    tbb::task_arena arena(n);
    return arena.execute(std::forward<F>(f));
}

// The scene as text with where it came from, as the Python side hands it over.
struct SceneSource {
    std::string text;
    std::string name;     // in messages (the path as given, or "<dict>")
    std::string baseDir;  // meshes are relative to it
    std::optional<int> width, height, spp;
};

std::unique_ptr<LoadedScene> loadSource(const SceneSource& src) {
    Scene scene = parseScene(src.text, src.name, src.baseDir);
    scene.file = src.name;
    SceneOverrides o;
    o.width = src.width;
    o.height = src.height;
    o.spp = src.spp;
    for (const std::optional<int>* v : {&o.width, &o.height, &o.spp})
        if (*v && **v <= 0) throw InputError("width, height and spp must be positive");
    return resolveLoaded(std::move(scene), o);
}

PyRender renderScene(const SceneSource& src, double tol, std::optional<uint64_t> seed, int threads,
                     bool quiet) {
    if (!(tol > 0)) throw InputError("tol must be a positive number");
    RenderStats stats;
    std::unique_ptr<LoadedScene> loaded;
    RenderSettings settings;
    auto image = runNative(threads, [&] {
        loaded = loadSource(src);
        settings.ray.tol = tol;
        settings.seed = seed ? *seed : loaded->scene.image.seed;
        settings.quiet = quiet;
        return std::make_shared<Image>(renderImage(loaded->resolved, *loaded->embree, settings, &stats));
    });
    const ResolvedScene& rs = loaded->resolved;
    PyRender r;
    r.image = std::move(image);
    r.meta = renderMetadata(src.name, rs, tol);
    r.warnings = rs.warnings;
    py::dict s;
    s["width"] = rs.width;
    s["height"] = rs.height;
    s["spp"] = rs.spp;
    s["tol"] = tol;
    s["seed"] = settings.seed;
    s["seconds"] = stats.seconds;
    s["chords_per_ray"] = stats.chordsPerRay();
    s["max_chords"] = stats.maxChords;
    s["segments_per_pixel"] = stats.segmentsPerPixel();
    s["build_seconds"] = loaded->buildSeconds;
    s["fit_seconds"] = loaded->fitSeconds;
    s["embree_memory_mb"] = double(loaded->embree->memoryBytes()) / (1024.0 * 1024.0);
    s["subsets"] = rs.projections.size();
    s["residual_max"] = stats.residualMax;
    s["residual_mean"] = stats.residualMean;
    s["hits"] = stats.hits;
    s["fold_pixels"] = stats.foldPixels;
    s["unrefined_pixels"] = stats.unrefinedPixels;
    s["no_inverse_pixels"] = stats.noInversePixels;
    r.stats = s;
    return r;
}

PyRender rasterScene(const SceneSource& src, double tol, bool gouraud, std::optional<uint64_t> seed,
                     int threads, bool quiet) {
    if (!(tol > 0)) throw InputError("tol must be a positive number");
    RasterStats stats;
    std::unique_ptr<LoadedScene> loaded;
    auto image = runNative(threads, [&] {
        loaded = loadSource(src);
        RasterSettings settings;
        settings.tol = tol;
        settings.gouraud = gouraud;
        settings.seed = seed ? *seed : loaded->scene.image.seed;
        settings.quiet = quiet;
        return std::make_shared<Image>(rasterImage(loaded->resolved, *loaded->embree, settings, &stats));
    });
    const ResolvedScene& rs = loaded->resolved;
    PyRender r;
    r.image = std::move(image);
    r.meta = renderMetadata(src.name, rs, tol);
    r.meta.hasResidual = false;
    r.meta.extra.push_back({"cezanne:renderer", gouraud ? "raster-gouraud" : "raster"});
    r.warnings = rs.warnings;
    py::dict s;
    s["width"] = rs.width;
    s["height"] = rs.height;
    s["spp"] = rs.spp;
    s["tol"] = tol;
    s["seconds"] = stats.seconds;
    s["tessellate_seconds"] = stats.tessellateSeconds;
    s["triangles"] = stats.triangles;
    s["vertices"] = stats.vertices;
    s["culled_triangles"] = stats.culledTriangles;
    s["off_sheet_triangles"] = stats.offSheetTriangles;
    s["fold_pixels"] = stats.foldPixels;
    r.stats = s;
    return r;
}

py::dict stmapScene(const SceneSource& src, std::optional<double> plateFov, double overscan,
                    int threads) {
    std::unique_ptr<LoadedScene> loaded;
    StmapSettings settings;
    settings.plateFov = plateFov;
    settings.overscan = overscan;
    Stmap map = runNative(threads, [&] {
        loaded = loadSource(src);
        return makeStmap(loaded->resolved, settings);
    });
    const auto [forwardMeta, inverseMeta] = stmapMetadata(src.name, loaded->resolved, map);
    PyRender forward, inverse;
    forward.image = std::make_shared<Image>(std::move(map.forward));
    forward.meta = forwardMeta;
    inverse.image = std::make_shared<Image>(std::move(map.inverse));
    inverse.meta = inverseMeta;
    py::dict plate;
    plate["width"] = map.plate.width;
    plate["height"] = map.plate.height;
    plate["fov"] = map.plate.fov;
    plate["overscan"] = map.plate.overscan;
    plate["render_fov"] = map.plate.renderFov;
    py::dict out;
    out["map"] = forward;
    out["inverse"] = inverse;
    out["plate"] = plate;
    out["projection"] = loaded->resolved.projections[size_t(map.projection)].model.name;
    out["map_undefined"] = map.forwardUndefined;
    out["inverse_undefined"] = map.inverseUndefined;
    return out;
}

std::string checkScene(const SceneSource& src) {
    return runNative(1, [&] { return resolvedJson(*loadSource(src)).dump(2); });
}

LoadedRender renderOrFile(const py::object& x) {
    if (py::isinstance<PyRender>(x)) return toLoaded(x.cast<const PyRender&>());
    const fs::path path = py::str(x).cast<std::string>();
    return readRender(path);
}

std::string compareAny(const py::object& a, const py::object& b, int threads) {
    const LoadedRender la = renderOrFile(a), lb = renderOrFile(b);
    const std::string na = py::isinstance<PyRender>(a) ? "A" : py::str(a).cast<std::string>();
    const std::string nb = py::isinstance<PyRender>(b) ? "B" : py::str(b).cast<std::string>();
    py::gil_scoped_release release;
    const CompareResult r = compareRenders(la, lb, threads, na, nb);
    return compareJson(r, {});
}

// Sets a PaintParams field from a keyword named as the command line's option
// (--blur-factor: blur_factor).
void setPaintParam(PaintParams& p, const std::string& key, const py::handle& v) {
    if (key == "threshold") p.threshold = v.cast<double>();
    else if (key == "radii") p.radii = v.cast<std::vector<double>>();
    else if (key == "curvature") p.curvature = v.cast<double>();
    else if (key == "blur_factor") p.blurFactor = v.cast<double>();
    else if (key == "opacity") p.opacity = v.cast<double>();
    else if (key == "grid") p.gridFactor = v.cast<double>();
    else if (key == "min_length") p.minLength = v.cast<int>();
    else if (key == "max_length") p.maxLength = v.cast<int>();
    else if (key == "jitter_h") p.jitterH = v.cast<double>();
    else if (key == "jitter_s") p.jitterS = v.cast<double>();
    else if (key == "jitter_v") p.jitterV = v.cast<double>();
    else if (key == "jitter_r") p.jitterR = v.cast<double>();
    else if (key == "jitter_g") p.jitterG = v.cast<double>();
    else if (key == "jitter_b") p.jitterB = v.cast<double>();
    else if (key == "clip_ids") p.clipIds = v.cast<bool>();
    else if (key == "depth_scale") p.depthScale = v.cast<double>();
    else if (key == "normal_threshold") p.normalThreshold = v.cast<double>();
    else if (key == "order_jitter") p.orderJitter = v.cast<double>();
    else if (key == "layer_error") p.blurredLayerError = v.cast<bool>();
    else throw InputError("paint: unknown parameter '" + key + "'");
}

PyRender paintAny(const py::object& in, const std::string& style, std::optional<uint64_t> seed,
                  int threads, const py::kwargs& kw) {
    PaintParams params;
    applyStyle(params, style);
    if (seed) params.seed = *seed;
    for (const auto& [k, v] : kw) setPaintParam(params, py::str(k).cast<std::string>(), v);
    validateParams(params);
    const LoadedRender loaded = renderOrFile(in);
    auto painted = runNative(threads, [&] { return paintRender(loaded, params); });
    PyRender r;
    r.image = std::make_shared<Image>(std::move(painted.painting));
    r.meta = loaded.meta;
    r.meta.hasResidual = loaded.has("residual");
    r.meta.extra.push_back({"cezanne:paint:style", params.style});
    r.meta.extra.push_back({"cezanne:paint:seed", std::to_string(params.seed)});
    r.warnings = painted.warnings;
    py::dict s;
    s["strokes_per_layer"] = painted.stats.strokesPerLayer;
    s["gap_fill_strokes"] = painted.stats.gapFillStrokes;
    s["layer_error"] = painted.stats.layerError;
    s["strokes"] = painted.strokes.size();
    r.stats = s;
    return r;
}

}  // namespace
}  // namespace cz

PYBIND11_MODULE(_cezanne, m) {
    using namespace cz;
    m.doc() = "cezanne's native core (use the `cezanne` package)";
    static py::exception<InputError> sceneError(m, "SceneError", PyExc_ValueError);
    py::register_exception_translator([](std::exception_ptr p) {
        try {
            if (p) std::rethrow_exception(p);
        } catch (const InputError& e) {
            sceneError(e.what());
        } catch (const RenderError& e) {
            PyErr_SetString(PyExc_RuntimeError, e.what());
        }
    });

    py::class_<SceneSource>(m, "_Source")
        .def(py::init([](std::string text, std::string name, std::string baseDir,
                         std::optional<int> w, std::optional<int> h, std::optional<int> spp) {
                 return SceneSource{std::move(text), std::move(name), std::move(baseDir), w, h, spp};
             }),
             py::arg("text"), py::arg("name"), py::arg("base_dir"), py::arg("width") = py::none(),
             py::arg("height") = py::none(), py::arg("spp") = py::none());

    m.def("load_text", [](const std::string& path) {
        // The same checks and messages as the command line's loadScene, then the text.
        loadScene(path);
        std::ifstream in(path, std::ios::binary);
        std::ostringstream text;
        text << in.rdbuf();
        return text.str();
    });
    m.def("toml_to_dict", [](const std::string& text, const std::string& name) {
        toml::table table;
        try {
            table = toml::parse(text, name);
        } catch (const toml::parse_error& e) {
            throw InputError(SourceLoc{name, int(e.source().begin.line)}, "",
                             std::string(e.description()));
        }
        return toPython(table);
    });
    m.def("dict_to_toml", [](const py::dict& d) {
        std::ostringstream os;
        os << toTomlTable(d, "") << "\n";
        return os.str();
    });

    py::class_<PyRender, std::shared_ptr<PyRender>>(m, "Render")
        .def_property_readonly("width", [](const PyRender& r) { return r.image->width; })
        .def_property_readonly("height", [](const PyRender& r) { return r.image->height; })
        .def_readonly("stats", &PyRender::stats)
        .def_readonly("warnings", &PyRender::warnings)
        .def_property_readonly("R", [](const PyRender& r) { return channelView(r, 0, 1); })
        .def_property_readonly("G", [](const PyRender& r) { return channelView(r, 1, 1); })
        .def_property_readonly("B", [](const PyRender& r) { return channelView(r, 2, 1); })
        .def_property_readonly("A", [](const PyRender& r) { return channelView(r, 3, 1); })
        .def_property_readonly("rgb", [](const PyRender& r) { return channelView(r, 0, 3); })
        .def_property_readonly("rgba", [](const PyRender& r) { return channelView(r, 0, 4); })
        .def_property_readonly("Z", [](const PyRender& r) { return channelView(r, 4, 1); })
        .def_property_readonly("P", [](const PyRender& r) { return channelView(r, 5, 3); })
        .def_property_readonly("N", [](const PyRender& r) { return channelView(r, 8, 3); })
        .def_property_readonly("objectId", [](const PyRender& r) { return channelView(r, 11, 1); })
        .def_property_readonly("instanceId", [](const PyRender& r) { return channelView(r, 12, 1); })
        .def_property_readonly("projectionId", [](const PyRender& r) { return channelView(r, 13, 1); })
        .def_property_readonly("residual", [](const PyRender& r) { return channelView(r, 14, 1); })
        .def_property_readonly("flags", [](const PyRender& r) { return channelView(r, 15, 1); })
        .def_property_readonly("has_residual", [](const PyRender& r) { return r.meta.hasResidual; })
        .def("channel", [](const PyRender& r, const std::string& name) {
                 for (int c = 0; c < kPixelChannels; ++c)
                     if (kChannelNames[c] == name) return channelView(r, c, 1);
                 throw py::key_error("no channel '" + name + "'");
             }, py::arg("name"))
        .def_property_readonly_static("channel_names", [](py::object) { return kChannelNames; })
        .def("write", [](const PyRender& r, const fs::path& path) {
                 py::gil_scoped_release release;
                 writeRender(path, *r.image, r.meta);
             }, py::arg("path"));

    m.def("render", &renderScene, py::arg("source"), py::arg("tol"), py::arg("seed"),
          py::arg("threads"), py::arg("quiet"));
    m.def("raster", &rasterScene, py::arg("source"), py::arg("tol"), py::arg("gouraud"),
          py::arg("seed"), py::arg("threads"), py::arg("quiet"));
    m.def("check", &checkScene, py::arg("source"));
    m.def("stmap", &stmapScene, py::arg("source"), py::arg("plate_fov"), py::arg("overscan"),
          py::arg("threads"));
    m.def("compare", &compareAny, py::arg("a"), py::arg("b"), py::arg("threads") = 0);
    m.def("paint", &paintAny, py::arg("render"), py::arg("style") = "impressionist",
          py::arg("seed") = py::none(), py::arg("threads") = 0);
    m.def("read", [](const std::string& path) { return fromLoaded(readRender(path)); },
          py::arg("path"));
    m.def("styles", &styleNames);
    m.def("write_png", [](const std::string& path,
                          py::array_t<float, py::array::c_style | py::array::forcecast> rgb) {
        if (rgb.ndim() != 3 || (rgb.shape(2) != 3 && rgb.shape(2) != 4) || rgb.shape(0) < 1 ||
            rgb.shape(1) < 1)
            throw InputError("write_png: expected an array of height x width x 3 (or 4) floats");
        const int h = int(rgb.shape(0)), w = int(rgb.shape(1)), c = int(rgb.shape(2));
        Image img(w, h);
        const float* src = rgb.data();
        for (size_t k = 0; k < img.pixels.size(); ++k) {
            img.pixels[k].r = src[k * c];
            img.pixels[k].g = src[k * c + 1];
            img.pixels[k].b = src[k * c + 2];
        }
        py::gil_scoped_release release;
        writePng(path, img);
    }, py::arg("path"), py::arg("rgb"));
}
