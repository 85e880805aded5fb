#include "speculum/bsdf/null.h"

#include <cmath>

namespace speculum {

namespace {
/// Directions closer than this (1 - cosine) count as the pass-through direction [Mitsuba's
/// DeltaEpsilon].
constexpr Float DeltaEpsilon = 1e-4;

bool passes_through(const Vec3 &wi, const Vec3 &wo) {
    return std::abs(dot(-wi, wo) - 1) <= DeltaEpsilon;
}
} // namespace

NullBSDF::NullBSDF() {
    add_lobe(BSDFFlags::Null);
}

Spectrum NullBSDF::eval_model(const BSDFContext &ctx, const SurfaceInteraction &, const Vec3 &wi,
                              const Vec3 &wo, Measure measure) const {
    if (measure != Measure::Discrete || !ctx.is_enabled(BSDFFlags::Null, 0) ||
        !passes_through(wi, wo))
        return {};
    return Spectrum(1);
}

Float NullBSDF::pdf_model(const BSDFContext &ctx, const SurfaceInteraction &, const Vec3 &wi,
                          const Vec3 &wo, Measure measure) const {
    if (measure != Measure::Discrete || !ctx.is_enabled(BSDFFlags::Null, 0) ||
        !passes_through(wi, wo))
        return 0;
    return 1;
}

std::optional<BSDFSample> NullBSDF::sample_model(const BSDFContext &ctx, const SurfaceInteraction &,
                                                 const Vec3 &wi, Float, const Vec2 &) const {
    if (!ctx.is_enabled(BSDFFlags::Null, 0)) return std::nullopt;
    BSDFSample s;
    s.wo = -wi;
    s.weight = Spectrum(1);
    s.pdf = 1;
    s.eta = 1;
    s.measure = Measure::Discrete;
    s.sampled_flags = BSDFFlags::Null;
    s.sampled_component = 0;
    return s;
}

} // namespace speculum
