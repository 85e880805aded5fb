#include "speculum/bsdf/coating.h"
#include "speculum/bsdf/fresnel.h"
#include "speculum/bsdf/plastic.h"

#include <fmt/format.h>

#include <cmath>

namespace speculum {

namespace {
/// Directions closer than this (1 - cosine) count as the specular direction [Mitsuba's
/// DeltaEpsilon].
constexpr Float DeltaEpsilon = 1e-4;

Float sign_of(Float v) {
    return v < 0 ? -1 : 1;
}

/// Which parts of a coating a query asks for: its own lobe (component `own`) and/or the nested
/// model's lobes (components below `own`).
struct CoatingParts {
    bool own, nested;
};

CoatingParts coating_parts(const BSDFContext &ctx, uint32_t own_flags, int own,
                           uint32_t nested_flags) {
    return {(ctx.type_mask & own_flags) != 0 && (ctx.component < 0 || ctx.component == own),
            (ctx.type_mask & nested_flags) != 0 && (ctx.component < own)};
}
} // namespace

Float coating_specular_sampling_weight(const Texture &sigma_a, Float thickness) {
    const Spectrum s = sigma_a.mean() * (-2 * thickness);
    const Float avg_absorption = Spectrum(std::exp(s.r), std::exp(s.g), std::exp(s.b)).average();
    return 1 / (avg_absorption + 1);
}

// --- coating ------------------------------------------------------------------------------------

SmoothCoating::SmoothCoating(Float eta, Float thickness, TexturePtr sigma_a,
                             TexturePtr specular_reflectance, BSDFPtr nested)
    : m_eta(eta), m_inv_eta(1 / eta), m_thickness(thickness), m_sigma_a(std::move(sigma_a)),
      m_specular_reflectance(std::move(specular_reflectance)), m_nested(std::move(nested)) {
    for (auto &l : m_nested->lobes()) add_lobe(l.flags, l.roughness);
    m_coating_component = int(m_nested->component_count());
    add_lobe(BSDFFlags::DeltaReflection);
    m_specular_sampling_weight = coating_specular_sampling_weight(*m_sigma_a, m_thickness);
}

std::string SmoothCoating::to_string() const {
    return fmt::format("coating (eta {}, thickness {}, over {})", m_eta, m_thickness,
                       m_nested->to_string());
}

Vec3 SmoothCoating::refract_in(const Vec3 &w, Float &R) const {
    Float cos_t;
    R = fresnel_dielectric(std::abs(w.z), m_eta, cos_t);
    return {m_inv_eta * w.x, m_inv_eta * w.y, sign_of(w.z) * std::abs(cos_t)};
}

Vec3 SmoothCoating::refract_out(const Vec3 &w, Float &R) const {
    Float cos_t;
    R = fresnel_dielectric(std::abs(w.z), m_inv_eta, cos_t);
    return {m_eta * w.x, m_eta * w.y, sign_of(w.z) * std::abs(cos_t)};
}

Spectrum SmoothCoating::absorption(const SurfaceInteraction &si, const Vec3 &wi_in,
                                   const Vec3 &wo_in) const {
    const Spectrum sigma = m_sigma_a->eval(si) * m_thickness;
    if (sigma.is_black()) return Spectrum(1);
    const Float len = 1 / std::abs(wi_in.z) + 1 / std::abs(wo_in.z);
    return {std::exp(-sigma.r * len), std::exp(-sigma.g * len), std::exp(-sigma.b * len)};
}

Spectrum SmoothCoating::eval_model(const BSDFContext &ctx, const SurfaceInteraction &si,
                                   const Vec3 &wi, const Vec3 &wo, Measure measure) const {
    const CoatingParts parts =
        coating_parts(ctx, BSDFFlags::DeltaReflection, m_coating_component, m_nested->flags());
    Spectrum result;

    // The interface's mirror reflection (Fresnel as seen from outside, on either side).
    if (measure == Measure::Discrete && parts.own &&
        std::abs(dot(reflect_local(wi), wo) - 1) <= DeltaEpsilon) {
        Float cos_t;
        result +=
            m_specular_reflectance->eval(si) * fresnel_dielectric(std::abs(wi.z), m_eta, cos_t);
    }

    // The nested model between the two refractions.
    if (parts.nested) {
        Float R12, R21;
        const Vec3 wi_in = refract_in(wi, R12), wo_in = refract_in(wo, R21);
        if (R12 == 1 || R21 == 1 || wo_in.z == 0) return result;
        Spectrum f = nested_eval(*m_nested, ctx, si, wi_in, wo_in, measure);
        if (f.is_black()) return result;
        f *= absorption(si, wi_in, wo_in) * ((1 - R12) * (1 - R21));
        // Solid-angle compression of the refraction and the cosine of the outside direction.
        if (measure == Measure::SolidAngle) f *= m_inv_eta * m_inv_eta * wo.z / wo_in.z;
        result += f;
    }
    return result;
}

Float SmoothCoating::pdf_model(const BSDFContext &ctx, const SurfaceInteraction &si, const Vec3 &wi,
                               const Vec3 &wo, Measure measure) const {
    const CoatingParts parts =
        coating_parts(ctx, BSDFFlags::DeltaReflection, m_coating_component, m_nested->flags());
    Float R12;
    const Vec3 wi_in = refract_in(wi, R12);
    const Float p_spec = reallocate_specular_probability(R12, m_specular_sampling_weight);
    Float result = 0;

    if (measure == Measure::Discrete && parts.own &&
        std::abs(dot(reflect_local(wi), wo) - 1) <= DeltaEpsilon)
        result += parts.nested ? p_spec : 1;

    if (parts.nested) {
        Float R21;
        const Vec3 wo_in = refract_in(wo, R21);
        if (R12 == 1 || R21 == 1 || wo_in.z == 0) return result;
        Float pdf = nested_pdf(*m_nested, ctx, si, wi_in, wo_in, measure);
        if (measure == Measure::SolidAngle) pdf *= m_inv_eta * m_inv_eta * wo.z / wo_in.z;
        result += parts.own ? pdf * (1 - p_spec) : pdf;
    }
    return result;
}

std::optional<BSDFSample> SmoothCoating::sample_model(const BSDFContext &ctx,
                                                      const SurfaceInteraction &si, const Vec3 &wi,
                                                      Float u_lobe, const Vec2 &u) const {
    const CoatingParts parts =
        coating_parts(ctx, BSDFFlags::DeltaReflection, m_coating_component, m_nested->flags());
    if (!parts.own && !parts.nested) return std::nullopt;
    Float R12;
    const Vec3 wi_in = refract_in(wi, R12);
    const Float p_spec = reallocate_specular_probability(R12, m_specular_sampling_weight);

    // Choose the interface or the nested model; u_lobe is rescaled for the nested choice.
    bool choose_own = parts.own;
    if (parts.own && parts.nested) {
        if (u_lobe < p_spec) {
            u_lobe /= p_spec;
        } else {
            u_lobe = (u_lobe - p_spec) / (1 - p_spec);
            choose_own = false;
        }
    }

    if (choose_own) {
        BSDFSample s;
        s.wo = reflect_local(wi);
        s.pdf = parts.nested ? p_spec : 1;
        if (!(s.pdf > 0)) return std::nullopt;
        s.weight = m_specular_reflectance->eval(si) * (R12 / s.pdf);
        s.measure = Measure::Discrete;
        s.sampled_flags = BSDFFlags::DeltaReflection;
        s.sampled_component = m_coating_component;
        s.eta = 1;
        return s;
    }

    if (R12 == 1) return std::nullopt;
    auto s = nested_sample(*m_nested, ctx, si, wi_in, u_lobe, u);
    if (!s) return std::nullopt;
    const Vec3 wo_in = s->wo;
    Float R21;
    s->wo = refract_out(wo_in, R21);
    if (R21 == 1 || wo_in.z == 0) return std::nullopt;
    s->weight *= absorption(si, wi_in, wo_in) * ((1 - R12) * (1 - R21));
    if (parts.own) {
        s->weight *= 1 / (1 - p_spec);
        s->pdf *= 1 - p_spec;
    }
    if (s->measure == Measure::SolidAngle) s->pdf *= m_inv_eta * m_inv_eta * s->wo.z / wo_in.z;
    if (!(s->pdf > 0)) return std::nullopt;
    return s;
}

// --- roughcoating -------------------------------------------------------------------------------

namespace {
Spectrum beer_lambert(const Spectrum &sigma, const Vec3 &wi_in, const Vec3 &wo_in) {
    if (sigma.is_black()) return Spectrum(1);
    const Float len = 1 / std::abs(wi_in.z) + 1 / std::abs(wo_in.z);
    return {std::exp(-sigma.r * len), std::exp(-sigma.g * len), std::exp(-sigma.b * len)};
}
} // namespace

RoughCoating::RoughCoating(Float eta, MicrofacetParams microfacet, Float thickness,
                           TexturePtr sigma_a, TexturePtr specular_reflectance, BSDFPtr nested)
    : m_eta(eta), m_inv_eta(1 / eta), m_microfacet(std::move(microfacet)), m_thickness(thickness),
      m_sigma_a(std::move(sigma_a)), m_specular_reflectance(std::move(specular_reflectance)),
      m_nested(std::move(nested)),
      m_transmittance(RoughTransmittance::for_microfacet(m_microfacet, eta)) {
    for (auto &l : m_nested->lobes()) add_lobe(l.flags, l.roughness);
    m_coating_component = int(m_nested->component_count());
    add_lobe(BSDFFlags::GlossyReflection, m_microfacet.nominal_alpha());
    m_specular_sampling_weight = coating_specular_sampling_weight(*m_sigma_a, m_thickness);
}

std::string RoughCoating::to_string() const {
    return fmt::format("roughcoating (eta {}, {}, thickness {}, over {})", m_eta,
                       m_microfacet.to_string(), m_thickness, m_nested->to_string());
}

Vec3 RoughCoating::refract(const Vec3 &w, bool inward) const {
    const Float s = inward ? m_inv_eta : m_eta;
    const Float sin2 = s * s * (1 - w.z * w.z);
    if (sin2 >= 1) return {};
    return {s * w.x, s * w.y, sign_of(w.z) * std::sqrt(1 - sin2)};
}

Spectrum RoughCoating::absorption(const SurfaceInteraction &si, const Vec3 &wi_in,
                                  const Vec3 &wo_in) const {
    return beer_lambert(m_sigma_a->eval(si) * m_thickness, wi_in, wo_in);
}

Spectrum RoughCoating::eval_model(const BSDFContext &ctx, const SurfaceInteraction &si,
                                  const Vec3 &wi, const Vec3 &wo, Measure measure) const {
    const CoatingParts parts =
        coating_parts(ctx, BSDFFlags::GlossyReflection, m_coating_component, m_nested->flags());
    const MicrofacetDistribution distr = m_microfacet.at(si);
    const Float alpha = distr.alpha_u();
    Spectrum result;

    // Microfacet reflection at the interface [Walter07, Eq. 20, times cos wo].
    if (parts.own && measure == Measure::SolidAngle && wi.z > 0 && wo.z > 0) {
        const Vec3 H = normalize(wi + wo);
        Float cos_t;
        const Float F = fresnel_dielectric(std::abs(dot(wi, H)), m_eta, cos_t);
        result +=
            m_specular_reflectance->eval(si) * (F * distr.D(H) * distr.G(wi, wo, H) / (4 * wi.z));
    }

    // The nested model through the smooth-refracted directions, rough transmittances in and out.
    if (parts.nested) {
        const Vec3 wi_in = refract(wi, true), wo_in = refract(wo, true);
        if (wi_in.z == 0 || wo_in.z == 0) return result;
        Spectrum f = nested_eval(*m_nested, ctx, si, wi_in, wo_in, measure);
        if (f.is_black()) return result;
        f *= absorption(si, wi_in, wo_in) *
             (m_transmittance.eval(wi.z, alpha) * m_transmittance.eval(wo.z, alpha));
        if (measure == Measure::SolidAngle) f *= m_inv_eta * m_inv_eta * wo.z / wo_in.z;
        result += f;
    }
    return result;
}

Float RoughCoating::pdf_model(const BSDFContext &ctx, const SurfaceInteraction &si, const Vec3 &wi,
                              const Vec3 &wo, Measure measure) const {
    const CoatingParts parts =
        coating_parts(ctx, BSDFFlags::GlossyReflection, m_coating_component, m_nested->flags());
    const MicrofacetDistribution distr = m_microfacet.at(si);
    Float p_spec = 1, p_nested = 1;
    if (parts.own && parts.nested) {
        p_spec = probability_specular(wi.z, distr.alpha_u());
        p_nested = 1 - p_spec;
    }
    Float result = 0;
    if (parts.own && measure == Measure::SolidAngle && wi.z > 0 && wo.z > 0) {
        const Vec3 H = normalize(wi + wo);
        const Float wo_h = dot(wo, H);
        if (wo_h > 0) result += distr.pdf(wi, H) / (4 * wo_h) * p_spec;
    }
    if (parts.nested) {
        const Vec3 wi_in = refract(wi, true), wo_in = refract(wo, true);
        if (wi_in.z == 0 || wo_in.z == 0) return result;
        Float pdf = nested_pdf(*m_nested, ctx, si, wi_in, wo_in, measure);
        if (measure == Measure::SolidAngle) pdf *= m_inv_eta * m_inv_eta * wo.z / wo_in.z;
        result += pdf * p_nested;
    }
    return result;
}

std::optional<BSDFSample> RoughCoating::sample_model(const BSDFContext &ctx,
                                                     const SurfaceInteraction &si, const Vec3 &wi,
                                                     Float u_lobe, const Vec2 &u) const {
    const CoatingParts parts =
        coating_parts(ctx, BSDFFlags::GlossyReflection, m_coating_component, m_nested->flags());
    if (!parts.own && !parts.nested) return std::nullopt;
    const MicrofacetDistribution distr = m_microfacet.at(si);

    bool choose_own = parts.own;
    if (parts.own && parts.nested) {
        const Float p_spec = probability_specular(wi.z, distr.alpha_u());
        if (u_lobe < p_spec) {
            u_lobe /= p_spec;
        } else {
            u_lobe = (u_lobe - p_spec) / (1 - p_spec);
            choose_own = false;
        }
    }

    BSDFSample s;
    if (choose_own) {
        // Mirror wi about a sampled microfacet normal (front side only).
        if (wi.z <= 0) return std::nullopt;
        const MicrofacetSample ms = distr.sample(wi, u);
        if (!(ms.pdf > 0)) return std::nullopt;
        s.wo = ms.m * (2 * dot(wi, ms.m)) - wi;
        if (s.wo.z <= 0) return std::nullopt;
        s.measure = Measure::SolidAngle;
        s.sampled_flags = BSDFFlags::GlossyReflection;
        s.sampled_component = m_coating_component;
        s.eta = 1;
    } else {
        const Vec3 wi_in = refract(wi, true);
        if (wi_in.z == 0) return std::nullopt;
        auto ns = nested_sample(*m_nested, ctx, si, wi_in, u_lobe, u);
        if (!ns) return std::nullopt;
        s = *ns;
        s.wo = refract(ns->wo, false);
        if (s.wo.z == 0) return std::nullopt;
    }
    // As Mitsuba: the mixture density and eval / pdf in the sampled lobe's measure.
    s.pdf = pdf_model(ctx, si, wi, s.wo, s.measure);
    if (!(s.pdf > 0)) return std::nullopt;
    s.weight = eval_model(ctx, si, wi, s.wo, s.measure) / s.pdf;
    return s;
}

} // namespace speculum
