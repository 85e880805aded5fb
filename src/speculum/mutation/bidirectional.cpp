// Veach's bidirectional mutation [Veach97, Sec. 11.4.1].
//
// Deletion: kd extended edges (the path padded with virtual vertices -1 and n) starting after a
// uniformly chosen x_l, with Veach's length probabilities. Addition: ka extended edges, ka from
// a two-tailed geometric distribution centred on kd; the ka - 1 new vertices are split into s'
// light-side vertices (a walk from x_l, or a fresh light subpath if l = -1) and t' camera-side
// ones (a walk from x_m, or a fresh camera subpath through a uniform film position if m = n),
// s' uniform over the allowed range, then connected deterministically. T(x -> y) sums over the
// splits that could have produced y (as Veach; Mitsuba 0.6 does the same in
// BidirectionalMutator::Q), each split's density being the product of the new vertices'
// densities under that strategy -- the BDPT strategy densities restricted to the new vertices.

#include "speculum/mutation/bidirectional.h"

#include "speculum/sampler/sampler.h"
#include "speculum/scene/scene.h"
#include "speculum/sensor/sensor.h"

#include <cmath>

namespace speculum {

namespace {

constexpr int UnboundedVertices = 64;

Float deletion_weight(int kd) {
    if (kd == 1) return 0.25;
    if (kd == 2) return 0.5;
    return std::ldexp(1.0, -kd);
}

/// Extends `sp` (sp.n >= 2, in sampling order) by `count` vertices: the walk of the
/// bidirectional core from the last vertex (BSDF or phase-function sampling, distances in media,
/// index-matched boundaries passed), without Russian roulette. The last new vertex may be the
/// environment if `env_last`.
bool extend(const Scene &scene, Sampler &rng, TransportMode mode, Subpath &sp, int count,
            bool env_last) {
    WalkSettings cfg;
    cfg.max_vertices = sp.n + count;
    cfg.rr_depth = 1 << 30;
    cfg.count_crossings = false; // exactly `count` vertices; Path::depth() is checked later
    const int want = sp.n + count;
    // The walk carries the throughput from the last kept vertex only to stop where it turns
    // black (a medium's sampling weight 0); without roulette its value matters nowhere else. A
    // kept vertex's stored beta may come from another mutation (a perturbation that retraced
    // it) or another path, so the walk starts from 1 instead of that stale field.
    sp.v[sp.n - 1].beta = Spectrum(1);
    if (continue_subpath(scene, rng, mode, cfg, sp) != want) return false;
    for (int i = want - count; i < want; ++i)
        if (sp.v[i].infinite && !(env_last && i + 1 == want)) return false;
    return true;
}

} // namespace

BidirectionalMutation::BidirectionalMutation(const MutatorSettings &s) : m_settings(s) {}

int BidirectionalMutation::min_vertices() const {
    // Without the direct component a path needs 3 edges (4 vertices); with media 2 edges and an
    // index-matched crossing are deep enough (the depth is checked on the proposal).
    if (!m_settings.exclude_direct) return 2;
    return m_settings.media ? 3 : 4;
}

int BidirectionalMutation::max_vertices() const {
    return m_settings.max_depth >= 0 ? m_settings.max_depth + 1 : UnboundedVertices;
}

// --- Discrete choices ---------------------------------------------------------------------------

void BidirectionalMutation::deletion_starts(int n, int kd, int &lo, int &hi) {
    // The kept light part ends before the sensor and the kept camera part starts after the
    // emitter: l <= n - 2, m = l + kd >= 1.
    lo = std::max(-1, 1 - kd);
    hi = std::min(n - kd, n - 2);
}

Float BidirectionalMutation::pdf_deletion(int n, int l, int kd) const {
    if (kd < 1 || kd > n + 1) return 0;
    int lo, hi;
    deletion_starts(n, kd, lo, hi);
    if (l < lo || l > hi) return 0;
    Float total = 0;
    for (int k = 1; k <= n + 1; ++k) total += deletion_weight(k);
    return deletion_weight(kd) / total / Float(hi - lo + 1);
}

Float BidirectionalMutation::pdf_addition(int n, int kd, int ka) const {
    const int ny_min = min_vertices();
    const int lo = std::max(1, ny_min - n + kd), hi = max_vertices() - n + kd;
    if (ka < lo || ka > hi) return 0;
    Float total = 0;
    for (int a = lo; a <= hi; ++a) total += std::ldexp(1.0, -std::abs(a - kd));
    return std::ldexp(1.0, -std::abs(ka - kd)) / total;
}

void BidirectionalMutation::split_range(int n, int l, int m, int added, int &lo, int &hi) const {
    lo = 0;
    hi = added;
    if (l == 0) hi = 0;                       // a kept emitter point is not extended
    if (m == n - 1) lo = added;               // nor a kept sensor point
    if (m == n) hi = std::min(hi, added - 1); // a new sensor point starts the camera side
    // Both endpoints kept: the reverse move could not re-add what this one deletes.
    if (l == 0 && m == n - 1) lo = hi + 1;
}

double BidirectionalMutation::transition_density(const Path &x, const Path &y, int l, int m) const {
    const int n = x.n, ny = y.n, kd = m - l, ka = ny - n + kd;
    if (ka < 1) return 0;
    const double p_choice = pdf_deletion(n, l, kd) * pdf_addition(n, kd, ka);
    if (!(p_choice > 0)) return 0;
    const int added = ka - 1;
    int lo, hi;
    split_range(n, l, m, added, lo, hi);
    if (lo > hi) return 0;
    const MisVertex *mis = y.densities();
    double sum = 0;
    for (int sp = lo; sp <= hi; ++sp) {
        const int j = l + 1 + sp; // light vertices of the strategy
        if (!y.strategy_valid(j)) continue;
        double p = 1;
        for (int i = l + 1; i <= l + added; ++i) p *= i < j ? mis[i].pdf_light : mis[i].pdf_camera;
        sum += p;
    }
    return p_choice * sum / double(hi - lo + 1);
}

// --- Proposal -----------------------------------------------------------------------------------

bool BidirectionalMutation::sample(const Scene &scene, Sampler &rng, const Path &x, Path &y,
                                   MutationRecord &rec) {
    const int n = x.n;
    if (n < 2) return false;

    // --- Deletion: length kd, then the start l --------------------------------------------
    Float total = 0;
    for (int k = 1; k <= n + 1; ++k) total += deletion_weight(k);
    Float u = rng.next_1d() * total;
    int kd = 1;
    for (; kd < n + 1; ++kd) {
        if (u < deletion_weight(kd)) break;
        u -= deletion_weight(kd);
    }
    int l_lo, l_hi;
    deletion_starts(n, kd, l_lo, l_hi);
    if (l_lo > l_hi) return false;
    const int starts = l_hi - l_lo + 1;
    const int l = l_lo + std::min(int(rng.next_1d() * starts), starts - 1);

    // --- Addition: length ka, then the split s' + t' = ka - 1 ------------------------------
    const int ny_min = min_vertices();
    const int ka_lo = std::max(1, ny_min - n + kd), ka_hi = max_vertices() - n + kd;
    if (ka_lo > ka_hi) return false;
    Float atotal = 0;
    for (int a = ka_lo; a <= ka_hi; ++a) atotal += std::ldexp(1.0, -std::abs(a - kd));
    u = rng.next_1d() * atotal;
    int ka = ka_lo;
    for (; ka < ka_hi; ++ka) {
        const Float w = std::ldexp(1.0, -std::abs(ka - kd));
        if (u < w) break;
        u -= w;
    }
    return sample_choice(scene, rng, x, y, rec, l, kd, ka);
}

bool BidirectionalMutation::sample_choice(const Scene &scene, Sampler &rng, const Path &x, Path &y,
                                          MutationRecord &rec, int l, int kd, int ka) {
    const int n = x.n, m = l + kd;
    if (!(pdf_deletion(n, l, kd) > 0) || !(pdf_addition(n, kd, ka) > 0)) return false;
    const int added = ka - 1, ny = n - kd + ka;
    int lo, hi;
    split_range(n, l, m, added, lo, hi);
    if (lo > hi) return false;
    const int s_new = lo + std::min(int(rng.next_1d() * (hi - lo + 1)), hi - lo);
    const int t_new = added - s_new;
    const int j = l + 1 + s_new; // light vertices of the generating strategy
    WalkSettings cfg;
    cfg.rr_depth = 1 << 30;
    cfg.count_crossings = false; // exact vertex counts; Path::depth() is checked on y

    // --- Light side -------------------------------------------------------------------------
    int light_first = 0; // index in m_light of the first new vertex
    if (s_new > 0) {
        if (l == -1) {
            cfg.max_vertices = s_new;
            if (light_subpath(scene, rng, cfg, m_light) != s_new) return false;
            light_first = 0;
        } else {
            m_light.reserve(s_new + 2);
            m_light.v[0] = x.x[l - 1];
            m_light.v[1] = x.x[l];
            m_light.n = 2;
            if (!extend(scene, rng, TransportMode::Importance, m_light, s_new, false)) return false;
            light_first = 2;
        }
    }

    // --- Camera side ------------------------------------------------------------------------
    int camera_first = 0;
    const bool env_ok = j == 0; // the camera walk ends on x_0 (possibly the environment)
    if (t_new > 0) {
        if (m == n) {
            const Vec2i size = scene.sensor().film().size();
            const Vec2 uf = rng.next_2d();
            cfg.max_vertices = t_new;
            if (camera_subpath(scene, rng, Vec2(uf.x * size.x, uf.y * size.y), cfg, m_camera) !=
                t_new)
                return false;
            camera_first = 0;
        } else {
            m_camera.reserve(t_new + 2);
            m_camera.v[0] = x.x[m + 1];
            m_camera.v[1] = x.x[m];
            m_camera.n = 2;
            if (!extend(scene, rng, TransportMode::Radiance, m_camera, t_new, env_ok)) return false;
            camera_first = 2;
        }
        for (int i = camera_first; i + 1 < m_camera.n; ++i)
            if (m_camera.v[i].infinite) return false;
        if (m_camera.v[m_camera.n - 1].infinite && !env_ok) return false;
    }

    // --- Assemble y: kept prefix, new light, new camera (reversed), kept suffix -------------
    if (int(m_scratch.size()) < ny) m_scratch.resize(ny);
    PathVertex *v = m_scratch.data();
    for (int i = 0; i <= l; ++i) v[i] = x.x[i];
    if (s_new > 0 && l >= 1) v[l] = m_light.v[1];
    for (int i = 0; i < s_new; ++i) v[l + 1 + i] = m_light.v[light_first + i];
    const int my = l + ka; // index of x_m in y
    for (int i = 0; i < t_new; ++i) v[my - 1 - i] = m_camera.v[camera_first + i];
    for (int i = m; i < n; ++i) v[my + (i - m)] = x.x[i];
    if (t_new > 0 && m <= n - 2) v[my] = m_camera.v[1];
    if (j >= 1) {
        v[j - 1].delta = false;
        v[j].delta = false;
        if (!v[j - 1].connectible() || !v[j].connectible()) return false;
    }

    // --- Validity: the generating strategy, the connection's visibility ----------------------
    if (!y.assign(scene, v, ny)) return false;
    if (!y.strategy_valid(j)) return false;
    // maxDepth counts index-matched crossings (as Mitsuba): deeper proposals have no
    // contribution.
    if (m_settings.max_depth >= 0 && y.depth() > m_settings.max_depth) return false;
    if (m_settings.exclude_direct && y.depth() <= 2) return false;
    if (m_settings.exclude_chains && specular_chain_path(y)) return false;
    if (j >= 1 && !path_visible(scene, y.x[j - 1], y.x[j])) return false;

    rec.l = l;
    rec.m = m;
    rec.added_light = s_new;
    rec.added_camera = t_new;
    rec.weight = Spectrum(1);
    return Q(scene, x, y, rec) > 0;
}

Float BidirectionalMutation::Q(const Scene &scene, const Path &source, const Path &proposal,
                               const MutationRecord &rec) const {
    // Each split's density is in the measure of its own strategy j, so each term is divided by
    // the contribution in that measure: Q = P(l, m, ka) / N sum_j prod_new p_j / lum(f_j)
    // (across refractions f_j depends on j; path.h).
    const int n = source.n, ny = proposal.n, l = rec.l, m = rec.m, kd = m - l, ka = ny - n + kd;
    if (ka < 1) return 0;
    const double p_choice = pdf_deletion(n, l, kd) * pdf_addition(n, kd, ka);
    if (!(p_choice > 0)) return 0;
    const int added = ka - 1;
    int lo, hi;
    split_range(n, l, m, added, lo, hi);
    if (lo > hi) return 0;
    const MisVertex *mis = proposal.densities();
    double sum = 0;
    for (int sp = lo; sp <= hi; ++sp) {
        const int j = l + 1 + sp;
        if (!proposal.strategy_valid(j)) continue;
        double p = 1;
        for (int i = l + 1; i <= l + added; ++i) p *= i < j ? mis[i].pdf_light : mis[i].pdf_camera;
        const double lum = proposal.contribution_in(scene, j).luminance();
        if (lum > 0) sum += p / lum;
    }
    const double q = p_choice * sum / double(hi - lo + 1);
    return std::isfinite(q) ? Float(q) : 0;
}

MutationRecord BidirectionalMutation::reverse(const Path &source, const Path &proposal,
                                              const MutationRecord &rec) const {
    MutationRecord r = rec;
    r.m = rec.l + (proposal.n - source.n) + (rec.m - rec.l);
    // The source's vertices between l and m are what the reverse move adds.
    const int removed = rec.m - rec.l - 1;
    r.added_light = std::min(removed, std::max(0, rec.added_light));
    r.added_camera = removed - r.added_light;
    return r;
}

} // namespace speculum
