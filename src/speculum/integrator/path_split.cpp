#include "speculum/integrator/path_split.h"
#include "speculum/mutation/manifold.h"
#include "speculum/pathspace/path.h"

namespace speculum {

HardPathRule::HardPathRule(const Scene &scene, const MutatorSettings &ms, bool near_specular) {
    if (!near_specular) return;
    // The chains' own manifold perturbation (make_mutator: 0 degrees means 1).
    m_manifold = std::make_unique<ManifoldPerturbation>(
        scene, ms.lambda, ms.avg_angle_change_surface > 0 ? ms.avg_angle_change_surface : 1,
        ms.avg_angle_change_medium > 0 ? ms.avg_angle_change_medium : 1, ms.specular_media);
}

HardPathRule::~HardPathRule() = default;

template <typename VertexAt, typename DiracAt>
HardPathRule::Class HardPathRule::hard(int n, VertexAt &&vertex, DiracAt &&dirac) const {
    // Whether the manifold perturbation may treat the connectible vertex v as specular.
    auto near_specular = [&](const PathVertex &v) {
        return m_manifold && m_manifold->nonspecular_prob_connectible(v, true) < 1;
    };
    bool glossy = false, smooth_interior = false;
    // The emitter lights x_1 directly and x_1 is connectible: next-event estimation (s = 1)
    // samples the path whatever the camera side is.
    const bool lit_directly = n >= 3 && !dirac(1) && vertex(1).connectible();
    for (int i = 1; i + 1 < n; ++i) {
        if (dirac(i)) continue;
        const PathVertex &v = vertex(i);
        if (!v.connectible()) continue;
        // A connectible interior vertex next to an interior Dirac vertex
        if (!lit_directly && ((i > 1 && dirac(i - 1)) || (i + 2 < n && dirac(i + 1))))
            return Class::Specular;
        (near_specular(v) ? glossy : smooth_interior) = true;
    }
    // ... or a glossy path that no connection of two smooth vertices samples: every edge has a
    // near-specular or Dirac end (the endpoints count as smooth), and some interior vertex is
    // smooth (E G .. G L, an emitter seen in glossy surfaces, is easy like its Dirac analogue).
    if (!glossy || !smooth_interior) return Class::Easy;
    auto smooth = [&](int i) {
        if (i == 0 || i == n - 1) return true;
        if (dirac(i)) return false;
        const PathVertex &v = vertex(i);
        return v.connectible() && !near_specular(v);
    };
    for (int j = 1; j < n; ++j)
        if (smooth(j - 1) && smooth(j)) return Class::Easy;
    return Class::Glossy;
}

bool HardPathRule::contains(const Path &x) const {
    return Class::Easy != hard(
        x.n, [&](int i) -> const PathVertex & { return x.x[i]; },
        [&](int i) { return x.x[i].delta; });
}

bool HardPathRule::vertices_hard(const PathVertex *v, int n) const {
    return Class::Easy != hard(
        n, [&](int i) -> const PathVertex & { return v[i]; }, [&](int i) { return v[i].delta; });
}

bool HardPathRule::record_hard(const BidirPathSampler::Workspace &ws,
                               const PathSampleRecord &rec) const {
    return record_class(ws, rec) != Class::Easy;
}

HardPathRule::Class HardPathRule::record_class(const BidirPathSampler::Workspace &ws,
                                               const PathSampleRecord &rec) const {
    if (is_sms_light_end_label(rec.s) || is_sms_interior_label(rec.s)) return Class::Specular;
    const int s = rec.s, t = rec.t, n = s + t;
    // The full path as connect() assembles it: y_0 .. y_{s-1}, z_{t-1} .. z_0; the connection
    // vertices y_{s-1}, z_{t-1} are not Dirac there. Fresh endpoints (s = 1, t = 1) are never
    // interior, so the stored subpath vertices stand for every interior vertex.
    auto vertex = [&](int i) -> const PathVertex & {
        return i < s ? ws.light.v[i] : ws.camera.v[n - 1 - i];
    };
    auto dirac = [&](int i) { return i != s - 1 && i != s && vertex(i).delta; };
    return hard(n, vertex, dirac);
}

} // namespace speculum
