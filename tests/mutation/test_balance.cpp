// Detailed balance of every mutation, numerically [Veach97, Sec. 11.3]: for random states x
// (BDPT paths) and proposals y, Q(y -> x | reverse(rec)) / Q(x -> y | rec) must equal
// f(y) T(y -> x) / (f(x) T(x -> y)), with f = path_contribution() and T recomputed here
// independently (Veach's discrete probabilities written out again, vertex densities from
// vertex_pdf / light_origin_pdf). Paths with delta vertices have no area-measure f: for them
// the test checks reversibility (Q of the reverse move is positive), that the kept vertices are
// bit-identical, that the perturbations keep every vertex's type and component, and that the
// caches of y agree with a fresh assign(). Convergence (test_metropolis) covers the rest.

#include "mutation_support.h"

#include "speculum/mutation/bidirectional.h"
#include "speculum/sensor/sensor.h"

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

bool same_bits(const Vec3 &a, const Vec3 &b) { return std::memcmp(&a, &b, sizeof(Vec3)) == 0; }

struct BalanceStats {
    int proposals = 0, checked = 0, reversible = 0;
    double worst = 0;
};

/// Proposes from random pool states; checks kept vertices, caches, reversibility, and (without
/// delta vertices, when `T` is given) the Q ratio.
BalanceStats run(const Scene &scene, const std::vector<PooledPath> &pool, Mutator &mut, int want,
                 uint64_t seed,
                 const std::function<double(const Path &, const Path &, const MutationRecord &)> &T) {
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
                if (x.is_specular(i)) EXPECT_EQ(x.x[i].component, y.x[i].component);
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
        // at a delta vertex (L D S S E with the sensor kept): then Q(y -> x) = 0 rejects it.
        if (!delta || std::string(mut.name()) != "bidirectional")
            EXPECT_GT(q_yx, 0) << mut.name() << ": n " << n << " -> " << ny << ", l " << rec.l
                               << " m " << rec.m << " s' " << rec.added_light << " t' "
                               << rec.added_camera << " x0 degenerate " << x.x[0].degenerate
                               << " y0 degenerate " << y.x[0].degenerate << " rev m " << rev.m;
        st.reversible += q_yx > 0;
        if (delta || !T || !(q_xy > 0)) continue;
        const double fx = area_contribution(scene, x), fy = area_contribution(scene, y);
        const double expect = fy * T(y, x, rev) / (fx * T(x, y, rec));
        const double got = q_yx / q_xy;
        const double e = rel_diff(got, expect);
        st.worst = std::max(st.worst, e);
        EXPECT_LT(e, 1e-6) << mut.name() << ": n " << n << " -> " << ny << ", l " << rec.l
                           << " m " << rec.m << ": Q ratio " << got << ", expected " << expect;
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
        std::printf("bidirectional (max_depth %d): %d proposals checked, worst relative error %.2g\n",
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
    auto scene = load(diffuse_box_scene(32, 32));
    const auto pool = path_pool(*scene, 300, 6, 4);
    auto mut = make_mutator("lens", *scene, {});
    auto T = [&](const Path &a, const Path &b, const MutationRecord &) {
        return lens_T(*scene, a, b);
    };
    const BalanceStats st = run(*scene, pool, *mut, 1500, 12, T);
    EXPECT_GT(st.checked, 1000);
    std::printf("lens: %d proposals checked, worst relative error %.2g\n", st.checked, st.worst);
}

TEST(DetailedBalance, DeltaPathsReversible) {
    for (auto fn : {glass_point_scene, glass_box_scene}) {
        auto scene = load(fn(32, 32));
        const auto pool = path_pool(*scene, 3000, 7, 6);
        for (const char *name : {"bidirectional", "lens", "caustic", "multichain"}) {
            auto mut = make_mutator(name, *scene, {});
            const BalanceStats st = run(*scene, pool, *mut, 300, 13, nullptr);
            std::printf("%s: %d proposals, %d reversible\n", name, st.proposals, st.reversible);
            if (std::string(name) != "multichain" || fn == glass_box_scene)
                EXPECT_GT(st.proposals, 20) << name;
        }
    }
}
