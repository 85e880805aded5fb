#pragma once
// Mitsuba's `roughdielectric`: a rough interface between two dielectrics [Walter07], with a
// glossy reflection lobe (component 0) and a glossy transmission lobe (component 1).
//
// The model is written in the symmetric (importance-transport) form of bsdf.h: the
// transmission term is Walter's BTDF with eta_o^2 in the numerator, eta_o being the index on
// the wo side [Walter07, Eq. 21]; the base class divides by (eta_o / eta_i)^2 in radiance
// mode, which is the solid-angle compression Mitsuba 0.6 applies there.

#include "speculum/bsdf/bsdf.h"
#include "speculum/bsdf/microfacet.h"
#include "speculum/texture/texture.h"

namespace speculum {

class RoughDielectric final : public BSDF {
public:
    /// `eta` = interior / exterior index of refraction (!= 1).
    RoughDielectric(MicrofacetParams microfacet, Float eta, TexturePtr specular_reflectance,
                    TexturePtr specular_transmittance);
    Float eta() const override { return m_eta; }
    const MicrofacetParams &microfacet() const { return m_microfacet; }
    std::string to_string() const override;

protected:
    Spectrum eval_model(const BSDFContext &, const SurfaceInteraction &, const Vec3 &, const Vec3 &,
                        Measure) const override;
    Float pdf_model(const BSDFContext &, const SurfaceInteraction &, const Vec3 &, const Vec3 &,
                    Measure) const override;
    std::optional<BSDFSample> sample_model(const BSDFContext &, const SurfaceInteraction &,
                                           const Vec3 &, Float, const Vec2 &) const override;

private:
    /// The distribution that samples for wi: without visible-normal sampling, Walter's widened
    /// roughness alpha (1.2 - 0.2 sqrt|cos wi|) [Walter07, Sec. 5.3], as Mitsuba 0.6.
    MicrofacetDistribution sampling_distribution(const MicrofacetDistribution &d,
                                                 const Vec3 &wi) const;

    MicrofacetParams m_microfacet;
    Float m_eta;
    TexturePtr m_specular_reflectance, m_specular_transmittance;
};

} // namespace speculum
