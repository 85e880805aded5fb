#pragma once
// Mitsuba's `conductor` (a smooth metal: one delta reflection lobe, component 0) and
// `roughconductor` (a microfacet metal [Walter07]: one glossy reflection lobe, component 0),
// both one-sided (nothing below the surface; wrap in `twosided`), with the exact Fresnel
// reflectance of a conductor per RGB channel.

#include "speculum/bsdf/bsdf.h"
#include "speculum/bsdf/microfacet.h"
#include "speculum/texture/texture.h"

namespace speculum {

/// Unpolarised Fresnel reflectance of a conductor with complex index eta + i k relative to the
/// outside medium, for an incident cosine `cos_i` in (0, 1] [Born & Wolf, Sec. 14.4.1] (the
/// same exact form as Mitsuba 0.6's fresnelConductorExact).
Float fresnel_conductor(Float cos_i, Float eta, Float k);
Spectrum fresnel_conductor(Float cos_i, const Spectrum &eta, const Spectrum &k);

class SmoothConductor final : public BSDF {
public:
    /// `eta`, `k` relative to the exterior medium.
    SmoothConductor(const Spectrum &eta, const Spectrum &k, TexturePtr specular_reflectance);
    std::string to_string() const override;
    const Spectrum &eta_rgb() const { return m_eta; }
    const Spectrum &k_rgb() const { return m_k; }

protected:
    Spectrum eval_model(const BSDFContext &, const SurfaceInteraction &, const Vec3 &, const Vec3 &,
                        Measure) const override;
    Float pdf_model(const BSDFContext &, const SurfaceInteraction &, const Vec3 &, const Vec3 &,
                    Measure) const override;
    std::optional<BSDFSample> sample_model(const BSDFContext &, const SurfaceInteraction &,
                                           const Vec3 &, Float, const Vec2 &) const override;

private:
    Spectrum m_eta, m_k;
    TexturePtr m_specular_reflectance;
};

class RoughConductor final : public BSDF {
public:
    RoughConductor(MicrofacetParams microfacet, const Spectrum &eta, const Spectrum &k,
                   TexturePtr specular_reflectance);
    std::string to_string() const override;
    const MicrofacetParams &microfacet() const { return m_microfacet; }
    const Spectrum &eta_rgb() const { return m_eta; }
    const Spectrum &k_rgb() const { return m_k; }

protected:
    /// F(wi.h) D(h) G(wi, wo, h) / (4 cos wi), i.e. the BRDF times cos wo [Walter07, Eq. 20].
    Spectrum eval_model(const BSDFContext &, const SurfaceInteraction &, const Vec3 &, const Vec3 &,
                        Measure) const override;
    /// pdf(h) / (4 |wo.h|) [Walter07, Eq. 14].
    Float pdf_model(const BSDFContext &, const SurfaceInteraction &, const Vec3 &, const Vec3 &,
                    Measure) const override;
    std::optional<BSDFSample> sample_model(const BSDFContext &, const SurfaceInteraction &,
                                           const Vec3 &, Float, const Vec2 &) const override;

private:
    MicrofacetParams m_microfacet;
    Spectrum m_eta, m_k;
    TexturePtr m_specular_reflectance;
};

} // namespace speculum
