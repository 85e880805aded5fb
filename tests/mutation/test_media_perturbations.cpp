// The lens, caustic and multi-chain perturbations and the distance perturbation on paths
// through participating media (issue 7):
// - detailed balance numerically: for BDPT paths x of the media scenes of support/agreement.h
//   (null-bounded isotropic and HG fog, fog around the sensor, a volumetric caustic, fog inside
//   a dielectric sphere)
//   and proposals y whose changed part holds a medium vertex, Q(y -> x) / Q(x -> y) equals
//   T(y -> x) f(y) / (T(x -> y) f(x)) with T and f recomputed here: the film density, direction
//   densities and distance densities written out again, vertex densities from vertex_pdf
//   (mutation_support), the edges' medium densities from edge_transport, and for paths without
//   delta vertices f = path_contribution (the volume-measure contribution with transmittance);
// - the distance perturbation's proposals against its own density (chi-square over
//   (pivot, ln(t'/t)) cells, the expected counts from Q(x -> y) luminance(f_k(y)) of the paths
//   the move would reach).

#include "mutation_support.h"

#include "speculum/mutation/distance.h"
#include "speculum/mutation/lens.h"
#include "speculum/mutation/multichain.h"
#include "speculum/sensor/sensor.h"
#include "support/agreement.h"
#include "support/chi2.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <functional>

using namespace speculum;
using namespace speculum::test;

namespace {

using QFn = std::function<double(const Path &, const Path &, const MutationRecord &)>;

std::unique_ptr<Scene> media_scene(SceneFn fn, int w = 32, int h = 32) {
    return load(fn(integrator_block("bdpt", 7), w, h));
}

/// Veach's film density of the offset times the camera's area (volume) density of y_{n-2}.
double film_T(const Scene &scene, const Path &x, const Path &y) {
    const Vec2i size = scene.sensor().film().size();
    const double r1 = 0.1, r2 = std::sqrt(0.05 * size.x * size.y / M_PI);
    const Vec2 d = y.film_pos() - x.film_pos();
    const double r = std::hypot(double(d.x), double(d.y));
    if (r < r1 || r > r2) return 0;
    return size.x * size.y / (2 * M_PI * r * r * std::log(r2 / r1)) *
           camera_density(scene, y, y.n - 2);
}

/// Density (solid angle) of a direction at angle theta from the axis, 1/theta on [t1, t2].
double cone_density(double theta, double t1, double t2) {
    if (theta < t1 || theta > t2) return 0;
    return 1 / (theta * std::log(t2 / t1) * 2 * M_PI * std::sin(theta));
}

/// |cos at b| / d^2 from a to b (no cosine at a medium vertex).
double to_area(const PathVertex &a, const PathVertex &b) {
    const Vec3 d = b.p - a.p;
    const double c = b.kind == VertexKind::Medium ? 1 : std::abs(dot(b.n, normalize(d)));
    return c / squared_norm(d);
}

double lens_Q(const Scene &scene, const Path &a, const Path &b, const MutationRecord &r) {
    return film_T(scene, a, b) / contribution_media(scene, b, r.l + 1);
}

double caustic_Q(const Scene &scene, const Path &a, const Path &b, const MutationRecord &r) {
    const int k = r.l;
    const double theta =
        angle_between(edge_direction(a.x[k], a.x[k + 1]), edge_direction(b.x[k], b.x[k + 1]));
    const Vec2i size = scene.sensor().film().size();
    const double pixel = 45 * M_PI / 180 / size.x, r2 = std::sqrt(0.05 * size.x * size.y / M_PI);
    double chain = 0;
    for (int i = k; i + 2 < a.n; ++i) chain += norm(a.x[i + 1].p - a.x[i].p);
    const double f = norm(a.x[a.n - 1].p - a.x[a.n - 2].p) / chain;
    return cone_density(theta, 0.1 * pixel * f, r2 * pixel * f) * to_area(b.x[k], b.x[k + 1]) /
           contribution_media(scene, b, b.n - 1);
}

double multichain_Q(const Scene &scene, const MultiChainPerturbation &mut, const Path &a,
                    const Path &b) {
    std::vector<int> chain;
    int e = 0;
    if (!mut.structure(b, chain, e)) return 0;
    double t = film_T(scene, a, b);
    for (int d : chain) {
        // The old direction carried into the new shading frame (world space at a medium vertex).
        const Vec3 w_old = normalize(a.x[d - 1].p - a.x[d].p);
        const bool medium = a.x[d].kind == VertexKind::Medium;
        const Vec3 base =
            medium ? w_old
                   : normalize(b.x[d].si.sh_frame.to_world(a.x[d].si.sh_frame.to_local(w_old)));
        const double theta = angle_between(base, normalize(b.x[d - 1].p - b.x[d].p));
        t *= cone_density(theta, 0.0001 * M_PI / 180, 0.1 * M_PI / 180) *
             to_area(b.x[d], b.x[d - 1]);
    }
    return t / contribution_media(scene, b, e);
}

/// The distance perturbation's T written out: choice of vertex and pivot, the density of t' on
/// the line (|ln(t'/t)| with density 1/r on [1e-3, 1], uniform sign: per unit t' divided by t'),
/// the measure of x_i (volume: 1 / t'^2, unless the pivot is a delta vertex).
double distance_T(const Path &a, const Path &b, const MutationRecord &r) {
    const int i = r.l + 1, p = r.pivot;
    int movable = 0;
    for (int j = 1; j + 1 < a.n; ++j) movable += DistancePerturbation::pivots(a, j) != 0;
    const int mask = DistancePerturbation::pivots(a, i);
    const int sides = (mask & 1) + ((mask >> 1) & 1);
    const double t = norm(a.x[i].p - a.x[p].p), t_new = norm(b.x[i].p - b.x[p].p);
    const double s = std::abs(std::log(t_new / t));
    if (s < 1e-3 || s > 1) return 0;
    const double line = 1 / (s * std::log(1e3)) / 2 / t_new;
    return line * (a.x[p].delta ? 1 : 1 / (t_new * t_new)) / (movable * sides);
}

double distance_Q(const Scene &scene, const Path &a, const Path &b, const MutationRecord &r) {
    return distance_T(a, b, r) /
           contribution_media(scene, b, DistancePerturbation::strategy(r.l + 1, r.pivot));
}

struct MediaBalance {
    int proposals = 0, checked = 0, medium_changed = 0, crossing_changed = 0, no_delta = 0;
    double worst = 0;
};

bool has_delta(const Path &p) {
    for (int i = 0; i < p.n; ++i)
        if (p.is_specular(i)) return true;
    return false;
}

/// Proposes from random pool states whose changed part will hold a medium vertex (the states
/// are filtered to paths that touch media) and checks each proposal against `q_ind`.
MediaBalance check_balance(const Scene &scene, const std::vector<PooledPath> &pool, Mutator &mut,
                           int want, uint64_t seed, const QFn &q_ind) {
    MediaBalance st;
    // Every other attempt from a path with a medium vertex (the others: any path through media).
    std::vector<const Path *> states, with_vertex;
    for (const PooledPath &pp : pool) {
        if (!pp.path.touches_media() || mut.suitability(pp.path) == 0) continue;
        states.push_back(&pp.path);
        for (int i = 1; i + 1 < pp.path.n; ++i)
            if (pp.path.x[i].kind == VertexKind::Medium) {
                with_vertex.push_back(&pp.path);
                break;
            }
    }
    if (states.empty()) return st;
    if (with_vertex.empty()) with_vertex = states;
    IndependentSampler rng(1);
    rng.start(seed, Vec2i(0, 0), 0);
    Path y, fresh;
    const std::string name = mut.name();
    for (int attempt = 0; attempt < 400 * want && st.checked < want; ++attempt) {
        const auto &from = attempt % 2 ? states : with_vertex;
        const Path &x = *from[size_t(rng.next_1d() * from.size()) % from.size()];
        MutationRecord rec;
        if (!mut.sample(scene, rng, x, y, rec)) continue;
        ++st.proposals;
        // --- The perturbations keep the vertex kinds, delta flags and components --------------
        if (x.n != y.n) {
            ADD_FAILURE() << name << ": vertex count changed";
            continue;
        }
        bool medium = false;
        for (int i = 0; i < x.n; ++i) {
            EXPECT_EQ(x.x[i].kind, y.x[i].kind) << name << " vertex " << i;
            EXPECT_EQ(x.is_specular(i), y.is_specular(i)) << name << " vertex " << i;
            if (x.is_specular(i)) {
                EXPECT_EQ(x.x[i].component, y.x[i].component) << name;
            }
            if (i > rec.l && i < rec.m) medium |= y.x[i].kind == VertexKind::Medium;
            // A media walk ends on a black throughput: a retraced vertex left at the zero default
            // made every later bidirectional extension from it fail (MLT in media was 15-25% too
            // dark per region). The bidirectional mutation now starts its walks from 1, but the
            // vertices' throughput must still not be black.
            if (i > rec.l && i < rec.m) {
                EXPECT_FALSE(y.x[i].beta.is_black()) << name << " " << i;
            }
        }
        bool crossing = false;
        for (int i = std::max(rec.l, 0); i < rec.m && i + 1 < y.n; ++i)
            crossing |= y.edge(i).crossings > 0;
        st.medium_changed += medium;
        st.crossing_changed += crossing;
        EXPECT_TRUE(fresh.assign(scene, y.x.data(), y.n)) << name;
        EXPECT_LT(rel_diff(fresh.luminance(), y.luminance()), 1e-12) << name;

        // --- The ratio of both directions against the independent Q ----------------------------
        const MutationRecord rev = mut.reverse(x, y, rec);
        const double q_xy = mut.Q(scene, x, y, rec), q_yx = mut.Q(scene, y, x, rev);
        EXPECT_GT(q_xy, 0) << name;
        // A caustic move has no reverse when y's angle range excludes the angle (test_balance).
        if (name != "caustic") {
            EXPECT_GT(q_yx, 0) << name << " n " << x.n << " l " << rec.l;
        }
        if (!(q_xy > 0) || !(q_yx > 0)) continue;
        // --- Lens: retracing y through x's film position returns x (the move is reversible) ----
        if (name == "lens") {
            const int c = rec.l + 1;
            std::vector<PathVertex> back(y.x.begin(), y.x.begin() + y.n);
            const bool ok = trace_camera_chain(scene, y, x.film_pos(), c, back.data());
            double err = ok ? 0 : 1;
            for (int i = c; ok && i < y.n; ++i)
                err = std::max(err, double(norm(back[i].p - x.x[i].p)));
            EXPECT_LT(err, 1e-3) << "lens move not reversible: vertex " << c << " kind "
                                 << int(x.x[c].kind) << " -> " << (ok ? int(back[c].kind) : -1);
        }
        const double expect = q_ind(y, x, rev) / q_ind(x, y, rec);
        const double e = rel_diff(q_yx / q_xy, expect);
        st.worst = std::max(st.worst, e);
        EXPECT_LT(e, 1e-6) << name << ": Q ratio " << q_yx / q_xy << ", expected " << expect
                           << " (n " << x.n << ", l " << rec.l << ", m " << rec.m << ")";
        // --- Without delta vertices f_k is the volume-measure contribution -------------------
        if (!has_delta(x)) {
            const int k = name == "distance" ? DistancePerturbation::strategy(rec.l + 1, rec.pivot)
                          : name == "lens"   ? rec.l + 1
                                             : -1;
            if (k >= 0) {
                EXPECT_LT(rel_diff(contribution_media(scene, y, k), area_contribution(scene, y)),
                          1e-6)
                    << name;
                ++st.no_delta;
            }
        }
        ++st.checked;
    }
    std::printf("%s: %d proposals, %d ratios checked (worst relative error %.2g), %d with a "
                "medium vertex moved, %d with a moved edge crossing a null boundary, %d f_k = f "
                "checks\n",
                name.c_str(), st.proposals, st.checked, st.worst, st.medium_changed,
                st.crossing_changed, st.no_delta);
    return st;
}

struct BalanceCase {
    SceneFn scene;
    const char *mutator;
    int min_checked, min_medium;
};

void run_cases(const std::vector<BalanceCase> &cases, int pool_samples, int want) {
    for (const BalanceCase &c : cases) {
        auto scene = media_scene(c.scene);
        const auto pool = path_pool(*scene, pool_samples, 7, 31);
        auto mut = make_mutator(c.mutator, *scene, {});
        QFn q;
        const std::string nm = c.mutator;
        if (nm == "lens")
            q = [&](const Path &a, const Path &b, const MutationRecord &r) {
                return lens_Q(*scene, a, b, r);
            };
        else if (nm == "caustic")
            q = [&](const Path &a, const Path &b, const MutationRecord &r) {
                return caustic_Q(*scene, a, b, r);
            };
        else if (nm == "multichain")
            q = [&](const Path &a, const Path &b, const MutationRecord &) {
                return multichain_Q(*scene, static_cast<const MultiChainPerturbation &>(*mut), a,
                                    b);
            };
        else
            q = [&](const Path &a, const Path &b, const MutationRecord &r) {
                return distance_Q(*scene, a, b, r);
            };
        const MediaBalance st = check_balance(*scene, pool, *mut, want, 41, q);
        EXPECT_GE(st.checked, c.min_checked) << c.mutator;
        EXPECT_GE(st.medium_changed, c.min_medium) << c.mutator;
    }
}

} // namespace

// Isotropic fog behind null boundaries (fog box), HG fog (box), fog around the sensor (the
// camera edge in a medium): lens and distance moves; a medium vertex is moved in most of them.
TEST(MediaPerturbationBalance, LensAndDistanceFog) {
    run_cases({{fog_box_scene, "lens", 200, 50},
               {fog_box_scene, "distance", 300, 300},
               {hg_box_scene, "lens", 200, 50},
               {hg_box_scene, "distance", 300, 300},
               {hg_fog_scene, "lens", 200, 100},
               {hg_fog_scene, "distance", 300, 300}},
              600, 300);
}

// A glass sphere focusing the light into fog: L S S M E (caustic), E S S M (lens through the
// sphere), E M S S D (multi-chain), distance moves along refracted rays (delta pivots).
TEST(MediaPerturbationBalance, VolumetricCaustic) {
    run_cases({{volumetric_caustic_scene, "lens", 200, 50},
               {volumetric_caustic_scene, "caustic", 30, 20},
               {volumetric_caustic_scene, "multichain", 20, 10},
               {volumetric_caustic_scene, "distance", 300, 300}},
              3000, 300);
}

// Fog inside a dielectric sphere: E S M (lens through the refracting boundary, the medium vertex
// at its kept distance), E S M S D L (multi-chain from a medium vertex), distance moves along
// refracted rays.
TEST(MediaPerturbationBalance, FogBehindGlass) {
    run_cases({{glass_fog_scene, "lens", 200, 30},
               {glass_fog_scene, "multichain", 20, 10},
               {glass_fog_scene, "distance", 300, 300}},
              1500, 300);
}

// The distance perturbation's proposals from one fixed medium vertex against the density its Q
// claims: cells over (pivot side, signed ln(t'/t) on the log scale); the expected mass of a cell
// integrates T(x -> y) / (measure of x_i) dt' over the paths y the move reaches (built here,
// with their Q; moves that leave the medium or are blocked have Q = 0 and fall in the failure
// cell).
TEST(MediaPerturbationHistogram, DistanceAlongEdge) {
    for (SceneFn fn : {fog_box_scene, volumetric_caustic_scene}) {
        auto scene = media_scene(fn);
        const auto pool = path_pool(*scene, 2000, 5, 51);
        // A path with one movable medium vertex: a delta pivot if possible (a move along a
        // refracted ray), else two pivots, else any.
        const Path *x = nullptr;
        int vi = -1;
        for (int pass = 0; pass < 3 && !x; ++pass)
            for (const PooledPath &pp : pool) {
                const Path &p = pp.path;
                if (x || DistancePerturbation::movable(p) != 1) continue;
                for (int i = 1; i + 1 < p.n && !x; ++i) {
                    const int m = DistancePerturbation::pivots(p, i);
                    const bool delta_pivot =
                        ((m & 1) && p.x[i - 1].delta) || ((m & 2) && p.x[i + 1].delta);
                    if ((pass == 0 && delta_pivot) || (pass == 1 && m == 3) ||
                        (pass == 2 && m != 0)) {
                        x = &p;
                        vi = i;
                    }
                }
            }
        ASSERT_NE(x, nullptr);
        auto mut = make_mutator("distance", *scene, {});
        const int mask = DistancePerturbation::pivots(*x, vi);
        // Cells: side (2) x sign (2) x 12 log-scale cells of |s| in [1e-3, 1].
        constexpr int L = 12;
        const double lr1 = std::log(1e-3), lr2 = 0;
        auto cell_of = [&](int side, double s) {
            const double u = (std::log(std::abs(s)) - lr1) / (lr2 - lr1);
            const int c = std::clamp(int(u * L), 0, L - 1);
            return (side * 2 + (s > 0 ? 1 : 0)) * L + c;
        };
        const int cells = 4 * L;
        std::vector<double> observed(cells + 1, 0), expected(cells + 1, 0);

        // --- Histogram of proposals ------------------------------------------------------------
        const int N = 60000;
        IndependentSampler rng(1);
        rng.start(61, Vec2i(0, 0), 0);
        Path y;
        for (int k = 0; k < N; ++k) {
            MutationRecord rec;
            if (!mut->sample(*scene, rng, *x, y, rec)) {
                observed[cells] += 1;
                continue;
            }
            const int p = rec.pivot, side = p < vi ? 0 : 1;
            const double s = std::log(norm(y.x[vi].p - y.x[p].p) / norm(x->x[vi].p - x->x[p].p));
            observed[cell_of(side, s)] += 1;
        }

        // --- Expected: integrate the density Q claims over each cell ----------------------------
        constexpr int Sub = 32;
        std::vector<PathVertex> v(x->x.begin(), x->x.begin() + x->n);
        double total = 0;
        for (int side = 0; side < 2; ++side) {
            if (!(mask & (1 << side))) continue;
            const int p = side == 0 ? vi - 1 : vi + 1;
            const Vec3 w = normalize(x->x[vi].p - x->x[p].p);
            const double t = norm(x->x[vi].p - x->x[p].p);
            for (int sign = 0; sign < 2; ++sign)
                for (int c = 0; c < L; ++c)
                    for (int j = 0; j < Sub; ++j) {
                        const double lr = lr1 + (lr2 - lr1) * (c + (j + 0.5) / Sub) / L;
                        const double s = (sign ? 1 : -1) * std::exp(lr);
                        const double t_new = t * std::exp(s);
                        v[vi] = x->x[vi];
                        v[vi].p = x->x[p].p + w * Float(t_new);
                        const EdgeTransport et =
                            edge_transport(*scene, x->x[vi + 1], v[vi], TransportMode::Radiance);
                        if (!et.open || !et.end_medium) continue;
                        v[vi].medium = et.end_medium;
                        if (!y.assign(*scene, v.data(), x->n)) continue;
                        MutationRecord rec;
                        rec.l = vi - 1;
                        rec.m = vi + 1;
                        rec.pivot = p;
                        const int k = DistancePerturbation::strategy(vi, p);
                        const double T =
                            mut->Q(*scene, *x, y, rec) * y.contribution_in(*scene, k).luminance();
                        if (!(T > 0)) continue;
                        // Back to a density per unit s: T / (measure of x_i) dt'/ds.
                        const double measure = x->x[p].delta ? 1 : 1 / (t_new * t_new);
                        const double ds = std::abs(s) * (lr2 - lr1) / (L * Sub);
                        const double mass = T / measure * t_new * ds;
                        expected[(side * 2 + sign) * L + c] += mass * N;
                        total += mass;
                    }
        }
        expected[cells] = std::max(0.0, 1 - total) * N;

        // --- Pearson's statistic over cells with an expected count >= 5 (the rest pooled) ------
        const PooledChi2 pc = pearson_pooled(observed, expected);
        if (!pc.pool_counted) {
            EXPECT_LT(pc.pool_observed, 10) << "proposals where the density claims none";
        }
        const double p_value = chi2_survival(pc.chi2, pc.dof);
        std::printf("distance histogram (vertex %d of %d, pivots %d, delta pivot %d): chi2 %.1f, "
                    "dof %d, p %.3g, failed %.0f of %d (expected %.0f)\n",
                    vi, x->n, mask,
                    int(((mask & 1) && x->x[vi - 1].delta) || ((mask & 2) && x->x[vi + 1].delta)),
                    pc.chi2, pc.dof, p_value, observed[cells], N, expected[cells]);
        // Two scenes: Sidak over 2 tests at 1%.
        EXPECT_GT(p_value, 1 - std::pow(0.99, 0.5));
        EXPECT_GT(pc.dof, 12);
    }
}
