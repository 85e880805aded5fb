// The smooth dielectric: Fresnel values, Snell's law, lobe selection frequencies, sample
// weights consistent with eval / pdf, and the radiance-mode 1 / eta^2 scaling.

#include "speculum/bsdf/dielectric.h"
#include "speculum/bsdf/fresnel.h"
#include "speculum/core/rng.h"
#include "speculum/core/warp.h"

#include <gtest/gtest.h>

using namespace speculum;

TEST(Fresnel, AnalyticValues) {
    Float cos_t;
    // Normal incidence: ((eta - 1) / (eta + 1))^2 from either side.
    EXPECT_NEAR(fresnel_dielectric(1, 1.5, cos_t), 0.04, 1e-12);
    EXPECT_NEAR(cos_t, -1, 1e-12);
    EXPECT_NEAR(fresnel_dielectric(-1, 1.5, cos_t), 0.04, 1e-12);
    EXPECT_NEAR(cos_t, 1, 1e-12);
    // Brewster's angle: p-polarised reflectance vanishes, F = rs^2 / 2 there.
    const Float tb = std::atan(1.5), ci = std::cos(tb);
    const Float F = fresnel_dielectric(ci, 1.5, cos_t);
    const Float ct = -cos_t;
    const Float rs = (ci - 1.5 * ct) / (ci + 1.5 * ct);
    EXPECT_NEAR(F, 0.5 * rs * rs, 1e-12);
    // Total internal reflection beyond the critical angle from inside.
    const Float crit = std::asin(1 / 1.5);
    EXPECT_EQ(fresnel_dielectric(-std::cos(crit + 0.01), 1.5, cos_t), 1);
    EXPECT_EQ(cos_t, 0);
    EXPECT_LT(fresnel_dielectric(-std::cos(crit - 0.01), 1.5, cos_t), 1);
    EXPECT_EQ(lookup_ior("BK7").value(), 1.5046);
    EXPECT_FALSE(lookup_ior("unobtainium"));
}

TEST(Dielectric, SnellAndSampleWeights) {
    const Float eta = 1.5;
    SmoothDielectric bsdf(eta, Spectrum(1), Spectrum(1));
    SurfaceInteraction si; // flat: shading = geometric frame
    si.n_g = Vec3(0, 0, 1);
    PCG32 rng(3, 4);
    for (TransportMode mode : {TransportMode::Radiance, TransportMode::Importance}) {
        const BSDFContext ctx{mode};
        for (int i = 0; i < 2000; ++i) {
            Vec3 wi = warp::square_to_uniform_sphere({rng.next_double(), rng.next_double()});
            const auto s = bsdf.sample(ctx, si, wi, rng.next_double(), {0.5, 0.5});
            if (!s) continue;
            EXPECT_EQ(s->measure, Measure::Discrete);
            // Weight equals eval / pdf for the sampled direction (same measure).
            const Spectrum f = bsdf.eval(ctx, si, wi, s->wo, Measure::Discrete);
            const Float pdf = bsdf.pdf(ctx, si, wi, s->wo, Measure::Discrete);
            ASSERT_GT(pdf, 0);
            EXPECT_NEAR(s->weight.r, f.r / pdf, 1e-9);
            EXPECT_NEAR(s->pdf, pdf, 1e-12);
            // Smooth measures see nothing of a delta lobe.
            EXPECT_TRUE(bsdf.eval(ctx, si, wi, s->wo).is_black());
            if (s->sampled_flags == BSDFFlags::DeltaTransmission) {
                // Snell: n_i sin_i = n_t sin_t, in the plane of incidence, opposite side.
                const Float ni = wi.z > 0 ? 1 : eta, nt = wi.z > 0 ? eta : 1;
                const Float sin_i = safe_sqrt(1 - wi.z * wi.z), sin_t = safe_sqrt(1 - s->wo.z * s->wo.z);
                EXPECT_NEAR(ni * sin_i, nt * sin_t, 1e-9);
                EXPECT_LT(wi.z * s->wo.z, 0);
                EXPECT_NEAR(cross(Vec3(wi.x, wi.y, 0), Vec3(s->wo.x, s->wo.y, 0)).z, 0, 1e-9);
                EXPECT_LT(wi.x * s->wo.x + wi.y * s->wo.y, 1e-12);
                // Radiance is scaled by (n_i / n_t)^2, importance is not.
                const Float expect = mode == TransportMode::Radiance ? (ni / nt) * (ni / nt) : 1;
                EXPECT_NEAR(s->weight.g, expect, 1e-9);
                EXPECT_NEAR(s->eta, nt / ni, 1e-12);
            } else {
                EXPECT_NEAR(dot(s->wo, reflect_local(wi)), 1, 1e-12);
                EXPECT_NEAR(s->weight.g, 1, 1e-12);
            }
        }
    }
}

TEST(Dielectric, ReflectionIsChosenWithFresnelProbability) {
    // For a fixed wi, the fraction of reflected samples is F; a binomial count of n trials has
    // standard deviation sqrt(n F (1 - F)).
    SmoothDielectric bsdf(1.33, Spectrum(1), Spectrum(1));
    SurfaceInteraction si;
    si.n_g = Vec3(0, 0, 1);
    const Vec3 wi = normalize(Vec3(0.8, 0.1, 0.3));
    Float cos_t;
    const Float F = fresnel_dielectric(wi.z, 1.33, cos_t);
    PCG32 rng(9, 1);
    const int n = 100000;
    int reflected = 0;
    for (int i = 0; i < n; ++i) {
        auto s = bsdf.sample({}, si, wi, rng.next_double(), {0, 0});
        ASSERT_TRUE(s);
        reflected += s->sampled_flags == BSDFFlags::DeltaReflection;
    }
    EXPECT_NEAR(reflected, n * F, 5 * std::sqrt(n * F * (1 - F)));
    // Lobe masks restrict sampling to one component.
    BSDFContext only_t;
    only_t.type_mask = BSDFFlags::DeltaTransmission;
    auto s = bsdf.sample(only_t, si, wi, 0.0, {0, 0});
    ASSERT_TRUE(s);
    EXPECT_EQ(s->sampled_component, 1);
    EXPECT_NEAR(s->weight.r, (1 - F) / (1.33 * 1.33), 1e-12);
}

#include "support/bsdf_check.h"

TEST(DielectricBattery, StandardChecks) {
    test::BSDFCheckOptions o;
    o.incident_cos = {0.9, 0.4, -0.3, -0.9};
    o.reciprocal = false;
    EXPECT_TRUE(test::check_bsdf(SmoothDielectric(1.5, Spectrum(1), Spectrum(1)), "dielectric", o));
}
