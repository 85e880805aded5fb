#pragma once
// Mitsuba's `mask`: an opacity mask over a nested BSDF. With probability 1 - opacity light
// passes straight through (a Null lobe: wo = -wi, Measure::Discrete, the last component);
// otherwise it scatters by the nested BSDF scaled by the opacity (components 0..n-1 are the
// nested ones).

#include "speculum/bsdf/bsdf.h"
#include "speculum/texture/texture.h"

namespace speculum {

class Mask final : public CompositeBSDF {
public:
    /// `opacity` per channel (1 = opaque); its luminance is the probability of sampling the
    /// nested BSDF.
    Mask(TexturePtr opacity, BSDFPtr nested);
    /// The nested BSDF's (its transmission scales radiance by 1 / eta^2; the pass-through lobe
    /// compensates, as it does not change the medium).
    Float eta() const override { return m_nested->eta(); }
    Spectrum diffuse_reflectance(const SurfaceInteraction &si) const override {
        return m_nested->diffuse_reflectance(si) * m_opacity->eval(si);
    }
    int null_component() const { return int(component_count()) - 1; }
    std::string to_string() const override;

protected:
    Spectrum eval_model(const BSDFContext &, const SurfaceInteraction &, const Vec3 &, const Vec3 &,
                        Measure) const override;
    Float pdf_model(const BSDFContext &, const SurfaceInteraction &, const Vec3 &, const Vec3 &,
                    Measure) const override;
    std::optional<BSDFSample> sample_model(const BSDFContext &, const SurfaceInteraction &,
                                           const Vec3 &, Float, const Vec2 &) const override;

private:
    /// Which parts a query enables: the pass-through lobe, the nested BSDF.
    bool null_enabled(const BSDFContext &ctx) const;
    bool nested_enabled(const BSDFContext &ctx) const;
    /// Undoes the radiance-mode 1 / eta^2 that the public wrapper applies to every
    /// transmission, for the pass-through lobe.
    Float null_compensation(const BSDFContext &ctx, const Vec3 &wi) const;

    TexturePtr m_opacity;
    BSDFPtr m_nested;
};

} // namespace speculum
