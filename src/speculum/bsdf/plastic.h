#pragma once
// Mitsuba's `plastic` (smooth dielectric coating over a diffuse base, with internal scattering
// accounted for in closed form) and `roughplastic` (the same with a rough interface).
//
// Both are one-sided reflection models: everything is zero when wi or wo is below the surface.
// Components: 0 = the interface's reflection (DeltaReflection for `plastic`, GlossyReflection for
// `roughplastic`), 1 = the diffuse base seen through the interface (DiffuseReflection).

#include "speculum/bsdf/bsdf.h"
#include "speculum/texture/texture.h"

#include <vector>

namespace speculum {

/// Diffuse Fresnel reflectance: the Fresnel reflectance averaged over a cosine-weighted
/// hemisphere of incident directions, Fdr(eta) = 2 * integral_0^1 F(c, eta) c dc, where `eta` is
/// the index ratio across the interface in the direction of travel (eta < 1: leaving a denser
/// medium, total internal reflection included). Computed by quadrature to ~1e-10, as Mitsuba's
/// fresnelDiffuseReflectance(eta, fast = false).
Float fresnel_diffuse_reflectance(Float eta);

/// Mitsuba's choice between the specular and the diffuse lobe: the probability of the
/// specular one, given its physical weight `p` (Fresnel reflectance or 1 - rough transmittance)
/// and the constant steering weight `w` from the mean reflectances.
inline Float reallocate_specular_probability(Float p, Float w) {
    const Float den = p * w + (1 - p) * (1 - w);
    return den > 0 ? p * w / den : 0;
}

class SmoothPlastic final : public BSDF {
public:
    /// `eta` = interior / exterior index of refraction of the coating interface. `nonlinear`
    /// selects Mitsuba's colour-shifting form of the internal-scattering series.
    SmoothPlastic(Float eta, TexturePtr specular_reflectance, TexturePtr diffuse_reflectance,
                  bool nonlinear);
    /// The diffuse base as it appears through the interface: rho (1 - Fdr_ext), as Mitsuba.
    Spectrum diffuse_reflectance(const SurfaceInteraction &si) const override;
    std::string to_string() const override;

    Float interface_eta() const { return m_eta; }
    /// Diffuse Fresnel reflectance of the interface seen from inside (1 / eta) and outside.
    Float fdr_int() const { return m_fdr_int; }
    Float fdr_ext() const { return m_fdr_ext; }
    /// Constant weight steering samples to the specular lobe: sAvg / (sAvg + dAvg) of the
    /// luminances of the mean reflectances (0 when eta = 1).
    Float specular_sampling_weight() const { return m_specular_sampling_weight; }

protected:
    Spectrum eval_model(const BSDFContext &, const SurfaceInteraction &, const Vec3 &,
                        const Vec3 &, Measure) const override;
    Float pdf_model(const BSDFContext &, const SurfaceInteraction &, const Vec3 &, const Vec3 &,
                    Measure) const override;
    std::optional<BSDFSample> sample_model(const BSDFContext &, const SurfaceInteraction &,
                                           const Vec3 &, Float, const Vec2 &) const override;

private:
    /// Diffuse base albedo divided by the internal-scattering series.
    Spectrum scattered_diffuse(const SurfaceInteraction &si) const;
    /// Diffuse lobe value f |cos wo| for wi, wo above the surface, Fi = F(cos wi).
    Spectrum diffuse_value(const SurfaceInteraction &si, Float Fi, const Vec3 &wo) const;
    Float probability_specular(Float Fi) const {
        return reallocate_specular_probability(Fi, m_specular_sampling_weight);
    }

    Float m_eta, m_inv_eta2;
    TexturePtr m_specular_reflectance, m_diffuse_reflectance;
    bool m_nonlinear;
    Float m_fdr_int, m_fdr_ext;
    Float m_specular_sampling_weight;
};

/// Computes the `specularSamplingWeight` of plastic-like models from mean reflectances.
Float plastic_specular_sampling_weight(const Texture &specular, const Texture &diffuse);

} // namespace speculum
