#pragma once
// Mitsuba's `difftrans`: an ideal diffuse transmitter (a thin translucent sheet). Light arriving
// on either side leaves, cosine-distributed, on the other side with albedo `transmittance`;
// nothing is reflected. One component: DiffuseTransmission. f = T / pi is symmetric in wi and wo,
// and there is no index change (eta = 1), so the radiance and importance forms agree.

#include "speculum/bsdf/bsdf.h"
#include "speculum/texture/texture.h"

namespace speculum {

class DiffuseTransmitter final : public BSDF {
public:
    explicit DiffuseTransmitter(TexturePtr transmittance);
    /// Mitsuba reports no diffuse reflectance for this model.
    Spectrum diffuse_reflectance(const SurfaceInteraction &) const override { return {}; }
    std::string to_string() const override;

protected:
    Spectrum eval_model(const BSDFContext &, const SurfaceInteraction &, const Vec3 &, const Vec3 &,
                        Measure) const override;
    Float pdf_model(const BSDFContext &, const SurfaceInteraction &, const Vec3 &, const Vec3 &,
                    Measure) const override;
    std::optional<BSDFSample> sample_model(const BSDFContext &, const SurfaceInteraction &,
                                           const Vec3 &, Float, const Vec2 &) const override;

private:
    TexturePtr m_transmittance;
};

} // namespace speculum
