#include "speculum/bsdf/roughdiffuse.h"
#include "speculum/core/warp.h"

#include <fmt/format.h>

namespace speculum {

RoughDiffuse::RoughDiffuse(TexturePtr reflectance, TexturePtr alpha, bool fast_approx)
    : m_reflectance(std::move(reflectance)), m_alpha(std::move(alpha)), m_fast_approx(fast_approx) {
    // Mitsuba reports an infinite roughness for this lobe: never a specular constraint.
    add_lobe(BSDFFlags::GlossyReflection, Infinity);
}

std::string RoughDiffuse::to_string() const {
    return fmt::format("roughdiffuse (reflectance {}, alpha {}{})", m_reflectance->to_string(),
                       m_alpha->to_string(), m_fast_approx ? ", fast approximation" : "");
}

Spectrum RoughDiffuse::eval_model(const BSDFContext &ctx, const SurfaceInteraction &si,
                                  const Vec3 &wi, const Vec3 &wo, Measure measure) const {
    if (measure != Measure::SolidAngle || !ctx.is_enabled(BSDFFlags::GlossyReflection, 0) ||
        wi.z <= 0 || wo.z <= 0)
        return {};
    return albedo_factor(si, wi, wo) * (InvPi * wo.z);
}

Spectrum RoughDiffuse::albedo_factor(const SurfaceInteraction &si, const Vec3 &wi,
                                     const Vec3 &wo) const {
    // --- Roughness: RMS slope to Oren–Nayar's slope-area deviation (Mitsuba's 1 / sqrt(2)) ----
    const Float sigma = m_alpha->eval(si).average() / std::sqrt(Float(2));
    const Float sigma2 = sigma * sigma;

    // --- Angles: alpha = max(theta_i, theta_o), beta = min, and cos(phi_o - phi_i) ----------
    const Float sin_i = safe_sqrt(1 - wi.z * wi.z), sin_o = safe_sqrt(1 - wo.z * wo.z);
    Float cos_phi = 0;
    if (sin_i > 1e-4 && sin_o > 1e-4)
        cos_phi = std::clamp((wi.x * wo.x + wi.y * wo.y) / (sin_i * sin_o), Float(-1), Float(1));
    const bool wi_higher = wi.z > wo.z; // theta_i < theta_o: alpha = theta_o, beta = theta_i
    const Float sin_alpha = wi_higher ? sin_o : sin_i, sin_beta = wi_higher ? sin_i : sin_o;
    const Float tan_beta = wi_higher ? sin_i / wi.z : sin_o / wo.z;
    const Spectrum rho = m_reflectance->eval(si);

    if (m_fast_approx) {
        // The qualitative model of [Oren94]: pi f / rho = A + B max(0, cos(phi_i - phi_o))
        // sin(alpha) tan(beta).
        const Float A = 1 - 0.5 * sigma2 / (sigma2 + 0.33);
        const Float B = 0.45 * sigma2 / (sigma2 + 0.09);
        return rho * (A + B * std::max(cos_phi, Float(0)) * sin_alpha * tan_beta);
    }

    // --- Full model: direct term (C1..C3) and the interreflection term (C4) of [Oren94] ------
    const Float theta_i = std::acos(std::clamp(wi.z, Float(-1), Float(1)));
    const Float theta_o = std::acos(std::clamp(wo.z, Float(-1), Float(1)));
    const Float alpha = std::max(theta_i, theta_o), beta = std::min(theta_i, theta_o);
    const Float t = sigma2 / (sigma2 + 0.09);
    const Float t2 = (4 * InvPi * InvPi) * alpha * beta; // (2 alpha / pi)(2 beta / pi)
    const Float t3 = 2 * beta * InvPi;
    const Float C1 = 1 - 0.5 * sigma2 / (sigma2 + 0.33);
    Float C2 = 0.45 * t;
    C2 *= cos_phi > 0 ? sin_alpha : sin_alpha - t3 * t3 * t3;
    const Float C3 = 0.125 * t * t2 * t2;
    const Float C4 = 0.17 * sigma2 / (sigma2 + 0.13);
    // tan((alpha + beta) / 2) from the sines (half-angle formula).
    const Float tan_half = (sin_alpha + sin_beta) / (safe_sqrt(1 - sin_alpha * sin_alpha) +
                                                     safe_sqrt(1 - sin_beta * sin_beta));
    const Spectrum single =
        rho * (C1 + cos_phi * C2 * tan_beta + (1 - std::abs(cos_phi)) * C3 * tan_half);
    const Spectrum multiple = rho * rho * (C4 * (1 - cos_phi * t3 * t3));
    return single + multiple;
}

Float RoughDiffuse::pdf_model(const BSDFContext &ctx, const SurfaceInteraction &, const Vec3 &wi,
                              const Vec3 &wo, Measure measure) const {
    if (measure != Measure::SolidAngle || !ctx.is_enabled(BSDFFlags::GlossyReflection, 0) ||
        wi.z <= 0 || wo.z <= 0)
        return 0;
    return warp::square_to_cosine_hemisphere_pdf(wo);
}

std::optional<BSDFSample> RoughDiffuse::sample_model(const BSDFContext &ctx,
                                                     const SurfaceInteraction &si, const Vec3 &wi,
                                                     Float, const Vec2 &u) const {
    if (!ctx.is_enabled(BSDFFlags::GlossyReflection, 0) || wi.z <= 0) return std::nullopt;
    BSDFSample s;
    s.wo = warp::square_to_cosine_hemisphere(u);
    s.pdf = warp::square_to_cosine_hemisphere_pdf(s.wo);
    if (!(s.pdf > 0)) return std::nullopt;
    s.weight = albedo_factor(si, wi, s.wo); // f |cos| / pdf: the cosine and 1 / pi cancel
    s.sampled_flags = BSDFFlags::GlossyReflection;
    s.sampled_component = 0;
    return s;
}

} // namespace speculum
