#include "speculum/texture/texture.h"
#include "speculum/core/log.h"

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

TexturePtr read_albedo(const Properties &p, const std::string &name, const Spectrum &def) {
    TexturePtr t = texture_or_constant(p, name, def);
    if (!t->is_constant()) return t;
    const Spectrum v = t->mean();
    if (!v.is_finite() || v.has_negative())
        p.raise(name,
                fmt::format("must be finite and non-negative, got ({}, {}, {})", v.r, v.g, v.b));
    if (v.max_component() > 1) {
        log_warn("{}: {}: parameter '{}' has a component above 1 ({}); scaling it down to conserve "
                 "energy",
                 p.location_of(name).str(), p.plugin_type(), name, v.max_component());
        return std::make_shared<ConstantTexture>(v / v.max_component());
    }
    return t;
}

} // namespace speculum
