#include "speculum/texture/texture.h"

#include <fmt/format.h>

namespace speculum {

std::string ConstantTexture::to_string() const {
    return fmt::format("constant [{}, {}, {}]", m_value.r, m_value.g, m_value.b);
}

TexturePtr texture_or_constant(const Properties &props, const std::string &name,
                               const Spectrum &def) {
    if (ObjectPtr obj = props.get_object(name)) {
        auto tex = std::dynamic_pointer_cast<Texture>(obj);
        if (!tex)
            props.raise(name, fmt::format("must be a texture, but a {} was given",
                                          object_kind_name(obj->kind())));
        return tex;
    }
    return std::make_shared<ConstantTexture>(props.get_spectrum(name, def));
}

} // namespace speculum
