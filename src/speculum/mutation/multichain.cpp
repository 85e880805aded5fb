// Veach's multi-chain perturbation [Veach97, Sec. 11.4.2.4] (see multichain.h for the one
// deviation).

#include "speculum/mutation/multichain.h"

#include "speculum/mutation/lens.h"
#include "speculum/sampler/sampler.h"
#include "speculum/scene/scene.h"
#include "speculum/sensor/sensor.h"

#include <cmath>

namespace speculum {

namespace {

/// The old outgoing direction at D vertex `d` of `from` (towards d - 1), carried into the
/// shading frame of vertex `to` (the same index of the new path). A medium vertex has no frame:
/// the world direction is kept (the base is then symmetric too).
Vec3 carried_direction(const Path &from, const PathVertex &to, int d) {
    const Vec3 w = edge_direction(from.x[d], from.x[d - 1]);
    if (to.kind == VertexKind::Medium || from.x[d].kind == VertexKind::Medium) return w;
    return normalize(to.si.to_world(from.x[d].si.to_local(w)));
}

} // namespace

bool MultiChainPerturbation::structure(const Path &x, std::vector<int> &chain, int &e) const {
    chain.clear();
    if (x.n < 4) return false;
    int d = first_diffuse_from_camera(x);
    if (d < 1 || !x.is_connectible(d) || !x.x[d - 1].delta) return false;
    // Walk towards the light: each D followed by S+ ends on the next D.
    while (d >= 1 && x.x[d - 1].delta) {
        chain.push_back(d);
        int k = d - 1;
        while (k >= 1 && x.x[k].delta) --k;
        if (k < 1 || !x.is_connectible(k)) return false; // reached the emitter through S+
        d = k;
    }
    e = d;
    return e >= 1 && x.is_connectible(e - 1);
}

Float MultiChainPerturbation::suitability(const Path &x) const {
    int e;
    return structure(x, m_chain, e) ? 1 : 0;
}

bool MultiChainPerturbation::sample(const Scene &scene, Sampler &rng, const Path &x, Path &y,
                                    MutationRecord &rec) {
    int e;
    if (!structure(x, m_chain, e)) return false;
    const int n = x.n;

    // --- The lens part: a film offset, retracing E S* D ----------------------------------------
    const Float r = m_sizes.film.sample(rng.next_1d());
    const Float phi = 2 * Pi * rng.next_1d();
    const Vec2 film = x.film_pos() + Vec2(r * std::cos(phi), r * std::sin(phi));
    if (int(m_scratch.size()) < n) m_scratch.resize(n);
    PathVertex *v = m_scratch.data();
    for (int i = 0; i < e; ++i) v[i] = x.x[i];
    if (!trace_camera_chain(scene, x, film, m_chain[0], v)) return false;

    // --- Each further D S+ D chain: perturb the carried direction, retrace ---------------------
    for (size_t k = 0; k < m_chain.size(); ++k) {
        const int d = m_chain[k];
        const int stop = k + 1 < m_chain.size() ? m_chain[k + 1] : e;
        const Vec3 base = carried_direction(x, v[d], d);
        const Float theta = m_sizes.chain_angle.sample(rng.next_1d());
        const Vec3 w = perturb_direction(base, theta, 2 * Pi * rng.next_1d());
        if (!trace_specular_chain(scene, x, v, d, -1, stop, w, TransportMode::Radiance))
            return false;
    }

    // --- Connect the last D to the kept light part ----------------------------------------------
    if (!y.assign(scene, v, n) || !y.strategy_valid(e)) return false;
    if (!depth_allowed(y, m_sizes.max_depth, m_sizes.exclude_direct, m_sizes.exclude_chains)) return false;
    if (!path_visible(scene, y.x[e - 1], y.x[e])) return false;
    rec.l = e - 1;
    rec.m = scene.sensor().delta_direction() ? n : n - 1; // an orthographic film point moves
    // Directions recomputed from the offset ray hits can leave the jump range: no move.
    return Q(scene, x, y, rec) > 0;
}

Float MultiChainPerturbation::Q(const Scene &scene, const Path &source, const Path &proposal,
                                const MutationRecord &) const {
    const int n = proposal.n;
    int e;
    if (source.n != n || !structure(proposal, m_chain2, e) || !proposal.strategy_valid(e)) return 0;
    if (!retraceable_edges(source, e, n - 1) || !retraceable_edges(proposal, e, n - 1)) return 0;
    const double lum = proposal.contribution_in(scene, e).luminance();
    if (!(lum > 0)) return 0;
    const Vec2 fd = proposal.film_pos() - source.film_pos();
    double t = m_sizes.film.pdf_plane(std::sqrt(fd.x * fd.x + fd.y * fd.y)) * m_sizes.film_area *
               camera_area_density(proposal);
    for (int d : m_chain2) {
        const Vec3 base = carried_direction(source, proposal.x[d], d);
        const Vec3 w = edge_direction(proposal.x[d], proposal.x[d - 1]);
        t *= m_sizes.chain_angle.pdf_sphere(angle_between(base, w)) *
             convert_to_area(1, proposal.x[d], proposal.x[d - 1]);
    }
    return std::isfinite(t) ? Float(t / lum) : 0;
}

} // namespace speculum
