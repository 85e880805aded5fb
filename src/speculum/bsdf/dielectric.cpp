#include "speculum/bsdf/dielectric.h"
#include "speculum/bsdf/fresnel.h"

#include <fmt/format.h>

namespace speculum {

namespace {
/// Directions closer than this (1 - cosine) count as the specular direction [Mitsuba's
/// DeltaEpsilon].
constexpr Float DeltaEpsilon = 1e-4;
} // namespace

SmoothDielectric::SmoothDielectric(Float eta, const Spectrum &reflectance,
                                   const Spectrum &transmittance)
    : m_eta(eta), m_reflectance(reflectance), m_transmittance(transmittance) {
    add_lobe(BSDFFlags::DeltaReflection);
    add_lobe(BSDFFlags::DeltaTransmission);
}

std::string SmoothDielectric::to_string() const { return fmt::format("dielectric (eta {})", m_eta); }

Spectrum SmoothDielectric::eval_model(const BSDFContext &ctx, const SurfaceInteraction &,
                                      const Vec3 &wi, const Vec3 &wo, Measure measure) const {
    if (measure != Measure::Discrete) return {};
    const bool refl = ctx.is_enabled(BSDFFlags::DeltaReflection, 0);
    const bool trans = ctx.is_enabled(BSDFFlags::DeltaTransmission, 1);
    Float cos_t;
    const Float F = fresnel_dielectric(wi.z, m_eta, cos_t);
    if (wi.z * wo.z >= 0) {
        if (!refl || std::abs(dot(reflect_local(wi), wo) - 1) > DeltaEpsilon) return {};
        return m_reflectance * F;
    }
    if (!trans || std::abs(dot(refract_local(wi, cos_t, m_eta), wo) - 1) > DeltaEpsilon) return {};
    return m_transmittance * (1 - F);
}

Float SmoothDielectric::pdf_model(const BSDFContext &ctx, const SurfaceInteraction &,
                                  const Vec3 &wi, const Vec3 &wo, Measure measure) const {
    if (measure != Measure::Discrete) return 0;
    const bool refl = ctx.is_enabled(BSDFFlags::DeltaReflection, 0);
    const bool trans = ctx.is_enabled(BSDFFlags::DeltaTransmission, 1);
    Float cos_t;
    const Float F = fresnel_dielectric(wi.z, m_eta, cos_t);
    if (wi.z * wo.z >= 0) {
        if (!refl || std::abs(dot(reflect_local(wi), wo) - 1) > DeltaEpsilon) return 0;
        return trans ? F : 1;
    }
    if (!trans || std::abs(dot(refract_local(wi, cos_t, m_eta), wo) - 1) > DeltaEpsilon) return 0;
    return refl ? 1 - F : 1;
}

std::optional<BSDFSample> SmoothDielectric::sample_model(const BSDFContext &ctx,
                                                         const SurfaceInteraction &,
                                                         const Vec3 &wi, Float u_lobe,
                                                         const Vec2 &) const {
    const bool refl = ctx.is_enabled(BSDFFlags::DeltaReflection, 0);
    const bool trans = ctx.is_enabled(BSDFFlags::DeltaTransmission, 1);
    if (!refl && !trans) return std::nullopt;
    Float cos_t;
    const Float F = fresnel_dielectric(wi.z, m_eta, cos_t);
    BSDFSample s;
    s.measure = Measure::Discrete;
    // Both lobes: choose in proportion to Fresnel, so the weight is the colour alone.
    const bool choose_refl = refl && (!trans || u_lobe <= F);
    if (choose_refl) {
        s.wo = reflect_local(wi);
        s.pdf = trans ? F : 1;
        s.weight = m_reflectance * (trans ? 1 : F);
        s.sampled_flags = BSDFFlags::DeltaReflection;
        s.sampled_component = 0;
        s.eta = 1;
    } else {
        if (cos_t == 0) return std::nullopt; // total internal reflection
        s.wo = refract_local(wi, cos_t, m_eta);
        s.pdf = refl ? 1 - F : 1;
        s.weight = m_transmittance * (refl ? 1 : 1 - F);
        s.sampled_flags = BSDFFlags::DeltaTransmission;
        s.sampled_component = 1;
        s.eta = cos_t < 0 ? m_eta : 1 / m_eta;
    }
    if (!(s.pdf > 0)) return std::nullopt;
    return s;
}

} // namespace speculum
