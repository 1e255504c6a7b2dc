// cezanne's own PLY reader. assimp's PLY reader crashed, hung, asserted and asked for
// gigabytes on malformed files (fuzz_ply found seven such inputs), so PLY bytes never
// reach it: this reader checks the header and every value, and bounds each loop and
// allocation by the bytes the file holds.
#include "cezanne/scene/ply_reader.h"

#include <algorithm>
#include <array>
#include <cctype>
#include <charconv>
#include <cmath>
#include <cstring>
#include <limits>
#include <sstream>

namespace cz {

namespace {

// The header must end within this many bytes (PLY headers are a few hundred).
constexpr size_t kMaxHeaderBytes = 64 << 10;

enum class Type : uint8_t { None, I8, U8, I16, U16, I32, U32, F32, F64 };

Type typeOf(std::string_view t) {
    if (t == "char" || t == "int8") return Type::I8;
    if (t == "uchar" || t == "uint8") return Type::U8;
    if (t == "short" || t == "int16") return Type::I16;
    if (t == "ushort" || t == "uint16") return Type::U16;
    if (t == "int" || t == "int32") return Type::I32;
    if (t == "uint" || t == "uint32") return Type::U32;
    if (t == "float" || t == "float32") return Type::F32;
    if (t == "double" || t == "float64") return Type::F64;
    return Type::None;
}

size_t sizeOf(Type t) {
    switch (t) {
        case Type::I8: case Type::U8: return 1;
        case Type::I16: case Type::U16: return 2;
        case Type::I32: case Type::U32: case Type::F32: return 4;
        case Type::F64: return 8;
        case Type::None: break;
    }
    return 0;
}

bool isInteger(Type t) { return t != Type::None && t != Type::F32 && t != Type::F64; }

// The range of an integer type.
std::array<double, 2> rangeOf(Type t) {
    switch (t) {
        case Type::I8: return {-128.0, 127.0};
        case Type::U8: return {0.0, 255.0};
        case Type::I16: return {-32768.0, 32767.0};
        case Type::U16: return {0.0, 65535.0};
        case Type::I32: return {-2147483648.0, 2147483647.0};
        case Type::U32: return {0.0, 4294967295.0};
        default: break;
    }
    return {-HUGE_VAL, HUGE_VAL};
}

// What a vertex or face property is used for.
enum Slot : int8_t { kSkip = -1, kX, kY, kZ, kNx, kNy, kNz, kU, kV, kSlots };

Slot vertexSlot(const std::string& name) {
    static const std::pair<const char*, Slot> kNames[] = {
        {"x", kX}, {"y", kY}, {"z", kZ}, {"nx", kNx}, {"ny", kNy}, {"nz", kNz},
        {"u", kU}, {"v", kV}, {"s", kU}, {"t", kV}, {"texture_u", kU}, {"texture_v", kV},
        {"texture_s", kU}, {"texture_t", kV}};
    for (const auto& [n, slot] : kNames)
        if (name == n) return slot;
    return kSkip;
}

struct Property {
    std::string name;
    Type type = Type::None;       // a scalar's type, or a list's item type
    Type countType = Type::None;  // a list's count type; None for a scalar
    Slot slot = kSkip;
};

struct Element {
    std::string name;
    uint64_t count = 0;
    std::vector<Property> props;
};

enum class Format { Ascii, BinaryLE, BinaryBE };

struct Header {
    Format format = Format::Ascii;
    std::vector<Element> elements;
    size_t dataStart = 0;  // the first byte after the end_header line
};

bool plainName(const std::string& name) {
    return !name.empty() && std::all_of(name.begin(), name.end(), [](char ch) {
        return std::isalnum(static_cast<unsigned char>(ch)) || ch == '_' || ch == '-' || ch == '.';
    });
}

// The header, checked line by line: known keywords and types only, one plain name a
// property and nothing after it, `end_header` on a line of its own, element counts
// whose least size fits the bytes after the header.
Header readHeader(std::string_view bytes) {
    if (bytes.substr(0, 4) != "ply\n" && bytes.substr(0, 5) != "ply\r\n")
        throw PlyError("expected a PLY file to start with a line 'ply'");
    const std::string_view head = bytes.substr(0, kMaxHeaderBytes);
    size_t end = std::string_view::npos;
    for (size_t at = head.find("\nend_header"); at != std::string_view::npos;
         at = head.find("\nend_header", at + 1)) {
        const size_t after = at + 11;
        if (after == head.size() || head[after] == '\n' ||
            (head[after] == '\r' && after + 1 < head.size() && head[after + 1] == '\n')) {
            end = at + 1;
            break;
        }
    }
    if (end == std::string_view::npos)
        throw PlyError("expected a PLY header that ends in an 'end_header' line within its first " +
                       std::to_string(head.size()) + " bytes");
    Header h;
    const size_t newline = bytes.find('\n', end);
    h.dataStart = newline == std::string_view::npos ? bytes.size() : newline + 1;

    std::istringstream header{std::string(head.substr(0, end))};
    bool haveFormat = false;
    std::string line;
    int lineNo = 1;
    std::getline(header, line);  // "ply"
    while (std::getline(header, line)) {
        ++lineNo;
        if (!line.empty() && line.back() == '\r') line.pop_back();
        std::istringstream words(line);
        std::string w, extra;
        words >> w;
        const std::string where = "PLY header line " + std::to_string(lineNo) + ": ";
        if (w.empty() || w == "comment" || w == "obj_info") continue;
        if (w == "format") {
            words >> w;
            if (w != "ascii" && w != "binary_little_endian" && w != "binary_big_endian")
                throw PlyError(where + "expected format ascii | binary_little_endian | binary_big_endian");
            h.format = w == "ascii" ? Format::Ascii
                       : w == "binary_little_endian" ? Format::BinaryLE
                                                     : Format::BinaryBE;
            haveFormat = true;
        } else if (w == "element") {
            Element e;
            std::string count;
            words >> e.name >> count;
            const auto [ptr, ec] = std::from_chars(count.data(), count.data() + count.size(), e.count);
            if (!words || !plainName(e.name) || ec != std::errc() || ptr != count.data() + count.size() ||
                e.count > 0xffffffffull || (words >> extra))
                throw PlyError(where + "expected 'element NAME COUNT' with a whole COUNT from 0 to 4294967295");
            for (const Element& other : h.elements)
                if (other.name == e.name) throw PlyError(where + "a second element '" + e.name + "'");
            h.elements.push_back(std::move(e));
        } else if (w == "property") {
            if (h.elements.empty()) throw PlyError(where + "a property before any element");
            Property p;
            std::string type;
            words >> type;
            if (type == "list") {
                std::string countType, itemType;
                words >> countType >> itemType;
                p.countType = typeOf(countType);
                p.type = typeOf(itemType);
                if (!isInteger(p.countType) || p.type == Type::None)
                    throw PlyError(where + "expected 'property list COUNT_TYPE ITEM_TYPE NAME' with PLY "
                                           "types, an integer COUNT_TYPE");
            } else {
                p.type = typeOf(type);
                if (p.type == Type::None) throw PlyError(where + "expected 'property TYPE NAME' with a PLY type");
            }
            words >> p.name;
            // One plain name and nothing after it (a garbled line made assimp allocate
            // 26 GB: fuzz_ply).
            if (!words || !plainName(p.name) || (words >> extra))
                throw PlyError(where + "expected one property name (letters, digits, _) and nothing after it");
            if (h.elements.back().name == "vertex" && p.countType == Type::None) p.slot = vertexSlot(p.name);
            for (const Property& other : h.elements.back().props)
                if (other.name == p.name)
                    throw PlyError(where + "a second property '" + p.name + "' in element '" +
                                   h.elements.back().name + "'");
            h.elements.back().props.push_back(std::move(p));
        } else {
            throw PlyError(where + "expected format, element, property, comment or end_header");
        }
    }
    if (!haveFormat) throw PlyError("expected a PLY header with a format line");

    // The least the elements can take: a binary value its size (a list its count), an
    // ASCII value one character and a separator. Checked before anything is read.
    const bool binary = h.format != Format::Ascii;
    double minBytes = 0.0;
    for (const Element& e : h.elements) {
        if (e.count > 0 && e.props.empty())
            throw PlyError("element '" + e.name + "' has " + std::to_string(e.count) +
                           " items but no properties: expected at least one property");
        double per = 0.0;
        for (const Property& p : e.props)
            per += binary ? double(sizeOf(p.countType != Type::None ? p.countType : p.type)) : 2.0;
        minBytes += double(e.count) * per;
    }
    if (!binary) minBytes = std::max(0.0, minBytes - 1.0);  // no separator after the last
    const double dataBytes = double(bytes.size() - h.dataStart);
    if (minBytes > dataBytes) {
        std::ostringstream msg;
        msg << "its header declares elements that need at least " << minBytes << " bytes, but "
            << dataBytes << " bytes follow it: expected counts that match the data";
        throw PlyError(msg.str());
    }
    return h;
}

// A value's place, put into words only for a message.
struct Where {
    const Element& e;
    uint64_t item;
    const Property& p;
    bool count = false;  // a list's count, not one of its values
    std::string text() const {
        return "element '" + e.name + "' item " + std::to_string(item) + " property '" + p.name + "'" +
               (count ? "'s count" : "");
    }
};

// The values after the header, one at a time, in the file's format.
class Values {
public:
    Values(std::string_view bytes, size_t at, Format format)
        : p_(bytes.data() + at), end_(bytes.data() + bytes.size()), format_(format) {}

    // The next value, read as `type`; `where` names it for a message.
    double next(Type type, const Where& where) {
        return format_ == Format::Ascii ? nextAscii(type, where) : nextBinary(type, where);
    }

    size_t left() const { return size_t(end_ - p_); }
    bool binary() const { return format_ != Format::Ascii; }

private:
    double nextBinary(Type type, const Where& where) {
        const size_t n = sizeOf(type);
        if (left() < n) throw PlyError("the data ends inside " + where.text() + ": expected as many items as the header declares");
        unsigned char b[8];
        std::memcpy(b, p_, n);
        p_ += n;
        if (format_ == Format::BinaryBE) std::reverse(b, b + n);
        switch (type) {
            case Type::I8: return double(int8_t(b[0]));
            case Type::U8: return double(b[0]);
            case Type::I16: { int16_t v; std::memcpy(&v, b, 2); return v; }
            case Type::U16: { uint16_t v; std::memcpy(&v, b, 2); return v; }
            case Type::I32: { int32_t v; std::memcpy(&v, b, 4); return v; }
            case Type::U32: { uint32_t v; std::memcpy(&v, b, 4); return v; }
            case Type::F32: { float v; std::memcpy(&v, b, 4); return v; }
            case Type::F64: { double v; std::memcpy(&v, b, 8); return v; }
            case Type::None: break;
        }
        return 0.0;
    }

    static bool space(char c) { return c == ' ' || c == '\t' || c == '\n' || c == '\r' || c == '\f' || c == '\v'; }

    double nextAscii(Type type, const Where& where) {
        while (p_ < end_ && space(*p_)) ++p_;
        const char* start = p_;
        while (p_ < end_ && !space(*p_)) ++p_;
        if (start == p_) throw PlyError("the data ends inside " + where.text() + ": expected as many items as the header declares");
        const char* from = *start == '+' ? start + 1 : start;
        double v = 0.0;
        std::from_chars_result r{};
        if (isInteger(type)) {
            long long i = 0;
            r = std::from_chars(from, p_, i);
            v = double(i);
        } else if (type == Type::F32) {
            float f = 0.0f;
            r = std::from_chars(from, p_, f);
            v = f;
        } else {
            r = std::from_chars(from, p_, v);
        }
        const std::array<double, 2> range = rangeOf(type);
        if (r.ec != std::errc() || r.ptr != p_ || v < range[0] || v > range[1]) {
            const std::string token(start, size_t(std::min<ptrdiff_t>(p_ - start, 24)));
            throw PlyError(where.text() + " is '" + token + "': expected " +
                           (isInteger(type) ? "an integer in the range of its type" : "a number"));
        }
        return v;
    }

    const char* p_;
    const char* end_;
    Format format_;
};

}  // namespace

bool looksLikePly(std::string_view head, bool named) { return named || head.substr(0, 3) == "ply"; }

PlyMesh readPly(std::string_view bytes) {
    const Header h = readHeader(bytes);
    const Element* vertex = nullptr;
    const Element* face = nullptr;
    for (const Element& e : h.elements) {
        if (e.name == "vertex") vertex = &e;
        if (e.name == "face") face = &e;
    }
    std::array<bool, kSlots> have{};
    if (vertex)
        for (const Property& p : vertex->props)
            if (p.slot != kSkip) have[size_t(p.slot)] = true;
    if (!vertex || !have[kX] || !have[kY] || !have[kZ])
        throw PlyError("expected an element 'vertex' with properties x, y and z");
    const Property* indexList = nullptr;
    if (face)
        for (const Property& p : face->props)
            if (p.countType != Type::None && (p.name == "vertex_indices" || p.name == "vertex_index")) indexList = &p;
    if (!face || !indexList || !isInteger(indexList->type))
        throw PlyError("expected an element 'face' with an integer list property vertex_indices");
    const bool withNormals = have[kNx] && have[kNy] && have[kNz];
    const bool withUvs = have[kU] && have[kV];

    PlyMesh mesh;
    // Items are reserved for only as many as the bytes left can hold.
    Values values(bytes, h.dataStart, h.format);
    const size_t perItemMin = values.binary() ? 1 : 2;
    auto reserveFor = [&](auto& v, uint64_t count, size_t each) {
        v.reserve(size_t(std::min<uint64_t>(count, values.left() / perItemMin + 1)) * each);
    };
    for (const Element& e : h.elements) {
        if (&e == vertex) {
            reserveFor(mesh.positions, e.count, 3);
            if (withNormals) reserveFor(mesh.normals, e.count, 3);
            if (withUvs) reserveFor(mesh.uvs, e.count, 2);
        } else if (&e == face) {
            reserveFor(mesh.faceStart, e.count, 1);
            mesh.faceStart.push_back(0);
        }
        for (uint64_t i = 0; i < e.count; ++i) {
            std::array<double, kSlots> slot{};
            for (const Property& p : e.props) {
                if (p.countType == Type::None) {
                    const double v = values.next(p.type, Where{e, i, p});
                    if (p.slot != kSkip) slot[size_t(p.slot)] = v;
                    continue;
                }
                const double n = values.next(p.countType, Where{e, i, p, true});
                const size_t least = values.binary() ? sizeOf(p.type) : 2;
                if (n < 0.0 || n * double(least) > double(values.left()) + 1.0)
                    throw PlyError(Where{e, i, p}.text() + " is a list of " + std::to_string(int64_t(n)) +
                                   " values: expected a count >= 0 that the data holds");
                const bool indices = &e == face && &p == indexList;
                const size_t start = mesh.indices.size();
                for (int64_t k = 0; k < int64_t(n); ++k) {
                    const double v = values.next(p.type, Where{e, i, p});
                    if (!indices) continue;
                    if (v < 0.0 || v >= double(vertex->count))
                        throw PlyError("face " + std::to_string(i) + " names vertex " + std::to_string(int64_t(v)) +
                                       ": expected an index from 0 to " + std::to_string(int64_t(vertex->count) - 1));
                    mesh.indices.push_back(uint32_t(v));
                }
                if (indices) {
                    if (mesh.indices.size() - start < 3) mesh.indices.resize(start);  // a point or line
                    else mesh.faceStart.push_back(uint32_t(mesh.indices.size()));
                    if (mesh.indices.size() > 0xffffffffull)
                        throw PlyError("more than 4294967295 face indices: expected a smaller mesh");
                }
            }
            if (&e != vertex) continue;
            for (int c = kX; c <= kZ; ++c) {
                const float f = float(slot[size_t(c)]);
                if (!std::isfinite(f))
                    throw PlyError("vertex " + std::to_string(i) +
                                   " has NaN or inf coordinates: expected finite vertex coordinates");
                mesh.positions.push_back(f);
            }
            if (withNormals)
                for (int c = kNx; c <= kNz; ++c) mesh.normals.push_back(float(slot[size_t(c)]));
            if (withUvs)
                for (int c = kU; c <= kV; ++c) mesh.uvs.push_back(float(slot[size_t(c)]));
        }
    }
    return mesh;
}

}  // namespace cz
