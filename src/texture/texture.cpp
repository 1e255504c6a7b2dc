// Opening materials' textures through the OpenImageIO plugin and looking them up.
#include "cezanne/texture/texture.h"

#include "cezanne/image/oiio_plugin.h"
#include "cezanne/trace/shade.h"

namespace cz {

TextureSet::TextureSet(const Scene& scene) : scene_(scene) {
    bool any = false;
    for (const Material& m : scene.materials) any = any || !m.texture.empty();
    if (!any) return;
    const OiioApi& api = oiio();
    handles_.assign(scene.materials.size(), nullptr);
    for (size_t k = 0; k < scene.materials.size(); ++k) {
        const Material& m = scene.materials[k];
        if (m.texture.empty()) continue;
        std::string why;
        if (!api.textureOpen(m.texture.string(), scene.limits.maxMemoryBytes, &handles_[k], &why)) {
            for (char& c : why)
                if (c == '\n' || c == '\r') c = ' ';  // one line
            while (!why.empty() && why.back() == ' ') why.pop_back();
            throw InputError(m.textureLoc, m.textureKey,
                             "expected an image file OpenImageIO can read, '" + m.texture.string() + "': " + why);
        }
    }
}

Vec3 TextureSet::lookup(const ShadePoint& sp, const Material& m) const {
    const size_t k = size_t(&m - scene_.materials.data());
    if (k >= handles_.size() || !handles_[k]) return m.color;
    // UVs have v up the image; the TextureSystem's t runs down it.
    float rgb[3];
    oiio().textureLookup(handles_[k], float(sp.uv.x), float(1.0 - sp.uv.y), float(sp.duvdx.x), float(-sp.duvdx.y),
                         float(sp.duvdy.x), float(-sp.duvdy.y), rgb);
    return Vec3(rgb[0], rgb[1], rgb[2]);
}

}  // namespace cz
