// The manifold perturbation on paths through participating media (issue 7; mutation/manifold.h,
// MANIFOLD.md Sec. 1.6, 1.8):
// - detailed balance numerically (with HG medium vertices treated as specular: T with the
//   probability of the treatment written out, f with the offset Jacobian |d x / d(x_b, offsets,
//   distances)| by finite differences): for BDPT paths x of the media scenes of support/agreement.h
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
/// Vertex i of y as a chain vertex after `pred` (a medium vertex: its frame from its direction
/// to pred).
bool test_chain_vertex(const Path &y, int i, const Vec3 &pred, manifold::ManifoldVertex &v) {
    using namespace manifold;
    if (y.x[i].kind == VertexKind::Medium) return medium_vertex(y.x[i].p, pred, v);
    if (!surface_vertex(y.x[i].si, v)) return false;
    v.degenerate = y.is_specular(i);
    return true;
}

double chain_G(const Path &y, int from, int to) {
    using namespace manifold;
    const int step = to > from ? 1 : -1;
    ManifoldChain chain;
    chain.push_back(pinned_position(y.x[from].p));
    for (int i = from + step; i != to; i += step) {
        // Medium vertices treated as specular keep their distance from the from side: the
        // library's tangent map with the distance coupling
        ManifoldVertex v;
        if (!test_chain_vertex(y, i, chain.back().p, v)) return 0;
        chain.push_back(v);
    }
    const Vec3 n =
        y.x[to].kind == VertexKind::Medium ? normalize(y.x[to].p - y.x[to - step].p) : y.x[to].n;
    chain.push_back(movable(y.x[to].p, n));
    if (!classify(chain)) return 0;
    return generalized_G(chain, n);
}

/// Half-mass angle of a Henyey-Greenstein lobe from its inverse CDF in cos theta,
/// cos theta = (1 + g^2 - ((1 - g^2) / (1 + g - 2 g xi))^2) / (2 g) at xi = 1/2 (|g| > 0).
double hg_half_angle(double g) {
    g = std::abs(g);
    const double k = (1 - g * g) / (1 + g - 2 * g * 0.5);
    return std::acos(std::clamp((1 + g * g - k * k) / (2 * g), -1.0, 1.0));
}

/// P_ns written out for these scenes (diffuse and smooth dielectric surfaces; isotropic or HG
/// media): Dirac 0, diffuse 1, isotropic medium 1, HG medium (1 - cos q) / (1 - cos(q + td)).
double p_ns_written(const Path &x, int i, double theta_diff) {
    if (x.is_specular(i)) return 0;
    if (x.x[i].kind != VertexKind::Medium) return 1;
    const auto *hg = dynamic_cast<const HGPhase *>(&x.x[i].medium->phase());
    if (!hg || hg->g() == 0) return 1;
    const double q = hg_half_angle(hg->g());
    return (1 - std::cos(q)) / (1 - std::cos(std::min(M_PI, q + theta_diff)));
}

/// Probability of treating the vertices strictly between a and b and between b and c of x as
/// specular and b, c as not (the mutator's default theta_diff of media: 1 degree).
double treatment_written(const Path &x, int a, int b, int c) {
    const int step = c > a ? 1 : -1;
    double p = 1;
    for (int i = a + step; i != c + step; i += step) {
        const double ns = p_ns_written(x, i, M_PI / 180);
        p *= (i == b || i == c) ? ns : 1 - ns;
    }
    return p;
}

/// |d x_nonDirac / d(x_b, offsets, distances)| by central differences: per part (a .. b with
/// medium distances from the a side, c .. b from the c side; ends fixed) the matrix of the
/// parameters (constraint_raw of every interior vertex, and |x_i - x_{i-1}| of a medium vertex)
/// over the coordinates (a surface vertex sliding in its orthonormal frame, position and normal
/// to first order; a medium vertex along its frame and its incoming direction), inverted, the
/// Dirac vertices crossed out; the product of the parts. A part with no non-Dirac interior
/// vertex is 1.
double offset_jacobian_written(const Path &y, int a, int b, int c) {
    using namespace manifold;
    auto part = [&](int from) -> double {
        const int dir = b > from ? 1 : -1;
        ManifoldChain chain{pinned_position(y.x[from].p)};
        for (int i = from + dir; i != b; i += dir) {
            ManifoldVertex v;
            if (!test_chain_vertex(y, i, chain.back().p, v)) return 0;
            chain.push_back(v);
        }
        chain.push_back(pinned_position(y.x[b].p));
        if (!classify(chain)) return 0;
        const int n = int(chain.size()) - 1;
        std::vector<int> off, dim;
        int size = 0;
        bool free = false;
        for (int i = 1; i < n; ++i) {
            const bool med = chain[size_t(i)].type == VertexType::Medium;
            free |= med || !chain[size_t(i)].degenerate;
            off.push_back(size);
            dim.push_back(med ? 3 : 2);
            size += med ? 3 : 2;
        }
        if (!free) return 1;
        // A medium vertex's offset in its frame (Mitsuba's coordinateSystem) on the branch of
        // the unperturbed vertex: the differences must not straddle the branch switch
        auto medium_offset = [](const ManifoldChain &cc, int i, int branch) {
            const Vec3 wi = normalize(cc[size_t(i - 1)].p - cc[size_t(i)].p);
            const Vec3 wo = normalize(cc[size_t(i + 1)].p - cc[size_t(i)].p);
            const Vec3 t = branch == 0 ? normalize(Vec3(wi.z, 0, -wi.x))
                                       : normalize(Vec3(0, wi.z, -wi.y));
            const Vec3 sv = cross(t, wi);
            return Vec2(dot(sv, wo), dot(t, wo));
        };
        auto params = [&](const ManifoldChain &cc) {
            std::vector<double> p;
            for (int i = 1; i < n; ++i) {
                const bool med = cc[size_t(i)].type == VertexType::Medium;
                const Vec2 o = med ? medium_offset(cc, i, chain[size_t(i)].frame_branch)
                                   : constraint_raw(cc, size_t(i));
                p.push_back(o.x);
                p.push_back(o.y);
                if (med) p.push_back(norm(cc[size_t(i)].p - cc[size_t(i - 1)].p));
            }
            return p;
        };
        const double h = 1e-6;
        DenseMatrix M(size, size);
        for (int j = 1; j < n; ++j)
            for (int k = 0; k < dim[size_t(j - 1)]; ++k) {
                const ManifoldVertex &v = chain[size_t(j)];
                auto moved = [&](double e) {
                    ManifoldChain cc = chain;
                    ManifoldVertex &w = cc[size_t(j)];
                    if (v.type == VertexType::Medium) {
                        const Vec3 axis = k == 0   ? v.dpdu
                                          : k == 1 ? v.dpdv
                                                   : normalize(chain[size_t(j - 1)].p - v.p);
                        w.p = v.p + axis * Float(e);
                    } else {
                        const Float du = k == 0 ? Float(e) : 0, dv = k == 1 ? Float(e) : 0;
                        w.p = v.p + v.dpdu * du + v.dpdv * dv;
                        w.n = normalize(v.n + v.dndu * du + v.dndv * dv);
                    }
                    return params(cc);
                };
                const std::vector<double> pp = moved(h), pm = moved(-h);
                for (int r = 0; r < size; ++r)
                    M(r, off[size_t(j - 1)] + k) = Float((pp[size_t(r)] - pm[size_t(r)]) / (2 * h));
            }
        DenseMatrix Mi;
        if (!dense_inverse(M, Mi)) return 0;
        for (int j = 1; j < n; ++j) {
            if (chain[size_t(j)].type == VertexType::Medium || !chain[size_t(j)].degenerate)
                continue;
            for (int k = 0; k < 2; ++k) {
                const int q = off[size_t(j - 1)] + k;
                for (int r = 0; r < size; ++r) Mi(q, r) = Mi(r, q) = 0;
                Mi(q, q) = 1;
            }
        }
        return std::abs(double(dense_determinant(Mi)));
    };
    return part(a) * part(c);
}

/// T(x -> y) for the move (a, step) with non-specular b: vMF x (dw -> dA or dA_perp at y_b) x
/// the distance density at a medium x_b x the probability of the specular treatment.
double T_written(const Scene &scene, const Path &x, const Path &y, int a, int b, int c, int step) {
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
    double t = vmf.eval(dot(w0, w1)) * geo * treatment_written(x, a, b, c);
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
std::vector<Float> reverse_numbers(const Scene &scene, const ManifoldPerturbation &mut,
                                   const Path &x, const Path &y, int a, int b, int c, int step) {
    // The choice of b and c first: a number per vertex with 0 < P_ns < 1 up to c (treated as
    // specular: above P_ns; b and c: below)
    std::vector<Float> u;
    for (int i = a + step; i != c + step; i += step) {
        const Float p = mut.nonspecular_prob(y, i);
        if (p > 0 && p < 1) u.push_back(i == b || i == c ? Float(0) : Float(0.9999999));
    }
    const double pw = std::max(1 / (4 * M_PI), leaving_density(scene, y, a, step));
    const double kappa = VonMisesFisher::for_peak(Float(pw * Lambda * Lambda)).kappa;
    const Vec3 wy = normalize(y.x[a + step].p - y.x[a].p);
    const Vec3 l = Frame(wy).to_local(normalize(x.x[a + step].p - x.x[a].p));
    const double e = std::exp(-2 * kappa);
    const double xi = kappa > 0 ? (std::exp(kappa * (l.z - 1)) - e) / (1 - e) : (1 + l.z) / 2;
    double phi = std::atan2(double(l.y), double(l.x)) / (2 * M_PI);
    if (phi < 0) phi += 1;
    u.push_back(Float(1 - xi));
    u.push_back(Float(phi));
    u.push_back(0.5);
    if (y.x[b].kind == VertexKind::Medium) {
        const double sigma = Lambda * mean_sigma_t(y.x[b]);
        const double dl = norm(x.x[b].p - x.x[b - step].p) - norm(y.x[b].p - y.x[b - step].p);
        u.back() = Float(dl < 0 ? 0.5 * std::exp(sigma * dl) : 1 - 0.5 * std::exp(-sigma * dl));
    }
    return u;
}

struct BalanceCounts {
    int proposals = 0, checked = 0, supernode = 0, medium_a = 0, medium_b = 0, medium_c = 0;
    int medium_b_chain = 0, medium_walk = 0, reversed = 0, reversed_media_only = 0;
    /// Checked proposals with a medium vertex treated as specular between a and b, between b
    /// and c.
    int specular_medium_ab = 0, specular_medium_bc = 0;
    /// Reverse moves that return x_b to 1e-6 but walked vertices only beyond the tolerance.
    int ill_conditioned = 0;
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
        const double expect =
            (T_written(*scene, y, x, a, b, c, step) /
             (f_written(*scene, x) * offset_jacobian_written(x, a, b, c))) /
            (T_written(*scene, x, y, a, b, c, step) /
             (f_written(*scene, y) * offset_jacobian_written(y, a, b, c)));
        const double e = rel_diff(q_yx / q_xy, expect);
        st.worst = std::max(st.worst, e);
        EXPECT_LT(e, 1e-5) << "Q ratio " << q_yx / q_xy << ", expected " << expect << " (n " << x.n
                           << ", a " << a << ", b " << b << ", c " << c << ", " << path_class(x)
                           << ")";
        // --- Reversibility: the reverse move with x's numbers returns x -------------------------
        FixedSampler fixed(reverse_numbers(*scene, mut, x, y, a, b, c, step));
        ManifoldPerturbation rmut(*scene, Float(Lambda));
        MutationRecord rec2;
        double err = 1, err_walked = 0;
        if (rmut.sample_from(*scene, fixed, y, a, step, back, rec2)) {
            err = 0;
            for (int i = 0; i < x.n; ++i) {
                const double d = norm(back.x[i].p - x.x[i].p);
                // The vertices the walk b -> c solved for: near a fold of the specular manifold
                // (a caustic) they depend on x_b ill-conditioned, so the reverse move started
                // from the re-traced y (ray offsets ~1e-6) may land a little beyond the walk's
                // own reversibility tolerance although x_b returns to rounding
                const bool walked = (i - b) * step > 0 && (c - i) * step > 0;
                (walked ? err_walked : err) = std::max(walked ? err_walked : err, d);
            }
            ++st.reversed;
        }
        if (err_walked > tol && err < 1e-6 * scene_scale(*scene)) {
            ++st.ill_conditioned;
            std::printf("ill-conditioned walked chain (%s, a %d b %d c %d): walked vertices "
                        "return within %.2g, x_b within %.2g\n",
                        path_class(x).c_str(), a, b, c, err_walked, err);
        } else {
            err = std::max(err, err_walked);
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
        bool sab = false, sbc = false;
        for (int i = a + step; i != b; i += step) sab |= x.x[i].kind == VertexKind::Medium;
        for (int i = b + step; i != c; i += step) sbc |= x.x[i].kind == VertexKind::Medium;
        st.specular_medium_ab += sab;
        st.specular_medium_bc += sbc;
        st.medium_b_chain += mb && std::abs(b - a) > 1;
        st.medium_walk += mb && std::abs(c - b) > 1;
        ++st.checked;
    }
    std::printf("%d proposals, %d ratios checked (worst relative error %.2g), %d supernode moves; "
                "medium x_a %d, x_b %d (through a specular chain %d, walked to x_c %d), x_c %d; "
                "%d reversed (worst distance %.2g; %d moving only x_b in a medium: worst %.2g); "
                "medium vertices treated as specular a..b %d, b..c %d\n",
                st.proposals, st.checked, st.worst, st.supernode, st.medium_a, st.medium_b,
                st.medium_b_chain, st.medium_walk, st.medium_c, st.reversed, st.worst_reverse,
                st.reversed_media_only, st.worst_reverse_media_only, st.specular_medium_ab,
                st.specular_medium_bc);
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
    EXPECT_GE(st.specular_medium_ab, min.specular_medium_ab);
    EXPECT_GE(st.specular_medium_bc, min.specular_medium_bc);
    // Ill-conditioned walks are rare: at most 1 % of the checked proposals
    EXPECT_LE(st.ill_conditioned, st.checked / 100);
}

} // namespace

// Isotropic fog (fog box): medium x_a, x_b, x_c with direct edges; the suitability is 1 there.
TEST(ManifoldMediaBalance, FogBox) {
    expect_at_least(check_media_balance(fog_box_scene, 600, 300, 71),
                    {.checked = 300, .medium_a = 30, .medium_b = 50, .medium_c = 30});
}

// HG fog (g = 0.9): the vMF peak from the phase function's density; medium vertices treated as
// specular (P_ns 0.82 at theta_diff 1 degree) in the propagation a -> b and in the walk b -> c
// (chains of medium vertices only), with T's treatment probability and f's offset Jacobian.
TEST(ManifoldMediaBalance, HGBox) {
    expect_at_least(check_media_balance(hg_box_scene, 600, 300, 72),
                    {.checked = 300,
                     .medium_a = 30,
                     .medium_b = 50,
                     .specular_medium_ab = 10,
                     .specular_medium_bc = 10});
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

// The same with HG g = 0.9 fog inside the sphere: medium vertices treated as specular next to
// the sphere's refractions, in the propagation and in the walk.
TEST(ManifoldMediaBalance, HGFogBehindGlass) {
    expect_at_least(check_media_balance(hg_glass_fog_scene, 1500, 300, 75),
                    {.checked = 300,
                     .medium_b_chain = 5,
                     .medium_walk = 5,
                     .specular_medium_ab = 8,
                     .specular_medium_bc = 8});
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
    // Medium vertices never treated as specular: x_b = x_{a-1}, x_c = x_{a-2}
    ManifoldPerturbation mut(scene, Float(Lambda), 1, 1, false);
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
            ManifoldPerturbation mut(scene, Float(Lambda), 1, 1, false);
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
