// The distance perturbation of medium vertices (see distance.h) [Pauly, Kollig & Keller 2000].

#include "speculum/mutation/distance.h"

#include "speculum/mutation/lens.h"
#include "speculum/sampler/sampler.h"
#include "speculum/scene/scene.h"

#include <bit>
#include <cmath>

namespace speculum {

int DistancePerturbation::pivots(const Path &x, int i) {
    if (i < 1 || i + 1 >= x.n || x.x[i].kind != VertexKind::Medium) return 0;
    int mask = 0;
    for (int side = 0; side < 2; ++side) {
        const int p = side == 0 ? i - 1 : i + 1, o = 2 * i - p;
        if (x.x[p].infinite || x.x[o].infinite || !x.is_connectible(o)) continue;
        if (!x.strategy_valid(strategy(i, p))) continue;
        mask |= 1 << side;
    }
    return mask;
}

int DistancePerturbation::movable(const Path &x) {
    int count = 0;
    for (int i = 1; i + 1 < x.n; ++i) count += pivots(x, i) != 0;
    return count;
}

bool DistancePerturbation::sample(const Scene &scene, Sampler &rng, const Path &x, Path &y,
                                  MutationRecord &rec) {
    const int n = x.n, count = movable(x);
    if (count == 0) return false;

    // --- The medium vertex and its pivot ------------------------------------------------------
    int pick = std::min(int(rng.next_1d() * Float(count)), count - 1), i = 1;
    for (; i + 1 < n; ++i)
        if (pivots(x, i) != 0 && pick-- == 0) break;
    const int mask = pivots(x, i);
    int side = mask == 3 ? (rng.next_1d() < 0.5 ? 0 : 1) : (mask == 1 ? 0 : 1);
    const int p = side == 0 ? i - 1 : i + 1;

    // --- t' = t exp(+-r) along the kept direction ----------------------------------------------
    const Vec3 from_pivot = x.x[i].p - x.x[p].p;
    const Float t = norm(from_pivot);
    if (!(t > 0)) return false;
    const Float r = m_sizes.distance.sample(rng.next_1d());
    const Float s = rng.next_1d() < 0.5 ? -r : r;
    const Float t_new = t * std::exp(s);
    if (int(m_scratch.size()) < n) m_scratch.resize(n);
    for (int j = 0; j < n; ++j) m_scratch[j] = x.x[j];
    PathVertex &v = m_scratch[i];
    v.p = x.x[p].p + from_pivot * (t_new / t);

    // --- The medium the path reaches it in from the camera side (Path::update checks it) ---------
    const EdgeTransport et = edge_transport(scene, x.x[i + 1], v, TransportMode::Radiance);
    if (!et.open || !et.end_medium) return false;
    v.medium = et.end_medium;
    if (!y.assign(scene, m_scratch.data(), n)) return false;
    if (!depth_allowed(y, m_sizes.max_depth, m_sizes.exclude_direct, m_sizes.exclude_chains)) return false;
    rec.l = i - 1;
    rec.m = i + 1;
    rec.pivot = p;
    return Q(scene, x, y, rec) > 0;
}

Float DistancePerturbation::Q(const Scene &scene, const Path &source, const Path &proposal,
                              const MutationRecord &rec) const {
    const int n = proposal.n, i = rec.l + 1, p = rec.pivot;
    if (source.n != n || rec.m != i + 1 || (p != i - 1 && p != i + 1)) return 0;
    const int mask = pivots(source, i), bit = p < i ? 1 : 2;
    if (!(mask & bit) || proposal.x[i].kind != VertexKind::Medium) return 0;
    const int k = strategy(i, p);
    if (!proposal.strategy_valid(k)) return 0;
    const double lum = proposal.contribution_in(scene, k).luminance();
    if (!(lum > 0)) return 0;

    // --- p(t' | t) on the line, the measure of x_i, the discrete choices -----------------------
    const double t = norm(source.x[i].p - source.x[p].p);
    const double t_new = norm(proposal.x[i].p - proposal.x[p].p);
    if (!(t > 0) || !(t_new > 0)) return 0;
    const double p_line = m_sizes.distance.pdf(Float(std::abs(std::log(t_new / t)))) / (2 * t_new);
    const double measure = source.x[p].delta ? 1 : 1 / (t_new * t_new);
    const double choice = 1.0 / (double(movable(source)) * double(std::popcount(unsigned(mask))));
    const double q = p_line * measure * choice / lum;
    return std::isfinite(q) ? Float(q) : 0;
}

} // namespace speculum
