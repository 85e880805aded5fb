#include "speculum/bsdf/phong.h"
#include "speculum/bsdf/fresnel.h"
#include "speculum/core/log.h"
#include "speculum/core/warp.h"

#include <fmt/format.h>

namespace speculum {

Float pair_energy_scale(const Texture &a, const Texture &b, const std::string &what) {
    if (!a.is_constant() || !b.is_constant()) return 1;
    const Float max_sum = (a.mean() + b.mean()).max_component();
    if (!(max_sum > 1)) return 1;
    const Float scale = 0.99 / max_sum;
    log_warn("{}: the reflectances sum to a channel-wise maximum of {} (> 1) and are scaled by {} "
             "to conserve energy (set ensureEnergyConservation=false to prevent this)",
             what, max_sum, scale);
    return scale;
}

Phong::Phong(TexturePtr exponent, TexturePtr specular, TexturePtr diffuse,
             bool ensure_energy_conservation)
    : m_exponent(std::move(exponent)), m_specular(std::move(specular)),
      m_diffuse(std::move(diffuse)) {
    if (ensure_energy_conservation) m_scale = pair_energy_scale(*m_specular, *m_diffuse, "phong");
    // Lobe choice in proportion to the mean luminances (Mitsuba's configure()).
    const Float s = m_specular->mean().luminance(), d = m_diffuse->mean().luminance();
    m_spec_weight = s + d > 0 ? s / (s + d) : 0.5;
    // Beckmann-equivalent roughness of the glossy lobe, sqrt(2 / (2 + n)) (Mitsuba's
    // getRoughness).
    add_lobe(BSDFFlags::GlossyReflection, std::sqrt(2 / (2 + m_exponent->mean().average())));
    add_lobe(BSDFFlags::DiffuseReflection);
}

std::string Phong::to_string() const {
    return fmt::format("phong (exponent {}, specular {}, diffuse {})", m_exponent->to_string(),
                       m_specular->to_string(), m_diffuse->to_string());
}

Spectrum Phong::eval_model(const BSDFContext &ctx, const SurfaceInteraction &si, const Vec3 &wi,
                           const Vec3 &wo, Measure measure) const {
    if (measure != Measure::SolidAngle || wi.z <= 0 || wo.z <= 0) return {};
    Spectrum f;
    if (ctx.is_enabled(BSDFFlags::GlossyReflection, 0)) {
        const Float cos_r = dot(wo, reflect_local(wi)), n = m_exponent->eval(si).average();
        if (cos_r > 0) f += m_specular->eval(si) * ((n + 2) * Inv2Pi * std::pow(cos_r, n));
    }
    if (ctx.is_enabled(BSDFFlags::DiffuseReflection, 1)) f += m_diffuse->eval(si) * InvPi;
    return f * (m_scale * wo.z);
}

Float Phong::pdf_model(const BSDFContext &ctx, const SurfaceInteraction &si, const Vec3 &wi,
                       const Vec3 &wo, Measure measure) const {
    if (measure != Measure::SolidAngle || wi.z <= 0 || wo.z <= 0) return 0;
    const bool spec = ctx.is_enabled(BSDFFlags::GlossyReflection, 0);
    const bool diff = ctx.is_enabled(BSDFFlags::DiffuseReflection, 1);
    Float pdf_spec = 0, pdf_diff = 0;
    if (spec) {
        // The sampled lobe (n + 1) / (2 pi) cos^n around the mirror direction; the part below
        // the horizon is not renormalised (those samples fail).
        const Float cos_r = dot(wo, reflect_local(wi)), n = m_exponent->eval(si).average();
        if (cos_r > 0) pdf_spec = (n + 1) * Inv2Pi * std::pow(cos_r, n);
    }
    if (diff) pdf_diff = warp::square_to_cosine_hemisphere_pdf(wo);
    if (spec && diff) return m_spec_weight * pdf_spec + (1 - m_spec_weight) * pdf_diff;
    return spec ? pdf_spec : pdf_diff;
}

std::optional<BSDFSample> Phong::sample_model(const BSDFContext &ctx, const SurfaceInteraction &si,
                                              const Vec3 &wi, Float u_lobe, const Vec2 &u) const {
    const bool spec = ctx.is_enabled(BSDFFlags::GlossyReflection, 0);
    const bool diff = ctx.is_enabled(BSDFFlags::DiffuseReflection, 1);
    if ((!spec && !diff) || wi.z <= 0) return std::nullopt;

    // --- Choose a lobe by the sampling weights, then sample it --------------------------------
    const bool choose_spec = spec && (!diff || u_lobe < m_spec_weight);
    BSDFSample s;
    if (choose_spec) {
        // cos(angle to the mirror direction) = u^(1 / (n + 1)) [Lafortune94].
        const Float n = m_exponent->eval(si).average();
        const Float cos_a = std::pow(u.y, 1 / (n + 1)), sin_a = safe_sqrt(1 - cos_a * cos_a);
        const Float phi = 2 * Pi * u.x;
        const Vec3 local(sin_a * std::cos(phi), sin_a * std::sin(phi), cos_a);
        s.wo = Frame(reflect_local(wi)).to_world(local);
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
