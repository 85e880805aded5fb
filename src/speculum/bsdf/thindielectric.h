#pragma once
// Mitsuba's `thindielectric`: a thin dielectric slab (a window pane) seen as one surface. Light
// is reflected specularly (component 0, delta reflection) or passes straight through without
// refraction (component 1, delta transmission, wo = -wi); the slab's internal reflections are
// summed into the reflectance R' = R + T^2 R / (1 - R^2) (T = 1 - R), as Mitsuba 0.6 does.
// There is no net refraction, so eta() = 1 and no radiance scaling applies.

#include "speculum/bsdf/bsdf.h"
#include "speculum/texture/texture.h"

namespace speculum {

class ThinDielectric final : public BSDF {
public:
    /// `eta` = interior / exterior index of refraction of the slab.
    ThinDielectric(Float eta, TexturePtr specular_reflectance, TexturePtr specular_transmittance);
    Float slab_eta() const { return m_eta; }
    /// Reflectance of the slab including internal reflections, for |cos theta_i| = `cos_i`.
    Float reflectance(Float cos_i) const;
    std::string to_string() const override;

protected:
    Spectrum eval_model(const BSDFContext &, const SurfaceInteraction &, const Vec3 &, const Vec3 &,
                        Measure) const override;
    Float pdf_model(const BSDFContext &, const SurfaceInteraction &, const Vec3 &, const Vec3 &,
                    Measure) const override;
    std::optional<BSDFSample> sample_model(const BSDFContext &, const SurfaceInteraction &,
                                           const Vec3 &, Float, const Vec2 &) const override;

private:
    Float m_eta;
    TexturePtr m_specular_reflectance, m_specular_transmittance;
};

} // namespace speculum
