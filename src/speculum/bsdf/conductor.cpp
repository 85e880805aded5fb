#include "speculum/bsdf/conductor.h"
#include "speculum/bsdf/fresnel.h"

#include <fmt/format.h>

namespace speculum {

namespace {
/// Directions closer than this (1 - cosine) count as the specular direction [Mitsuba's
/// DeltaEpsilon].
constexpr Float DeltaEpsilon = 1e-4;
} // namespace

Float fresnel_conductor(Float cos_i, Float eta, Float k) {
    // With n^2 = (eta + i k)^2 - sin^2 = (a + i b)^2:
    //   a^2 + b^2 = |eta^2 - k^2 - sin^2 + 2 i eta k|,  a = sqrt((a^2 + b^2 + Re) / 2),
    //   R_s = (a^2 + b^2 - 2 a cos + cos^2) / (a^2 + b^2 + 2 a cos + cos^2),
    //   R_p = R_s ((a^2 + b^2) cos^2 - 2 a cos sin^2 + sin^4) / (... + 2 a cos sin^2 + ...).
    const Float c2 = cos_i * cos_i, s2 = 1 - c2, s4 = s2 * s2;
    const Float re = eta * eta - k * k - s2;
    const Float a2b2 = safe_sqrt(re * re + 4 * eta * eta * k * k);
    const Float a = safe_sqrt(0.5 * (a2b2 + re));
    const Float t1 = a2b2 + c2, t2 = 2 * a * cos_i;
    const Float rs = (t1 - t2) / (t1 + t2);
    const Float t3 = a2b2 * c2 + s4, t4 = t2 * s2;
    const Float rp = t3 + t4 > 0 ? rs * (t3 - t4) / (t3 + t4) : rs;
    return 0.5 * (rs + rp);
}

Spectrum fresnel_conductor(Float cos_i, const Spectrum &eta, const Spectrum &k) {
    return {fresnel_conductor(cos_i, eta.r, k.r), fresnel_conductor(cos_i, eta.g, k.g),
            fresnel_conductor(cos_i, eta.b, k.b)};
}

// --- conductor ----------------------------------------------------------------------------

SmoothConductor::SmoothConductor(const Spectrum &eta, const Spectrum &k,
                                 TexturePtr specular_reflectance)
    : m_eta(eta), m_k(k), m_specular_reflectance(std::move(specular_reflectance)) {
    add_lobe(BSDFFlags::DeltaReflection);
}

std::string SmoothConductor::to_string() const {
    return fmt::format("conductor (eta [{}, {}, {}], k [{}, {}, {}])", m_eta.r, m_eta.g, m_eta.b,
                       m_k.r, m_k.g, m_k.b);
}

Spectrum SmoothConductor::eval_model(const BSDFContext &ctx, const SurfaceInteraction &si,
                                     const Vec3 &wi, const Vec3 &wo, Measure measure) const {
    if (measure != Measure::Discrete || !ctx.is_enabled(BSDFFlags::DeltaReflection, 0) ||
        wi.z <= 0 || wo.z <= 0 || std::abs(dot(reflect_local(wi), wo) - 1) > DeltaEpsilon)
        return {};
    return m_specular_reflectance->eval(si) * fresnel_conductor(wi.z, m_eta, m_k);
}

Float SmoothConductor::pdf_model(const BSDFContext &ctx, const SurfaceInteraction &, const Vec3 &wi,
                                 const Vec3 &wo, Measure measure) const {
    if (measure != Measure::Discrete || !ctx.is_enabled(BSDFFlags::DeltaReflection, 0) ||
        wi.z <= 0 || wo.z <= 0 || std::abs(dot(reflect_local(wi), wo) - 1) > DeltaEpsilon)
        return 0;
    return 1;
}

std::optional<BSDFSample> SmoothConductor::sample_model(const BSDFContext &ctx,
                                                        const SurfaceInteraction &si,
                                                        const Vec3 &wi, Float, const Vec2 &) const {
    if (!ctx.is_enabled(BSDFFlags::DeltaReflection, 0) || wi.z <= 0) return std::nullopt;
    BSDFSample s;
    s.wo = reflect_local(wi);
    s.pdf = 1;
    s.measure = Measure::Discrete;
    s.weight = m_specular_reflectance->eval(si) * fresnel_conductor(wi.z, m_eta, m_k);
    s.sampled_flags = BSDFFlags::DeltaReflection;
    s.sampled_component = 0;
    s.eta = 1;
    return s;
}

// --- roughconductor -----------------------------------------------------------------------

RoughConductor::RoughConductor(MicrofacetParams microfacet, const Spectrum &eta, const Spectrum &k,
                               TexturePtr specular_reflectance)
    : m_microfacet(std::move(microfacet)), m_eta(eta), m_k(k),
      m_specular_reflectance(std::move(specular_reflectance)) {
    add_lobe(BSDFFlags::GlossyReflection, m_microfacet.nominal_alpha());
}

std::string RoughConductor::to_string() const {
    return fmt::format("roughconductor ({}, eta [{}, {}, {}], k [{}, {}, {}])",
                       m_microfacet.to_string(), m_eta.r, m_eta.g, m_eta.b, m_k.r, m_k.g, m_k.b);
}

Spectrum RoughConductor::eval_model(const BSDFContext &ctx, const SurfaceInteraction &si,
                                    const Vec3 &wi, const Vec3 &wo, Measure measure) const {
    if (measure != Measure::SolidAngle || !ctx.is_enabled(BSDFFlags::GlossyReflection, 0) ||
        wi.z <= 0 || wo.z <= 0)
        return {};
    const Vec3 h = normalize(wi + wo);
    const MicrofacetDistribution distr = m_microfacet.at(si);
    const Float D = distr.D(h);
    if (D == 0) return {};
    const Float G = distr.G(wi, wo, h);
    const Float cos_ih = dot(wi, h);
    return m_specular_reflectance->eval(si) * fresnel_conductor(cos_ih, m_eta, m_k) *
           (D * G / (4 * wi.z));
}

Float RoughConductor::pdf_model(const BSDFContext &ctx, const SurfaceInteraction &si,
                                const Vec3 &wi, const Vec3 &wo, Measure measure) const {
    if (measure != Measure::SolidAngle || !ctx.is_enabled(BSDFFlags::GlossyReflection, 0) ||
        wi.z <= 0 || wo.z <= 0)
        return 0;
    const Vec3 h = normalize(wi + wo);
    // Jacobian of the reflection map h -> wo: d(omega_h) / d(omega_o) = 1 / (4 |wo.h|).
    return m_microfacet.at(si).pdf(wi, h) / (4 * std::abs(dot(wo, h)));
}

std::optional<BSDFSample> RoughConductor::sample_model(const BSDFContext &ctx,
                                                       const SurfaceInteraction &si, const Vec3 &wi,
                                                       Float, const Vec2 &u) const {
    if (!ctx.is_enabled(BSDFFlags::GlossyReflection, 0) || wi.z <= 0) return std::nullopt;
    const MicrofacetDistribution distr = m_microfacet.at(si);
    const MicrofacetSample ms = distr.sample(wi, u);
    if (!(ms.pdf > 0)) return std::nullopt;
    const Float cos_im = dot(wi, ms.m);
    BSDFSample s;
    s.wo = ms.m * (2 * cos_im) - wi;
    if (s.wo.z <= 0 || cos_im <= 0) return std::nullopt;
    s.pdf = ms.pdf / (4 * cos_im);
    // eval / pdf with the same microfacet normal: F D G / (4 cos wi) / (pdf_m / (4 wo.m)).
    const Float G = distr.G(wi, s.wo, ms.m);
    if (G == 0) return std::nullopt;
    const Float D = distr.D(ms.m);
    s.weight = m_specular_reflectance->eval(si) * fresnel_conductor(cos_im, m_eta, m_k) *
               (D * G / (4 * wi.z) / s.pdf);
    s.sampled_flags = BSDFFlags::GlossyReflection;
    s.sampled_component = 0;
    s.eta = 1;
    return s;
}

} // namespace speculum
