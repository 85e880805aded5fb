#pragma once
// Mitsuba 0.6's `scale`: a nested texture (or spectrum) multiplied by a constant factor.

#include "speculum/texture/texture.h"

namespace speculum {

class ScaleTexture final : public Texture {
public:
    ScaleTexture(TexturePtr nested, const Spectrum &scale)
        : m_nested(std::move(nested)), m_scale(scale) {}
    Spectrum eval(const SurfaceInteraction &si) const override {
        return m_nested->eval(si) * m_scale;
    }
    Spectrum mean() const override { return m_nested->mean() * m_scale; }
    bool is_constant() const override { return m_nested->is_constant(); }
    std::string to_string() const override;

private:
    TexturePtr m_nested;
    Spectrum m_scale;
};

} // namespace speculum
