#pragma once
// Mitsuba's `plastic` (smooth dielectric coating over a diffuse base, with internal scattering
// accounted for in closed form) and `roughplastic` (the same with a rough interface).
//
// Both are one-sided reflection models: everything is zero when wi or wo is below the surface.
// Components: 0 = the interface's reflection (DeltaReflection for `plastic`, GlossyReflection for
// `roughplastic`), 1 = the diffuse base seen through the interface (DiffuseReflection).

#include "speculum/bsdf/bsdf.h"
#include "speculum/bsdf/microfacet.h"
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
    Spectrum eval_model(const BSDFContext &, const SurfaceInteraction &, const Vec3 &, const Vec3 &,
                        Measure) const override;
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

/// The rough-Fresnel transmittance of Mitsuba's `roughplastic` and `roughcoating`: the fraction
/// of light arriving at cos(theta) that a rough dielectric interface transmits,
///   T(wi) = integral D(m) G(wi, wo(m), m) (1 - F(wi.m)) (wi.m) / cos(wi) dm
/// over microfacet normals m facing wi, wo(m) being wi refracted through m [Walter07, Eq. 18 with
/// the Jacobian of Eq. 17; importance form, without the eta^2 radiance factor], and its
/// cosine-weighted hemispherical average Td = 2 integral_0^1 T(c) c dc.
///
/// Mitsuba 0.6 reads these from precomputed data files (data/microfacet/*.dat, made by its
/// `rdielprec` utility by integrating `roughdielectric` numerically, tables over eta, alpha and
/// cos^(1/4), interpolated tricubically). We compute the same quantity at construction for the
/// given distribution and eta, by quadrature over a stratified grid mapped through the
/// distribution's own normal sampling (visible normals when available), on a table of 65
/// values of t = cos^(1/4) (Mitsuba's warp), interpolated linearly; for a textured alpha also
/// over 33 roughness values alpha = alpha_max s^4. Unlike Mitsuba's tables (alpha <= 4,
/// 1 < eta <= 4), any roughness and index are accepted.
class RoughTransmittance {
public:
    /// `eta`: index ratio across the interface in the direction of incidence (transmitted side
    /// over incident side). `alpha_max` < 0: a single roughness `alpha`; otherwise a table over
    /// [0, alpha_max].
    RoughTransmittance(MicrofacetType type, Float eta, Float alpha, Float alpha_max = -1);
    /// The table a rough plugin needs: one roughness for a constant alpha, a table over
    /// [0, 4] (Mitsuba's data range) for a textured one.
    static RoughTransmittance for_microfacet(const MicrofacetParams &mf, Float eta);
    /// T at |cos theta| and roughness alpha, in [0, 1].
    Float eval(Float cos_theta, Float alpha) const;
    /// Td at roughness alpha.
    Float eval_diffuse(Float alpha) const;
    /// Index ratio of the table.
    Float eta() const { return m_eta; }
    /// T by direct quadrature with n x n points (no table).
    static Float integrate(MicrofacetType type, Float eta, Float alpha, Float cos_theta,
                           int n = 48);

private:
    static constexpr int ThetaSamples = 65, AlphaSamples = 33;
    /// Row of the table for one roughness; returns its Td.
    Float fill_row(Float alpha, Float *row) const;
    /// Fractional row index of alpha.
    Float alpha_coordinate(Float alpha) const;

    MicrofacetType m_type;
    Float m_eta, m_alpha_max;
    int m_rows;
    std::vector<Float> m_table, m_diffuse;
};

class RoughPlastic final : public BSDF {
public:
    /// `eta` = interior / exterior index of refraction; `microfacet` must be isotropic.
    RoughPlastic(Float eta, MicrofacetParams microfacet, TexturePtr specular_reflectance,
                 TexturePtr diffuse_reflectance, bool nonlinear);
    /// rho Td_ext, as Mitsuba's getDiffuseReflectance.
    Spectrum diffuse_reflectance(const SurfaceInteraction &si) const override;
    std::string to_string() const override;

    Float interface_eta() const { return m_eta; }
    const MicrofacetParams &microfacet() const { return m_microfacet; }
    const RoughTransmittance &external_transmittance() const { return m_external; }
    /// Internal diffuse transmittance Td_int = Td_ext / eta^2.
    Float internal_diffuse_transmittance(Float alpha) const {
        return m_external.eval_diffuse(alpha) * m_inv_eta2;
    }
    Float specular_sampling_weight() const { return m_specular_sampling_weight; }

protected:
    Spectrum eval_model(const BSDFContext &, const SurfaceInteraction &, const Vec3 &, const Vec3 &,
                        Measure) const override;
    Float pdf_model(const BSDFContext &, const SurfaceInteraction &, const Vec3 &, const Vec3 &,
                    Measure) const override;
    std::optional<BSDFSample> sample_model(const BSDFContext &, const SurfaceInteraction &,
                                           const Vec3 &, Float, const Vec2 &) const override;

private:
    Float probability_specular(Float cos_wi, Float alpha) const {
        return reallocate_specular_probability(1 - m_external.eval(cos_wi, alpha),
                                               m_specular_sampling_weight);
    }

    Float m_eta, m_inv_eta2;
    MicrofacetParams m_microfacet;
    TexturePtr m_specular_reflectance, m_diffuse_reflectance;
    bool m_nonlinear;
    RoughTransmittance m_external;
    Float m_specular_sampling_weight;
};

} // namespace speculum
