#include "speculum/bsdf/roughdielectric.h"
#include "speculum/bsdf/fresnel.h"

#include <fmt/format.h>

namespace speculum {

namespace {

/// The microfacet normal of the pair (wi, wo), oriented to the upper hemisphere: the half
/// vector for reflection, the generalised half vector -(eta_i wi + eta_o wo) for refraction
/// [Walter07, Eq. 13 and 16]. `eta_o` is eta_o / eta_i (1 for reflection).
Vec3 half_vector(const Vec3 &wi, const Vec3 &wo, bool reflect, Float eta_o) {
    Vec3 h = reflect ? wi + wo : wi + wo * eta_o;
    h = normalize(h);
    return h.z < 0 ? -h : h;
}

} // namespace

RoughDielectric::RoughDielectric(MicrofacetParams microfacet, Float eta,
                                 TexturePtr specular_reflectance, TexturePtr specular_transmittance)
    : m_microfacet(std::move(microfacet)), m_eta(eta),
      m_specular_reflectance(std::move(specular_reflectance)),
      m_specular_transmittance(std::move(specular_transmittance)) {
    const Float alpha = m_microfacet.nominal_alpha();
    add_lobe(BSDFFlags::GlossyReflection, alpha);
    add_lobe(BSDFFlags::GlossyTransmission, alpha);
}

std::string RoughDielectric::to_string() const {
    return fmt::format("roughdielectric ({}, eta {})", m_microfacet.to_string(), m_eta);
}

MicrofacetDistribution RoughDielectric::sampling_distribution(const MicrofacetDistribution &d,
                                                              const Vec3 &wi) const {
    MicrofacetDistribution s = d;
    if (!s.sample_visible()) s.scale_alpha(1.2 - 0.2 * std::sqrt(std::abs(wi.z)));
    return s;
}

Spectrum RoughDielectric::eval_model(const BSDFContext &ctx, const SurfaceInteraction &si,
                                     const Vec3 &wi, const Vec3 &wo, Measure measure) const {
    if (measure != Measure::SolidAngle || wi.z == 0 || wo.z == 0) return {};
    const bool reflect = wi.z * wo.z > 0;
    if (reflect ? !ctx.is_enabled(BSDFFlags::GlossyReflection, 0)
                : !ctx.is_enabled(BSDFFlags::GlossyTransmission, 1))
        return {};
    // eta_o / eta_i across the interface for this wi.
    const Float eta_o = wi.z > 0 ? m_eta : 1 / m_eta;
    const Vec3 h = half_vector(wi, wo, reflect, eta_o);

    const MicrofacetDistribution distr = m_microfacet.at(si);
    const Float D = distr.D(h);
    if (D == 0) return {};
    Float cos_t;
    const Float F = fresnel_dielectric(dot(wi, h), m_eta, cos_t);
    const Float G = distr.G(wi, wo, h);
    if (G == 0) return {};

    if (reflect) {
        // [Walter07, Eq. 20] times |cos wo|.
        return m_specular_reflectance->eval(si) * (F * D * G / (4 * std::abs(wi.z)));
    }
    // [Walter07, Eq. 21] times |cos wo|, with eta_i = 1 and eta_o relative.
    const Float ih = dot(wi, h), oh = dot(wo, h);
    const Float denom = ih + eta_o * oh;
    const Float value = (1 - F) * D * G * eta_o * eta_o * ih * oh / (wi.z * denom * denom);
    return m_specular_transmittance->eval(si) * std::abs(value);
}

Float RoughDielectric::pdf_model(const BSDFContext &ctx, const SurfaceInteraction &si,
                                 const Vec3 &wi, const Vec3 &wo, Measure measure) const {
    if (measure != Measure::SolidAngle || wi.z == 0 || wo.z == 0) return 0;
    const bool has_r = ctx.is_enabled(BSDFFlags::GlossyReflection, 0);
    const bool has_t = ctx.is_enabled(BSDFFlags::GlossyTransmission, 1);
    const bool reflect = wi.z * wo.z > 0;
    if (reflect ? !has_r : !has_t) return 0;
    const Float eta_o = wi.z > 0 ? m_eta : 1 / m_eta;
    const Vec3 h = half_vector(wi, wo, reflect, eta_o);
    // Both directions must see the front of that microfacet (else no sample produces wo).
    if (dot(wi, h) * wi.z <= 0 || dot(wo, h) * wo.z <= 0) return 0;

    // Jacobian of wo with respect to the microfacet normal [Walter07, Eq. 14 and 17].
    Float dh_dwo;
    if (reflect) {
        dh_dwo = 1 / (4 * dot(wo, h));
    } else {
        const Float denom = dot(wi, h) + eta_o * dot(wo, h);
        dh_dwo = eta_o * eta_o * dot(wo, h) / (denom * denom);
    }
    const MicrofacetDistribution distr = sampling_distribution(m_microfacet.at(si), wi);
    const Vec3 wi_up = wi.z > 0 ? wi : -wi;
    Float pdf = distr.pdf(wi_up, h);
    if (has_r && has_t) {
        Float cos_t;
        const Float F = fresnel_dielectric(dot(wi, h), m_eta, cos_t);
        pdf *= reflect ? F : 1 - F;
    }
    return std::abs(pdf * dh_dwo);
}

std::optional<BSDFSample> RoughDielectric::sample_model(const BSDFContext &ctx,
                                                        const SurfaceInteraction &si,
                                                        const Vec3 &wi, Float u_lobe,
                                                        const Vec2 &u) const {
    const bool has_r = ctx.is_enabled(BSDFFlags::GlossyReflection, 0);
    const bool has_t = ctx.is_enabled(BSDFFlags::GlossyTransmission, 1);
    if ((!has_r && !has_t) || wi.z == 0) return std::nullopt;

    // --- Microfacet normal, sampled for wi mirrored to the upper side ----------------------
    const MicrofacetDistribution distr = m_microfacet.at(si);
    const MicrofacetDistribution sdistr = sampling_distribution(distr, wi);
    const Vec3 wi_up = wi.z > 0 ? wi : -wi;
    const MicrofacetSample ms = sdistr.sample(wi_up, u);
    if (!(ms.pdf > 0)) return std::nullopt;
    const Vec3 &m = ms.m;

    // --- Choose reflection or refraction by the Fresnel term of that microfacet ------------
    const Float cos_im = dot(wi, m);
    Float cos_t;
    const Float F = fresnel_dielectric(cos_im, m_eta, cos_t);
    const bool choose_r = has_r && (!has_t || u_lobe <= F);

    BSDFSample s;
    Float dh_dwo;
    Spectrum value;
    if (choose_r) {
        s.wo = m * (2 * cos_im) - wi;
        if (wi.z * s.wo.z <= 0) return std::nullopt;
        s.sampled_flags = BSDFFlags::GlossyReflection;
        s.sampled_component = 0;
        s.eta = 1;
        dh_dwo = 1 / (4 * dot(s.wo, m));
        value = m_specular_reflectance->eval(si) * (F / (4 * std::abs(wi.z)));
    } else {
        if (cos_t == 0) return std::nullopt; // total internal reflection at this microfacet
        // Refraction about m: wo = m (cos_im / eta_rel + cos_t) - wi / eta_rel.
        const Float eta_o = cos_im > 0 ? m_eta : 1 / m_eta;
        s.wo = m * (cos_im / eta_o + cos_t) - wi / eta_o;
        if (wi.z * s.wo.z >= 0) return std::nullopt;
        s.sampled_flags = BSDFFlags::GlossyTransmission;
        s.sampled_component = 1;
        s.eta = eta_o;
        const Float ih = cos_im, oh = dot(s.wo, m);
        const Float denom = ih + eta_o * oh;
        dh_dwo = eta_o * eta_o * oh / (denom * denom);
        value = m_specular_transmittance->eval(si) *
                std::abs((1 - F) * eta_o * eta_o * ih * oh / (wi.z * denom * denom));
    }

    // --- Density and weight, consistent with pdf_model and eval_model ----------------------
    const Float G = distr.G(wi, s.wo, m);
    const Float D = distr.D(m);
    if (G == 0 || D == 0) return std::nullopt;
    s.pdf = std::abs(ms.pdf * dh_dwo);
    if (has_r && has_t) s.pdf *= choose_r ? F : 1 - F;
    if (!(s.pdf > 0)) return std::nullopt;
    s.weight = value * (D * G / s.pdf);
    return s;
}

} // namespace speculum
