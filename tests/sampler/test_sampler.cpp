// Samplers: reproducibility per (seed, pixel, index), independence across pixels, and the
// stratification that makes the Sobol sampler low-discrepancy.

#include "speculum/sampler/sampler.h"

#include <gtest/gtest.h>

#include <set>
#include <vector>

using namespace speculum;

TEST(Sampler, RestartReproducesTheSameStream) {
    IndependentSampler ind(16);
    SobolSampler sob(16, "sobol");
    for (Sampler *s : std::initializer_list<Sampler *>{&ind, &sob}) {
        s->start(3, {5, 7}, 2);
        const Float a = s->next_1d();
        const Vec2 b = s->next_2d();
        s->start(3, {5, 7}, 2);
        EXPECT_EQ(s->next_1d(), a);
        EXPECT_EQ(s->next_2d(), b);
        s->start(3, {5, 8}, 2); // another pixel
        EXPECT_NE(s->next_1d(), a);
        s->start(4, {5, 7}, 2); // another seed
        EXPECT_NE(s->next_1d(), a);
    }
}

TEST(Sampler, ValuesInUnitInterval) {
    SobolSampler s(1, "sobol");
    IndependentSampler r(1);
    for (uint32_t i = 0; i < 4096; ++i) {
        s.start(1, {int(i % 7), 3}, i);
        r.start(1, {int(i % 7), 3}, i);
        for (int d = 0; d < 8; ++d) {
            const Float a = s.next_1d(), b = r.next_1d();
            ASSERT_TRUE(a >= 0 && a < 1);
            ASSERT_TRUE(b >= 0 && b < 1);
        }
    }
}

TEST(Sampler, SobolIsStratifiedInEveryDimension) {
    // For N = 2^m samples of one pixel, each 1D dimension puts exactly one sample in each of the
    // N intervals [k/N, (k+1)/N), and each 2D pair is a (0, m, 2)-net: exactly one sample in
    // every elementary interval of area 1/N [Owen scrambling preserves this].
    const uint32_t m = 6, N = 1u << m;
    SobolSampler s(N, "sobol");
    std::vector<std::vector<Float>> dims(6, std::vector<Float>(N));
    for (uint32_t i = 0; i < N; ++i) {
        s.start(11, {2, 9}, i);
        dims[0][i] = s.next_1d();
        const Vec2 a = s.next_2d();
        dims[1][i] = a.x;
        dims[2][i] = a.y;
        const Vec2 b = s.next_2d();
        dims[3][i] = b.x;
        dims[4][i] = b.y;
        dims[5][i] = s.next_1d();
    }
    for (auto &d : dims) {
        std::set<uint32_t> cells;
        for (Float v : d) cells.insert(uint32_t(v * N));
        EXPECT_EQ(cells.size(), N);
    }
    for (int pair : {1, 3}) {
        for (uint32_t k = 0; k <= m; ++k) { // cells of 2^k x 2^(m-k)
            std::set<std::pair<uint32_t, uint32_t>> cells;
            for (uint32_t i = 0; i < N; ++i)
                cells.insert({uint32_t(dims[pair][i] * (1u << k)),
                              uint32_t(dims[pair + 1][i] * (1u << (m - k)))});
            EXPECT_EQ(cells.size(), N) << "pair " << pair << " k " << k;
        }
    }
    // Independent samples are not stratified (this test can tell the difference).
    IndependentSampler ind(N);
    std::set<uint32_t> cells;
    for (uint32_t i = 0; i < N; ++i) {
        ind.start(11, {2, 9}, i);
        cells.insert(uint32_t(ind.next_1d() * N));
    }
    EXPECT_LT(cells.size(), N);
}

TEST(Sampler, MeanOfManySamplesIsOneHalf) {
    // Across pixels, both samplers are unbiased: the mean of U(0,1) is 1/2 with standard error
    // 1 / sqrt(12 n).
    const int n = 20000;
    for (int which = 0; which < 2; ++which) {
        std::unique_ptr<Sampler> s;
        if (which) s = std::make_unique<SobolSampler>(4, "sobol");
        else s = std::make_unique<IndependentSampler>(4);
        double sum = 0;
        for (int i = 0; i < n; ++i) {
            s->start(5, {i, i / 3}, uint32_t(i % 4));
            s->next_2d();
            sum += s->next_1d();
        }
        EXPECT_NEAR(sum / n, 0.5, 5 / std::sqrt(12.0 * n));
    }
}
