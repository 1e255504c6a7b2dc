// Cryptomatte (version 1.2 of the public specification) for object names: the
// MurmurHash3 of a name, its float id, the per-pixel ranking of names by coverage
// while samples are resolved, and the CryptoObject00..02 channels and header
// attributes of the EXR.
#pragma once

#include "cezanne/image/pixel.h"

#include <cstdint>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

namespace cz {

// MurmurHash3_x86_32 of `key` (the hash the specification names, seed 0).
uint32_t murmurHash3_32(std::string_view key, uint32_t seed = 0);

// The float a hash is stored as: its bits, with the exponent clamped to [1, 254] so
// no id is a denormal, an infinity or a NaN.
float cryptoFloat(uint32_t hash);

// The layer's name and the 7 hex digits that key its header attributes
// (cryptomatte/<key>/name, hash, conversion, manifest).
inline constexpr const char* kCryptoLayer = "CryptoObject";
std::string cryptoKey(std::string_view layer);

// Cryptomatte names of a scene's objects: object o's copy i is "name.i" when the
// object has more than one copy, "name" otherwise.
struct CryptoNames {
    std::vector<std::string> objects;  // [[object]] names, by objectId
    std::vector<int> copies;           // copies made by repeat, by objectId
    bool empty() const { return objects.empty(); }
    std::string name(int objectId, int instanceId) const;
};

// Ranks the names a pixel's samples hit: add() every hit sample, then rank() writes
// kCryptoRanks entries (most coverage first; ties to the smaller objectId, then
// instanceId; unused ranks objectId -1, coverage 0). Coverage is the name's share of
// all `spp` samples, so background samples count in the total and not for any name.
// Small and allocation-free: one per thread, reused pixel after pixel.
class CoverageRanker {
public:
    void clear() { n_ = 0; }
    void add(int objectId, int instanceId) {
        for (int k = 0; k < n_; ++k)
            if (e_[k].objectId == objectId && e_[k].instanceId == instanceId) {
                ++count_[k];
                return;
            }
        if (n_ == kMax) return;  // more distinct names than kMax in one pixel: the rest lost
        e_[n_].objectId = objectId, e_[n_].instanceId = instanceId, count_[n_] = 1;
        ++n_;
    }
    void rank(int spp, CryptoRank* out);

private:
    static constexpr int kMax = 64;
    int n_ = 0;
    CryptoRank e_[kMax];
    int count_[kMax];
};

// The 12 channels CryptoObject00.R .. CryptoObject02.A for every pixel (width*height*12
// floats, pixel-major): id, coverage, id, coverage, ... From image.crypto where the
// renderer ranked samples (spp > 1), else from the objectId/instanceId channels with
// coverage 1. `manifest` gets the JSON {"name": "8 hex digits"} of the names present.
std::vector<float> cryptoChannels(const Image& image, const CryptoNames& names,
                                  std::string* manifest);

// The channel names in the order cryptoChannels lays them out.
std::vector<std::string> cryptoChannelNames();

// The header attributes (name, value) for the layer with `manifest`.
std::vector<std::pair<std::string, std::string>> cryptoAttributes(const std::string& manifest);

}  // namespace cz
