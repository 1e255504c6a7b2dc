// Texture lookups for materials with `texture` (docs/textures.md): each material's
// image decoded through the OpenImageIO plugin (loaded only when a scene has a
// texture) into cezanne's own mip-map, filtered by the footprint a ShadePoint carries.
#pragma once

#include "cezanne/scene/scene.h"
#include "cezanne/texture/mipmap.h"

#include <memory>
#include <vector>

namespace cz {

struct ShadePoint;  // trace/shade.h

class TextureSet {
public:
    // Opens every material's texture. A file that cannot be decoded is an
    // InputError at the material's `texture` key.
    explicit TextureSet(const Scene& scene);

    // The diffuse albedo of material `m` of the object at sp: its texture's
    // colour at sp.uv filtered by sp.duvdx and sp.duvdy, else m.color.
    Vec3 albedo(const ShadePoint& sp, const Material& m) const {
        if (maps_.empty() || m.texture.empty()) return m.color;
        return lookup(sp, m);
    }

private:
    Vec3 lookup(const ShadePoint& sp, const Material& m) const;
    const Scene& scene_;
    std::vector<const MipMap*> maps_;  // by material; empty where no material has a texture
    std::vector<std::shared_ptr<const MipMap>> held_;
};

}  // namespace cz
