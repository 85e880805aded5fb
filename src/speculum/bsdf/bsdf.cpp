#include "speculum/bsdf/bsdf.h"

namespace speculum {

Float BSDF::transport_factor(const BSDFContext &ctx, const SurfaceInteraction &si, const Vec3 &wi,
                             const Vec3 &wo) const {
    Float factor = 1;
    if (ctx.mode == TransportMode::Radiance) {
        // Radiance crossing an interface is scaled by (eta_i / eta_t)^2 [Veach97, Sec. 5.2].
        if (wi.z * wo.z < 0) {
            const Float e = eta();
            if (e != 1) {
                const Float eta_rel = wi.z > 0 ? e : 1 / e; // wo side over wi side
                factor /= eta_rel * eta_rel;
            }
        }
    } else {
        // Adjoint BSDF for shading normals [Veach97, Eq. 5.19].
        const Float wi_ng = dot(si.to_world(wi), si.n_g), wo_ng = dot(si.to_world(wo), si.n_g);
        const Float num = std::abs(wi.z * wo_ng), den = std::abs(wo.z * wi_ng);
        if (den == 0) return 0;
        factor *= num / den;
    }
    return factor;
}

Spectrum BSDF::eval(const BSDFContext &ctx, const SurfaceInteraction &si, const Vec3 &wi,
                    const Vec3 &wo, Measure measure) const {
    const Spectrum f = eval_model(ctx, si, wi, wo, measure);
    if (f.is_black()) return f;
    return f * transport_factor(ctx, si, wi, wo);
}

Float BSDF::pdf(const BSDFContext &ctx, const SurfaceInteraction &si, const Vec3 &wi,
                const Vec3 &wo, Measure measure) const {
    return pdf_model(ctx, si, wi, wo, measure);
}

std::optional<BSDFSample> BSDF::sample(const BSDFContext &ctx, const SurfaceInteraction &si,
                                       const Vec3 &wi, Float u_lobe, const Vec2 &u) const {
    auto s = sample_model(ctx, si, wi, u_lobe, u);
    if (!s) return s;
    s->weight *= transport_factor(ctx, si, wi, s->wo);
    if (s->weight.is_black()) return std::nullopt;
    return s;
}

} // namespace speculum
