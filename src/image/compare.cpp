// Metrics between two renders (docs/outputs.md "compare"), their JSON form and the diff picture.
#include "cezanne/image/compare.h"
#include "cezanne/image/oiio_plugin.h"

#include "cezanne/common/error.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdint>
#include <limits>

namespace cz {

namespace {

bool sameId(const Pixel& p, const Pixel& q) {
    return p.objectId == q.objectId && p.instanceId == q.instanceId;
}

void requireChannels(const LoadedRender& r, const std::string& name) {
    std::string missing;
    for (const char* c : {"objectId", "instanceId", "Z"})
        if (!r.has(c)) missing += std::string(missing.empty() ? "" : ", ") + c;
    if (!missing.empty())
        throw InputError(SourceLoc{name, 0}, "",
                         "channel(s) " + missing + " missing (compare needs objectId, "
                         "instanceId and Z)");
}

// Pixels with an 8-neighbour of another id.
std::vector<std::uint8_t> boundaryMask(const Image& img) {
    const int w = img.width, h = img.height;
    std::vector<std::uint8_t> mask(size_t(w) * size_t(h), 0);
    tbb::parallel_for(tbb::blocked_range<int>(0, h), [&](const tbb::blocked_range<int>& rows) {
        for (int j = rows.begin(); j != rows.end(); ++j)
            for (int i = 0; i < w; ++i) {
                const Pixel& p = img.at(i, j);
                bool edge = false;
                for (int dj = -1; dj <= 1 && !edge; ++dj)
                    for (int di = -1; di <= 1 && !edge; ++di) {
                        const int x = i + di, y = j + dj;
                        if (x < 0 || y < 0 || x >= w || y >= h) continue;
                        edge = !sameId(p, img.at(x, y));
                    }
                mask[size_t(j) * w + i] = edge;
            }
    });
    return mask;
}

// Relative depth error at a pixel whose ids agree; nullopt where it is not defined.
std::optional<double> depthRel(const Pixel& pa, const Pixel& pb) {
    if (!std::isfinite(pa.z) || !std::isfinite(pb.z) || !(pa.z > 0)) return std::nullopt;
    return std::fabs(double(pa.z) - double(pb.z)) / double(pa.z);
}

// Per-row partial sums, added up in row order afterwards so the result does not
// depend on how the rows were split over threads.
struct RowStats {
    size_t mismatch = 0, nearSilhouette = 0;
    size_t depthCount = 0;
    double depthSum = 0, depthMax = 0;
};

ErrorStats residualStats(const Image& img) {
    ErrorStats s;
    double sum = 0;
    for (const Pixel& p : img.pixels) {
        if (!(p.objectId >= 0)) continue;
        const double r = std::fabs(double(p.residual));
        sum += r;
        s.max = std::max(s.max, r);
        ++s.count;
    }
    s.mean = s.count ? sum / double(s.count) : 0.0;
    return s;
}

std::vector<float> rgbOf(const Image& img) {
    std::vector<float> rgb(img.pixels.size() * 3);
    for (size_t i = 0; i < img.pixels.size(); ++i) {
        rgb[3 * i + 0] = img.pixels[i].r;
        rgb[3 * i + 1] = img.pixels[i].g;
        rgb[3 * i + 2] = img.pixels[i].b;
    }
    return rgb;
}

std::string number(double v) {
    if (!std::isfinite(v)) return "null";
    char buf[40];
    std::snprintf(buf, sizeof buf, "%.9g", v);
    return buf;
}

std::string jsonString(const std::string& s) {
    std::string out = "\"";
    for (const char c : s) {
        if (c == '"' || c == '\\') {
            out += '\\';
            out += c;
        } else if (static_cast<unsigned char>(c) < 0x20) {
            char buf[8];
            std::snprintf(buf, sizeof buf, "\\u%04x", unsigned(c));
            out += buf;
        } else {
            out += c;
        }
    }
    return out + "\"";
}

std::string statsJson(const ErrorStats& s) {
    return "{\"mean\": " + number(s.mean) + ", \"max\": " + number(s.max) +
           ", \"pixels\": " + std::to_string(s.count) + "}";
}

float srgbToLinear(int byte) {
    const float v = float(byte) / 255.0f;
    return v <= 0.04045f ? v / 12.92f : std::pow((v + 0.055f) / 1.055f, 2.4f);
}

void setSrgb(Pixel& p, int r, int g, int b) {
    p.r = srgbToLinear(r);
    p.g = srgbToLinear(g);
    p.b = srgbToLinear(b);
    p.a = 1.0f;
}

}  // namespace

CompareResult compareRenders(const LoadedRender& a, const LoadedRender& b, int threads,
                             const std::string& nameA, const std::string& nameB) {
    const Image& ia = a.image;
    const Image& ib = b.image;
    if (ia.width != ib.width || ia.height != ib.height)
        throw InputError("cannot compare '" + nameA + "' (" + std::to_string(ia.width) + " x " +
                         std::to_string(ia.height) + ") with '" + nameB + "' (" +
                         std::to_string(ib.width) + " x " + std::to_string(ib.height) +
                         "): the sizes differ");
    requireChannels(a, nameA);
    requireChannels(b, nameB);

    const int w = ia.width, h = ia.height;
    CompareResult r;
    r.width = w;
    r.height = h;
    const size_t npix = size_t(w) * size_t(h);
    if (npix == 0) throw InputError("'" + nameA + "': the image is empty");

    const std::vector<std::uint8_t> edgeA = boundaryMask(ia), edgeB = boundaryMask(ib);
    auto nearEdge = [&](int i, int j) {
        for (int dj = -1; dj <= 1; ++dj)
            for (int di = -1; di <= 1; ++di) {
                const int x = i + di, y = j + dj;
                if (x < 0 || y < 0 || x >= w || y >= h) continue;
                const size_t k = size_t(y) * w + x;
                if (edgeA[k] || edgeB[k]) return true;
            }
        return false;
    };

    std::vector<RowStats> rows(static_cast<size_t>(h));
    tbb::parallel_for(tbb::blocked_range<int>(0, h), [&](const tbb::blocked_range<int>& range) {
        for (int j = range.begin(); j != range.end(); ++j) {
            RowStats& s = rows[size_t(j)];
            for (int i = 0; i < w; ++i) {
                const Pixel& pa = ia.at(i, j);
                const Pixel& pb = ib.at(i, j);
                if (!sameId(pa, pb)) {
                    ++s.mismatch;
                    if (nearEdge(i, j)) ++s.nearSilhouette;
                } else if (const auto e = depthRel(pa, pb)) {
                    ++s.depthCount;
                    s.depthSum += *e;
                    s.depthMax = std::max(s.depthMax, *e);
                }
            }
        }
    });
    double depthSum = 0;
    for (const RowStats& s : rows) {
        r.idMismatchPixels += s.mismatch;
        r.idMismatchNearSilhouettePixels += s.nearSilhouette;
        r.depthRelErr.count += s.depthCount;
        depthSum += s.depthSum;
        r.depthRelErr.max = std::max(r.depthRelErr.max, s.depthMax);
    }
    r.idMismatch = double(r.idMismatchPixels) / double(npix);
    r.idMismatchNearSilhouette =
        r.idMismatchPixels ? double(r.idMismatchNearSilhouettePixels) / double(r.idMismatchPixels)
                           : 0.0;
    r.depthRelErr.mean = r.depthRelErr.count ? depthSum / double(r.depthRelErr.count) : 0.0;

    // Colour through OIIO (the plugin) so the numbers are those `idiff` would print.
    const std::vector<float> ra = rgbOf(ia), rb = rgbOf(ib);
    double rmse = 0, psnr = 0;
    std::string error;
    if (!oiio().compareRgb(ra.data(), rb.data(), ia.width, ia.height, threads, &rmse, &psnr, &error))
        throw RenderError("comparing the colour of '" + nameA + "' and '" + nameB +
                          "' failed: " + error);
    r.colorRmse = rmse;
    r.psnr = rmse > 0 ? psnr : INFINITY;

    if (a.has("residual")) r.residualA = residualStats(ia);
    if (b.has("residual")) r.residualB = residualStats(ib);
    return r;
}

std::vector<std::string> failedThresholds(const CompareResult& r, const CompareThresholds& t) {
    std::vector<std::string> out;
    auto check = [&](const char* name, double value, const std::optional<double>& limit) {
        // NaN never passes a threshold.
        if (limit && !(value <= *limit))
            out.push_back(std::string(name) + " " + number(value) + " > " + number(*limit));
    };
    check("id_mismatch", r.idMismatch, t.idMismatch);
    check("depth_rel_err.max", r.depthRelErr.max, t.depthRel);
    check("color_rmse", r.colorRmse, t.rmse);
    return out;
}

std::string compareJson(const CompareResult& r, const std::vector<std::string>& failures) {
    std::string s = "{";
    s += "\"width\": " + std::to_string(r.width);
    s += ", \"height\": " + std::to_string(r.height);
    s += ", \"id_mismatch\": " + number(r.idMismatch);
    s += ", \"id_mismatch_pixels\": " + std::to_string(r.idMismatchPixels);
    s += ", \"id_mismatch_near_silhouette\": " + number(r.idMismatchNearSilhouette);
    s += ", \"depth_rel_err\": " + statsJson(r.depthRelErr);
    s += ", \"color_rmse\": " + number(r.colorRmse);
    s += ", \"psnr\": " + number(r.psnr);
    if (r.residualA) s += ", \"residual_a\": " + statsJson(*r.residualA);
    if (r.residualB) s += ", \"residual_b\": " + statsJson(*r.residualB);
    s += std::string(", \"pass\": ") + (failures.empty() ? "true" : "false");
    s += ", \"failures\": [";
    for (size_t i = 0; i < failures.size(); ++i)
        s += (i ? ", " : "") + jsonString(failures[i]);
    s += "]}";
    return s;
}

Image compareDiffImage(const LoadedRender& a, const LoadedRender& b) {
    const Image& ia = a.image;
    const Image& ib = b.image;
    Image out(ia.width, ia.height);
    tbb::parallel_for(tbb::blocked_range<int>(0, ia.height),
                      [&](const tbb::blocked_range<int>& rows) {
        for (int j = rows.begin(); j != rows.end(); ++j)
            for (int i = 0; i < ia.width; ++i) {
                const Pixel& pa = ia.at(i, j);
                const Pixel& pb = ib.at(i, j);
                Pixel& o = out.at(i, j);
                if (!sameId(pa, pb)) {
                    setSrgb(o, 255, 0, 255);
                } else if (!(pa.objectId >= 0)) {
                    setSrgb(o, 48, 48, 48);
                } else if (const auto e = depthRel(pa, pb)) {
                    // log10(e) from -6 (black) to -2 (yellow), through red at -4.
                    const double t =
                        *e > 0 ? std::clamp((std::log10(*e) + 6.0) / 4.0, 0.0, 1.0) : 0.0;
                    const int red = int(std::lround(255.0 * std::min(1.0, 2.0 * t)));
                    const int green = int(std::lround(255.0 * std::max(0.0, 2.0 * t - 1.0)));
                    setSrgb(o, red, green, 0);
                } else {
                    setSrgb(o, 0, 80, 255);
                }
            }
    });
    return out;
}

}  // namespace cz
