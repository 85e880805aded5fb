#include "speculum/bsdf/bump.h"

#include <fmt/format.h>

namespace speculum {

// --- Evaluation in the perturbed frame ------------------------------------------------------

namespace {

/// Turns the wrapper's adjoint factor for si.sh_frame into the one for the perturbed frame:
/// (|wi'.z| |wo.z|) / (|wo'.z| |wi.z|), primes in the perturbed frame.
Float adjoint_ratio(const Vec3 &wi, const Vec3 &wo, const Vec3 &wi_p, const Vec3 &wo_p) {
    const Float den = std::abs(wo_p.z * wi.z);
    return den > 0 ? std::abs(wi_p.z * wo.z) / den : 0;
}

SurfaceInteraction with_frame(const SurfaceInteraction &si, const Frame &frame) {
    SurfaceInteraction p = si;
    p.sh_frame = frame;
    return p;
}

} // namespace

PerturbedFrameBSDF::PerturbedFrameBSDF(BSDFPtr nested) : m_nested(std::move(nested)) {
    for (auto &l : m_nested->lobes()) add_lobe(l.flags, l.roughness);
}

Spectrum PerturbedFrameBSDF::eval_model(const BSDFContext &ctx, const SurfaceInteraction &si,
                                        const Vec3 &wi, const Vec3 &wo, Measure m) const {
    const SurfaceInteraction ps = with_frame(si, perturbed_frame(si));
    const Vec3 wi_p = ps.to_local(si.to_world(wi)), wo_p = ps.to_local(si.to_world(wo));
    if (wo.z * wo_p.z <= 0) return {};
    Spectrum f = nested_eval(*m_nested, ctx, ps, wi_p, wo_p, m);
    if (ctx.mode == TransportMode::Importance && !f.is_black())
        f *= adjoint_ratio(wi, wo, wi_p, wo_p);
    return f;
}

Float PerturbedFrameBSDF::pdf_model(const BSDFContext &ctx, const SurfaceInteraction &si,
                                    const Vec3 &wi, const Vec3 &wo, Measure m) const {
    const SurfaceInteraction ps = with_frame(si, perturbed_frame(si));
    const Vec3 wi_p = ps.to_local(si.to_world(wi)), wo_p = ps.to_local(si.to_world(wo));
    if (wo.z * wo_p.z <= 0) return 0;
    // Densities in solid angle (and discrete probabilities) do not depend on the frame.
    return nested_pdf(*m_nested, ctx, ps, wi_p, wo_p, m);
}

std::optional<BSDFSample> PerturbedFrameBSDF::sample_model(const BSDFContext &ctx,
                                                           const SurfaceInteraction &si,
                                                           const Vec3 &wi, Float u_lobe,
                                                           const Vec2 &u) const {
    const SurfaceInteraction ps = with_frame(si, perturbed_frame(si));
    const Vec3 wi_p = ps.to_local(si.to_world(wi));
    auto s = nested_sample(*m_nested, ctx, ps, wi_p, u_lobe, u);
    if (!s) return s;
    const Vec3 wo_p = s->wo;
    s->wo = si.to_local(ps.to_world(wo_p));
    if (s->wo.z * wo_p.z <= 0) return std::nullopt;
    if (ctx.mode == TransportMode::Importance) s->weight *= adjoint_ratio(wi, s->wo, wi_p, wo_p);
    return s;
}

namespace {

/// Frame around `n` with s along dpdu (made orthogonal), then n flipped to the side of the
/// geometric normal (as Mitsuba, which flips n alone); falls back to `fallback` if n is
/// degenerate.
Frame frame_towards(Vec3 n, const SurfaceInteraction &si) {
    const Float len2 = squared_norm(n);
    if (!(len2 > 0) || !std::isfinite(len2)) return si.sh_frame;
    n = n / std::sqrt(len2);
    Frame f = Frame::from_normal_and_tangent(n, si.dpdu);
    if (dot(f.n, si.n_g) < 0) f.n = -f.n;
    return f;
}

} // namespace

// --- bumpmap --------------------------------------------------------------------------------

BumpMap::BumpMap(TexturePtr displacement, BSDFPtr nested, Float scale)
    : PerturbedFrameBSDF(std::move(nested)), m_displacement(std::move(displacement)),
      m_scale(scale) {}

std::string BumpMap::to_string() const {
    return fmt::format("bumpmap ({}, {})", m_displacement->to_string(), nested()->to_string());
}

Frame BumpMap::perturbed_frame(const SurfaceInteraction &si) const {
    // Displaced surface p + h n: dp'/du = dp/du + (dh/du) n (the n derivative is ignored); the
    // part of dp/du along n is dropped as well (Mitsuba's construction) [Blinn78].
    const Vec2 grad = m_displacement->eval_gradient(si) * m_scale;
    const Vec3 &n = si.sh_frame.n;
    const Vec3 dpdu = si.dpdu + n * (grad.x - dot(n, si.dpdu));
    const Vec3 dpdv = si.dpdv + n * (grad.y - dot(n, si.dpdv));
    return frame_towards(cross(dpdu, dpdv), si);
}

// --- normalmap ------------------------------------------------------------------------------

NormalMap::NormalMap(TexturePtr normals, BSDFPtr nested)
    : PerturbedFrameBSDF(std::move(nested)), m_normals(std::move(normals)) {}

std::string NormalMap::to_string() const {
    return fmt::format("normalmap ({}, {})", m_normals->to_string(), nested()->to_string());
}

Frame NormalMap::perturbed_frame(const SurfaceInteraction &si) const {
    const Spectrum v = m_normals->eval(si);
    const Vec3 n_local(2 * v.r - 1, 2 * v.g - 1, 2 * v.b - 1);
    return frame_towards(si.sh_frame.to_world(n_local), si);
}

} // namespace speculum
