// Materials' textures: each image decoded once a process through the OpenImageIO
// plugin (loaded only when a scene has a texture) into cezanne's own mip-map, and
// looked up filtered by the footprint a ShadePoint carries.
#include "cezanne/texture/texture.h"

#include "cezanne/image/oiio_plugin.h"
#include "cezanne/trace/shade.h"

#include <map>
#include <mutex>

namespace cz {
namespace {

// The process's mip-maps by path: a texture is decoded and mip-mapped once, and
// every later render (the editor's, a benchmark's) reuses it.
struct MipMapCache {
    std::mutex mutex;
    std::map<std::string, std::shared_ptr<const MipMap>> byPath;
};
MipMapCache& cache() {
    static MipMapCache c;
    return c;
}

}  // namespace

TextureSet::TextureSet(const Scene& scene) : scene_(scene) {
    bool any = false;
    for (const Material& m : scene.materials) any = any || !m.texture.empty();
    if (!any) return;
    const OiioApi& api = oiio();
    maps_.assign(scene.materials.size(), nullptr);
    MipMapCache& c = cache();
    std::lock_guard<std::mutex> lock(c.mutex);
    for (size_t k = 0; k < scene.materials.size(); ++k) {
        const Material& m = scene.materials[k];
        if (m.texture.empty()) continue;
        const std::string path = m.texture.string();
        auto refuse = [&](std::string why) {
            for (char& ch : why)
                if (ch == '\n' || ch == '\r') ch = ' ';  // one line
            while (!why.empty() && why.back() == ' ') why.pop_back();
            throw InputError(m.textureLoc, m.textureKey,
                             "expected an image file OpenImageIO can read, '" + path + "': " + why);
        };
        // The memory limit is this scene's: checked from the header for a path
        // decoded before too.
        auto it = c.byPath.find(path);
        TextureImage image;
        std::string why;
        if (!api.textureImage(path, scene.limits.maxMemoryBytes, it == c.byPath.end(), &image, &why)) refuse(why);
        if (it == c.byPath.end())
            it = c.byPath.emplace(path, std::make_shared<const MipMap>(image.width, image.height, image.rgb)).first;
        held_.push_back(it->second);
        maps_[k] = it->second.get();
    }
}

Vec3 TextureSet::lookup(const ShadePoint& sp, const Material& m) const {
    const size_t k = size_t(&m - scene_.materials.data());
    if (k >= maps_.size() || !maps_[k]) return m.color;
    return maps_[k]->filtered(sp.uv, sp.duvdx, sp.duvdy);
}

}  // namespace cz
