#include "speculum/bsdf/mask.h"

#include <fmt/format.h>

namespace speculum {

namespace {
/// Directions closer than this (1 - cosine) count as the pass-through direction [Mitsuba's
/// DeltaEpsilon].
constexpr Float DeltaEpsilon = 1e-4;
/// Largest double below one (reused sample numbers stay in [0, 1)).
constexpr Float OneMinusEpsilon = 0x1.fffffffffffffp-1;
bool is_pass_through(const Vec3 &wi, const Vec3 &wo) {
    return std::abs(1 + dot(wi, wo)) < DeltaEpsilon;
}
} // namespace

Mask::Mask(TexturePtr opacity, BSDFPtr nested)
    : m_opacity(std::move(opacity)), m_nested(std::move(nested)) {
    for (auto &l : m_nested->lobes()) add_lobe(l.flags, l.roughness);
    add_lobe(BSDFFlags::Null);
}

std::string Mask::to_string() const {
    return fmt::format("mask (opacity {}, {})", m_opacity->to_string(), m_nested->to_string());
}

bool Mask::null_enabled(const BSDFContext &ctx) const {
    return ctx.is_enabled(BSDFFlags::Null, null_component());
}

bool Mask::nested_enabled(const BSDFContext &ctx) const {
    return ctx.component < null_component();
}

Float Mask::null_compensation(const BSDFContext &ctx, const Vec3 &wi) const {
    const Float e = eta();
    if (ctx.mode != TransportMode::Radiance || e == 1) return 1;
    const Float eta_rel = wi.z > 0 ? e : 1 / e;
    return eta_rel * eta_rel;
}

Spectrum Mask::eval_model(const BSDFContext &ctx, const SurfaceInteraction &si, const Vec3 &wi,
                          const Vec3 &wo, Measure m) const {
    const Spectrum opacity = m_opacity->eval(si);
    Spectrum f;
    if (nested_enabled(ctx)) f = nested_eval(*m_nested, ctx, si, wi, wo, m) * opacity;
    if (m == Measure::Discrete && null_enabled(ctx) && is_pass_through(wi, wo))
        f += (Spectrum(1) - opacity) * null_compensation(ctx, wi);
    return f;
}

Float Mask::pdf_model(const BSDFContext &ctx, const SurfaceInteraction &si, const Vec3 &wi,
                      const Vec3 &wo, Measure m) const {
    const bool nested = nested_enabled(ctx), null = null_enabled(ctx);
    const Float prob = std::clamp(m_opacity->eval(si).luminance(), Float(0), Float(1));
    Float pdf = 0;
    if (nested) pdf = nested_pdf(*m_nested, ctx, si, wi, wo, m) * (null ? prob : 1);
    if (m == Measure::Discrete && null && is_pass_through(wi, wo)) pdf += nested ? 1 - prob : 1;
    return pdf;
}

std::optional<BSDFSample> Mask::sample_model(const BSDFContext &ctx, const SurfaceInteraction &si,
                                             const Vec3 &wi, Float u_lobe, const Vec2 &u) const {
    const bool nested = nested_enabled(ctx), null = null_enabled(ctx);
    const Spectrum opacity = m_opacity->eval(si);
    const Float prob =
        nested && null ? std::clamp(opacity.luminance(), Float(0), Float(1)) : (nested ? 1 : 0);

    // --- The nested BSDF, with probability `prob` --------------------------------------------
    if (nested && u_lobe < prob) {
        auto s = nested_sample(*m_nested, ctx, si, wi, std::min(u_lobe / prob, OneMinusEpsilon), u);
        if (!s) return s;
        s->weight *= opacity / prob;
        s->pdf *= prob;
        if (s->measure == Measure::Discrete && null && is_pass_through(wi, s->wo)) {
            // A nested delta lobe along -wi coincides with the pass-through lobe.
            const Spectrum f =
                s->weight * s->pdf + (Spectrum(1) - opacity) * null_compensation(ctx, wi);
            s->pdf += 1 - prob;
            s->weight = f / s->pdf;
        }
        return s;
    }
    if (!null) return std::nullopt;

    // --- Straight through, with probability 1 - prob ------------------------------------------
    BSDFSample s;
    s.wo = -wi;
    s.pdf = 1 - prob;
    if (!(s.pdf > 0)) return std::nullopt;
    Spectrum f = (Spectrum(1) - opacity) * null_compensation(ctx, wi);
    if (nested) {
        // A nested delta lobe along -wi (refraction at normal incidence) adds to it.
        f += nested_eval(*m_nested, ctx, si, wi, s.wo, Measure::Discrete) * opacity;
        s.pdf += nested_pdf(*m_nested, ctx, si, wi, s.wo, Measure::Discrete) * prob;
    }
    s.weight = f / s.pdf;
    s.measure = Measure::Discrete;
    s.sampled_flags = BSDFFlags::Null;
    s.sampled_component = null_component();
    s.eta = 1;
    return s;
}

} // namespace speculum
