#include "speculum/bsdf/ward.h"
#include "speculum/bsdf/phong.h"
#include "speculum/core/warp.h"

#include <fmt/format.h>

namespace speculum {

Ward::Ward(WardVariant variant, TexturePtr alpha_u, TexturePtr alpha_v, TexturePtr specular,
           TexturePtr diffuse, bool ensure_energy_conservation)
    : m_variant(variant), m_alpha_u(std::move(alpha_u)), m_alpha_v(std::move(alpha_v)),
      m_specular(std::move(specular)), m_diffuse(std::move(diffuse)) {
    if (ensure_energy_conservation) m_scale = pair_energy_scale(*m_specular, *m_diffuse, "ward");
    const Float s = m_specular->mean().luminance(), d = m_diffuse->mean().luminance();
    m_spec_weight = s + d > 0 ? s / (s + d) : 0.5;
    add_lobe(BSDFFlags::GlossyReflection,
             0.5 * (m_alpha_u->mean().average() + m_alpha_v->mean().average()));
    add_lobe(BSDFFlags::DiffuseReflection);
}

std::string Ward::to_string() const {
    const char *names[] = {"ward", "ward-duer", "balanced"};
    return fmt::format("ward ({}, alphaU {}, alphaV {})", names[int(m_variant)],
                       m_alpha_u->to_string(), m_alpha_v->to_string());
}

namespace {

/// exp(-tan^2(theta_h) (cos^2(phi_h) / au^2 + sin^2(phi_h) / av^2)) for an unnormalised half
/// vector h [Ward92, Eq. 5a].
Float ward_exp(const Vec3 &h, Float au, Float av) {
    const Float x = h.x / au, y = h.y / av;
    return std::exp(-(x * x + y * y) / (h.z * h.z));
}

} // namespace

Spectrum Ward::eval_model(const BSDFContext &ctx, const SurfaceInteraction &si, const Vec3 &wi,
                          const Vec3 &wo, Measure measure) const {
    if (measure != Measure::SolidAngle || wi.z <= 0 || wo.z <= 0) return {};
    Spectrum f;
    if (ctx.is_enabled(BSDFFlags::GlossyReflection, 0)) {
        const Vec3 h = wi + wo; // unnormalised half vector
        const Float au = m_alpha_u->eval(si).average(), av = m_alpha_v->eval(si).average();
        Float norm = 0;
        switch (m_variant) {
        case WardVariant::Ward: // 1 / (4 pi au av sqrt(cos_i cos_o)) [Ward92]
            norm = 1 / (4 * Pi * au * av * std::sqrt(wi.z * wo.z));
            break;
        case WardVariant::WardDuer: // 1 / (4 pi au av cos_i cos_o) [Duer06]
            norm = 1 / (4 * Pi * au * av * wi.z * wo.z);
            break;
        case WardVariant::Balanced: // (h.h) / (pi au av (h.n)^4), h unnormalised [Geisler10]
            norm = dot(h, h) / (Pi * au * av * sqr(h.z * h.z));
            break;
        }
        const Float spec = norm * ward_exp(h, au, av);
        // Mitsuba drops minute values, which keeps the density well-behaved far from the lobe.
        if (spec > 1e-10) f += m_specular->eval(si) * spec;
    }
    if (ctx.is_enabled(BSDFFlags::DiffuseReflection, 1)) f += m_diffuse->eval(si) * InvPi;
    return f * (m_scale * wo.z);
}

Float Ward::pdf_model(const BSDFContext &ctx, const SurfaceInteraction &si, const Vec3 &wi,
                      const Vec3 &wo, Measure measure) const {
    if (measure != Measure::SolidAngle || wi.z <= 0 || wo.z <= 0) return 0;
    const bool spec = ctx.is_enabled(BSDFFlags::GlossyReflection, 0);
    const bool diff = ctx.is_enabled(BSDFFlags::DiffuseReflection, 1);
    Float pdf_spec = 0, pdf_diff = 0;
    if (spec) {
        // p(h) = exp(...) / (pi au av cos^3 theta_h), and p(wo) = p(h) / (4 wo.h) [Walter05].
        const Vec3 h = normalize(wi + wo);
        const Float au = m_alpha_u->eval(si).average(), av = m_alpha_v->eval(si).average();
        pdf_spec = ward_exp(h, au, av) / (4 * Pi * au * av * dot(h, wi) * h.z * h.z * h.z);
    }
    if (diff) pdf_diff = warp::square_to_cosine_hemisphere_pdf(wo);
    if (spec && diff) return m_spec_weight * pdf_spec + (1 - m_spec_weight) * pdf_diff;
    return spec ? pdf_spec : pdf_diff;
}

std::optional<BSDFSample> Ward::sample_model(const BSDFContext &ctx, const SurfaceInteraction &si,
                                             const Vec3 &wi, Float u_lobe, const Vec2 &u) const {
    const bool spec = ctx.is_enabled(BSDFFlags::GlossyReflection, 0);
    const bool diff = ctx.is_enabled(BSDFFlags::DiffuseReflection, 1);
    if ((!spec && !diff) || wi.z <= 0) return std::nullopt;

    // --- Choose a lobe by the sampling weights, then sample it --------------------------------
    const bool choose_spec = spec && (!diff || u_lobe < m_spec_weight);
    BSDFSample s;
    if (choose_spec) {
        // Half vector: tan(phi_h) = (av / au) tan(2 pi u), and
        // tan^2(theta_h) = -log(1 - u') / (cos^2 phi_h / au^2 + sin^2 phi_h / av^2) [Walter05].
        const Float au = m_alpha_u->eval(si).average(), av = m_alpha_v->eval(si).average();
        const Float phi = std::atan2(av * std::sin(2 * Pi * u.y), au * std::cos(2 * Pi * u.y));
        const Float cp = std::cos(phi), sp = std::sin(phi);
        const Float tan2 = -std::log1p(-u.x) / (cp * cp / (au * au) + sp * sp / (av * av));
        const Float cos_t = 1 / std::sqrt(1 + tan2), sin_t = safe_sqrt(1 - cos_t * cos_t);
        const Vec3 h(sin_t * cp, sin_t * sp, cos_t);
        s.wo = h * (2 * dot(wi, h)) - wi;
        s.sampled_flags = BSDFFlags::GlossyReflection;
        s.sampled_component = 0;
        if (s.wo.z <= 0) return std::nullopt;
    } else {
        s.wo = warp::square_to_cosine_hemisphere(u);
        s.sampled_flags = BSDFFlags::DiffuseReflection;
        s.sampled_component = 1;
    }
    s.pdf = pdf_model(ctx, si, wi, s.wo, Measure::SolidAngle);
    if (!(s.pdf > 0)) return std::nullopt;
    s.weight = eval_model(ctx, si, wi, s.wo, Measure::SolidAngle) / s.pdf;
    return s;
}

} // namespace speculum
