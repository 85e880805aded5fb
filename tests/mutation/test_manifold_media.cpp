// The manifold perturbation on paths through participating media (issue 7; mutation/manifold.h,
// MANIFOLD.md Sec. 1.6, 1.8):
// - detailed balance numerically: for BDPT paths x of the media scenes of support/agreement.h
//   (null-bounded isotropic, HG and heterogeneous fog, a volumetric caustic behind a glass
//   sphere, HG fog inside a dielectric sphere) and the manifold proposals y, Q(y -> x) / Q(x -> y)
//   equals T(y -> x) f(y) / (T(x -> y) f(x)) with T and f written out here: the vMF density with
//   its peak from the phase function / BSDF / sensor density, dw -> dA at a surface x_b or dw ->
//   dA_perp at a medium x_b (1 / l^2 for a direct edge, the library's generalized G with the
//   incoming edge as the normal through a specular chain), the distance density (sigma / 2)
//   exp(-sigma |dl|), sigma = lambda mean sigma_t(x_b), and f = f_k from contribution_media (vertex
//   and medium densities recomputed, transmittance on every edge) with each specular run converted
//   to the area (perpendicular area at a medium vertex) of its end vertex;
// - exact reversibility: the reverse move from y with the random numbers that map y's direction
//   and length back onto x's returns x;
// - proposal histograms of a medium x_b' (a direct edge from the sensor or from a medium vertex
//   x_a): counts over cells of (direction, length) against the mass T (Q's density) gives them.

#include "mutation_support.h"

#include "speculum/bsdf/bsdf.h"
#include "speculum/core/frame.h"
#include "speculum/emitter/emitter.h"
#include "speculum/manifold/geometric.h"
#include "speculum/medium/medium.h"
#include "speculum/mutation/manifold.h"
#include "speculum/sensor/sensor.h"
#include "support/agreement.h"
#include "support/chi2.h"
#include "support/fixed_sampler.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>

using namespace speculum;
using namespace speculum::test;

namespace {

constexpr double Lambda = 50;

/// The walk's scene scale (largest absolute bounds coordinate, at least 1e-3).
double scene_scale(const Scene &scene) {
    const Bounds3 &b = scene.bounds();
    double s = 1e-3;
    for (int i = 0; i < 3; ++i)
        s = std::max({s, std::abs(double(b.min[i])), std::abs(double(b.max[i]))});
    return s;
}

std::unique_ptr<Scene> media_scene(SceneFn fn) {
    return load(fn(integrator_block("bdpt", 7), 32, 32));
}

/// Phase function density written out: isotropic 1 / (4 pi), Henyey-Greenstein
/// (1 - g^2) / (4 pi (1 + g^2 + 2 g wi.wo)^1.5) (wi towards the previous vertex).
double phase_density(const Medium &m, const Vec3 &wi, const Vec3 &wo) {
    if (const auto *hg = dynamic_cast<const HGPhase *>(&m.phase())) {
        const double g = hg->g();
        return (1 - g * g) / (4 * M_PI * std::pow(1 + g * g + 2 * g * dot(wi, wo), 1.5));
    }
    return 1 / (4 * M_PI);
}

/// Sampling density (solid angle) of the direction leaving x_a towards x_{a+step}.
double leaving_density(const Scene &scene, const Path &x, int a, int step) {
    const PathVertex &v = x.x[a];
    const Vec3 wo = normalize(x.x[a + step].p - v.p);
    if (v.kind == VertexKind::Sensor) return scene.sensor().pdf_direction(v.p, wo);
    if (v.kind == VertexKind::Emitter) return v.emitter->pdf_ray_direction(v.position_sample(), wo);
    const Vec3 wi = normalize(x.x[a - step].p - v.p);
    if (v.kind == VertexKind::Medium) return phase_density(*v.medium, wi, wo);
    const BSDFContext ctx{step > 0 ? TransportMode::Importance : TransportMode::Radiance};
    return v.si.bsdf()->pdf(ctx, v.si, v.si.to_local(wi), v.si.to_local(wo), Measure::SolidAngle);
}

/// Mean sigma_t at a medium vertex (1/length).
double mean_sigma_t(const PathVertex &v) {
    Spectrum s, a;
    v.medium->coefficients(v.p, s, a);
    return (s + a).average();
}

/// The generalized G from the pinned x_from (no cosine there) through the specular vertices of
/// y to x_to, whose "normal" is its geometric normal, or its incoming edge at a medium vertex.
double chain_G(const Path &y, int from, int to) {
    using namespace manifold;
    const int step = to > from ? 1 : -1;
    ManifoldChain chain;
    chain.push_back(pinned_position(y.x[from].p));
    for (int i = from + step; i != to; i += step) {
        ManifoldVertex v;
        if (!surface_vertex(y.x[i].si, v)) return 0;
        chain.push_back(v);
    }
    const Vec3 n =
        y.x[to].kind == VertexKind::Medium ? normalize(y.x[to].p - y.x[to - step].p) : y.x[to].n;
    chain.push_back(movable(y.x[to].p, n));
    if (!classify(chain)) return 0;
    return generalized_G(chain, n);
}

/// T(x -> y) for the move (a, step) with non-specular b: vMF x (dw -> dA or dA_perp at y_b) x
/// the distance density at a medium x_b.
double T_written(const Scene &scene, const Path &x, const Path &y, int a, int b, int step) {
    const double pw = std::max(1 / (4 * M_PI), leaving_density(scene, x, a, step));
    const VonMisesFisher vmf = VonMisesFisher::for_peak(Float(pw * Lambda * Lambda));
    const Vec3 w0 = normalize(x.x[a + step].p - x.x[a].p);
    const Vec3 w1 = normalize(y.x[a + step].p - y.x[a].p);
    const bool medium = y.x[b].kind == VertexKind::Medium;
    double geo;
    if (b == a + step) {
        const Vec3 d = y.x[b].p - y.x[a].p;
        geo = (medium ? 1.0 : std::abs(dot(y.x[b].n, normalize(d)))) / squared_norm(d);
    } else {
        geo = chain_G(y, a, b);
    }
    double t = vmf.eval(dot(w0, w1)) * geo;
    if (medium) {
        const double sigma = Lambda * mean_sigma_t(x.x[b]);
        const double dl = norm(y.x[b].p - y.x[b - step].p) - norm(x.x[b].p - x.x[b - step].p);
        t *= 0.5 * sigma * std::exp(-sigma * std::abs(dl));
    }
    return t;
}

/// f in the manifold measure: f_k of the reference strategy with each specular run u S+ w
/// converted from the area of its first vertex in strategy k's order to the (perpendicular)
/// area of its end: dA(x_{from+-1}) / dA(x_to) = G d^2 / |cos| at x_{from+-1}.
double f_written(const Scene &scene, const Path &y) {
    const int k = y.reference_strategy();
    double f = contribution_media(scene, y, k);
    int u = 0;
    for (int w = 1; w < y.n; ++w) {
        if (y.is_specular(w)) continue;
        if (w - u >= 2) {
            const int from = w < k ? u : w, to = w < k ? w : u;
            if (!(w < k) && !(u >= k)) return 0;
            const int s1 = from + (to > from ? 1 : -1);
            const Vec3 d = y.x[s1].p - y.x[from].p;
            f *= chain_G(y, from, to) * squared_norm(d) / std::abs(dot(y.x[s1].n, normalize(d)));
        }
        u = w;
    }
    return f;
}

/// The random numbers with which sample_from(y, a, step) proposes x's direction at x_a and
/// (medium x_b) x's last segment length: the inverse vMF and two-sided exponential CDFs.
std::vector<Float> reverse_numbers(const Scene &scene, const Path &x, const Path &y, int a, int b,
                                   int step) {
    const double pw = std::max(1 / (4 * M_PI), leaving_density(scene, y, a, step));
    const double kappa = VonMisesFisher::for_peak(Float(pw * Lambda * Lambda)).kappa;
    const Vec3 wy = normalize(y.x[a + step].p - y.x[a].p);
    const Vec3 l = Frame(wy).to_local(normalize(x.x[a + step].p - x.x[a].p));
    const double e = std::exp(-2 * kappa);
    const double xi = kappa > 0 ? (std::exp(kappa * (l.z - 1)) - e) / (1 - e) : (1 + l.z) / 2;
    double phi = std::atan2(double(l.y), double(l.x)) / (2 * M_PI);
    if (phi < 0) phi += 1;
    std::vector<Float> u{Float(1 - xi), Float(phi), 0.5};
    if (y.x[b].kind == VertexKind::Medium) {
        const double sigma = Lambda * mean_sigma_t(y.x[b]);
        const double dl = norm(x.x[b].p - x.x[b - step].p) - norm(y.x[b].p - y.x[b - step].p);
        u[2] = Float(dl < 0 ? 0.5 * std::exp(sigma * dl) : 1 - 0.5 * std::exp(-sigma * dl));
    }
    return u;
}

struct BalanceCounts {
    int proposals = 0, checked = 0, supernode = 0, medium_a = 0, medium_b = 0, medium_c = 0;
    int medium_b_chain = 0, medium_walk = 0, reversed = 0, reversed_media_only = 0;
    double worst = 0, worst_reverse = 0, worst_reverse_media_only = 0;
};

BalanceCounts check_media_balance(SceneFn fn, int pool_samples, int want, uint64_t seed) {
    auto scene = media_scene(fn);
    const auto pool = path_pool(*scene, pool_samples, 7, seed);
    ManifoldPerturbation mut(*scene, Float(Lambda));
    // Every other attempt from a path with a medium vertex next to a specular vertex (a medium
    // x_b reached through a specular chain, or walked from); the others from any media path
    std::vector<const Path *> states, next_to_specular;
    for (const PooledPath &pp : pool) {
        const Path &p = pp.path;
        if (!p.touches_media() || mut.suitability(p) == 0) continue;
        states.push_back(&p);
        for (int i = 1; i + 1 < p.n; ++i)
            if (p.x[i].kind == VertexKind::Medium &&
                (p.is_specular(i - 1) || p.is_specular(i + 1))) {
                next_to_specular.push_back(&p);
                break;
            }
    }
    BalanceCounts st;
    if (states.empty()) return st;
    if (next_to_specular.empty()) next_to_specular = states;
    IndependentSampler rng(1);
    rng.start(seed + 1, Vec2i(0, 0), 0);
    Path y, back;
    // The perturbation's own reversibility tolerance (ReversibleTolerance relative to the walk's
    // scene scale), which also covers the ray-offset displacement of a retraced surface vertex
    const double tol = 1e-4 * scene_scale(*scene);
    for (int attempt = 0; attempt < 200 * want && st.checked < want; ++attempt) {
        const auto &from = attempt % 2 ? states : next_to_specular;
        const Path &x = *from[size_t(rng.next_1d() * from.size()) % from.size()];
        MutationRecord rec;
        if (!mut.sample(*scene, rng, x, y, rec)) continue;
        ++st.proposals;
        const int step = rec.added_camera, b = rec.added_light;
        const int a = step > 0 ? rec.l : rec.m, c = step > 0 ? rec.m : rec.l;
        // --- The configuration is kept --------------------------------------------------------
        if (x.n != y.n) {
            ADD_FAILURE() << "vertex count changed";
            continue;
        }
        for (int i = 0; i < x.n; ++i) {
            EXPECT_EQ(x.x[i].kind, y.x[i].kind) << i;
            EXPECT_EQ(x.is_specular(i), y.is_specular(i)) << i;
        }
        const MutationRecord rev = mut.reverse(x, y, rec);
        const double q_xy = mut.Q(*scene, x, y, rec), q_yx = mut.Q(*scene, y, x, rev);
        if (a < 0 || a >= x.n) {
            ++st.supernode; // the Gaussian position moves: test_manifold_perturbation
            continue;
        }
        EXPECT_GT(q_xy, 0);
        EXPECT_GT(q_yx, 0);
        if (!(q_xy > 0) || !(q_yx > 0)) continue;
        // --- The ratio against T and f written out ---------------------------------------------
        const double expect = (T_written(*scene, y, x, a, b, step) / f_written(*scene, x)) /
                              (T_written(*scene, x, y, a, b, step) / f_written(*scene, y));
        const double e = rel_diff(q_yx / q_xy, expect);
        st.worst = std::max(st.worst, e);
        EXPECT_LT(e, 1e-5) << "Q ratio " << q_yx / q_xy << ", expected " << expect << " (n " << x.n
                           << ", a " << a << ", b " << b << ", c " << c << ", " << path_class(x)
                           << ")";
        // --- Reversibility: the reverse move with x's numbers returns x -------------------------
        FixedSampler fixed(reverse_numbers(*scene, x, y, a, b, step));
        ManifoldPerturbation rmut(*scene, Float(Lambda));
        MutationRecord rec2;
        double err = 1;
        if (rmut.sample_from(*scene, fixed, y, a, step, back, rec2)) {
            err = 0;
            for (int i = 0; i < x.n; ++i) err = std::max(err, double(norm(back.x[i].p - x.x[i].p)));
            ++st.reversed;
        }
        st.worst_reverse = std::max(st.worst_reverse, err);
        EXPECT_LT(err, tol) << "not reversible: " << path_class(x) << " a " << a << " b " << b;
        const bool mb = x.x[b].kind == VertexKind::Medium;
        // Only medium vertices moved (a medium x_b on direct edges): no ray offsets, no walk, so
        // the reverse move returns x to rounding
        if (mb && std::abs(b - a) == 1 && std::abs(c - b) == 1) {
            ++st.reversed_media_only;
            st.worst_reverse_media_only = std::max(st.worst_reverse_media_only, err);
            EXPECT_LT(err, 1e-9 * scene_scale(*scene)) << path_class(x);
        }
        st.medium_a += x.x[a].kind == VertexKind::Medium;
        st.medium_b += mb;
        st.medium_c += x.x[c].kind == VertexKind::Medium;
        st.medium_b_chain += mb && std::abs(b - a) > 1;
        st.medium_walk += mb && std::abs(c - b) > 1;
        ++st.checked;
    }
    std::printf("%d proposals, %d ratios checked (worst relative error %.2g), %d supernode moves; "
                "medium x_a %d, x_b %d (through a specular chain %d, walked to x_c %d), x_c %d; "
                "%d reversed (worst distance %.2g; %d moving only x_b in a medium: worst %.2g)\n",
                st.proposals, st.checked, st.worst, st.supernode, st.medium_a, st.medium_b,
                st.medium_b_chain, st.medium_walk, st.medium_c, st.reversed, st.worst_reverse,
                st.reversed_media_only, st.worst_reverse_media_only);
    const ManifoldPerturbationStats &s = mut.stats();
    std::printf("  stats: proposals %llu, generated %llu (media %llu), propagation failed %llu, "
                "walks %llu (failed %llu, non-reversible %llu), reconnection failed %llu\n",
                (unsigned long long)s.proposals, (unsigned long long)s.generated,
                (unsigned long long)s.generated_media, (unsigned long long)s.propagate_failed,
                (unsigned long long)s.walks, (unsigned long long)s.walk_failed,
                (unsigned long long)s.non_reversible, (unsigned long long)s.reconnect_failed);
    return st;
}

/// The counts of `st` are at least those of `min` (the ones the test names).
void expect_at_least(const BalanceCounts &st, const BalanceCounts &min) {
    EXPECT_GE(st.checked, min.checked);
    EXPECT_GE(st.medium_a, min.medium_a);
    EXPECT_GE(st.medium_b, min.medium_b);
    EXPECT_GE(st.medium_c, min.medium_c);
    EXPECT_GE(st.medium_b_chain, min.medium_b_chain);
    EXPECT_GE(st.medium_walk, min.medium_walk);
}

} // namespace

// Isotropic fog (fog box): medium x_a, x_b, x_c with direct edges; the suitability is 1 there.
TEST(ManifoldMediaBalance, FogBox) {
    expect_at_least(check_media_balance(fog_box_scene, 600, 300, 71),
                    {.checked = 300, .medium_a = 30, .medium_b = 50, .medium_c = 30});
}

// HG fog (g = 0.9, non-specular here): the vMF peak from the phase function's density.
TEST(ManifoldMediaBalance, HGBox) {
    expect_at_least(check_media_balance(hg_box_scene, 600, 300, 72),
                    {.checked = 300, .medium_a = 30, .medium_b = 50});
}

// A glass sphere focusing the light into fog: L S S M E (x_b medium through the chain, or the
// walk from a medium x_b through the sphere to the light), index-matched fog boundaries crossed
// by the propagation and the walk.
TEST(ManifoldMediaBalance, VolumetricCaustic) {
    expect_at_least(check_media_balance(volumetric_caustic_scene, 3000, 300, 73),
                    {.checked = 300, .medium_b_chain = 5, .medium_walk = 5});
}

// HG fog (g = 0.5) inside a dielectric sphere: medium vertices behind a refracting boundary.
TEST(ManifoldMediaBalance, FogBehindGlass) {
    expect_at_least(check_media_balance(glass_fog_scene, 1500, 300, 74),
                    {.checked = 300, .medium_b_chain = 5, .medium_walk = 5});
}

// Heterogeneous fog (a random density grid, delta tracking): sigma_t differs between x_b and
// x'_b, so the distance densities do not cancel in the ratio.
std::string heterogeneous_fog_box(const std::string &integ, int w, int h) {
    return heterogeneous_box(fog_box_scene, integ, w, h, "woodcock",
                             R"(<phase type="isotropic"/>)");
}
TEST(ManifoldMediaBalance, HeterogeneousFogBox) {
    expect_at_least(check_media_balance(heterogeneous_fog_box, 600, 300, 76),
                    {.checked = 300, .medium_b = 50});
}

// The same with HG g = 0.9 fog inside the sphere.
TEST(ManifoldMediaBalance, HGFogBehindGlass) {
    expect_at_least(check_media_balance(hg_glass_fog_scene, 1500, 300, 75),
                    {.checked = 300, .medium_b_chain = 5, .medium_walk = 5});
}

namespace {

/// Histogram of the proposals x_b' (a medium vertex on a direct edge from x_a, step -1) over
/// cells of (u1, u2, u3) in [0,1)^3: u1 = the vMF CDF of cos theta, u2 = phi / 2 pi around the
/// old direction, u3 = the two-sided exponential CDF of the length change, all written out here.
/// Expected mass of a cell: the integral of Q's density T(x -> y) (volume measure) times
/// dV / du = l'^2 |d cos / du1| 2 pi / p_dist(dl).
void check_medium_histogram(const Scene &scene, const Path &x, int a, int samples, uint64_t seed,
                            const char *what) {
    const int b = a - 1, c = a - 2;
    ManifoldPerturbation mut(scene, Float(Lambda));
    const double pw = std::max(1 / (4 * M_PI), leaving_density(scene, x, a, -1));
    const double kappa = VonMisesFisher::for_peak(Float(pw * Lambda * Lambda)).kappa;
    const double e2k = std::exp(-2 * kappa);
    const double sigma = Lambda * mean_sigma_t(x.x[b]);
    const Vec3 w_old = normalize(x.x[b].p - x.x[a].p);
    const Frame fr(w_old);
    const double l = norm(x.x[b].p - x.x[a].p);
    constexpr int R = 4, Sub = 3;
    const int cells = R * R * R;
    std::vector<double> observed(cells + 1, 0), expected(cells + 1, 0);
    auto cell_of = [&](double u1, double u2, double u3) {
        auto q = [](double u) { return std::clamp(int(u * R), 0, R - 1); };
        return (q(u1) * R + q(u2)) * R + q(u3);
    };

    // --- Proposals ------------------------------------------------------------------------------
    IndependentSampler rng(1);
    rng.start(seed, Vec2i(0, 0), 0);
    Path y;
    for (int k = 0; k < samples; ++k) {
        MutationRecord rec;
        if (!mut.sample_from(scene, rng, x, a, -1, y, rec)) {
            observed[cells] += 1;
            continue;
        }
        const Vec3 d = y.x[b].p - x.x[a].p;
        const Vec3 loc = fr.to_local(normalize(d));
        const double xi = (std::exp(kappa * (loc.z - 1)) - e2k) / (1 - e2k);
        double phi = std::atan2(double(loc.y), double(loc.x)) / (2 * M_PI);
        if (phi < 0) phi += 1;
        const double dl = norm(d) - l;
        const double u3 = dl < 0 ? 0.5 * std::exp(sigma * dl) : 1 - 0.5 * std::exp(-sigma * dl);
        observed[cell_of(1 - xi, phi, u3)] += 1;
    }

    // --- Expected: T (the mutation's) over sub-cell midpoints
    // --------------------------------------
    std::vector<PathVertex> v(x.x.begin(), x.x.begin() + x.n);
    double total = 0;
    const double du = 1.0 / (R * Sub);
    for (int i1 = 0; i1 < R * Sub; ++i1)
        for (int i2 = 0; i2 < R * Sub; ++i2)
            for (int i3 = 0; i3 < R * Sub; ++i3) {
                const double u1 = (i1 + 0.5) * du, u2 = (i2 + 0.5) * du, u3 = (i3 + 0.5) * du;
                const double xi = 1 - u1, den = xi + (1 - xi) * e2k;
                const double ct = 1 + std::log(den) / kappa;
                const double st = std::sqrt(std::max(0.0, 1 - ct * ct)), phi = 2 * M_PI * u2;
                const double dl =
                    u3 < 0.5 ? std::log(2 * u3) / sigma : -std::log(2 * (1 - u3)) / sigma;
                const double l_new = l + dl;
                if (!(l_new > 0)) continue;
                const Vec3 w = fr.to_world(
                    Vec3(Float(st * std::cos(phi)), Float(st * std::sin(phi)), Float(ct)));
                v[b] = x.x[b];
                v[b].p = x.x[a].p + w * Float(l_new);
                const EdgeTransport et =
                    edge_transport(scene, x.x[a], v[b], TransportMode::Radiance);
                if (!et.open || !et.end_medium) continue;
                v[b].medium = et.end_medium;
                if (!y.assign(scene, v.data(), x.n) || !path_visible(scene, y.x[b], y.x[c]))
                    continue;
                MutationRecord rec;
                rec.l = c;
                rec.m = a;
                rec.added_light = b;
                rec.added_camera = -1;
                const double T = mut.transition_density(scene, x, y, rec);
                if (!(T > 0)) continue;
                const double dct = (1 - e2k) / (kappa * den);
                const double pdist = 0.5 * sigma * std::exp(-sigma * std::abs(dl));
                const double mass = T * l_new * l_new * dct * 2 * M_PI / pdist * du * du * du;
                expected[cell_of(u1, u2, u3)] += mass * samples;
                total += mass;
            }
    expected[cells] = std::max(0.0, 1 - total) * samples;

    // --- Pearson's statistic over cells with an expected count >= 5 (the rest pooled) -----------
    const PooledChi2 pc = pearson_pooled(observed, expected);
    if (!pc.pool_counted) {
        EXPECT_LT(pc.pool_observed, 10) << what << ": proposals where the density claims none";
    }
    const double p = chi2_survival(pc.chi2, pc.dof);
    const ManifoldPerturbationStats &ms = mut.stats();
    std::printf("  stats: proposals %llu, generated %llu, propagation failed %llu, reconnection "
                "failed %llu\n",
                (unsigned long long)ms.proposals, (unsigned long long)ms.generated,
                (unsigned long long)ms.propagate_failed, (unsigned long long)ms.reconnect_failed);
    std::printf("%s: kappa %.3g, sigma %.3g, l %.3g: chi2 %.1f, dof %d, p %.3g; failed %.0f of %d "
                "(expected %.0f)\n",
                what, kappa, sigma, l, pc.chi2, pc.dof, p, observed[cells], samples,
                expected[cells]);
    // Two histograms: Sidak over 2 tests at 1%.
    EXPECT_GT(p, 1 - std::pow(0.99, 0.5)) << what;
    EXPECT_GT(pc.dof, 30) << what;
}

/// A path of `fn`'s pool with x_{a-1} a medium vertex (a = n-1 the sensor, or a medium vertex
/// when `medium_a`), x_{a-2} non-specular, whose pilot moves from (a, -1) succeed most often
/// (away from the fog's boundaries and occluders: moves that fail within a sliver of a cell,
/// e.g. lengths beyond a nearby boundary in the last 1e-4 of the length CDF, are below the
/// resolution of the cell integration).
const Path *find_medium_path(const Scene &scene, const std::vector<PooledPath> &pool, bool medium_a,
                             int &a_out) {
    const Path *best = nullptr;
    int best_ok = -1, seen = 0;
    Path y;
    for (const PooledPath &pp : pool) {
        const Path &x = pp.path;
        for (int a = x.n - 1; a >= 3; --a) {
            if (medium_a != (x.x[a].kind == VertexKind::Medium) || (!medium_a && a != x.n - 1))
                continue;
            if (x.x[a - 1].kind != VertexKind::Medium || !x.is_connectible(a - 2)) continue;
            // The next surface beyond x_b (along x_a -> x_b) is more than 14 / sigma away: the
            // length change crosses it with probability < 1e-6
            const Vec3 w = normalize(x.x[a - 1].p - x.x[a].p);
            SurfaceInteraction si;
            if (scene.intersect(Ray(x.x[a - 1].p, w), si) &&
                norm(si.p - x.x[a - 1].p) * Lambda * mean_sigma_t(x.x[a - 1]) < 14)
                continue;
            if (++seen > 60) return best;
            ManifoldPerturbation mut(scene, Float(Lambda));
            IndependentSampler rng(1);
            rng.start(seen, Vec2i(0, 0), 0);
            int ok = 0;
            for (int k = 0; k < 1000; ++k) {
                MutationRecord rec;
                ok += mut.sample_from(scene, rng, x, a, -1, y, rec);
            }
            if (ok > best_ok) {
                best_ok = ok;
                best = &x;
                a_out = a;
            }
        }
    }
    return best;
}

void medium_histograms(int samples) {
    // The fog box from the sensor (kappa from the camera's direction density) and the HG box
    // from a medium vertex (kappa from the phase function's density)
    for (int which = 0; which < 2; ++which) {
        auto scene = media_scene(which == 0 ? fog_box_scene : hg_box_scene);
        const auto pool = path_pool(*scene, 1500, 5, 95 + which);
        int a = -1;
        const Path *x = find_medium_path(*scene, pool, which == 1, a);
        ASSERT_NE(x, nullptr);
        check_medium_histogram(*scene, *x, a, samples, 91 + which,
                               which == 0 ? "fog box, sensor -> medium x_b"
                                          : "HG box, medium x_a -> medium x_b");
    }
}

} // namespace

TEST(ManifoldMediaHistogram, MediumVertexDirectionAndDistance) {
    medium_histograms(60000);
}
TEST(LongManifoldMediaHistogram, MediumVertexDirectionAndDistance) {
    medium_histograms(2000000);
}
