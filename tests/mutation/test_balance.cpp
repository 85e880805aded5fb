// Detailed balance of every mutation, numerically [Veach97, Sec. 11.3]: for random states x
// (BDPT paths) and proposals y, Q(y -> x | reverse(rec)) / Q(x -> y | rec) must equal
// f(y) T(y -> x) / (f(x) T(x -> y)), with f = path_contribution() and T recomputed here
// independently (Veach's discrete probabilities written out again, vertex densities from
// vertex_pdf / light_origin_pdf, the film density from its formula). Paths with delta vertices
// have no area-measure f: for them Q is recomputed from the same independent densities over the
// contribution C_k p_k in the measure of the proposal's strategy (C_k is checked against BDPT
// in test_path). Also: the kept vertices are bit-identical, the perturbations keep every
// vertex's type and component, y's caches agree with a fresh assign(), and perturbations are
// always reversible. Convergence (test_metropolis) covers the rest.

#include "mutation_support.h"

#include "speculum/mutation/bidirectional.h"
#include "speculum/mutation/multichain.h"
#include "speculum/sensor/sensor.h"
#include "support/agreement.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstring>

using namespace speculum;
using namespace speculum::test;

namespace {

// --- Independent transition densities -----------------------------------------------------------

double veach_deletion(int n, int l, int kd) {
    auto w = [](int k) { return k == 1 ? 0.25 : k == 2 ? 0.5 : std::pow(0.5, k); };
    double total = 0;
    for (int k = 1; k <= n + 1; ++k) total += w(k);
    // Starts: the kept light part ends before the sensor, the camera part after the emitter.
    const int lo = std::max(-1, 1 - kd), hi = std::min(n - kd, n - 2);
    if (l < lo || l > hi) return 0;
    return w(kd) / total / (hi - lo + 1);
}

double veach_addition(int n, int kd, int ka, const MutatorSettings &s) {
    const int ny_max = s.max_depth >= 0 ? s.max_depth + 1 : 64, ny_min = s.exclude_direct ? 4 : 2;
    double total = 0, mine = 0;
    for (int a = 1; a <= 200; ++a) {
        const int ny = n - kd + a;
        if (ny < ny_min || ny > ny_max) continue;
        const double w = std::pow(0.5, std::abs(a - kd));
        total += w;
        if (a == ka) mine = w;
    }
    return mine / total;
}

/// T(x -> y) of the bidirectional mutation for paths without delta vertices.
double bidir_T(const Scene &scene, const Path &x, const Path &y, int l, int m,
               const MutatorSettings &s) {
    const int n = x.n, ny = y.n, kd = m - l, ka = ny - n + kd, added = ka - 1;
    int lo = 0, hi = added;
    if (l == 0) hi = 0;
    if (m == n - 1) lo = added;
    if (m == n) hi = std::min(hi, added - 1);
    if (l == 0 && m == n - 1) return 0;
    if (lo > hi) return 0;
    double sum = 0;
    for (int sp = lo; sp <= hi; ++sp) {
        const int j = l + 1 + sp;
        // Strategy j samples y: the connection is not at a point light seen directly.
        if (j == 0 && y.x[0].degenerate) continue;
        if (ny == 2 && j == 1 && y.x[0].degenerate) continue;
        double p = 1;
        for (int i = l + 1; i <= l + added; ++i)
            p *= i < j ? light_density(scene, y, i) : camera_density(scene, y, i);
        sum += p;
    }
    return veach_deletion(n, l, kd) * veach_addition(n, kd, ka, s) * sum / (hi - lo + 1);
}

/// T(x -> y) of the lens perturbation: Veach's film density times the camera ray's density.
double lens_T(const Scene &scene, const Path &x, const Path &y) {
    const Vec2i size = scene.sensor().film().size();
    const double r1 = 0.1, r2 = std::sqrt(0.05 * size.x * size.y / M_PI);
    const Vec2 d = y.film_pos() - x.film_pos();
    const double r = std::sqrt(d.x * d.x + d.y * d.y);
    if (r < r1 || r > r2) return 0;
    const double g = 1 / (2 * M_PI * r * r * std::log(r2 / r1));
    return g * size.x * size.y * camera_density(scene, y, y.n - 2);
}

/// f_k(y) = C_k(y) p_k(y) with p_k recomputed here (C_k is checked against BDPT in test_path).
double contribution_in(const Scene &scene, const Path &y, int k) {
    double p = 1;
    for (int i = 0; i < y.n; ++i)
        p *= i < k ? light_density(scene, y, i) : camera_density(scene, y, i);
    return (y.strategy_contribution(scene, k) * p).luminance();
}

/// Q(x -> y) of the bidirectional mutation for any path: each split's density over the
/// contribution in its own strategy's measure.
double bidir_Q(const Scene &scene, const Path &x, const Path &y, int l, int m,
               const MutatorSettings &s) {
    const int n = x.n, ny = y.n, kd = m - l, ka = ny - n + kd, added = ka - 1;
    int lo = 0, hi = added;
    if (l == 0) hi = 0;
    if (m == n - 1) lo = added;
    if (m == n) hi = std::min(hi, added - 1);
    if (l == 0 && m == n - 1) return 0;
    if (lo > hi) return 0;
    double sum = 0;
    for (int sp = lo; sp <= hi; ++sp) {
        const int j = l + 1 + sp;
        if (!y.strategy_valid(j)) continue;
        double p = 1;
        for (int i = l + 1; i <= l + added; ++i)
            p *= i < j ? light_density(scene, y, i) : camera_density(scene, y, i);
        sum += p / contribution_in(scene, y, j);
    }
    return veach_deletion(n, l, kd) * veach_addition(n, kd, ka, s) * sum / (hi - lo + 1);
}

bool same_bits(const Vec3 &a, const Vec3 &b) {
    return std::memcmp(&a, &b, sizeof(Vec3)) == 0;
}

struct BalanceStats {
    int proposals = 0, checked = 0, reversible = 0;
    double worst = 0;
};

/// Proposes from random pool states; checks kept vertices, caches, reversibility, and (without
/// delta vertices, when `T` is given) the Q ratio.
BalanceStats
run(const Scene &scene, const std::vector<PooledPath> &pool, Mutator &mut, int want, uint64_t seed,
    const std::function<double(const Path &, const Path &, const MutationRecord &)> &T,
    const std::function<double(const Path &, const Path &, const MutationRecord &)> &Q_ind =
        nullptr) {
    BalanceStats st;
    IndependentSampler rng(1);
    rng.start(seed, Vec2i(0, 0), 0);
    Path y, fresh;
    for (int attempt = 0; attempt < 200 * want && (T ? st.checked : st.proposals) < want;
         ++attempt) {
        const Path &x = pool[size_t(rng.next_1d() * pool.size()) % pool.size()].path;
        if (mut.suitability(x) == 0) continue;
        MutationRecord rec;
        if (!mut.sample(scene, rng, x, y, rec)) continue;
        ++st.proposals;
        const int n = x.n, ny = y.n;

        // --- Kept vertices are bit-identical ------------------------------------------------
        for (int i = 0; i <= rec.l; ++i) {
            EXPECT_TRUE(same_bits(x.x[i].p, y.x[i].p) && same_bits(x.x[i].n, y.x[i].n))
                << mut.name() << ": kept vertex " << i;
        }
        for (int i = std::max(rec.m, 0); i < n; ++i) {
            const int iy = i + ny - n;
            EXPECT_TRUE(same_bits(x.x[i].p, y.x[iy].p) && same_bits(x.x[i].n, y.x[iy].n))
                << mut.name() << ": kept vertex " << i;
        }
        // --- Perturbations keep the types and components ----------------------------------
        if (std::string(mut.name()) != "bidirectional") {
            EXPECT_EQ(n, ny);
            for (int i = 0; i < n; ++i) {
                EXPECT_EQ(x.is_specular(i), y.is_specular(i)) << mut.name() << " vertex " << i;
                if (x.is_specular(i)) {
                    EXPECT_EQ(x.x[i].component, y.x[i].component);
                }
            }
        }
        // --- Caches agree with a fresh assign ----------------------------------------------------
        EXPECT_TRUE(fresh.assign(scene, y.x.data(), y.n));
        EXPECT_LT(rel_diff(fresh.luminance(), y.luminance()), 1e-12);

        // --- Reversibility and the ratio ------------------------------------------------------
        const MutationRecord rev = mut.reverse(x, y, rec);
        const double q_xy = mut.Q(scene, x, y, rec), q_yx = mut.Q(scene, y, x, rev);
        bool delta = false;
        for (int i = 0; i < n; ++i) delta |= x.is_specular(i);
        for (int i = 0; i < ny; ++i) delta |= y.is_specular(i);
        EXPECT_GT(q_xy, 0) << mut.name();
        // A bidirectional move may have no reverse when x's regenerated part needs a connection
        // at a delta vertex (L D S S E with the sensor kept), and a caustic one when y's angle
        // range (scaled by y's edge lengths) excludes the angle: then Q(y -> x) = 0 rejects it.
        const std::string nm = mut.name();
        if ((!delta || nm != "bidirectional") && nm != "caustic") {
            EXPECT_GT(q_yx, 0) << mut.name() << ": n " << n << " -> " << ny << ", l " << rec.l
                               << " m " << rec.m << " s' " << rec.added_light << " t' "
                               << rec.added_camera << " rev m " << rev.m;
        }
        st.reversible += q_yx > 0;
        if (Q_ind && q_xy > 0 && q_yx > 0) {
            // Any path: Q against the independent formula (ratio of both directions).
            const double expect = Q_ind(y, x, rev) / Q_ind(x, y, rec);
            const double e = rel_diff(q_yx / q_xy, expect);
            st.worst = std::max(st.worst, e);
            EXPECT_LT(e, 1e-6) << mut.name() << ": Q ratio " << q_yx / q_xy << ", expected "
                               << expect;
            ++st.checked;
        }
        if (delta || !T || !(q_xy > 0)) continue;
        const double fx = area_contribution(scene, x), fy = area_contribution(scene, y);
        const double expect = fy * T(y, x, rev) / (fx * T(x, y, rec));
        const double got = q_yx / q_xy;
        const double e = rel_diff(got, expect);
        st.worst = std::max(st.worst, e);
        EXPECT_LT(e, 1e-6) << mut.name() << ": n " << n << " -> " << ny << ", l " << rec.l << " m "
                           << rec.m << ": Q ratio " << got << ", expected " << expect;
        ++st.checked;
    }
    return st;
}

} // namespace

TEST(DetailedBalance, BidirectionalDiffuse) {
    auto scene = load(diffuse_box_scene());
    const auto pool = path_pool(*scene, 300, 6, 3);
    for (const MutatorSettings s : {MutatorSettings{-1, false}, MutatorSettings{6, true}}) {
        BidirectionalMutation mut(s);
        auto T = [&](const Path &a, const Path &b, const MutationRecord &r) {
            return bidir_T(*scene, a, b, r.l, r.m, s);
        };
        // States the chain can be in under these settings.
        std::vector<PooledPath> states;
        for (const PooledPath &pp : pool)
            if (!s.exclude_direct || pp.path.edges() >= 3) states.push_back(pp);
        const BalanceStats st = run(*scene, states, mut, 1500, 11, T);
        EXPECT_GT(st.checked, 1000);
        std::printf(
            "bidirectional (max_depth %d): %d proposals checked, worst relative error %.2g\n",
            s.max_depth, st.checked, st.worst);
    }
}

TEST(DetailedBalance, BidirectionalRespectsMaxDepth) {
    auto scene = load(diffuse_box_scene());
    const auto pool = path_pool(*scene, 200, 4, 5);
    MutatorSettings s{4, true};
    BidirectionalMutation mut(s);
    IndependentSampler rng(1);
    rng.start(9, Vec2i(0, 0), 0);
    Path y;
    int ok = 0;
    for (int k = 0; k < 4000; ++k) {
        const Path &x = pool[k % pool.size()].path;
        if (x.edges() < 3) continue;
        MutationRecord rec;
        if (!mut.sample(*scene, rng, x, y, rec)) continue;
        ++ok;
        EXPECT_LE(y.edges(), 4);
        EXPECT_GE(y.edges(), 3);
    }
    EXPECT_GT(ok, 500);
}

TEST(DetailedBalance, LensDiffuse) {
    // A pinhole, and a thin lens (the lens point is kept; the ray aims at the in-focus point).
    for (const std::string &xml :
         {diffuse_box_scene(32, 32), thinlens_scene(R"(<integrator type="bdpt"/>)", 32, 32)}) {
        auto scene = load(xml);
        const auto pool = path_pool(*scene, 300, 6, 4);
        auto mut = make_mutator("lens", *scene, {});
        auto T = [&](const Path &a, const Path &b, const MutationRecord &) {
            return lens_T(*scene, a, b);
        };
        const BalanceStats st = run(*scene, pool, *mut, 1500, 12, T);
        EXPECT_GT(st.checked, 1000);
        std::printf("lens (%s): %d proposals checked, worst relative error %.2g\n",
                    scene->sensor().is_pinhole() ? "pinhole" : "thin lens", st.checked, st.worst);
    }
}

TEST(DetailedBalance, DeltaPaths) {
    for (auto fn : {glass_point_scene, glass_box_scene}) {
        auto scene = load(fn(32, 32));
        const auto pool = path_pool(*scene, 3000, 7, 6);
        const Vec2i size = scene->sensor().film().size();
        const double r2 = std::sqrt(0.05 * size.x * size.y / M_PI),
                     pixel = 45 * M_PI / 180 / size.x;
        const LogRadius angle{0.1 * pixel, r2 * pixel};
        const LogRadius chain_angle{0.0001 * M_PI / 180, 0.1 * M_PI / 180};
        for (const char *name : {"bidirectional", "lens", "caustic", "multichain"}) {
            auto mut = make_mutator(name, *scene, {});
            std::function<double(const Path &, const Path &, const MutationRecord &)> q;
            const std::string nm = name;
            if (nm == "bidirectional")
                q = [&](const Path &a, const Path &b, const MutationRecord &r) {
                    return bidir_Q(*scene, a, b, r.l, r.m, MutatorSettings{});
                };
            else if (nm == "lens")
                q = [&](const Path &a, const Path &b, const MutationRecord &r) {
                    return lens_T(*scene, a, b) / contribution_in(*scene, b, r.l + 1);
                };
            else if (nm == "caustic")
                q = [&](const Path &a, const Path &b, const MutationRecord &r) {
                    const int k = r.l;
                    const double theta = angle_between(edge_direction(a.x[k], a.x[k + 1]),
                                                       edge_direction(b.x[k], b.x[k + 1]));
                    const Vec3 d = b.x[k + 1].p - b.x[k].p;
                    const double conv = std::abs(dot(b.x[k + 1].n, normalize(d))) / squared_norm(d);
                    // Veach's scale: camera edge length over the light chain's length (of a).
                    double chain = 0;
                    for (int i = k; i + 2 < a.n; ++i) chain += norm(a.x[i + 1].p - a.x[i].p);
                    const double f = norm(a.x[a.n - 1].p - a.x[a.n - 2].p) / chain;
                    const double t1 = angle.r1 * f, t2 = angle.r2 * f;
                    if (theta < t1 || theta > t2) return 0.0;
                    return 1 / (theta * std::log(t2 / t1)) / (2 * M_PI * std::sin(theta)) * conv /
                           contribution_in(*scene, b, b.n - 1);
                };
            else if (nm == "multichain")
                q = [&](const Path &a, const Path &b, const MutationRecord &r) {
                    std::vector<int> chain;
                    int e = 0;
                    if (!static_cast<const MultiChainPerturbation &>(*mut).structure(b, chain, e))
                        return 0.0;
                    double t = lens_T(*scene, a, b);
                    for (int d : chain) {
                        // The old direction carried into the new vertex's shading frame.
                        const Vec3 w_old = normalize(a.x[d - 1].p - a.x[d].p);
                        const Vec3 base = normalize(
                            b.x[d].si.sh_frame.to_world(a.x[d].si.sh_frame.to_local(w_old)));
                        const Vec3 dv = b.x[d - 1].p - b.x[d].p;
                        const double theta = angle_between(base, normalize(dv));
                        t *= chain_angle.pdf(theta) / (2 * M_PI * std::sin(theta)) *
                             std::abs(dot(b.x[d - 1].n, normalize(dv))) / squared_norm(dv);
                    }
                    return t / contribution_in(*scene, b, e);
                };
            const BalanceStats st = run(*scene, pool, *mut, 300, 13, nullptr, q);
            std::printf("%s: %d proposals, %d reversible, %d Q ratios checked (worst %.2g)\n", name,
                        st.proposals, st.reversible, st.checked, st.worst);
            if (std::string(name) != "multichain" || fn == glass_box_scene) {
                EXPECT_GT(st.proposals, 20) << name;
            }
        }
    }
}

// An orthographic sensor (a Dirac direction per film point): every path has the delta sensor
// vertex, so Q is checked against the independent densities over C_k p_k (z_1's camera density is
// the discrete 1 of the Dirac direction, z_0's the film's 1 / A). The lens perturbation moves the
// film point (a translation: constant film Jacobian); the multi-chain perturbation's lens part
// too (kept vertices, caches, reversibility); the caustic perturbation, which ends on a
// connection to the sensor, is never suitable.
TEST(DetailedBalance, OrthographicPaths) {
    const std::string box = with_ortho_sensor(glass_box_scene(32, 32), 32, 32, "0.9, 0.7, -3.4",
                                              "0, 0, 0", 1.25);
    const std::string point = with_ortho_sensor(glass_point_scene(32, 32), 32, 32,
                                                "0, 1.2, -3.2", "0, -0.5, 0", 1.1);
    for (const std::string *xml : {&box, &point}) {
        auto scene = load(*xml);
        ASSERT_TRUE(scene->sensor().delta_direction());
        const auto pool = path_pool(*scene, 3000, 7, 21);
        auto caustic = make_mutator("caustic", *scene, {});
        for (const PooledPath &pp : pool) EXPECT_EQ(caustic->suitability(pp.path), 0);
        for (const char *name : {"bidirectional", "bidirectional6", "lens", "multichain"}) {
            const bool ex = std::string(name) == "bidirectional6";
            const MutatorSettings ms = ex ? MutatorSettings{6, true} : MutatorSettings{};
            auto mut = make_mutator(ex ? "bidirectional" : name, *scene, ms);
            // Q against the independent densities (bidirectional, lens); none for multichain.
            const bool lens = std::string(name) == "lens";
            const bool with_q = std::string(name) != "multichain";
            auto q = [&](const Path &a, const Path &b, const MutationRecord &r) {
                if (lens) return lens_T(*scene, a, b) / contribution_in(*scene, b, r.l + 1);
                return bidir_Q(*scene, a, b, r.l, r.m, ms);
            };
            // With the direct component excluded, the chains' states have 3 edges or more.
            std::vector<PooledPath> states;
            for (const PooledPath &pp : pool)
                if (!ms.exclude_direct || pp.path.edges() >= 3) states.push_back(pp);
            const BalanceStats st = with_q ? run(*scene, states, *mut, 300, 23, nullptr, q)
                                           : run(*scene, states, *mut, 300, 23, nullptr);
            std::printf("orthographic %s: %d proposals, %d reversible, %d Q ratios checked "
                        "(worst %.2g)\n",
                        name, st.proposals, st.reversible, st.checked, st.worst);
            if (with_q) {
                EXPECT_GT(st.checked, 100) << name;
            } else if (xml == &box) {
                EXPECT_GT(st.proposals, 20) << name;
            }
        }
    }
}

TEST(DetailedBalance, SpecularChainsLeftToTheDirectPassAreNeverProposed) {
    // With exclude_chains (the direct pass renders the specular chains, E S+ L), no mutator
    // returns a proposal whose every interior vertex is specular (specular_chain_path); the
    // chains' target is 0 there. Without it the bidirectional mutation does propose them in the
    // glass scene (the light seen through the sphere), so the count can fail.
    auto scene = load(light_behind_glass_scene(integrator_block("bdpt", 6), 16, 16));
    const auto pool = path_pool(*scene, 3000, 6, 41);
    std::vector<const Path *> states;
    for (const PooledPath &pp : pool)
        if (pp.path.edges() >= 3 && !specular_chain_path(pp.path)) states.push_back(&pp.path);
    ASSERT_GT(states.size(), 200u);
    auto chain_proposals = [&](const char *name, bool exclude, int count, int *proposals) {
        MutatorSettings ms;
        ms.max_depth = 6;
        ms.exclude_direct = true;
        ms.exclude_chains = exclude;
        auto mut = make_mutator(name, *scene, ms);
        IndependentSampler rng(3);
        Path y;
        int chains = 0;
        *proposals = 0;
        for (int i = 0; i < count; ++i) {
            const Path &x = *states[size_t(i) % states.size()];
            if (mut->suitability(x) <= 0) continue;
            rng.start(17, Vec2i(i, 0), 0);
            MutationRecord rec;
            if (!mut->sample(*scene, rng, x, y, rec)) continue;
            ++*proposals;
            chains += specular_chain_path(y);
        }
        return chains;
    };
    int proposals = 0;
    const int without = chain_proposals("bidirectional", false, 100000, &proposals);
    std::printf("bidirectional without exclude_chains: %d of %d proposals are specular chains\n",
                without, proposals);
    EXPECT_GT(without, 10);
    for (const char *name : {"bidirectional", "lens", "caustic", "multichain", "manifold"}) {
        EXPECT_EQ(chain_proposals(name, true, 20000, &proposals), 0) << name;
        EXPECT_GT(proposals, 100) << name;
    }
}
