#include "speculum/bsdf/plastic.h"
#include "speculum/bsdf/fresnel.h"
#include "speculum/core/warp.h"

#include <fmt/format.h>

#include <algorithm>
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
    : m_eta(eta), m_inv_eta2(1 / (eta * eta)),
      m_specular_reflectance(std::move(specular_reflectance)),
      m_diffuse_reflectance(std::move(diffuse_reflectance)), m_nonlinear(nonlinear) {
    m_fdr_int = fresnel_diffuse_reflectance(1 / m_eta);
    m_fdr_ext = fresnel_diffuse_reflectance(m_eta);
    m_specular_sampling_weight =
        m_eta == 1
            ? 0
            : plastic_specular_sampling_weight(*m_specular_reflectance, *m_diffuse_reflectance);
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

Spectrum SmoothPlastic::diffuse_value(const SurfaceInteraction &si, Float Fi,
                                      const Vec3 &wo) const {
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

// --- Rough-Fresnel transmittance ---------------------------------------------------------------

namespace {
/// wi refracted through a microfacet m (wi.m > 0) into a medium of relative index eta [Walter07,
/// Eq. 40]; false on total internal reflection.
bool refract_through(const Vec3 &wi, const Vec3 &m, Float eta, Vec3 &wo) {
    const Float c = dot(wi, m);
    const Float k = 1 - (1 - c * c) / (eta * eta);
    if (k <= 0) return false;
    wo = m * (c / eta - std::sqrt(k)) - wi / eta;
    return true;
}

/// cos(theta) of table entry i (t = cos^(1/4) uniform; the first entry slightly off zero, as
/// Mitsuba's rdielprec).
Float table_cos(int i, int n) {
    const Float t = i == 0 ? Float(0.1) / (n - 1) : Float(i) / (n - 1);
    return std::max(t * t * t * t, Float(1e-6));
}
} // namespace

Float RoughTransmittance::integrate(MicrofacetType type, Float eta, Float alpha, Float cos_theta,
                                    int n) {
    const MicrofacetDistribution distr(type, alpha, alpha, type != MicrofacetType::Phong);
    const Vec3 wi(safe_sqrt(1 - cos_theta * cos_theta), 0, cos_theta);
    // Monte Carlo estimator of the integral over m with the distribution's own sampling,
    // evaluated on a stratified n x n grid of midpoints (a deterministic quadrature).
    double sum = 0;
    for (int i = 0; i < n; ++i) {
        for (int j = 0; j < n; ++j) {
            const MicrofacetSample ms = distr.sample(wi, Vec2((i + 0.5) / n, (j + 0.5) / n));
            if (!(ms.pdf > 0)) continue;
            const Float c = dot(wi, ms.m);
            Vec3 wo;
            if (c <= 0 || !refract_through(wi, ms.m, eta, wo)) continue;
            const Float F = fresnel(c, eta);
            sum += distr.D(ms.m) * distr.G(wi, wo, ms.m) * (1 - F) * c / (cos_theta * ms.pdf);
        }
    }
    return std::clamp(Float(sum / (Float(n) * n)), Float(0), Float(1));
}

RoughTransmittance::RoughTransmittance(MicrofacetType type, Float eta, Float alpha, Float alpha_max)
    : m_type(type), m_eta(eta), m_alpha_max(alpha_max) {
    m_rows = alpha_max < 0 ? 1 : AlphaSamples;
    m_table.resize(size_t(m_rows) * ThetaSamples);
    m_diffuse.resize(m_rows);
    for (int r = 0; r < m_rows; ++r) {
        Float a = alpha;
        if (alpha_max >= 0) {
            const Float s = Float(r) / (AlphaSamples - 1);
            a = alpha_max * s * s * s * s;
        }
        m_diffuse[r] = fill_row(a, &m_table[size_t(r) * ThetaSamples]);
    }
}

Float RoughTransmittance::fill_row(Float alpha, Float *row) const {
    const int n = m_rows == 1 ? 48 : 32;
    for (int i = 0; i < ThetaSamples; ++i)
        row[i] = integrate(m_type, m_eta, alpha, table_cos(i, ThetaSamples), n);
    // Td = 2 int_0^1 T(c) c dc = int_0^1 8 t^7 T(t) dt with c = t^4 (composite Simpson).
    Float sum = 0;
    for (int i = 0; i < ThetaSamples; ++i) {
        const Float t = Float(i) / (ThetaSamples - 1);
        const Float w = (i == 0 || i == ThetaSamples - 1) ? 1 : (i % 2 ? 4 : 2);
        sum += w * 8 * std::pow(t, 7) * row[i];
    }
    return std::clamp(sum / (3 * (ThetaSamples - 1)), Float(0), Float(1));
}

Float RoughTransmittance::alpha_coordinate(Float alpha) const {
    if (m_rows == 1) return 0;
    const Float s = std::pow(std::clamp(alpha / m_alpha_max, Float(0), Float(1)), Float(0.25));
    return s * (AlphaSamples - 1);
}

Float RoughTransmittance::eval(Float cos_theta, Float alpha) const {
    const Float x =
        std::pow(std::min(std::abs(cos_theta), Float(1)), Float(0.25)) * (ThetaSamples - 1);
    const int i = std::min(int(x), ThetaSamples - 2);
    const Float fx = x - i;
    auto row_value = [&](int r) {
        const Float *row = &m_table[size_t(r) * ThetaSamples];
        return row[i] * (1 - fx) + row[i + 1] * fx;
    };
    if (m_rows == 1) return row_value(0);
    const Float y = alpha_coordinate(alpha);
    const int j = std::min(int(y), AlphaSamples - 2);
    const Float fy = y - j;
    return row_value(j) * (1 - fy) + row_value(j + 1) * fy;
}

Float RoughTransmittance::eval_diffuse(Float alpha) const {
    if (m_rows == 1) return m_diffuse[0];
    const Float y = alpha_coordinate(alpha);
    const int j = std::min(int(y), AlphaSamples - 2);
    const Float fy = y - j;
    return m_diffuse[j] * (1 - fy) + m_diffuse[j + 1] * fy;
}

// --- roughplastic -------------------------------------------------------------------------------

RoughTransmittance RoughTransmittance::for_microfacet(const MicrofacetParams &mf, Float eta) {
    if (mf.alpha_u->is_constant())
        return RoughTransmittance(mf.type, eta, mf.alpha_u->mean().average());
    return RoughTransmittance(mf.type, eta, 0, 4);
}

RoughPlastic::RoughPlastic(Float eta, MicrofacetParams microfacet, TexturePtr specular_reflectance,
                           TexturePtr diffuse_reflectance, bool nonlinear)
    : m_eta(eta), m_inv_eta2(1 / (eta * eta)), m_microfacet(std::move(microfacet)),
      m_specular_reflectance(std::move(specular_reflectance)),
      m_diffuse_reflectance(std::move(diffuse_reflectance)), m_nonlinear(nonlinear),
      m_external(RoughTransmittance::for_microfacet(m_microfacet, eta)) {
    m_specular_sampling_weight =
        plastic_specular_sampling_weight(*m_specular_reflectance, *m_diffuse_reflectance);
    add_lobe(BSDFFlags::GlossyReflection, m_microfacet.nominal_alpha());
    add_lobe(BSDFFlags::DiffuseReflection);
}

std::string RoughPlastic::to_string() const {
    return fmt::format("roughplastic (eta {}, {}, diffuse {}, nonlinear {})", m_eta,
                       m_microfacet.to_string(), m_diffuse_reflectance->to_string(), m_nonlinear);
}

Spectrum RoughPlastic::diffuse_reflectance(const SurfaceInteraction &si) const {
    const Float alpha = m_microfacet.at(si).alpha_u();
    return m_diffuse_reflectance->eval(si) * m_external.eval_diffuse(alpha);
}

Spectrum RoughPlastic::eval_model(const BSDFContext &ctx, const SurfaceInteraction &si,
                                  const Vec3 &wi, const Vec3 &wo, Measure measure) const {
    const bool spec = ctx.is_enabled(BSDFFlags::GlossyReflection, 0);
    const bool diff = ctx.is_enabled(BSDFFlags::DiffuseReflection, 1);
    if (measure != Measure::SolidAngle || wi.z <= 0 || wo.z <= 0 || (!spec && !diff)) return {};
    const MicrofacetDistribution distr = m_microfacet.at(si);
    const Float alpha = distr.alpha_u();
    Spectrum result;

    // Microfacet reflection at the interface: F D G / (4 cos wi) [Walter07, Eq. 20, times cos wo].
    if (spec) {
        const Vec3 H = normalize(wi + wo);
        const Float value =
            fresnel(dot(wi, H), m_eta) * distr.D(H) * distr.G(wi, wo, H) / (4 * wi.z);
        result += m_specular_reflectance->eval(si) * value;
    }

    // The diffuse base through the rough interface: rough transmittances in and out, the
    // internal-scattering series with the rough internal diffuse reflectance 1 - Td_int.
    if (diff) {
        const Float T12 = m_external.eval(wi.z, alpha), T21 = m_external.eval(wo.z, alpha);
        // Mitsuba interpolates Td_int from its own table for 1 / eta; reciprocity of the
        // interface makes it Td_ext / eta^2 exactly (as n^2 (1 - Fdr(1/n)) = 1 - Fdr(n) for a
        // smooth one), which avoids tabulating the kink at the critical angle.
        const Float fdr = 1 - internal_diffuse_transmittance(alpha);
        const Spectrum rho = m_diffuse_reflectance->eval(si);
        const Spectrum d = m_nonlinear ? rho / (Spectrum(1) - rho * fdr) : rho / (1 - fdr);
        result += d * (InvPi * wo.z * T12 * T21 * m_inv_eta2);
    }
    return result;
}

Float RoughPlastic::pdf_model(const BSDFContext &ctx, const SurfaceInteraction &si, const Vec3 &wi,
                              const Vec3 &wo, Measure measure) const {
    const bool spec = ctx.is_enabled(BSDFFlags::GlossyReflection, 0);
    const bool diff = ctx.is_enabled(BSDFFlags::DiffuseReflection, 1);
    if (measure != Measure::SolidAngle || wi.z <= 0 || wo.z <= 0 || (!spec && !diff)) return 0;
    const MicrofacetDistribution distr = m_microfacet.at(si);
    Float p_spec = 1, p_diff = 1;
    if (spec && diff) {
        p_spec = probability_specular(wi.z, distr.alpha_u());
        p_diff = 1 - p_spec;
    }
    Float result = 0;
    if (spec) {
        // Half-vector density times the Jacobian 1 / (4 wo.H) [Walter07, Eq. 14].
        const Vec3 H = normalize(wi + wo);
        const Float wo_h = dot(wo, H);
        if (wo_h > 0) result += distr.pdf(wi, H) / (4 * wo_h) * p_spec;
    }
    if (diff) result += p_diff * warp::square_to_cosine_hemisphere_pdf(wo);
    return result;
}

std::optional<BSDFSample> RoughPlastic::sample_model(const BSDFContext &ctx,
                                                     const SurfaceInteraction &si, const Vec3 &wi,
                                                     Float u_lobe, const Vec2 &u) const {
    const bool spec = ctx.is_enabled(BSDFFlags::GlossyReflection, 0);
    const bool diff = ctx.is_enabled(BSDFFlags::DiffuseReflection, 1);
    if (wi.z <= 0 || (!spec && !diff)) return std::nullopt;
    const MicrofacetDistribution distr = m_microfacet.at(si);
    bool choose_spec = spec;
    if (spec && diff) choose_spec = u_lobe < probability_specular(wi.z, distr.alpha_u());

    BSDFSample s;
    if (choose_spec) {
        // Mirror wi about a sampled microfacet normal.
        const MicrofacetSample ms = distr.sample(wi, u);
        if (!(ms.pdf > 0)) return std::nullopt;
        s.wo = ms.m * (2 * dot(wi, ms.m)) - wi;
        if (s.wo.z <= 0) return std::nullopt;
        s.sampled_flags = BSDFFlags::GlossyReflection;
        s.sampled_component = 0;
    } else {
        s.wo = warp::square_to_cosine_hemisphere(u);
        s.sampled_flags = BSDFFlags::DiffuseReflection;
        s.sampled_component = 1;
    }
    // As Mitsuba: the mixture density and eval / pdf, robust to round-off.
    s.pdf = pdf_model(ctx, si, wi, s.wo, Measure::SolidAngle);
    if (!(s.pdf > 0)) return std::nullopt;
    s.weight = eval_model(ctx, si, wi, s.wo, Measure::SolidAngle) / s.pdf;
    s.eta = 1;
    s.measure = Measure::SolidAngle;
    return s;
}

} // namespace speculum
