// Veach's caustic perturbation [Veach97, Sec. 11.4.2.3].

#include "speculum/mutation/caustic.h"

#include "speculum/mutation/lens.h"
#include "speculum/sampler/sampler.h"
#include "speculum/scene/scene.h"

#include <cmath>

namespace speculum {

LogRadius CausticPerturbation::angle_range(const Path &x, int b) const {
    // Veach's heuristic [Veach97, p. 354]: an angle at x_b moves the point seen by the camera by
    // about the same number of pixels when scaled by the ratio of the camera edge's length to
    // the length of the light chain.
    Float chain = 0;
    for (int i = b; i + 2 < x.n; ++i) chain += norm(x.x[i + 1].p - x.x[i].p);
    const Float f = norm(x.x[x.n - 1].p - x.x[x.n - 2].p) / chain;
    return LogRadius{m_sizes.angle.r1 * f, m_sizes.angle.r2 * f};
}

int CausticPerturbation::chain_start(const Path &x) const {
    const int n = x.n;
    if (n < 4) return -1;
    if (!x.is_connectible(n - 2) || !x.x[n - 3].delta) return -1;
    // The move ends on a connection to the sensor: none to a Dirac-direction (orthographic) one.
    if (!x.is_connectible(n - 1)) return -1;
    int b = n - 3;
    while (b >= 0 && x.x[b].delta) --b;
    if (b < 0) return -1;
    if (b == 0) return x.x[0].infinite ? -1 : 0; // a direction at infinity is not perturbed
    return x.x[b].connectible() ? b : -1;
}

bool CausticPerturbation::sample(const Scene &scene, Sampler &rng, const Path &x, Path &y,
                                 MutationRecord &rec) {
    const int n = x.n, b = chain_start(x);
    if (b < 0) return false;

    // --- Perturb the direction leaving x_b ---------------------------------------------------
    const Vec3 w = edge_direction(x.x[b], x.x[b + 1]);
    const Float theta = angle_range(x, b).sample(rng.next_1d());
    const Float phi = 2 * Pi * rng.next_1d();
    const Vec3 w_new = perturb_direction(w, theta, phi);

    // --- Retrace (L|D) S+ D, connect to the camera ---------------------------------------------
    if (int(m_scratch.size()) < n) m_scratch.resize(n);
    for (int i = 0; i <= b; ++i) m_scratch[i] = x.x[i];
    m_scratch[n - 1] = x.x[n - 1];
    if (!trace_specular_chain(scene, x, m_scratch.data(), b, +1, n - 2, w_new,
                              TransportMode::Importance))
        return false;
    if (!y.assign(scene, m_scratch.data(), n) || !y.strategy_valid(n - 1)) return false;
    if (!depth_allowed(y, m_sizes.max_depth, m_sizes.exclude_direct, m_sizes.exclude_chains)) return false;
    if (!path_visible(scene, y.x[n - 2], y.x[n - 1])) return false;
    rec.l = b;
    rec.m = n - 1;
    // Directions recomputed from the offset ray hits can leave the jump range: no move.
    return Q(scene, x, y, rec) > 0;
}

Float CausticPerturbation::Q(const Scene &scene, const Path &source, const Path &proposal,
                             const MutationRecord &rec) const {
    const int b = rec.l, n = proposal.n;
    if (source.n != n || b < 0 || !proposal.strategy_valid(n - 1)) return 0;
    if (!retraceable_edges(source, b, n - 2) || !retraceable_edges(proposal, b, n - 2)) return 0;
    const double lum = proposal.contribution_in(scene, n - 1).luminance();
    if (!(lum > 0)) return 0;
    const Vec3 w0 = edge_direction(source.x[b], source.x[b + 1]);
    const Vec3 w1 = edge_direction(proposal.x[b], proposal.x[b + 1]);
    const double t = angle_range(source, b).pdf_sphere(angle_between(w0, w1)) *
                     convert_to_area(1, proposal.x[b], proposal.x[b + 1]);
    return std::isfinite(t) ? Float(t / lum) : 0;
}

} // namespace speculum
