#include "speculum/bsdf/thindielectric.h"
#include "speculum/bsdf/fresnel.h"

#include <fmt/format.h>

namespace speculum {

namespace {
/// Directions closer than this (1 - cosine) count as the specular direction [Mitsuba's
/// DeltaEpsilon].
constexpr Float DeltaEpsilon = 1e-4;
} // namespace

ThinDielectric::ThinDielectric(Float eta, TexturePtr specular_reflectance,
                               TexturePtr specular_transmittance)
    : m_eta(eta), m_specular_reflectance(std::move(specular_reflectance)),
      m_specular_transmittance(std::move(specular_transmittance)) {
    add_lobe(BSDFFlags::DeltaReflection);
    add_lobe(BSDFFlags::DeltaTransmission);
}

std::string ThinDielectric::to_string() const {
    return fmt::format("thindielectric (eta {})", m_eta);
}

Float ThinDielectric::reflectance(Float cos_i) const {
    Float cos_t;
    Float R = fresnel_dielectric(std::abs(cos_i), m_eta, cos_t);
    // Geometric series of the bounces inside the slab: R + T R T + T R^3 T + ...
    if (R < 1) R += (1 - R) * (1 - R) * R / (1 - R * R);
    return R;
}

Spectrum ThinDielectric::eval_model(const BSDFContext &ctx, const SurfaceInteraction &si,
                                    const Vec3 &wi, const Vec3 &wo, Measure measure) const {
    if (measure != Measure::Discrete) return {};
    const Float R = reflectance(wi.z);
    if (wi.z * wo.z >= 0) {
        if (!ctx.is_enabled(BSDFFlags::DeltaReflection, 0) ||
            std::abs(dot(reflect_local(wi), wo) - 1) > DeltaEpsilon)
            return {};
        return m_specular_reflectance->eval(si) * R;
    }
    if (!ctx.is_enabled(BSDFFlags::DeltaTransmission, 1) ||
        std::abs(dot(-wi, wo) - 1) > DeltaEpsilon)
        return {};
    return m_specular_transmittance->eval(si) * (1 - R);
}

Float ThinDielectric::pdf_model(const BSDFContext &ctx, const SurfaceInteraction &, const Vec3 &wi,
                                const Vec3 &wo, Measure measure) const {
    if (measure != Measure::Discrete) return 0;
    const bool has_r = ctx.is_enabled(BSDFFlags::DeltaReflection, 0);
    const bool has_t = ctx.is_enabled(BSDFFlags::DeltaTransmission, 1);
    const Float R = reflectance(wi.z);
    if (wi.z * wo.z >= 0) {
        if (!has_r || std::abs(dot(reflect_local(wi), wo) - 1) > DeltaEpsilon) return 0;
        return has_t ? R : 1;
    }
    if (!has_t || std::abs(dot(-wi, wo) - 1) > DeltaEpsilon) return 0;
    return has_r ? 1 - R : 1;
}

std::optional<BSDFSample> ThinDielectric::sample_model(const BSDFContext &ctx,
                                                       const SurfaceInteraction &si, const Vec3 &wi,
                                                       Float u_lobe, const Vec2 &) const {
    const bool has_r = ctx.is_enabled(BSDFFlags::DeltaReflection, 0);
    const bool has_t = ctx.is_enabled(BSDFFlags::DeltaTransmission, 1);
    if (!has_r && !has_t) return std::nullopt;
    const Float R = reflectance(wi.z);
    BSDFSample s;
    s.measure = Measure::Discrete;
    s.eta = 1;
    // Both lobes: choose in proportion to R, so the weight is the colour alone.
    if (has_r && (!has_t || u_lobe <= R)) {
        s.wo = reflect_local(wi);
        s.pdf = has_t ? R : 1;
        s.weight = m_specular_reflectance->eval(si) * (has_t ? 1 : R);
        s.sampled_flags = BSDFFlags::DeltaReflection;
        s.sampled_component = 0;
    } else {
        s.wo = -wi;
        s.pdf = has_r ? 1 - R : 1;
        s.weight = m_specular_transmittance->eval(si) * (has_r ? 1 : 1 - R);
        s.sampled_flags = BSDFFlags::DeltaTransmission;
        s.sampled_component = 1;
    }
    if (!(s.pdf > 0)) return std::nullopt;
    return s;
}

} // namespace speculum
