// Strokes as SVG: each spline as its cubic Bezier segments, stroked with a round
// pen as wide as the brush, in drawing order.
#include "cezanne/paint/svg.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <sstream>

#include "cezanne/common/error.h"
#include "cezanne/common/output_files.h"

namespace cz {

namespace {

std::string num(float v) {
    char buf[32];
    std::snprintf(buf, sizeof buf, "%.2f", double(v));
    return buf;
}

std::string rgb(const std::array<float, 3>& c) {
    char buf[48];
    auto byte = [](float v) { return int(std::lround(std::clamp(v, 0.0f, 1.0f) * 255.0f)); };
    std::snprintf(buf, sizeof buf, "rgb(%d,%d,%d)", byte(c[0]), byte(c[1]), byte(c[2]));
    return buf;
}

void writeStroke(std::ostream& out, const Stroke& s) {
    const std::string color = rgb(s.color);
    const std::string opacity =
        s.opacity < 1 ? " opacity=\"" + num(s.opacity) + "\"" : std::string();
    if (s.points.size() == 1) {
        out << "<circle cx=\"" << num(s.points[0].x) << "\" cy=\"" << num(s.points[0].y)
            << "\" r=\"" << num(s.radius) << "\" fill=\"" << color << "\"" << opacity << "/>\n";
        return;
    }
    const auto beziers = strokeBeziers(s);
    out << "<path d=\"M" << num(beziers[0][0].x) << ',' << num(beziers[0][0].y);
    for (const Bezier& b : beziers) {
        out << " C" << num(b[1].x) << ',' << num(b[1].y) << ' ' << num(b[2].x) << ',' << num(b[2].y)
            << ' ' << num(b[3].x) << ',' << num(b[3].y);
    }
    out << "\" stroke=\"" << color << "\" stroke-width=\"" << num(2 * s.radius) << "\"" << opacity
        << "/>\n";
}

}  // namespace

std::string strokesSvg(const PaintResult& result, int width, int height) {
    std::ostringstream out;
    out << "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n"
        << "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"" << width << "\" height=\""
        << height << "\" viewBox=\"0 0 " << width << ' ' << height << "\">\n";
    int layer = -1;
    for (const Stroke& s : result.strokes) {
        if (s.layer != layer) {
            if (layer >= 0) out << "</g>\n";
            layer = s.layer;
            out << "<g id=\"layer" << layer
                << "\" fill=\"none\" stroke-linecap=\"round\" stroke-linejoin=\"round\">\n";
        }
        writeStroke(out, s);
    }
    if (layer >= 0) out << "</g>\n";
    out << "</svg>\n";
    return out.str();
}

void writeStrokesSvg(const std::filesystem::path& path, const PaintResult& result, int width,
                     int height) {
    OutputSet set;
    set.stage(path, strokesSvg(result, width, height));
    set.commit();
}

}  // namespace cz
