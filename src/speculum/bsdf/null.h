#pragma once
// Mitsuba's `null`: an index-matched boundary that does not scatter (medium boundaries, shapes
// that only delimit a participating medium). One component, BSDFFlags::Null: wo = -wi in
// Measure::Discrete with weight 1 and probability 1; nothing in solid angle.

#include "speculum/bsdf/bsdf.h"

namespace speculum {

class NullBSDF final : public BSDF {
public:
    NullBSDF();
    std::string to_string() const override { return "null"; }

protected:
    Spectrum eval_model(const BSDFContext &, const SurfaceInteraction &, const Vec3 &, const Vec3 &,
                        Measure) const override;
    Float pdf_model(const BSDFContext &, const SurfaceInteraction &, const Vec3 &, const Vec3 &,
                    Measure) const override;
    std::optional<BSDFSample> sample_model(const BSDFContext &, const SurfaceInteraction &,
                                           const Vec3 &, Float, const Vec2 &) const override;
};

} // namespace speculum
