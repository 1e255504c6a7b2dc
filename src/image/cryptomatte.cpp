// Cryptomatte ids for object names: MurmurHash3_x86_32, the float conversion, the
// ranking of a pixel's names by coverage, and the channels and manifest of the EXR.
#include "cezanne/image/cryptomatte.h"

#include "cezanne/common/frame_buffer.h"

#include <nlohmann/json.hpp>

#include <algorithm>
#include <cstdio>
#include <cstring>
#include <map>

namespace cz {

namespace {

inline uint32_t rotl32(uint32_t x, int r) { return (x << r) | (x >> (32 - r)); }

std::string hex8(uint32_t v) {
    char buf[9];
    std::snprintf(buf, sizeof buf, "%08x", v);
    return buf;
}

}  // namespace

uint32_t murmurHash3_32(std::string_view key, uint32_t seed) {
    const auto* data = reinterpret_cast<const unsigned char*>(key.data());
    const size_t len = key.size(), blocks = len / 4;
    constexpr uint32_t c1 = 0xcc9e2d51u, c2 = 0x1b873593u;
    uint32_t h = seed;
    for (size_t b = 0; b < blocks; ++b) {
        uint32_t k;
        std::memcpy(&k, data + 4 * b, 4);  // little-endian blocks (x86)
        k *= c1;
        k = rotl32(k, 15);
        k *= c2;
        h ^= k;
        h = rotl32(h, 13);
        h = h * 5 + 0xe6546b64u;
    }
    const unsigned char* tail = data + 4 * blocks;
    uint32_t k = 0;
    switch (len & 3) {
        case 3: k ^= uint32_t(tail[2]) << 16; [[fallthrough]];
        case 2: k ^= uint32_t(tail[1]) << 8; [[fallthrough]];
        case 1:
            k ^= uint32_t(tail[0]);
            k *= c1;
            k = rotl32(k, 15);
            k *= c2;
            h ^= k;
    }
    h ^= uint32_t(len);
    h ^= h >> 16;
    h *= 0x85ebca6bu;
    h ^= h >> 13;
    h *= 0xc2b2ae35u;
    h ^= h >> 16;
    return h;
}

float cryptoFloat(uint32_t hash) {
    const uint32_t exponent = std::clamp((hash >> 23) & 0xffu, 1u, 254u);
    const uint32_t bits = (hash & 0x807fffffu) | (exponent << 23);
    float f;
    std::memcpy(&f, &bits, 4);
    return f;
}

std::string cryptoKey(std::string_view layer) { return hex8(murmurHash3_32(layer)).substr(0, 7); }

std::string CryptoNames::name(int objectId, int instanceId) const {
    const std::string& base = objects[size_t(objectId)];
    if (copies[size_t(objectId)] <= 1) return base;
    return base + "." + std::to_string(instanceId);
}

void CoverageRanker::rank(int spp, CryptoRank* out) {
    // Selection of the top kCryptoRanks: n_ is small (at most spp distinct names).
    const int keep = std::min(n_, kCryptoRanks);
    for (int r = 0; r < keep; ++r) {
        int best = r;
        for (int k = r + 1; k < n_; ++k) {
            const bool more = count_[k] > count_[best] ||
                              (count_[k] == count_[best] &&
                               (e_[k].objectId < e_[best].objectId ||
                                (e_[k].objectId == e_[best].objectId &&
                                 e_[k].instanceId < e_[best].instanceId)));
            if (more) best = k;
        }
        std::swap(e_[r], e_[best]);
        std::swap(count_[r], count_[best]);
        out[r] = e_[r];
        out[r].coverage = float(count_[r]) / float(spp);
    }
    for (int r = keep; r < kCryptoRanks; ++r) out[r] = CryptoRank{};
}

std::vector<std::string> cryptoChannelNames() {
    std::vector<std::string> names;
    for (int layer = 0; layer < kCryptoRanks / 2; ++layer)
        for (const char* c : {"R", "G", "B", "A"}) {
            char buf[64];
            std::snprintf(buf, sizeof buf, "%s%02d.%s", kCryptoLayer, layer, c);
            names.push_back(buf);
        }
    return names;
}

std::vector<float> cryptoChannels(const Image& image, const CryptoNames& names,
                                  std::string* manifest) {
    const size_t npix = image.pixels.size();
    const bool ranked = image.crypto.size() == npix * kCryptoRanks;
    std::vector<float> out;
    assignFrame(out, npix * 2 * kCryptoRanks, 0.0f);
    // One hash per (object, copy) present: names repeat over many pixels.
    std::map<std::pair<int, int>, float> ids;
    auto idOf = [&](int o, int i) -> float {
        const auto [it, fresh] = ids.try_emplace({o, i}, 0.0f);
        if (fresh) it->second = cryptoFloat(murmurHash3_32(names.name(o, i)));
        return it->second;
    };
    auto valid = [&](int o) { return o >= 0 && size_t(o) < names.objects.size(); };
    for (size_t p = 0; p < npix; ++p) {
        float* dst = out.data() + p * 2 * kCryptoRanks;
        if (ranked) {
            const CryptoRank* r = image.crypto.data() + p * kCryptoRanks;
            for (int k = 0; k < kCryptoRanks; ++k)
                if (valid(r[k].objectId) && r[k].coverage > 0) {
                    dst[2 * k] = idOf(r[k].objectId, r[k].instanceId);
                    dst[2 * k + 1] = r[k].coverage;
                }
        } else {
            const Pixel& px = image.pixels[p];
            const int o = int(px.objectId);
            if (px.objectId >= 0 && valid(o)) {
                dst[0] = idOf(o, int(px.instanceId));
                dst[1] = 1.0f;
            }
        }
    }
    if (manifest) {
        nlohmann::ordered_json m = nlohmann::ordered_json::object();
        std::map<std::string, std::string> sorted;  // by name: the same bytes every time
        for (const auto& [key, id] : ids) {
            uint32_t bits;
            std::memcpy(&bits, &id, 4);
            sorted.emplace(names.name(key.first, key.second), hex8(bits));
        }
        for (const auto& [name, hex] : sorted) m[name] = hex;
        *manifest = m.dump();
    }
    return out;
}

std::vector<std::pair<std::string, std::string>> cryptoAttributes(const std::string& manifest) {
    const std::string prefix = "cryptomatte/" + cryptoKey(kCryptoLayer) + "/";
    return {{prefix + "name", kCryptoLayer},
            {prefix + "hash", "MurmurHash3_32"},
            {prefix + "conversion", "uint32_to_float32"},
            {prefix + "manifest", manifest}};
}

}  // namespace cz
