// What the bench measures with: a scene kept together with its resolution and
// Embree scenes, the error of a render against a reference, the reprojection
// error read back from the P channel, memory figures, and a CSV file.
#pragma once

#include "cezanne/image/compare.h"
#include "cezanne/scene/resolve.h"
#include "cezanne/scene/scene.h"
#include "cezanne/trace/embree_scene.h"

#include <filesystem>
#include <fstream>
#include <memory>
#include <string>
#include <vector>

namespace cz {

// A scene, its resolution and its Embree scenes (each refers to the one before,
// so the world never moves). The Embree scenes depend on the camera and the
// geometry only, so a world can be re-resolved for another projection of the same
// subsets without rebuilding them (setProjections).
struct BenchWorld {
    Scene scene;
    ResolvedScene rs;
    std::unique_ptr<EmbreeScene> embree;
    double buildSeconds = 0.0;  // EmbreeScene construction

    // Resolves `scene`, builds the Embree scenes and fits the projections.
    static std::unique_ptr<BenchWorld> make(Scene scene);
    // Replaces the projections (same count, same object membership), re-resolves
    // into the same ResolvedScene object and re-fits.
    void setProjections(const std::vector<ProjectionDesc>& projections);
};

// Errors of a render against the reference (same size).
struct ErrorFigures {
    double idMismatch = 0, nearSilhouette = 0;
    double depthMean = 0, depthMax = 0;
};
ErrorFigures errorAgainst(const Image& image, const Image& reference, bool residualChannel);

// |T(P) - X| in pixels over hit pixels, with P the world position the image
// stores (float) sent back through its pixel's projection and placement, X the
// pixel center (spp = 1). For the raster this is its interpolation error, for the
// tracer its residual (up to float rounding of P).
struct Reprojection {
    double mean = 0, max = 0;
    long pixels = 0;
};
Reprojection reprojectionError(const ResolvedScene& rs, const Image& image);

// Peak resident set of the process so far (getrusage), and the current one.
size_t peakRssBytes();
size_t currentRssBytes();

// One CSV file, written row by row and flushed, so an interrupted sweep keeps
// what it measured.
class Csv {
public:
    Csv(const std::filesystem::path& path, const std::vector<std::string>& header);
    Csv& operator<<(const std::string& v);
    Csv& operator<<(const char* v) { return *this << std::string(v); }
    Csv& operator<<(double v);
    Csv& operator<<(long v);
    Csv& operator<<(int v) { return *this << long(v); }
    Csv& operator<<(size_t v) { return *this << long(v); }
    void end();  // finishes the row

private:
    std::ofstream out_;
    bool first_ = true;
    size_t columns_ = 0, column_ = 0;
    std::filesystem::path path_;
};

// The CPU model from /proc/cpuinfo ("unknown" if unreadable).
std::string cpuModel();

}  // namespace cz
