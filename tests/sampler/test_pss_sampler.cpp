// The primary-sample-space sampler [Kelemen02]: large steps give uniform samples (chi-square
// in 1D and 2D), the small-step mutation is symmetric (T(x -> y) = T(y -> x) on a histogram of
// transitions) with log-uniform sizes in [s1, s2], reject restores the exact previous values,
// lazily updated coordinates see the missed mutations, and replay reproduces a source sampler.

#include "speculum/sampler/pss_sampler.h"
#include "support/chi2.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <optional>

using namespace speculum;
using namespace speculum::test;

namespace {

double chi2_uniform(const std::vector<double> &count, double total) {
    const double e = total / count.size();
    double c = 0;
    for (double n : count) c += (n - e) * (n - e) / e;
    return chi2_survival(c, int(count.size()) - 1);
}

} // namespace

TEST(PSSSampler, LargeStepsAreUniform) {
    PCG32 rng(1, 2);
    PSSSampler s(&rng);
    const int bins = 64, iters = 200000;
    std::vector<double> c0(bins), c3(bins);
    for (int i = 0; i < iters; ++i) {
        s.set_large_step(true);
        const Float a = s.next_1d();
        s.next_2d();
        const Float d = s.next_1d();
        ASSERT_GE(a, 0);
        ASSERT_LT(a, 1);
        c0[int(a * bins)] += 1;
        c3[int(d * bins)] += 1;
        (i % 3 ? s.accept() : s.reject());
    }
    const double p0 = chi2_uniform(c0, iters), p3 = chi2_uniform(c3, iters);
    std::printf("large steps: p %.3f, %.3f\n", p0, p3);
    EXPECT_GT(p0, 0.0005);
    EXPECT_GT(p3, 0.0005);
}

TEST(PSSSampler, LargeStepPairsAreUniform2D) {
    PCG32 rng(3, 4);
    PSSSampler s(&rng);
    Chi2Options o;
    o.samples = 200000;
    o.res_x = o.res_y = 16;
    const Chi2Result r = chi2_square(
        [&](PCG32 &) -> std::optional<Vec2> {
            s.set_large_step(true);
            const Vec2 v = s.next_2d();
            s.accept();
            return v;
        },
        [](const Vec2 &) { return 1.0; }, o);
    EXPECT_TRUE(r.passed) << r.message;
}

TEST(PSSSampler, SmallStepIsSymmetric) {
    // Transitions of uniformly distributed points over a 256-bin histogram of (x, y): the
    // counts of (i, j) and (j, i) have equal expectations when T is symmetric.
    PCG32 rng(5, 6), xr(7, 8);
    PSSSampler s(&rng);
    const int bins = 256, n = 2000000;
    std::vector<double> m(size_t(bins) * bins);
    std::vector<double> log_size(32);
    const double s1 = 1.0 / 1024, s2 = 1.0 / 64;
    for (int i = 0; i < n; ++i) {
        const Float x = xr.next_double(), y = s.mutate(x);
        ASSERT_GE(y, 0);
        ASSERT_LT(y, 1);
        m[size_t(x * bins) * bins + size_t(y * bins)] += 1;
        double d = std::abs(y - x);
        d = std::min(d, 1 - d); // wrapped distance
        const double t = (std::log(d) - std::log(s1)) / (std::log(s2) - std::log(s1));
        ASSERT_GT(t, -1e-9);
        ASSERT_LT(t, 1 + 1e-9);
        log_size[std::min(31, int(t * 32))] += 1;
    }
    double chi = 0;
    int dof = 0;
    for (int i = 0; i < bins; ++i)
        for (int j = i + 1; j < bins; ++j) {
            const double a = m[size_t(i) * bins + j], b = m[size_t(j) * bins + i];
            if (a + b < 10) continue;
            chi += (a - b) * (a - b) / (a + b);
            ++dof;
        }
    const double p = chi2_survival(chi, dof);
    std::printf("symmetry: chi2 %.1f, %d pairs, p %.3f\n", chi, dof, p);
    EXPECT_GT(dof, 500);
    EXPECT_GT(p, 0.0005);
    // Mutation sizes are log-uniform in [s1, s2].
    const double ps = chi2_uniform(log_size, n);
    std::printf("log-uniform sizes: p %.3f\n", ps);
    EXPECT_GT(ps, 0.0005);
}

TEST(PSSSampler, RejectRestoresExactValues) {
    // Iterations read a varying number of coordinates (path lengths vary) and are accepted or
    // rejected at random. After a reject every coordinate is back to its value before the
    // iteration, bit for bit: untouched ones trivially, and every read one that was up to date
    // (read in the last accepted iteration). (Coordinates that lagged behind were first brought
    // up to date lazily, to a value the state defines only when read.)
    PCG32 rng(9, 10), choice(11, 12);
    PSSSampler s(&rng);
    std::vector<uint64_t> stamp; // time of the accepted iteration that last read the coordinate
    int rejected = 0, checked = 0, changed = 0;
    for (int it = 0; it < 20000; ++it) {
        const uint64_t T = s.time();
        const bool large = choice.next_double() < 0.3;
        s.set_large_step(large);
        std::vector<Float> before(s.size());
        for (size_t i = 0; i < s.size(); ++i) before[i] = s.value(i);
        const int n = it % 40 == 0 ? int(s.size()) + 1 : 1 + int(choice.next_bounded(12));
        std::vector<Float> proposed(n);
        for (int i = 0; i < n; ++i) proposed[i] = s.next_1d();
        if (choice.next_double() < 0.5) {
            s.accept();
            if (stamp.size() < size_t(n)) stamp.resize(n, 0);
            for (int i = 0; i < n; ++i) stamp[i] = T;
            for (int i = 0; i < n; ++i) ASSERT_EQ(s.value(i), proposed[i]);
        } else {
            s.reject();
            ++rejected;
            for (size_t i = 0; i < before.size(); ++i) {
                const bool read = i < size_t(n);
                if (read && !(T > 0 && i < stamp.size() && stamp[i] == T - 1)) continue;
                const Float v = s.value(i);
                ASSERT_EQ(std::memcmp(&before[i], &v, sizeof(Float)), 0)
                    << "iteration " << it << " coordinate " << i << (read ? " (read)" : "");
                if (read) {
                    ++checked;
                    changed += proposed[i] != before[i];
                }
            }
        }
    }
    std::printf("%d rejects, %d restored coordinates checked (%d had changed)\n", rejected, checked,
                changed);
    EXPECT_GT(rejected, 5000);
    EXPECT_GT(checked, 5000);
    EXPECT_GT(changed, checked / 2);
}

TEST(PSSSampler, LazyCoordinatesCatchUp) {
    // A coordinate read only every k-th iteration has moved by k small steps: compared with an
    // eager copy that reads it every iteration (same mutation random numbers cannot be shared,
    // so compare distributions: the mean |displacement| after k steps grows with k).
    const int k = 16, trials = 20000;
    double lazy = 0, single = 0;
    for (int t = 0; t < trials; ++t) {
        PCG32 rng(100 + t, 7);
        PSSSampler s(&rng);
        const Float x0 = s.next_1d(); // iteration 0 creates it
        s.accept();
        for (int i = 1; i < k; ++i) {
            s.set_large_step(false);
            s.accept(); // iterations that do not read it
        }
        s.set_large_step(false);
        const Float xk = s.next_1d();
        double d = std::abs(xk - x0);
        lazy += std::min(d, 1 - d);
        const Float x1 = s.mutate(x0);
        d = std::abs(x1 - x0);
        single += std::min(d, 1 - d);
    }
    lazy /= trials;
    single /= trials;
    // k independent symmetric steps: E|sum| ~ sqrt(k) E|step| (roughly; > 2x for k = 16).
    std::printf("mean displacement: one step %.5f, %d steps %.5f\n", single, k, lazy);
    EXPECT_GT(lazy, 2.5 * single);
    EXPECT_LT(lazy, 5.0 * single);
}

TEST(PSSSampler, ReplayReproducesSource) {
    IndependentSampler src(1), ref(1);
    src.start(3, Vec2i(1, 2), 5);
    ref.start(3, Vec2i(1, 2), 5);
    PCG32 rng(1, 1);
    PSSSampler a(&rng), b(&rng);
    a.set_replay(&src);
    b.set_replay(&src);
    // Two streams pulling from one source in consumption order.
    for (int i = 0; i < 20; ++i) {
        PSSSampler &s = i % 3 ? a : b;
        const Vec2 v = s.next_2d();
        const Vec2 r = ref.next_2d();
        EXPECT_EQ(v.x, r.x);
        EXPECT_EQ(v.y, r.y);
    }
    a.accept();
    b.accept();
    a.set_replay(nullptr);
    // After the first iteration the chain's own generator takes over.
    a.set_large_step(true);
    EXPECT_NE(a.next_1d(), ref.next_1d());
}
