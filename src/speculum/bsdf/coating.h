#pragma once
// Mitsuba's `coating` (a smooth dielectric layer, optionally absorbing, over a nested BSDF) and
// `roughcoating` (the same with a rough interface) [Weidlich & Wilkie 2007, "Arbitrarily
// Layered Micro-Facet Surfaces"].
//
// The nested model is queried with wi and wo refracted into the layer through a smooth
// interface; the result is attenuated by the two Fresnel (or rough) transmittances and by
// Beer-Lambert absorption along both refracted paths. Light internally reflected inside the
// layer is discarded, as in Mitsuba.
//
// Components: the nested model's components first (same indices), then the coating's own
// reflection (DeltaReflection for `coating`, GlossyReflection for `roughcoating`), last, as in
// Mitsuba.

#include "speculum/bsdf/bsdf.h"
#include "speculum/bsdf/microfacet.h"
#include "speculum/bsdf/plastic.h"
#include "speculum/texture/texture.h"

namespace speculum {

class SmoothCoating final : public CompositeBSDF {
public:
    /// `eta` = interior / exterior index of refraction of the layer; `sigma_a` is the
    /// absorption coefficient inside it, in inverse units of `thickness`.
    SmoothCoating(Float eta, Float thickness, TexturePtr sigma_a, TexturePtr specular_reflectance,
                  BSDFPtr nested);
    Float eta() const override { return m_nested->eta(); }
    Spectrum diffuse_reflectance(const SurfaceInteraction &si) const override {
        return m_nested->diffuse_reflectance(si);
    }
    std::string to_string() const override;

    /// Constant weight steering samples to the coating's reflection: 1 / (1 + mean
    /// exp(-2 thickness sigmaA)), as Mitsuba.
    Float specular_sampling_weight() const { return m_specular_sampling_weight; }

protected:
    Spectrum eval_model(const BSDFContext &, const SurfaceInteraction &, const Vec3 &, const Vec3 &,
                        Measure) const override;
    Float pdf_model(const BSDFContext &, const SurfaceInteraction &, const Vec3 &, const Vec3 &,
                    Measure) const override;
    std::optional<BSDFSample> sample_model(const BSDFContext &, const SurfaceInteraction &,
                                           const Vec3 &, Float, const Vec2 &) const override;

private:
    /// Refracts an outside direction into the layer keeping its hemisphere; sets R to the
    /// Fresnel reflectance.
    Vec3 refract_in(const Vec3 &w, Float &R) const;
    /// Refracts a direction inside the layer out of it; R = 1 on total internal reflection.
    Vec3 refract_out(const Vec3 &w, Float &R) const;
    /// Beer-Lambert transmittance along both refracted directions.
    Spectrum absorption(const SurfaceInteraction &si, const Vec3 &wi_in, const Vec3 &wo_in) const;

    Float m_eta, m_inv_eta;
    Float m_thickness;
    TexturePtr m_sigma_a, m_specular_reflectance;
    BSDFPtr m_nested;
    int m_coating_component;
    Float m_specular_sampling_weight;
};

/// Mitsuba 0.6's `roughcoating`: the interface reflects with a microfacet lobe (F D G /
/// (4 cos wi), front side only, as Mitsuba's distribution vanishes below the horizon); the
/// nested model sees wi and wo refracted through the *smooth* interface, attenuated by the rough
/// transmittances T(|cos wi|) T(|cos wo|) (see RoughTransmittance) and the absorption.
class RoughCoating final : public CompositeBSDF {
public:
    RoughCoating(Float eta, MicrofacetParams microfacet, Float thickness, TexturePtr sigma_a,
                 TexturePtr specular_reflectance, BSDFPtr nested);
    Float eta() const override { return m_nested->eta(); }
    Spectrum diffuse_reflectance(const SurfaceInteraction &si) const override {
        return m_nested->diffuse_reflectance(si);
    }
    std::string to_string() const override;

    const MicrofacetParams &microfacet() const { return m_microfacet; }
    const RoughTransmittance &transmittance() const { return m_transmittance; }
    Float specular_sampling_weight() const { return m_specular_sampling_weight; }

protected:
    Spectrum eval_model(const BSDFContext &, const SurfaceInteraction &, const Vec3 &, const Vec3 &,
                        Measure) const override;
    Float pdf_model(const BSDFContext &, const SurfaceInteraction &, const Vec3 &, const Vec3 &,
                    Measure) const override;
    std::optional<BSDFSample> sample_model(const BSDFContext &, const SurfaceInteraction &,
                                           const Vec3 &, Float, const Vec2 &) const override;

private:
    /// Refraction through the smooth interface keeping the hemisphere; (0, 0, 0) on total
    /// internal reflection. `inward`: from outside into the layer.
    Vec3 refract(const Vec3 &w, bool inward) const;
    Spectrum absorption(const SurfaceInteraction &si, const Vec3 &wi_in, const Vec3 &wo_in) const;
    Float probability_specular(Float cos_wi, Float alpha) const {
        return reallocate_specular_probability(1 - m_transmittance.eval(cos_wi, alpha),
                                               m_specular_sampling_weight);
    }

    Float m_eta, m_inv_eta;
    MicrofacetParams m_microfacet;
    Float m_thickness;
    TexturePtr m_sigma_a, m_specular_reflectance;
    BSDFPtr m_nested;
    int m_coating_component;
    RoughTransmittance m_transmittance;
    Float m_specular_sampling_weight;
};

/// The coating's steering weight from the absorption (shared with `roughcoating`).
Float coating_specular_sampling_weight(const Texture &sigma_a, Float thickness);

} // namespace speculum
