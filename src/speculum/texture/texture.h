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
    /// Gradient of the luminance of `eval` with respect to the surface parameters, (d/du, d/dv),
    /// per unit of u and v (bump mapping). The default takes forward differences with a step of
    /// 1e-4 in uv, moving si.p along dpdu/dpdv with it (Mitsuba 0.6's Texture::evalGradient).
    virtual Vec2 eval_gradient(const SurfaceInteraction &si) const {
        constexpr Float eps = 1e-4;
        SurfaceInteraction s = si;
        const Float v0 = eval(si).luminance();
        s.p = si.p + si.dpdu * eps;
        s.uv = si.uv + Vec2(eps, 0);
        const Float vu = eval(s).luminance();
        s.p = si.p + si.dpdv * eps;
        s.uv = si.uv + Vec2(0, eps);
        const Float vv = eval(s).luminance();
        return {(vu - v0) / eps, (vv - v0) / eps};
    }
};

class ConstantTexture final : public Texture {
public:
    explicit ConstantTexture(const Spectrum &v) : m_value(v) {}
    Spectrum eval(const SurfaceInteraction &) const override { return m_value; }
    Spectrum mean() const override { return m_value; }
    bool is_constant() const override { return true; }
    Vec2 eval_gradient(const SurfaceInteraction &) const override { return {0, 0}; }
    std::string to_string() const override;

private:
    Spectrum m_value;
};

using TexturePtr = std::shared_ptr<Texture>;

/// The parameter `name` as a texture: a nested/referenced texture if there is one, else a
/// spectrum/float value, else `def`.
TexturePtr texture_or_constant(const Properties &props, const std::string &name,
                               const Spectrum &def);

/// A reflectance-like parameter (albedo, specular reflectance, transmittance): as
/// texture_or_constant, but a constant must be finite and non-negative, and a constant above 1
/// is scaled down to 1 with a warning (Mitsuba's ensureEnergyConservation).
TexturePtr read_albedo(const Properties &props, const std::string &name, const Spectrum &def);

} // namespace speculum
