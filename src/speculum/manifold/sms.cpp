#include "speculum/manifold/sms.h"

#include "speculum/bsdf/bsdf.h"
#include "speculum/bsdf/fresnel.h"
#include "speculum/core/rng.h"
#include "speculum/scene/scene.h"

#include <cmath>

namespace speculum::manifold {

bool sms_specular(const BSDF *bsdf) {
    if (!bsdf || bsdf->lobes().empty()) return false;
    const uint32_t dirac = BSDFFlags::DeltaReflection | BSDFFlags::DeltaTransmission;
    if ((bsdf->flags() & ~dirac) != 0) return false;
    return !(bsdf->flags() & BSDFFlags::DeltaTransmission) || bsdf->eta() != 1;
}

bool sms_initial_chain(const Scene &scene, const SmsStart &x, const Vec3 &d, const SmsTarget &y,
                       ManifoldChain &chain, int k, PCG32 *rng) {
    if (k < 1 || (k > 1 && !rng)) return false;
    chain.clear();
    chain.push_back(pinned_position(x.p, x.n, x.offset_eps));
    Vec3 o = x.p, dir = d;
    Float eps = squared_norm(x.n) > 0
                    ? 2 * x.offset_eps / std::max(std::abs(dot(d, x.n)), Float(1e-2))
                    : Float(0);
    for (int i = 1; i <= k; ++i) {
        // --- The next hit along dir: an SMS-specular surface ---------------------------------
        SurfaceInteraction si;
        if (!intersect_precise(scene, Ray(o, dir, eps), si) || !sms_specular(si.bsdf()))
            return false;
        ManifoldVertex s;
        if (!surface_vertex(si, s)) return false;
        const bool transmits = (s.bsdf->flags() & BSDFFlags::DeltaTransmission) != 0;
        const bool reflects = (s.bsdf->flags() & BSDFFlags::DeltaReflection) != 0;
        bool refract;
        if (i == k) {
            // The last vertex: its type from the sides of the previous point and y
            refract = dot(s.n_g, o - s.p) * dot(s.n_g, y.p - s.p) < 0;
            if (refract ? !transmits : !reflects) return false;
        } else if (transmits && reflects) {
            // Before it: refraction with the Fresnel transmittance's probability (about the
            // shading normal), so that every type sequence has a positive probability.
            Float cos_t = 0;
            const Float F = fresnel_dielectric(dot(-dir, s.n), s.bsdf->eta(), cos_t);
            refract = Float(rng->next_double()) >= F;
        } else {
            refract = transmits;
        }
        s.type = refract ? VertexType::Refraction : VertexType::Reflection;
        s.m = Vec3(0, 0, 1);
        s.o = Vec2(0, 0);
        s.degenerate = true;
        Vec3 wo;
        if (offset_scatter(s, -dir, wo) != ScatterResult::Ok) return false;
        chain.push_back(s);
        o = s.p;
        dir = normalize(wo);
        eps = 2 * s.offset_eps / std::max(std::abs(dot(dir, s.n_g)), Float(1e-2));
    }

    // --- The endpoint: the last scattered ray meets y's plane ahead ---------------------------
    const Float dn = dot(dir, y.n);
    if (!(std::abs(dn) > 1e-9)) return false;
    const Float t = dot(y.p - o, y.n) / dn;
    if (!(t > 0) || !std::isfinite(t)) return false;
    chain.push_back(movable(o + dir * t, y.n));
    return true;
}

WalkStatus sms_solve(ManifoldWalk &walk, const Scene &scene, const SmsStart &x, const Vec3 &d,
                     const SmsTarget &y, ManifoldChain &chain, int k, PCG32 *rng) {
    if (!sms_initial_chain(scene, x, d, y, chain, k, rng)) return WalkStatus::Unsupported;
    return walk.move(chain, y.p, y.n);
}

bool same_solution(const ManifoldChain &a, const ManifoldChain &b, Float tol) {
    if (a.size() != b.size() || a.size() < 3) return false;
    for (size_t i = 1; i + 1 < a.size(); ++i)
        if (a[i].shape != b[i].shape || a[i].type != b[i].type ||
            !(squared_norm(a[i].p - b[i].p) < tol * tol))
            return false;
    return true;
}

} // namespace speculum::manifold
