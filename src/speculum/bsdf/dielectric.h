#pragma once
// Mitsuba's `dielectric`: a smooth interface between two dielectrics (glass, water), with
// one delta reflection lobe (component 0) and one delta transmission lobe (component 1).

#include "speculum/bsdf/bsdf.h"

namespace speculum {

class SmoothDielectric final : public BSDF {
public:
    /// `eta` = interior / exterior index of refraction.
    SmoothDielectric(Float eta, const Spectrum &reflectance, const Spectrum &transmittance);
    Float eta() const override { return m_eta; }
    std::string to_string() const override;

protected:
    Spectrum eval_model(const BSDFContext &, const SurfaceInteraction &, const Vec3 &,
                        const Vec3 &, Measure) const override;
    Float pdf_model(const BSDFContext &, const SurfaceInteraction &, const Vec3 &, const Vec3 &,
                    Measure) const override;
    std::optional<BSDFSample> sample_model(const BSDFContext &, const SurfaceInteraction &,
                                           const Vec3 &, Float, const Vec2 &) const override;

private:
    Float m_eta;
    Spectrum m_reflectance, m_transmittance;
};

} // namespace speculum
