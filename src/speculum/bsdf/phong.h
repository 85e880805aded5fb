#pragma once
// Mitsuba's `phong`: the energy-normalised modified Phong model [Lafortune94], a glossy lobe
// around the mirror direction (component 0) plus a Lambertian lobe (component 1).

#include "speculum/bsdf/bsdf.h"
#include "speculum/texture/texture.h"

namespace speculum {

/// Mitsuba's BSDF::ensureEnergyConservation for a pair of reflectances: if their channel-wise
/// sum can exceed one, the factor 0.99 / max that both are scaled by (with a warning naming
/// `what`), else 1. Only constant textures are checked (textures have no maximum yet).
Float pair_energy_scale(const Texture &a, const Texture &b, const std::string &what);

class Phong final : public BSDF {
public:
    /// `exponent` is the Phong exponent n (channel average), the lobe is
    /// ks (n + 2) / (2 pi) cos^n(angle to the mirror direction) [Lafortune94].
    Phong(TexturePtr exponent, TexturePtr specular, TexturePtr diffuse,
          bool ensure_energy_conservation = true);
    Spectrum diffuse_reflectance(const SurfaceInteraction &si) const override {
        return m_diffuse->eval(si) * m_scale;
    }
    /// Probability of sampling the glossy lobe when both lobes are enabled.
    Float specular_sampling_weight() const { return m_spec_weight; }
    /// Factor applied to both reflectances by the energy-conservation check.
    Float energy_scale() const { return m_scale; }
    std::string to_string() const override;

protected:
    Spectrum eval_model(const BSDFContext &, const SurfaceInteraction &, const Vec3 &, const Vec3 &,
                        Measure) const override;
    Float pdf_model(const BSDFContext &, const SurfaceInteraction &, const Vec3 &, const Vec3 &,
                    Measure) const override;
    std::optional<BSDFSample> sample_model(const BSDFContext &, const SurfaceInteraction &,
                                           const Vec3 &, Float, const Vec2 &) const override;

private:
    TexturePtr m_exponent, m_specular, m_diffuse;
    Float m_scale = 1, m_spec_weight = 0.5;
};

} // namespace speculum
