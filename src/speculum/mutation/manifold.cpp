// The manifold perturbation [Jakob12, Sec. 5; MANIFOLD.md Sec. 1.6].

#include "speculum/mutation/manifold.h"

#include "speculum/core/frame.h"
#include "speculum/emitter/emitter.h"
#include "speculum/bsdf/bsdf.h"
#include "speculum/manifold/geometric.h"
#include "speculum/medium/medium.h"
#include "speculum/mutation/lens.h"
#include "speculum/sampler/sampler.h"
#include "speculum/scene/scene.h"
#include "speculum/sensor/sensor.h"

#include <algorithm>
#include <cmath>

namespace speculum {

namespace {

constexpr Float InvFourPi = 1 / (4 * Pi);
/// Tries of the record choice before giving up (Mitsuba).
constexpr int MaxRecordTries = 1000;
/// Quantile of the lobe width in P_ns (MTS_MANIFOLD_QUANTILE_SURFACE).
constexpr Float NonspecularQuantile = 0.9;
/// Quantile of the phase function's lobe width in P_ns (MTS_MANIFOLD_QUANTILE_MEDIUM).
constexpr Float NonspecularQuantileMedium = 0.5;
/// Sensor-side perturbation probability (Mitsuba's SENSOR_PROB).
constexpr Float SensorProb = 0.25;
/// Reversibility: the walk back must return the vertex next to x_c within this distance
/// relative to the scene scale (Mitsuba: Epsilon relative to the coordinates). Ten times the
/// walk's convergence tolerance.
constexpr Float ReversibleTolerance = 1e-4;

} // namespace

bool ManifoldPerturbation::chain_vertex(const Path &y, int i, const Vec3 &pred,
                                        manifold::ManifoldVertex &v) {
    using namespace manifold;
    const PathVertex &pv = y.x[i];
    if (pv.kind == VertexKind::Medium) return medium_vertex(pv.p, pred, v);
    if (pv.kind != VertexKind::Surface || !surface_vertex(pv.si, v)) return false;
    v.degenerate = y.is_specular(i); // false: glossy, treated as specular (offset manifold)
    return true;
}

namespace {

/// Area ratio dA(x_{from+step}) / dA(x_to) of the specular chain from (pinned) .. to (moving in
/// its tangent plane, geometric normal), first order [Jakob12, Sec. 4.2]. 0 on failure.
Float chain_area_ratio(const Path &y, int from, int to) {
    using namespace manifold;
    const int step = to > from ? 1 : -1;
    ManifoldChain chain;
    chain.reserve(size_t(std::abs(to - from)) + 1);
    chain.push_back(y.x[from].infinite
                        ? ManifoldPerturbation::direction_endpoint(y, from, from + step, 1)
                        : pinned_position(y.x[from].p));
    for (int i = from + step; i != to; i += step) {
        ManifoldVertex v;
        if (!ManifoldPerturbation::chain_vertex(y, i, chain.back().p, v)) return 0;
        chain.push_back(v);
    }
    // A medium vertex moves in the plane perpendicular to its incoming edge (MANIFOLD.md
    // Sec. 1.8, Mitsuba G(): "last.n = edge direction"): dV = dA_perp dl along that edge
    const Vec3 n_to = y.x[to].kind == VertexKind::Medium
                          ? normalize(y.x[to].p - y.x[to - step].p)
                          : y.x[to].n;
    chain.push_back(movable(y.x[to].p, n_to));
    if (!classify(chain)) return 0;
    std::vector<Mat2> Tp;
    if (!compute_tangents(chain, Tp)) return 0;
    const Float r = std::abs(Tp[1].det());
    return std::isfinite(r) ? r : 0;
}

/// The walk of the perturbation: Mitsuba's, plus an early stop of stalled walks once beta has
/// been halved to 1/32 (measured on water-caustic's wavy water surface, 22k walks: 36% fewer
/// walk iterations for 1% more failed walks; the walks that get there almost never converge
/// within the 20-iteration cap).
manifold::WalkOptions walk_options() {
    manifold::WalkOptions o;
    o.min_beta = 0.05;
    return o;
}

} // namespace

Float ManifoldPerturbation::medium_distance_rate(const Path &x, int b) const {
    const PathVertex &v = x.x[b];
    if (v.kind != VertexKind::Medium || !v.medium) return 0;
    Spectrum sigma_s, sigma_a;
    v.medium->coefficients(v.p, sigma_s, sigma_a);
    const Float rate = m_lambda * Float((sigma_s + sigma_a).average());
    return std::isfinite(rate) && rate > 0 ? rate : 0;
}

Float ManifoldPerturbation::sample_laplace(Float rate, Float u) {
    // Inverse CDF of (rate / 2) exp(-rate |d|)
    return u < Float(0.5) ? std::log(std::max(2 * u, Float(1e-300))) / rate
                          : -std::log(std::max(2 * (1 - u), Float(1e-300))) / rate;
}

Float ManifoldPerturbation::laplace_pdf(Float rate, Float d) {
    return rate > 0 ? Float(0.5) * rate * std::exp(-rate * std::abs(d)) : 0;
}

void ManifoldPerturbationStats::merge(const ManifoldPerturbationStats &o) {
    proposals += o.proposals;
    no_record += o.no_record;
    propagate_failed += o.propagate_failed;
    walks += o.walks;
    walk_failed += o.walk_failed;
    non_reversible += o.non_reversible;
    reconnect_failed += o.reconnect_failed;
    depth_rejected += o.depth_rejected;
    generated += o.generated;
    generated_importance += o.generated_importance;
    generated_radiance += o.generated_radiance;
    generated_media += o.generated_media;
    generated_infinite_end += o.generated_infinite_end;
    generated_supernode_glossy += o.generated_supernode_glossy;
    generated_specular_media += o.generated_specular_media;
}

// --- von Mises-Fisher ---------------------------------------------------------------------------

VonMisesFisher VonMisesFisher::for_peak(Float peak) {
    VonMisesFisher d;
    if (!(peak > InvFourPi) || !std::isfinite(peak)) return d;
    // peak(kappa) = kappa / (2 pi (1 - e^{-2 kappa})): solve h(kappa) = kappa - 2 pi peak
    // (1 - e^{-2 kappa}) = 0 for kappa > 0. h is convex with h(0) = 0, h'(0) = 1 - 4 pi peak < 0,
    // so Newton from kappa_0 = 2 pi peak (where h = 2 pi peak e^{-2 kappa_0} >= 0) decreases
    // monotonically to the positive root. For the usual peaks (lambda^2 p_w, kappa ~ 1e3..1e6)
    // e^{-2 kappa_0} underflows and kappa_0 is the root to double precision. (This is called
    // for every proposal and every Q: a bisection cost a quarter of MEPT's time.)
    const Float two_pi_peak = 2 * Pi * peak;
    Float k = two_pi_peak;
    for (int it = 0; it < 100; ++it) {
        const Float e = std::exp(-2 * k);
        const Float h = k + two_pi_peak * std::expm1(-2 * k);
        const Float dh = 1 - 2 * two_pi_peak * e;
        if (!(h > 0) || !(dh > 0)) break;
        const Float next = k - h / dh;
        if (!(next < k)) break;
        k = next;
        if (h < 1e-15 * k) break;
    }
    d.kappa = k;
    return d;
}

Float VonMisesFisher::eval(Float cos_theta) const {
    if (kappa == 0) return InvFourPi;
    return kappa / (2 * Pi * -std::expm1(-2 * kappa)) * std::exp(kappa * (cos_theta - 1));
}

Vec3 VonMisesFisher::sample(const Vec2 &u) const {
    const Float phi = 2 * Pi * u.y;
    Float ct;
    if (kappa == 0) {
        ct = 1 - 2 * u.x;
    } else {
        // Inverse CDF of cos theta: 1 + log(xi + (1 - xi) e^{-2 kappa}) / kappa, xi in (0, 1]
        const Float xi = 1 - u.x;
        ct = 1 + std::log(xi + (1 - xi) * std::exp(-2 * kappa)) / kappa;
    }
    ct = std::clamp(ct, Float(-1), Float(1));
    const Float st = std::sqrt(std::max(Float(0), 1 - ct * ct));
    return Vec3(st * std::cos(phi), st * std::sin(phi), ct);
}

// --- The mutator ---------------------------------------------------------------------------------

ManifoldPerturbation::ManifoldPerturbation(const Scene &scene, Float lambda,
                                           Float avg_angle_change_deg,
                                           Float avg_angle_change_medium_deg, bool specular_media)
    : m_lambda(lambda), m_theta_diff(avg_angle_change_deg * Pi / 180),
      m_theta_diff_medium(avg_angle_change_medium_deg * Pi / 180),
      m_specular_media(specular_media),
      m_walk(scene, walk_options()), m_lens_ok(!scene.sensor().is_pinhole()) {}

Float ManifoldPerturbation::suitability(const Path &x) const {
    if (x.n < 3) return 0;
    return !x.touches_media() || retraceable_edges(x, 0, x.n - 1) ? 1 : 0;
}

bool ManifoldPerturbation::chain_ends(const Path &x, int a, int step, int &b, int &c) {
    const int n = x.n;
    if (a < 0 || a >= n || x.is_specular(a) || x.x[a].infinite) return false;
    b = a + step;
    while (b >= 0 && b < n && x.is_specular(b)) b += step;
    // x_b moves on a surface: an interior vertex with a smooth part
    if (b < 1 || b > n - 2 || x.x[b].kind != VertexKind::Surface || !x.is_connectible(b))
        return false;
    c = b + step;
    while (c >= 0 && c < n && x.is_specular(c)) c += step;
    // x_c may be an emitter at infinity (a pinned-direction end, manifold_endpoints.cpp)
    return c >= 0 && c < n;
}

Float ManifoldPerturbation::direction_pdf(const Scene &scene, const Path &x, int a, int step) {
    const PathVertex &v = x.x[a], &next = x.x[a + step];
    const Vec3 wo = edge_direction(v, next);
    switch (v.kind) {
    case VertexKind::Surface: {
        const BSDF *bsdf = v.si.bsdf();
        if (!bsdf || a - step < 0 || a - step >= x.n) return 0;
        const Vec3 wi = edge_direction(v, x.x[a - step]);
        const TransportMode mode = step > 0 ? TransportMode::Importance : TransportMode::Radiance;
        return bsdf->pdf(BSDFContext{mode}, v.si, v.si.to_local(wi), v.si.to_local(wo),
                         Measure::SolidAngle);
    }
    case VertexKind::Medium: {
        // The phase function's sampling density (MANIFOLD.md Sec. 1.6 step 2)
        if (!v.medium || a - step < 0 || a - step >= x.n) return 0;
        return v.medium->phase().pdf(edge_direction(v, x.x[a - step]), wo);
    }
    case VertexKind::Emitter:
        return v.emitter ? v.emitter->pdf_ray_direction(v.position_sample(), wo) : 0;
    case VertexKind::Sensor: return scene.sensor().pdf_direction(v.p, wo);
    default: return 0;
    }
}

Float ManifoldPerturbation::direction_to_area(const Path &y, int a, int b) {
    const int step = b > a ? 1 : -1;
    if (b == a + step) return convert_to_area(1, y.x[a], y.x[b]);
    const Float ratio = chain_area_ratio(y, a, b);
    const PathVertex &v1 = y.x[a + step];
    const Vec3 d = v1.p - y.x[a].p;
    const Float d2 = squared_norm(d);
    if (!(ratio > 0) || !(d2 > 0)) return 0;
    // A medium x_{a+step} (treated as specular): the ratio is of its perpendicular area,
    // dA_perp = d^2 dw, no cosine
    const Float cos1 =
        v1.kind == VertexKind::Medium ? Float(1) : std::abs(dot(d / std::sqrt(d2), v1.n));
    const Float g = ratio * cos1 / d2;
    return std::isfinite(g) ? g : 0;
}

Spectrum ManifoldPerturbation::manifold_contribution(const Scene &scene, const Path &y, int k,
                                                     int lo, int hi) {
    if (k < 0) k = y.reference_strategy();
    if (hi < 0) hi = y.n - 1;
    if (k < 0 || !y.strategy_valid(k)) return {};
    Spectrum f = y.contribution_in(scene, k);
    // Each specular run u S+ w between consecutive non-specular vertices: f_k is a density in
    // the area of the run's first vertex in strategy k's sampling order; convert it to x_w
    // (light side, w < k) or x_u (camera side, u >= k)
    int u = 0;
    for (int w = 1; w < y.n; ++w) {
        if (y.is_specular(w)) continue;
        if (w - u >= 2 && u >= lo && w <= hi) {
            Float r = 0;
            if (w < k) r = chain_area_ratio(y, u, w);
            else if (u >= k)
                r = y.x[u].infinite ? chain_area_ratio(y, u, w) * infinite_camera_factor(y, u, w)
                                    : chain_area_ratio(y, w, u);
            if (!(r > 0)) return {};
            f *= r;
        }
        u = w;
    }
    return f;
}

bool ManifoldPerturbation::sample(const Scene &scene, Sampler &rng, const Path &x, Path &y,
                                  MutationRecord &rec) {
    const int n = x.n;
    if (n < 3) return false;
    // --- Choose a and the direction (Mitsuba sampleMutationRecord) -----------------------------
    int a = -1, step = 0, b, c;
    for (int tries = 0;; ++tries) {
        if (tries >= MaxRecordTries) {
            ++m_stats.proposals;
            ++m_stats.no_record;
            return false;
        }
        Float u = rng.next_1d();
        a = -1;
        if (x.is_connectible(n - 1)) {
            if (u < SensorProb) {
                a = n - 1;
                step = -1;
            } else {
                u = (u - SensorProb) / (1 - SensorProb);
            }
        }
        if (a < 0) {
            step = u < 0.5 ? 1 : -1;
            // a = -1 is the emitter "supernode" (a position perturbation of x_0), a = n the
            // sensor supernode (a lens position perturbation of x_{n-1}); Mitsuba draws a over
            // its k + 1 vertices, both supernodes included
            a = std::min(int(Float(n + 2) * rng.next_1d()), n + 1) - 1;
            if (a < 0) {
                if (step < 0 || !position_perturbable(x)) continue;
            } else if (a == n) {
                if (step > 0 || !lens_perturbable(scene, x)) continue;
            } else {
                // Never start at a vertex treated as specular (Mitsuba: a coin with P_ns(x_a))
                const Float p_ns = nonspecular_prob(x, a);
                if (!(p_ns > 0) || (p_ns < 1 && rng.next_1d() > p_ns)) continue;
            }
        }
        if (choose_chain(x, a, step, rng, b, c)) break;
    }
    ++m_stats.proposals;
    return sample_chain(scene, rng, x, a, b, c, step, y, rec);
}

Float ManifoldPerturbation::nonspecular_prob_surface(Float alpha, Float theta_diff) {
    if (!(alpha > 0)) return 0;
    if (std::isinf(alpha)) return 1;
    // Lobe width at the 0.9 quantile, as Mitsuba computes it (without the Beckmann square
    // root, MANIFOLD.md Sec. 1.7), against the cone widened by the mean half-vector change
    const Float theta_dom = std::atan(-std::log(1 - NonspecularQuantile) * alpha * alpha);
    const Float p = (1 - std::cos(theta_dom)) / (1 - std::cos(theta_dom + theta_diff));
    return std::clamp(p, Float(0), Float(1));
}

Float ManifoldPerturbation::medium_lobe_angle(Float g) {
    // The angle around the forward (g > 0) or backward (g < 0) direction holding the fraction
    // q of the Henyey-Greenstein phase function's mass: the inverse of its CDF in cos theta,
    //     cos theta_q = (1 + g^2 - ((1 - g^2) / (1 + g - 2 g q))^2) / (2 g),
    // written without the division by g (exact at g = 0: cos theta_q = 1 - 2q)
    const Float a = std::min(std::abs(g), Float(0.999999));
    const Float q = NonspecularQuantileMedium;
    const Float t0 = 1 + a, t1 = 1 + a * a, t2 = t0 - 2 * a * q;
    const Float c = (t0 * t0 - 2 * q * t0 * t1 + 2 * a * q * q * t1) / (t2 * t2);
    return std::acos(std::clamp(c, Float(-1), Float(1)));
}

Float ManifoldPerturbation::nonspecular_prob_medium(Float g, Float theta_diff) {
    // Mitsuba nonspecularProbMedium: an isotropic phase function is never treated as specular;
    // otherwise the HG lobe width at the 0.5 quantile against the cone widened by the mean
    // change of the scattering angle (the widened cone capped at pi)
    if (g == 0 || !std::isfinite(g)) return 1;
    const Float dom = medium_lobe_angle(g);
    const Float wide = std::min(Float(Pi), dom + std::max(theta_diff, Float(0)));
    const Float den = 1 - std::cos(wide);
    if (!(den > 0)) return 1;
    return std::clamp((1 - std::cos(dom)) / den, Float(0), Float(1));
}

Float ManifoldPerturbation::nonspecular_prob(const Path &x, int i) const {
    if (!x.is_connectible(i)) return 0;
    return nonspecular_prob_connectible(x.x[i], i > 0 && i + 1 < x.n);
}

Float ManifoldPerturbation::nonspecular_prob_connectible(const PathVertex &v, bool interior) const {
    if (v.kind == VertexKind::Medium && interior)
        return m_specular_media && v.medium
                   ? nonspecular_prob_medium(v.medium->phase().mean_cosine(), m_theta_diff_medium)
                   : 1;
    if (v.kind != VertexKind::Surface) return 1;
    const BSDF *bsdf = v.si.bsdf();
    if (!bsdf) return 1;
    // Mean over the smooth lobes: diffuse lobes count as alpha = infinity
    Float sum = 0;
    int count = 0;
    for (const BSDFLobe &l : bsdf->lobes()) {
        if (!(l.flags & BSDFFlags::Smooth)) continue;
        sum += (l.flags & BSDFFlags::Diffuse) ? Float(1)
                                              : nonspecular_prob_surface(l.roughness, m_theta_diff);
        ++count;
    }
    return count ? sum / Float(count) : 0;
}

bool ManifoldPerturbation::choose_chain(const Path &x, int a, int step, Sampler &rng, int &b,
                                        int &c) const {
    const int n = x.n;
    if (a == -1) {
        if (step != 1 || !position_perturbable(x)) return false;
    } else if (a == n) {
        const PathVertex &s = x.x[n - 1];
        if (step != -1 || !m_lens_ok || s.kind != VertexKind::Sensor || s.degenerate)
            return false;
    } else if (a < 0 || a >= n || !x.is_connectible(a) || x.x[a].infinite) {
        return false;
    }
    // The next vertex treated as non-specular, each with probability P_ns (Mitsuba
    // getSpecularChainEnd); random numbers only for glossy vertices (0 < P_ns < 1)
    auto chain_end = [&](int pos) {
        for (; pos >= 0 && pos < n; pos += step) {
            const Float p = nonspecular_prob(x, pos);
            if (p >= 1 || (p > 0 && rng.next_1d() <= p)) return pos;
        }
        return -1;
    };
    b = chain_end(a + step);
    if (a == -1) {
        // x_b = x_0 moves on the emitter
        if (b != 0) return false;
    } else if (a == n) {
        // x_b = x_{n-1} moves on the lens
        if (b != n - 1) return false;
    } else if (b < 1 || b > n - 2 ||
               (x.x[b].kind != VertexKind::Surface && x.x[b].kind != VertexKind::Medium)) {
        // x_b moves on a surface (an interior vertex with a smooth part) or in a medium
        return false;
    }
    c = chain_end(b + step);
    return c >= 0; // an emitter at infinity is a pinned-direction end
}

Float ManifoldPerturbation::treatment_prob(const Path &x, int a, int b, int c) const {
    const int step = c > a ? 1 : -1;
    Float p = 1;
    for (int i = a + step; i != c + step; i += step) {
        const Float ns = nonspecular_prob(x, i);
        p *= (i == b || i == c) ? ns : 1 - ns;
    }
    return p;
}

bool ManifoldPerturbation::walk_chain(const Scene &scene, const Path &x, int b, int c, int step,
                                      const Vec3 &pb_new, const Vec3 &nb_new, PathVertex *out) {
    using namespace manifold;
    ++m_stats.walks;
    // --- The walk plane: normal n1 + n2 projected perpendicular to x_b' - x_b (reversible) ------
    const Vec3 pb_old = x.x[b].p;
    Vec3 rel = pb_new - pb_old;
    const Float len = norm(rel);
    if (!(len > 0)) {
        ++m_stats.walk_failed;
        return false;
    }
    rel = rel / len;
    Vec3 n1 = x.x[b].n;
    Vec3 n2 = nb_new;
    if (x.x[b].kind == VertexKind::Medium) {
        // A medium vertex: the incident directions (from x_{b-step}) in x and the proposal
        // (MANIFOLD.md Sec. 1.6 step 4); the same pair in the reverse move
        n1 = normalize(pb_old - x.x[b - step].p);
        n2 = normalize(pb_new - out[b - step].p);
    }
    if (dot(n1, n2) < 0) n1 = -n1;
    Vec3 np = n1 + n2;
    np = np - rel * dot(rel, np);
    const Float nl = norm(np);
    if (!(nl > 0)) {
        ++m_stats.walk_failed;
        return false;
    }
    np = np / nl;

    // --- The source chain x_c (pinned) .. x_b (movable) ------------------------------------------
    const PathVertex &vc = x.x[c];
    ManifoldChain chain;
    chain.push_back(vc.infinite ? direction_endpoint(x, c, c - step, far_distance(scene))
                                : pinned_position(vc.p,
                                                  vc.kind == VertexKind::Surface ? vc.n : Vec3(),
                                                  vc.eps()));
    for (int i = c - step; i != b; i -= step) {
        // A medium vertex treated as specular keeps its offset in the frame of its direction to
        // the c side and its distance from there, as the walk's projection does (walk.h). The
        // re-trace below cannot start a medium vertex's segment at an emitter at infinity.
        ManifoldVertex v;
        if (!chain_vertex(x, i, chain.back().p, v) ||
            (v.type == VertexType::Medium && vc.infinite && i == c - step)) {
            ++m_stats.walk_failed;
            return false;
        }
        chain.push_back(v);
    }
    chain.push_back(movable(pb_old, np));
    if (!classify(chain)) {
        ++m_stats.walk_failed;
        return false;
    }
    store_offsets(chain);
    const Vec3 p0 = chain[1].p;

    // --- Walk to x_b', then back (reversibility) ---------------------------------------------------
    if (m_walk.move(chain, pb_new, np) != WalkStatus::Success) {
        ++m_stats.walk_failed;
        return false;
    }
    ManifoldChain back = chain;
    const Float tol = ReversibleTolerance * m_walk.scale();
    if (m_walk.move(back, pb_old, np) != WalkStatus::Success || norm(back[1].p - p0) > tol) {
        ++m_stats.non_reversible;
        return false;
    }

    // --- Re-trace the walked chain in the scene (Mitsuba `update`) -------------------------------
    int prev = c;
    for (size_t j = 1; j + 1 < chain.size(); ++j) {
        const int i = c - step * int(j);
        PathVertex v;
        bool hit;
        const bool medium = chain[j].type == VertexType::Medium;
        if (out[prev].infinite) {
            // From an emitter at infinity: along its direction from the walked proxy point
            hit = trace_vertex(scene, Ray(chain[0].p, out[prev].n), v);
        } else {
            // In media: crossing index-matched boundaries as the core's edges do (lens.h); a
            // medium vertex at its walked distance
            const Vec3 d = normalize(chain[j].p - out[prev].p);
            const Float dist = medium ? norm(chain[j].p - out[prev].p) : 0;
            hit = scene.has_media() ? retrace_vertex(scene, out[prev], d, x.x[i], dist, v)
                                    : trace_vertex(scene, out[prev], d, v);
        }
        if (!hit || v.kind != x.x[i].kind || (!medium && v.si.shape != chain[j].shape) ||
            norm(v.p - chain[j].p) > tol) {
            ++m_stats.reconnect_failed;
            return false;
        }
        v.delta = x.x[i].delta;
        v.component = x.x[i].component;
        v.sampled_flags = x.x[i].sampled_flags;
        out[i] = v;
        prev = i;
    }
    return true;
}

bool ManifoldPerturbation::sample_from(const Scene &scene, Sampler &rng, const Path &x, int a,
                                       int step, Path &y, MutationRecord &rec) {
    ++m_stats.proposals;
    int b, c;
    if (!choose_chain(x, a, step, rng, b, c)) return false;
    return sample_chain(scene, rng, x, a, b, c, step, y, rec);
}

bool ManifoldPerturbation::sample_chain(const Scene &scene, Sampler &rng, const Path &x, int a,
                                        int b, int c, int step, Path &y, MutationRecord &rec) {
    const int n = x.n;

    if (int(m_scratch.size()) < n) m_scratch.resize(n);
    for (int i = 0; i < n; ++i) m_scratch[i] = x.x[i];
    if (a < 0) {
        // --- The emitter supernode: a Gaussian position perturbation of x_b = x_0 ----------------
        if (!perturb_position(scene, rng, x, m_scratch[0])) {
            ++m_stats.propagate_failed;
            return false;
        }
    } else if (a == n) {
        // --- The sensor supernode: a Gaussian lens position perturbation of x_b = x_{n-1} -------
        if (!perturb_lens(scene, rng, x, m_scratch[n - 1])) {
            ++m_stats.propagate_failed;
            return false;
        }
    } else {
    // --- Perturb the direction at x_a (vMF around the old direction) -----------------------------
    const Float pw = std::max(InvFourPi, direction_pdf(scene, x, a, step));
    const VonMisesFisher vmf = VonMisesFisher::for_peak(pw * m_lambda * m_lambda);
    const Vec3 w_old = edge_direction(x.x[a], x.x[a + step]);
    const Vec3 w_new = normalize(Frame(w_old).to_world(vmf.sample(rng.next_2d())));

    // --- A medium x_b: the last segment's length perturbed (two-sided exponential) -------------
    Float dist_b = 0;
    if (x.x[b].kind == VertexKind::Medium) {
        const Float rate = medium_distance_rate(x, b);
        if (!(rate > 0)) {
            ++m_stats.propagate_failed;
            return false;
        }
        dist_b = norm(x.x[b].p - x.x[b - step].p) + sample_laplace(rate, rng.next_1d());
        if (!(dist_b > 0)) {
            ++m_stats.propagate_failed;
            return false;
        }
    }

    // --- Propagate through the specular vertices a+step .. b-step to x_b ------------------------
    const TransportMode mode = step > 0 ? TransportMode::Importance : TransportMode::Radiance;
    if (!propagate(scene, x, a, b, step, w_new, mode, dist_b)) {
        ++m_stats.propagate_failed;
        return false;
    }
    }

    // --- Re-solve x_b .. x_c, or connect directly ------------------------------------------------
    if (std::abs(c - b) > 1) {
        if (!walk_chain(scene, x, b, c, step, m_scratch[b].p, m_scratch[b].n, m_scratch.data()))
            return false;
    }
    if (!path_visible(scene, m_scratch[b], m_scratch[b + step])) {
        ++m_stats.reconnect_failed;
        return false;
    }

    // --- The proposal keeps the configuration ------------------------------------------------------
    if (!y.assign(scene, m_scratch.data(), n)) {
        ++m_stats.reconnect_failed;
        return false;
    }
    for (int i = 0; i < n; ++i)
        if (y.is_specular(i) != x.is_specular(i)) {
            ++m_stats.reconnect_failed;
            return false;
        }
    if (!depth_allowed(y, m_max_depth, m_exclude_direct, m_exclude_chains)) {
        ++m_stats.depth_rejected;
        return false;
    }
    y.x[n - 1].film_pos = y.film_pos();
    rec.l = std::min(a, c);
    rec.m = std::max(a, c);
    rec.added_light = b;
    rec.added_camera = step;
    // Q is not evaluated here: the chain evaluates Q(x -> y) next and treats a zero or
    // non-finite value as an invalid proposal (a third evaluation cost ~5% of MEPT's time).
    ++m_stats.generated;
    ++(step > 0 ? m_stats.generated_importance : m_stats.generated_radiance);
    bool media = false;
    for (int i = std::max(rec.l, 0); i <= std::min(rec.m, n - 1); ++i)
        media |= y.x[i].kind == VertexKind::Medium;
    m_stats.generated_media += media;
    if (x.x[c].infinite) ++m_stats.generated_infinite_end;
    if (supernode_with_offsets(x, a, b, c)) ++m_stats.generated_supernode_glossy;
    bool specular_media = false;
    for (int i = std::max(rec.l, 0) + 1; i < std::min(rec.m, n - 1); ++i)
        specular_media |= i != b && y.x[i].kind == VertexKind::Medium;
    m_stats.generated_specular_media += specular_media;
    return true;
}

bool ManifoldPerturbation::propagate(const Scene &scene, const Path &x, int a, int b, int step,
                                     Vec3 d, TransportMode mode, Float dist_b) {
    using namespace manifold;
    PathVertex *out = m_scratch.data();
    const bool media = scene.has_media();
    for (int i = a + step;; i += step) {
        PathVertex &v = out[i];
        if (media) {
            // Index-matched boundaries crossed without a vertex; a medium x_b at the perturbed
            // distance dist_b from x_{b-step} (lens.h retrace_vertex)
            const Float dist = i == b ? dist_b : norm(x.x[i].p - x.x[i - step].p);
            if (!retrace_vertex(scene, out[i - step], d, x.x[i], dist, v)) return false;
            if (v.kind == VertexKind::Medium) {
                v.component = -1;
                v.delta = false;
                if (i == b) return true;
                // A medium vertex treated as specular (Sec. 1.7): at its old distance from
                // its predecessor, scattering by the same angle in the frame of the new
                // incident direction (the direction-space offset; Mitsuba also jitters the
                // azimuth, which this deterministic propagation does not)
                if (x.x[i].kind != VertexKind::Medium || !scatter_medium(x, i, step, v, d))
                    return false;
                continue;
            }
            if (x.x[i].kind != VertexKind::Surface) return false;
        } else if (!trace_vertex(scene, out[i - step], d, v)) {
            return false;
        }
        const BSDF *bsdf = v.si.bsdf();
        // The same shape and BSDF (Mitsuba: "todo: this is perhaps a bit drastic")
        if (!bsdf || v.si.shape != x.x[i].si.shape || bsdf != x.x[i].si.bsdf()) return false;
        v.component = x.x[i].component;
        v.sampled_flags = x.x[i].sampled_flags;
        if (i == b) {
            if (!bsdf->has_smooth()) return false;
            v.delta = false;
            return true;
        }
        const Vec3 wi = -d;
        if (x.is_specular(i)) {
            // A Dirac vertex: the same delta component as in x
            if (!follow_delta_component(v, *bsdf, mode, d)) return false;
            continue;
        }
        // A glossy vertex treated as specular: keep its microfacet normal (offset) in the local
        // frame [Jakob12, Sec. 5; Mitsuba propagates with the stored half vector]
        ManifoldChain local(3);
        local[0] = pinned_position(x.x[i - step].p);
        if (!surface_vertex(x.x[i].si, local[1])) return false;
        local[2] = movable(x.x[i + step].p, Vec3(0, 0, 1));
        if (!classify(local)) return false;
        store_offsets(local);
        ManifoldVertex nv;
        if (!surface_vertex(v.si, nv)) return false;
        nv.type = local[1].type;
        nv.eta = local[1].eta;
        nv.m = local[1].m;
        Vec3 wo;
        if (offset_scatter(nv, wi, wo) != ScatterResult::Ok) return false;
        v.delta = false;
        d = wo;
    }
}

bool ManifoldPerturbation::scatter_medium(const Path &x, int i, int step, const PathVertex &v,
                                          Vec3 &d) const {
    using namespace manifold;
    // The offset m = (s . wo, t . wo, wi . wo) of x_i in x, the frame from the incident
    // direction towards x_{i-step}
    ManifoldChain local(3);
    local[0] = pinned_position(x.x[i - step].p);
    if (!medium_vertex(x.x[i].p, x.x[i - step].p, local[1])) return false;
    local[2] = movable(x.x[i + step].p, Vec3(0, 0, 1));
    store_offsets(local);
    // The same offset in the proposal's frame; a frame on the other branch of medium_frame is
    // refused as in the walk (constraint.h), which keeps the map smooth and its reverse the same
    ManifoldVertex nv;
    if (!medium_vertex(v.p, m_scratch[size_t(i - step)].p, nv) ||
        nv.frame_branch != local[1].frame_branch)
        return false;
    nv.m = local[1].m;
    Vec3 wo;
    if (offset_scatter(nv, -d, wo) != ScatterResult::Ok) return false;
    d = wo;
    return true;
}

bool ManifoldPerturbation::position_perturbable(const Path &x) {
    const PathVertex &e = x.x[0];
    return x.n >= 2 && e.kind == VertexKind::Emitter && e.emitter && !e.degenerate &&
           !e.infinite && !(e.emitter->flags() & EmitterFlags::DeltaPosition) &&
           squared_norm(e.n) > 0;
}

Float ManifoldPerturbation::position_sigma(const Path &x) const {
    const PathVertex &e = x.x[0];
    const Float pdf_a = e.emitter->pdf_ray_position(e.position_sample());
    if (!(pdf_a > 0) || !std::isfinite(pdf_a)) return 0;
    return 1 / std::sqrt(2 * Pi * pdf_a * m_lambda * m_lambda);
}

bool ManifoldPerturbation::perturb_position(const Scene &scene, Sampler &rng, const Path &x,
                                            PathVertex &out) const {
    const PathVertex &e = x.x[0];
    const Float sigma = position_sigma(x);
    if (!(sigma > 0)) return false;
    // 2D standard normal (Box-Muller) in the tangent plane of x_0, then back onto the emitter
    // along -n (Mitsuba PathVertex::perturbPosition)
    const Vec2 u = rng.next_2d();
    const Float r = std::sqrt(-2 * std::log(std::max(Float(1e-300), 1 - u.x)));
    const Float phi = 2 * Pi * u.y;
    const Frame f(e.n);
    const Vec3 q = e.p + f.s * (sigma * r * std::cos(phi)) + f.t * (sigma * r * std::sin(phi));
    const Float lift = std::max(Float(1e-6), 100 * e.eps());
    Ray ray(q + e.n * lift, -e.n);
    SurfaceInteraction si;
    if (!scene.intersect(ray, si) || si.emitter() != e.emitter) return false;
    out = PathVertex{};
    out.kind = VertexKind::Emitter;
    out.emitter = e.emitter;
    out.si = si;
    out.p = si.p;
    out.n = dot(si.n_g, e.n) < 0 ? -si.n_g : si.n_g;
    out.uv = si.uv;
    out.offset_eps = si.offset_eps;
    return true;
}

Float ManifoldPerturbation::position_density(const Scene &, const Path &source,
                                             const Path &proposal) const {
    if (!position_perturbable(source) || !position_perturbable(proposal)) return 0;
    const PathVertex &e = source.x[0], &e2 = proposal.x[0];
    const Float sigma = position_sigma(source);
    if (!(sigma > 0)) return 0;
    const Frame f(e.n);
    const Vec3 d = e2.p - e.p;
    const Float dx = dot(d, f.s), dy = dot(d, f.t);
    // Gaussian density in the tangent plane; the projection along -n maps plane area to
    // emitter area with |n . n'|
    const Float g = std::exp(-(dx * dx + dy * dy) / (2 * sigma * sigma)) / (2 * Pi * sigma * sigma);
    return g * std::abs(dot(e.n, e2.n));
}

bool ManifoldPerturbation::lens_perturbable(const Scene &scene, const Path &x) {
    if (x.n < 2) return false;
    const PathVertex &s = x.x[x.n - 1];
    const Sensor &sensor = scene.sensor();
    if (s.kind != VertexKind::Sensor || s.degenerate || sensor.is_pinhole() ||
        !(squared_norm(s.n) > 0))
        return false;
    const Float pdf_a = sensor.pdf_position(s.p);
    return pdf_a > 0 && std::isfinite(pdf_a);
}

namespace {
/// Whether p lies on the thin lens: the aperture disk of area 1 / pdf_position around the
/// camera origin, in the plane perpendicular to the camera axis.
bool on_lens(const Sensor &sensor, const Vec3 &p) {
    const Float pdf_a = sensor.pdf_position(p);
    const Vec3 d = p - sensor.to_world().point(Vec3(0, 0, 0));
    const Vec3 n = sensor.forward();
    const Float r2 = 1 / (Pi * pdf_a);
    const Float h = dot(d, n);
    return squared_norm(d) - h * h <= r2 && std::abs(h) <= 1e-6 * (1 + std::sqrt(r2));
}
} // namespace

Float ManifoldPerturbation::lens_sigma(const Scene &scene, const Path &x) const {
    const Float pdf_a = scene.sensor().pdf_position(x.x[x.n - 1].p);
    if (!(pdf_a > 0) || !std::isfinite(pdf_a)) return 0;
    return 1 / std::sqrt(2 * Pi * pdf_a * m_lambda * m_lambda);
}

bool ManifoldPerturbation::perturb_lens(const Scene &scene, Sampler &rng, const Path &x,
                                        PathVertex &out) const {
    const PathVertex &s = x.x[x.n - 1];
    const Float sigma = lens_sigma(scene, x);
    if (!(sigma > 0)) return false;
    // 2D standard normal (Box-Muller) in the lens plane (Mitsuba perturbPosition for a sensor
    // sample: the same Gaussian as for an emitter). The thin lens is a flat disk, so the
    // projection back onto it is the identity; a point outside the aperture fails the move.
    const Vec2 u = rng.next_2d();
    const Float r = std::sqrt(-2 * std::log(std::max(Float(1e-300), 1 - u.x)));
    const Float phi = 2 * Pi * u.y;
    const Frame f(s.n);
    const Vec3 q = s.p + f.s * (sigma * r * std::cos(phi)) + f.t * (sigma * r * std::sin(phi));
    if (!on_lens(scene.sensor(), q)) return false;
    out = s;
    out.p = q;
    return true;
}

Float ManifoldPerturbation::lens_density(const Scene &scene, const Path &source,
                                         const Path &proposal) const {
    if (!lens_perturbable(scene, source) || !lens_perturbable(scene, proposal)) return 0;
    const PathVertex &s = source.x[source.n - 1], &s2 = proposal.x[proposal.n - 1];
    if (!on_lens(scene.sensor(), s2.p)) return 0;
    const Float sigma = lens_sigma(scene, source);
    if (!(sigma > 0)) return 0;
    const Frame f(s.n);
    const Vec3 d = s2.p - s.p;
    const Float dx = dot(d, f.s), dy = dot(d, f.t);
    // Area density on the lens (the lens plane is the tangent plane: no projection factor)
    return std::exp(-(dx * dx + dy * dy) / (2 * sigma * sigma)) / (2 * Pi * sigma * sigma);
}

Float ManifoldPerturbation::offset_jacobian(const Path &y, int a, int b, int c) {
    using namespace manifold;
    const int step = c > a ? 1 : -1;
    int glossy = 0;
    bool media = false;
    for (int i = a + step; i != c; i += step) {
        glossy += !y.is_specular(i);
        media |= i != b && y.x[i].kind == VertexKind::Medium;
    }
    if (glossy <= 1) return 1; // only x_b: no offsets
    if (media) return offset_jacobian_media(y, a, b, c);
    ManifoldChain chain;
    // Emitter / sensor supernode (glossy vertices treated as specular between x_b and x_c): the
    // chain starts at x_b (manifold_endpoints.cpp)
    const bool supernode = a < 0 || a >= y.n;
    if (supernode) {
        if (!supernode_chain_start(y, b, chain)) return 0;
    } else {
        chain.push_back(pinned_position(y.x[a].p));
    }
    for (int i = (supernode ? b : a) + step; i != c; i += step) {
        ManifoldVertex v;
        if (y.x[i].kind != VertexKind::Surface || !surface_vertex(y.x[i].si, v)) return 0;
        v.degenerate = y.is_specular(i);
        chain.push_back(v);
    }
    chain.push_back(fixed_end_vertex(y, c, c - step));
    if (!classify(chain)) return 0;
    const Float det = offset_determinant(chain, supernode ? 1 : size_t(std::abs(b - a)));
    return std::isfinite(det) ? det : 0;
}

Float ManifoldPerturbation::offset_jacobian_media(const Path &y, int a, int b, int c) {
    using namespace manifold;
    const int step = c > a ? 1 : -1;
    // The proposal's parameters are x_b and, per vertex treated as specular, its offset and (a
    // medium vertex) its distance from the a side between a and b (the propagation) and from the
    // c side between b and c (the walk). With x_b fixed the two parts are independent, so the
    // Jacobian is the product of the two fixed-end chains' (manifold/geometric.h).
    auto part = [&](int from, ManifoldVertex first) -> Float {
        const int dir = b > from ? 1 : -1;
        ManifoldChain chain{first};
        for (int i = from + dir; i != b; i += dir) {
            ManifoldVertex v;
            if (!chain_vertex(y, i, chain.back().p, v)) return 0;
            chain.push_back(v);
        }
        chain.push_back(pinned_position(y.x[b].p));
        if (!classify(chain)) return 0;
        return offset_determinant_fixed_ends(chain);
    };
    Float det = 1;
    if (a >= 0 && a < y.n) det *= part(a, pinned_position(y.x[a].p));
    det *= part(c, fixed_end_vertex(y, c, c - step));
    return std::isfinite(det) ? det : 0;
}

Float ManifoldPerturbation::transition_density(const Scene &scene, const Path &source,
                                               const Path &proposal,
                                               const MutationRecord &rec) const {
    const int step = rec.added_camera, b = rec.added_light;
    const int a = step > 0 ? rec.l : rec.m;
    const int n = source.n;
    if (a == -1 && step == 1 && b == 0 && proposal.n == n) {
        const Float t = position_density(scene, source, proposal) *
                        treatment_prob(source, a, b, rec.m);
        return std::isfinite(t) ? t : 0;
    }
    if (a == n && step == -1 && b == n - 1 && proposal.n == n) {
        const Float t = lens_density(scene, source, proposal) *
                        treatment_prob(source, a, b, rec.l);
        return std::isfinite(t) ? t : 0;
    }
    if (proposal.n != n || (step != 1 && step != -1) || a < 0 || a >= n || b < 1 || b > n - 2)
        return 0;
    const Float pw = std::max(InvFourPi, direction_pdf(scene, source, a, step));
    const VonMisesFisher vmf = VonMisesFisher::for_peak(pw * m_lambda * m_lambda);
    const Vec3 w_old = edge_direction(source.x[a], source.x[a + step]);
    const Vec3 w_new = edge_direction(proposal.x[a], proposal.x[a + step]);
    const int c = step > 0 ? rec.m : rec.l;
    // The choice of which vertices of (a, c] are treated as specular (Sec. 1.7); 1 without
    // glossy vertices
    Float t = vmf.eval(dot(w_old, w_new)) * direction_to_area(proposal, a, b) *
              treatment_prob(source, a, b, c);
    if (source.x[b].kind == VertexKind::Medium) {
        // The length of the last segment: dV(x_b) = dA_perp dl, dw / dA_perp from
        // direction_to_area (the incoming edge as the normal), dl from the two-sided exponential
        if (proposal.x[b].kind != VertexKind::Medium) return 0;
        const Float l_old = norm(source.x[b].p - source.x[b - step].p);
        const Float l_new = norm(proposal.x[b].p - proposal.x[b - step].p);
        t *= laplace_pdf(medium_distance_rate(source, b), l_new - l_old);
    }
    return std::isfinite(t) ? t : 0;
}

Float ManifoldPerturbation::Q(const Scene &scene, const Path &source, const Path &proposal,
                              const MutationRecord &rec) const {
    const Float t = transition_density(scene, source, proposal, rec);
    if (!(t > 0)) return 0;
    // Both paths' changed edges are retraceable (no mask-like boundary: the move and its reverse
    // exist), as the other perturbations require (lens.h)
    const int lo = std::max(rec.l, 0), hi = std::min(rec.m, source.n - 1);
    if ((source.touches_media() || proposal.touches_media()) &&
        (!retraceable_edges(source, lo, hi) || !retraceable_edges(proposal, lo, hi)))
        return 0;
    // Runs outside [l, m] are the same in source and proposal: their factors cancel
    const int step = rec.added_camera;
    const int a = step > 0 ? rec.l : rec.m, c = step > 0 ? rec.m : rec.l;
    // f in the coordinates of the proposal, (x_b, offsets of the glossy vertices treated as
    // specular): f_M |d x_glossy / d(o, x_b)| (Mitsuba `SpecularManifold::det`)
    const double det = offset_jacobian(proposal, a, rec.added_light, c);
    const double lum =
        manifold_contribution(scene, proposal, -1, rec.l, rec.m).luminance() * det;
    if (!(lum > 0) || !std::isfinite(lum)) return 0;
    const double q = t / lum;
    return std::isfinite(q) ? Float(q) : 0;
}

} // namespace speculum
