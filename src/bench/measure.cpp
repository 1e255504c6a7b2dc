// The bench's measuring tools (bench/measure.h).
#include "cezanne/bench/measure.h"

#include "cezanne/common/error.h"
#include "cezanne/composite/fit.h"

#include <sys/resource.h>
#include <unistd.h>

#include <chrono>
#include <cstdio>

namespace cz {

std::unique_ptr<BenchWorld> BenchWorld::make(Scene scene) {
    auto w = std::make_unique<BenchWorld>();
    w->scene = std::move(scene);
    w->rs = resolveScene(w->scene);
    const auto start = std::chrono::steady_clock::now();
    w->embree = std::make_unique<EmbreeScene>(w->rs);
    w->buildSeconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    fitProjections(w->rs, *w->embree);
    return w;
}

void BenchWorld::setProjections(const std::vector<ProjectionDesc>& projections) {
    if (projections.size() != scene.projections.size())
        throw RenderError("bench: a world keeps its number of projections");
    scene.projections = projections;
    // Assigned into the same object: the Embree scenes hold a reference to it.
    rs = resolveScene(scene);
    fitProjections(rs, *embree);
}

namespace {

LoadedRender asLoaded(const Image& image, bool residual) {
    LoadedRender r;
    r.image = image;
    r.present.fill(true);
    r.present[14] = residual;
    r.meta.hasResidual = residual;
    return r;
}

}  // namespace

ErrorFigures errorAgainst(const Image& image, const Image& reference, bool residualChannel) {
    const CompareResult c =
        compareRenders(asLoaded(image, residualChannel), asLoaded(reference, true), 0, "run", "reference");
    ErrorFigures e;
    e.idMismatch = c.idMismatch;
    e.nearSilhouette = c.idMismatchNearSilhouette;
    e.depthMean = c.depthRelErr.mean;
    e.depthMax = c.depthRelErr.max;
    return e;
}

Reprojection reprojectionError(const ResolvedScene& rs, const Image& image) {
    Reprojection r;
    double sum = 0.0;
    for (int j = 0; j < image.height; ++j)
        for (int i = 0; i < image.width; ++i) {
            const Pixel& px = image.at(i, j);
            if (px.objectId < 0 || !std::isfinite(px.z)) continue;
            const int p = int(px.projectionId);
            if (p < 0 || p >= int(rs.projections.size())) continue;
            const ResolvedProjection& rp = rs.projections[size_t(p)];
            const Vec3 e = rs.camera.toEye(Vec3(px.px, px.py, px.pz));
            const Vec2 at = rs.window.imagePoint(rp.placement.apply(rp.model.forward(e)), image.width,
                                                 image.height);
            const double d = glm::length(at - Vec2(i + 0.5, j + 0.5));
            if (!std::isfinite(d)) continue;
            sum += d;
            r.max = std::max(r.max, d);
            ++r.pixels;
        }
    r.mean = r.pixels ? sum / double(r.pixels) : 0.0;
    return r;
}

size_t peakRssBytes() {
    rusage u{};
    getrusage(RUSAGE_SELF, &u);
    return size_t(u.ru_maxrss) * 1024;  // Linux: kilobytes
}

size_t currentRssBytes() {
    long pages = 0, resident = 0;
    if (FILE* f = std::fopen("/proc/self/statm", "r")) {
        if (std::fscanf(f, "%ld %ld", &pages, &resident) != 2) resident = 0;
        std::fclose(f);
    }
    return size_t(resident) * size_t(sysconf(_SC_PAGESIZE));
}

Csv::Csv(const std::filesystem::path& path, const std::vector<std::string>& header)
    : columns_(header.size()), path_(path) {
    std::filesystem::create_directories(path.parent_path().empty() ? "." : path.parent_path());
    out_.open(path);
    if (!out_) throw RenderError("bench: cannot write " + path.string());
    for (size_t k = 0; k < header.size(); ++k) out_ << (k ? "," : "") << header[k];
    out_ << "\n";
}

Csv& Csv::operator<<(const std::string& v) {
    out_ << (first_ ? "" : ",") << v;
    first_ = false;
    ++column_;
    return *this;
}

Csv& Csv::operator<<(double v) {
    char buf[32];
    if (!std::isfinite(v)) std::snprintf(buf, sizeof buf, "nan");
    else std::snprintf(buf, sizeof buf, "%.6g", v);
    return *this << std::string(buf);
}

Csv& Csv::operator<<(long v) { return *this << std::to_string(v); }

void Csv::end() {
    if (column_ != columns_)
        throw RenderError("bench: " + path_.string() + ": row of " + std::to_string(column_) +
                          " values for " + std::to_string(columns_) + " columns");
    out_ << "\n";
    out_.flush();
    first_ = true;
    column_ = 0;
}

std::string cpuModel() {
    if (FILE* f = std::fopen("/proc/cpuinfo", "r")) {
        char line[512];
        while (std::fgets(line, sizeof line, f)) {
            std::string s(line);
            if (s.rfind("model name", 0) == 0) {
                std::fclose(f);
                const size_t c = s.find(':');
                std::string m = c == std::string::npos ? s : s.substr(c + 1);
                while (!m.empty() && (m.back() == '\n' || m.back() == ' ')) m.pop_back();
                while (!m.empty() && m.front() == ' ') m.erase(m.begin());
                return m;
            }
        }
        std::fclose(f);
    }
    return "unknown";
}

}  // namespace cz
