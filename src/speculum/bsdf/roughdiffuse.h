#pragma once
// Mitsuba's `roughdiffuse`: the Oren–Nayar model of a rough diffuse surface (V-grooves of
// Lambertian facets, with masking, shadowing and interreflection) [Oren94]. One-sided, one
// glossy-reflection lobe (as Mitsuba labels it), sampled from the cosine hemisphere.

#include "speculum/bsdf/bsdf.h"
#include "speculum/texture/texture.h"

namespace speculum {

class RoughDiffuse final : public BSDF {
public:
    /// `alpha` is the RMS slope of the microgeometry (Beckmann-style, as Mitsuba; converted to
    /// Oren–Nayar's sigma by 1 / sqrt(2)); its channel average is used. `fast_approx` selects
    /// the qualitative model without the interreflection term [Oren94].
    RoughDiffuse(TexturePtr reflectance, TexturePtr alpha, bool fast_approx);
    Spectrum diffuse_reflectance(const SurfaceInteraction &si) const override {
        return m_reflectance->eval(si);
    }
    std::string to_string() const override;

protected:
    Spectrum eval_model(const BSDFContext &, const SurfaceInteraction &, const Vec3 &, const Vec3 &,
                        Measure) const override;
    Float pdf_model(const BSDFContext &, const SurfaceInteraction &, const Vec3 &, const Vec3 &,
                    Measure) const override;
    std::optional<BSDFSample> sample_model(const BSDFContext &, const SurfaceInteraction &,
                                           const Vec3 &, Float, const Vec2 &) const override;

private:
    /// pi f(wi, wo): the factor multiplying the Lambertian rho / pi (both directions above).
    Spectrum albedo_factor(const SurfaceInteraction &si, const Vec3 &wi, const Vec3 &wo) const;

    TexturePtr m_reflectance, m_alpha;
    bool m_fast_approx;
};

} // namespace speculum
