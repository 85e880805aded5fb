#include "speculum/bsdf/plastic.h"
#include "speculum/bsdf/fresnel.h"
#include "speculum/core/warp.h"

#include <fmt/format.h>

#include <cmath>

namespace speculum {

namespace {
/// Directions closer than this (1 - cosine) count as the specular direction [Mitsuba's
/// DeltaEpsilon].
constexpr Float DeltaEpsilon = 1e-4;

Float fresnel(Float cos_i, Float eta) {
    Float cos_t;
    return fresnel_dielectric(cos_i, eta, cos_t);
}
} // namespace

// --- Diffuse Fresnel reflectance ----------------------------------------------------------------

Float fresnel_diffuse_reflectance(Float eta) {
    if (eta == 1) return 0;
    // Below the critical cosine (eta < 1) every direction is totally reflected; that part of
    // 2 c dc integrates to c_crit^2. Above it, substitute c = c_crit + (1 - c_crit) t^2 so the
    // square-root behaviour of F at the critical angle becomes smooth in t, then Simpson.
    const Float c_crit = eta < 1 ? std::sqrt(1 - eta * eta) : 0;
    const int n = 4096; // even
    auto integrand = [&](Float t) {
        const Float c = c_crit + (1 - c_crit) * t * t;
        return fresnel(c, eta) * 2 * c * (2 * (1 - c_crit) * t);
    };
    Float sum = integrand(0) + integrand(1);
    for (int i = 1; i < n; ++i) sum += (i % 2 ? 4 : 2) * integrand(Float(i) / n);
    return c_crit * c_crit + sum / (3 * n);
}

Float plastic_specular_sampling_weight(const Texture &specular, const Texture &diffuse) {
    const Float d_avg = diffuse.mean().luminance(), s_avg = specular.mean().luminance();
    return d_avg + s_avg > 0 ? s_avg / (d_avg + s_avg) : 0.5;
}

// --- plastic ------------------------------------------------------------------------------------

SmoothPlastic::SmoothPlastic(Float eta, TexturePtr specular_reflectance,
                             TexturePtr diffuse_reflectance, bool nonlinear)
    : m_eta(eta), m_inv_eta2(1 / (eta * eta)), m_specular_reflectance(std::move(specular_reflectance)),
      m_diffuse_reflectance(std::move(diffuse_reflectance)), m_nonlinear(nonlinear) {
    m_fdr_int = fresnel_diffuse_reflectance(1 / m_eta);
    m_fdr_ext = fresnel_diffuse_reflectance(m_eta);
    m_specular_sampling_weight =
        m_eta == 1 ? 0 : plastic_specular_sampling_weight(*m_specular_reflectance, *m_diffuse_reflectance);
    add_lobe(BSDFFlags::DeltaReflection);
    add_lobe(BSDFFlags::DiffuseReflection);
}

std::string SmoothPlastic::to_string() const {
    return fmt::format("plastic (eta {}, diffuse {}, nonlinear {})", m_eta,
                       m_diffuse_reflectance->to_string(), m_nonlinear);
}

Spectrum SmoothPlastic::diffuse_reflectance(const SurfaceInteraction &si) const {
    return m_diffuse_reflectance->eval(si) * (1 - m_fdr_ext);
}

Spectrum SmoothPlastic::scattered_diffuse(const SurfaceInteraction &si) const {
    // Light refracted into the layer bounces between the base (albedo rho) and the interface
    // (diffuse reflectance Fdr_int from inside): the series sum_k (rho Fdr_int)^k = 1 / (1 - rho
    // Fdr_int). Mitsuba's default (`nonlinear` false) uses 1 / (1 - Fdr_int) instead, which keeps
    // texture colours unshifted.
    const Spectrum rho = m_diffuse_reflectance->eval(si);
    if (m_nonlinear) return rho / (Spectrum(1) - rho * m_fdr_int);
    return rho / (1 - m_fdr_int);
}

Spectrum SmoothPlastic::diffuse_value(const SurfaceInteraction &si, Float Fi, const Vec3 &wo) const {
    // Refraction in (1 - Fi), out (1 - Fo), and the radiance compression 1 / eta^2 of leaving
    // the layer: symmetric in wi and wo.
    const Float Fo = fresnel(wo.z, m_eta);
    return scattered_diffuse(si) * (InvPi * wo.z * m_inv_eta2 * (1 - Fi) * (1 - Fo));
}

Spectrum SmoothPlastic::eval_model(const BSDFContext &ctx, const SurfaceInteraction &si,
                                   const Vec3 &wi, const Vec3 &wo, Measure measure) const {
    if (wi.z <= 0 || wo.z <= 0) return {};
    const Float Fi = fresnel(wi.z, m_eta);
    if (measure == Measure::Discrete) {
        if (!ctx.is_enabled(BSDFFlags::DeltaReflection, 0) ||
            std::abs(dot(reflect_local(wi), wo) - 1) > DeltaEpsilon)
            return {};
        return m_specular_reflectance->eval(si) * Fi;
    }
    if (!ctx.is_enabled(BSDFFlags::DiffuseReflection, 1)) return {};
    return diffuse_value(si, Fi, wo);
}

Float SmoothPlastic::pdf_model(const BSDFContext &ctx, const SurfaceInteraction &, const Vec3 &wi,
                               const Vec3 &wo, Measure measure) const {
    if (wi.z <= 0 || wo.z <= 0) return 0;
    const bool spec = ctx.is_enabled(BSDFFlags::DeltaReflection, 0);
    const bool diff = ctx.is_enabled(BSDFFlags::DiffuseReflection, 1);
    Float p_spec = spec ? 1 : 0;
    if (spec && diff) p_spec = probability_specular(fresnel(wi.z, m_eta));
    if (measure == Measure::Discrete) {
        if (!spec || std::abs(dot(reflect_local(wi), wo) - 1) > DeltaEpsilon) return 0;
        return p_spec;
    }
    if (!diff) return 0;
    return warp::square_to_cosine_hemisphere_pdf(wo) * (1 - p_spec);
}

std::optional<BSDFSample> SmoothPlastic::sample_model(const BSDFContext &ctx,
                                                      const SurfaceInteraction &si, const Vec3 &wi,
                                                      Float u_lobe, const Vec2 &u) const {
    const bool spec = ctx.is_enabled(BSDFFlags::DeltaReflection, 0);
    const bool diff = ctx.is_enabled(BSDFFlags::DiffuseReflection, 1);
    if ((!spec && !diff) || wi.z <= 0) return std::nullopt;
    const Float Fi = fresnel(wi.z, m_eta);
    const Float p_spec = spec && diff ? probability_specular(Fi) : (spec ? 1 : 0);

    BSDFSample s;
    s.eta = 1;
    if (spec && (!diff || u_lobe < p_spec)) {
        // Mirror reflection at the interface.
        s.wo = reflect_local(wi);
        s.pdf = p_spec;
        s.weight = m_specular_reflectance->eval(si) * (Fi / p_spec);
        s.measure = Measure::Discrete;
        s.sampled_flags = BSDFFlags::DeltaReflection;
        s.sampled_component = 0;
    } else {
        // The diffuse base, cosine-distributed.
        s.wo = warp::square_to_cosine_hemisphere(u);
        s.pdf = warp::square_to_cosine_hemisphere_pdf(s.wo) * (1 - p_spec);
        if (!(s.pdf > 0)) return std::nullopt;
        const Float Fo = fresnel(s.wo.z, m_eta);
        s.weight = scattered_diffuse(si) * (m_inv_eta2 * (1 - Fi) * (1 - Fo) / (1 - p_spec));
        s.measure = Measure::SolidAngle;
        s.sampled_flags = BSDFFlags::DiffuseReflection;
        s.sampled_component = 1;
    }
    if (!(s.pdf > 0)) return std::nullopt;
    return s;
}

} // namespace speculum
