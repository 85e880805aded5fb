// The chi-square harness itself: it accepts correct samplers and rejects wrong ones, so the
// BSDF and emitter tests built on it can fail.

#include "speculum/core/warp.h"
#include "support/chi2.h"

#include <gtest/gtest.h>

using namespace speculum;
using namespace speculum::test;

TEST(Chi2, SurvivalFunctionKnownValues) {
    // chi2 with 1 dof: P(X >= 3.841) = 0.05; 10 dof: P(X >= 18.307) = 0.05; 2 dof: exp(-x/2).
    EXPECT_NEAR(chi2_survival(3.841459, 1), 0.05, 1e-5);
    EXPECT_NEAR(chi2_survival(18.307038, 10), 0.05, 1e-5);
    EXPECT_NEAR(chi2_survival(5.0, 2), std::exp(-2.5), 1e-12);
    EXPECT_NEAR(chi2_survival(150, 100), 0.000898, 2e-5);
}

TEST(Chi2, AcceptsCosineHemisphereAndRejectsWrongPdf) {
    auto sample = [](PCG32 &rng) -> std::optional<DirectionSample> {
        return DirectionSample{warp::square_to_cosine_hemisphere({rng.next_double(), rng.next_double()})};
    };
    Chi2Options o;
    o.samples = 200000;
    const auto good = chi2_directions(sample, [](const Vec3 &v) { return warp::square_to_cosine_hemisphere_pdf(v); }, {}, o);
    EXPECT_TRUE(good.passed) << good.message;
    // Claiming a uniform hemisphere density for cosine samples must fail.
    const auto bad = chi2_directions(sample, [](const Vec3 &v) { return warp::square_to_uniform_hemisphere_pdf(v) * (v.z >= 0); }, {}, o);
    EXPECT_FALSE(bad.passed) << bad.message;
}

TEST(Chi2, DiscreteCellsAndFailures) {
    // 30 % delta outcome 0, 20 % failure, 50 % uniform sphere.
    auto sample = [](PCG32 &rng) -> std::optional<DirectionSample> {
        const double u = rng.next_double();
        if (u < 0.3) return DirectionSample{{0, 0, 1}, 0};
        if (u < 0.5) return std::nullopt;
        return DirectionSample{warp::square_to_uniform_sphere({rng.next_double(), rng.next_double()})};
    };
    Chi2Options o;
    o.samples = 200000;
    auto pdf = [](const Vec3 &) { return 0.5 * Inv4Pi; };
    EXPECT_TRUE(chi2_directions(sample, pdf, {0.3}, o).passed);
    EXPECT_FALSE(chi2_directions(sample, pdf, {0.35}, o).passed); // wrong mass
    EXPECT_FALSE(chi2_directions(sample, [](const Vec3 &) { return 0.6 * Inv4Pi; }, {0.3}, o).passed);
}

TEST(Chi2, SquareDensities) {
    // Density 2x on [0,1]^2, sampled by sqrt(u).
    auto sample = [](PCG32 &rng) -> std::optional<Vec2> {
        return Vec2(std::sqrt(rng.next_double()), rng.next_double());
    };
    Chi2Options o;
    o.samples = 200000;
    EXPECT_TRUE(chi2_square(sample, [](const Vec2 &p) { return 2 * p.x; }, o).passed);
    EXPECT_FALSE(chi2_square(sample, [](const Vec2 &) { return 1.0; }, o).passed);
}
