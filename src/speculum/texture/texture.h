#pragma once
// Spectrally varying parameters. A BSDF parameter such as `reflectance` is either a constant or a
// nested texture; `texture_or_constant` reads both forms from the property bag.

#include "speculum/core/object.h"
#include "speculum/core/properties.h"
#include "speculum/core/spectrum.h"
#include "speculum/geometry/interaction.h"

#include <memory>

namespace speculum {

class Texture : public Object {
public:
    ObjectKind kind() const override { return ObjectKind::Texture; }
    /// Value at a surface point (uses si.uv).
    virtual Spectrum eval(const SurfaceInteraction &si) const = 0;
    /// Average value over the texture's domain.
    virtual Spectrum mean() const = 0;
    virtual bool is_constant() const { return false; }
};

class ConstantTexture final : public Texture {
public:
    explicit ConstantTexture(const Spectrum &v) : m_value(v) {}
    Spectrum eval(const SurfaceInteraction &) const override { return m_value; }
    Spectrum mean() const override { return m_value; }
    bool is_constant() const override { return true; }
    std::string to_string() const override;

private:
    Spectrum m_value;
};

using TexturePtr = std::shared_ptr<Texture>;

/// The parameter `name` as a texture: a nested/referenced texture if there is one, else a
/// spectrum/float value, else `def`.
TexturePtr texture_or_constant(const Properties &props, const std::string &name,
                               const Spectrum &def);

} // namespace speculum
