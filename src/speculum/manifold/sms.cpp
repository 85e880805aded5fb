#include "speculum/manifold/sms.h"

#include "speculum/bsdf/bsdf.h"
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
                       ManifoldChain &chain) {
    // --- The first hit along d: an SMS-specular surface ------------------------------------
    const Float cos0 = std::abs(dot(d, x.n));
    const Ray ray(
        x.p, d, squared_norm(x.n) > 0 ? 2 * x.offset_eps / std::max(cos0, Float(1e-2)) : Float(0));
    SurfaceInteraction si;
    if (!intersect_precise(scene, ray, si) || !sms_specular(si.bsdf())) return false;
    ManifoldVertex s;
    if (!surface_vertex(si, s)) return false;

    // --- Its type from the sides of x and y, a specular scattering about the shading normal -
    const bool opposite = dot(s.n_g, x.p - s.p) * dot(s.n_g, y.p - s.p) < 0;
    const bool transmits = (s.bsdf->flags() & BSDFFlags::DeltaTransmission) != 0;
    const bool reflects = (s.bsdf->flags() & BSDFFlags::DeltaReflection) != 0;
    if (opposite ? !transmits : !reflects) return false;
    s.type = opposite ? VertexType::Refraction : VertexType::Reflection;
    s.m = Vec3(0, 0, 1);
    s.o = Vec2(0, 0);
    s.degenerate = true;
    Vec3 wo;
    if (offset_scatter(s, -d, wo) != ScatterResult::Ok) return false;
    wo = normalize(wo);

    // --- The endpoint: the scattered ray meets y's plane ahead --------------------------------
    const Float dn = dot(wo, y.n);
    if (!(std::abs(dn) > 1e-9)) return false;
    const Float t = dot(y.p - s.p, y.n) / dn;
    if (!(t > 0) || !std::isfinite(t)) return false;
    chain.clear();
    chain.push_back(pinned_position(x.p, x.n, x.offset_eps));
    chain.push_back(s);
    chain.push_back(movable(s.p + wo * t, y.n));
    return true;
}

WalkStatus sms_solve(ManifoldWalk &walk, const Scene &scene, const SmsStart &x, const Vec3 &d,
                     const SmsTarget &y, ManifoldChain &chain) {
    if (!sms_initial_chain(scene, x, d, y, chain)) return WalkStatus::Unsupported;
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
