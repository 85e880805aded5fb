// Phase functions: chi-square of `sample` against `pdf` (isotropic, HG at g = -0.7, 0, 0.3, 0.9,
// Rayleigh), eval == pdf and sample weights of 1 (the models are normalised and sampled
// exactly), normalisation and mean cosine by quadrature (which pins down Mitsuba's sign
// convention: g > 0 scatters forward, wo near -wi), and reciprocity.

#include "speculum/core/frame.h"
#include "speculum/medium/phase.h"
#include "support/chi2.h"

#include <gtest/gtest.h>

#include <memory>
#include <vector>

using namespace speculum;
using namespace speculum::test;

namespace {

struct Model {
    std::string label;
    std::shared_ptr<PhaseFunction> phase;
    Float mean_cosine;
};

std::vector<Model> models() {
    return {
        {"isotropic", std::make_shared<IsotropicPhase>(), 0},
        {"hg(-0.7)", std::make_shared<HGPhase>(-0.7), -0.7},
        {"hg(0)", std::make_shared<HGPhase>(0.0), 0},
        {"hg(0.3)", std::make_shared<HGPhase>(0.3), 0.3},
        {"hg(0.9)", std::make_shared<HGPhase>(0.9), 0.9},
        {"rayleigh", std::make_shared<RayleighPhase>(), 0},
    };
}

const Vec3 kWi = normalize(Vec3(0.3, -0.5, 0.81));

/// integral over the sphere of f(wo) p(wi, wo), by the midpoint rule in the deflection angle's
/// cosine (fine near the forward peak) and azimuth around -wi.
Float integrate(const PhaseFunction &p, const Vec3 &wi, const std::function<Float(Float)> &f) {
    const Frame frame(-wi);
    const int nmu = 20000, nphi = 8;
    Float sum = 0;
    for (int i = 0; i < nmu; ++i) {
        const Float mu = -1 + (i + 0.5) * 2.0 / nmu;
        const Float s = safe_sqrt(1 - mu * mu);
        for (int j = 0; j < nphi; ++j) {
            const Float phi = (j + 0.5) * 2 * Pi / nphi;
            const Vec3 wo = frame.to_world(Vec3(s * std::cos(phi), s * std::sin(phi), mu));
            sum += f(mu) * p.eval(wi, wo);
        }
    }
    return sum * (2.0 / nmu) * (2 * Pi / nphi);
}

} // namespace

TEST(Phase, ChiSquareSampleMatchesPdf) {
    const auto ms = models();
    uint64_t seed = 10;
    for (const Model &m : ms) {
        auto sample = [&](PCG32 &rng) -> std::optional<DirectionSample> {
            auto s = m.phase->sample(kWi, {rng.next_double(), rng.next_double()});
            if (!s) return std::nullopt;
            return DirectionSample{s->wo};
        };
        auto pdf = [&](const Vec3 &wo) -> double { return m.phase->pdf(kWi, wo); };
        Chi2Options o;
        o.samples = 400000;
        o.res_x = 20;
        o.res_y = 40;
        o.seed = ++seed; // independent streams per model
        o.test_count = int(ms.size());
        const Chi2Result r = chi2_directions(sample, pdf, {}, o);
        EXPECT_TRUE(r.passed) << m.label << ": " << r.message;
        std::printf("%s: %s\n", m.label.c_str(), r.message.c_str());
    }
}

// A wrong sampler must fail the same test: HG(0.3) sampled, HG(0.35) claimed.
TEST(Phase, ChiSquareDetectsAWrongG) {
    HGPhase sampled(0.3), claimed(0.35);
    auto sample = [&](PCG32 &rng) -> std::optional<DirectionSample> {
        return DirectionSample{sampled.sample(kWi, {rng.next_double(), rng.next_double()})->wo};
    };
    Chi2Options o;
    o.samples = 400000;
    const Chi2Result r = chi2_directions(
        sample, [&](const Vec3 &wo) -> double { return claimed.pdf(kWi, wo); }, {}, o);
    EXPECT_FALSE(r.passed) << r.message;
}

TEST(Phase, EvalEqualsPdfAndSampleWeights) {
    PCG32 rng(7, 1);
    for (const Model &m : models()) {
        for (int i = 0; i < 2000; ++i) {
            auto s = m.phase->sample(kWi, {rng.next_double(), rng.next_double()});
            ASSERT_TRUE(s) << m.label;
            EXPECT_NEAR(norm(s->wo), 1, 1e-12) << m.label;
            EXPECT_EQ(s->weight, 1) << m.label;
            const Float e = m.phase->eval(kWi, s->wo);
            EXPECT_NEAR(s->pdf, e, 1e-12 * e) << m.label;
            EXPECT_NEAR(m.phase->pdf(kWi, s->wo), e, 1e-12 * e) << m.label;
        }
    }
}

TEST(Phase, NormalisedWithMeanCosine) {
    for (const Model &m : models()) {
        const Float total = integrate(*m.phase, kWi, [](Float) { return 1.0; });
        EXPECT_NEAR(total, 1, 2e-5) << m.label;
        // cos(theta) = mu = -dot(wi, wo): the mean cosine is g for HG.
        const Float mean = integrate(*m.phase, kWi, [](Float mu) { return mu; });
        EXPECT_NEAR(mean, m.mean_cosine, 2e-5) << m.label;
        EXPECT_EQ(m.phase->mean_cosine(), m.mean_cosine) << m.label;
    }
}

TEST(Phase, SampledMeanCosineIsG) {
    PCG32 rng(3, 5);
    for (const Float g : {-0.7, 0.3, 0.9}) {
        HGPhase p(g);
        const int n = 200000;
        double sum = 0, sum2 = 0;
        for (int i = 0; i < n; ++i) {
            const Float mu = -dot(kWi, p.sample(kWi, {rng.next_double(), rng.next_double()})->wo);
            sum += mu;
            sum2 += mu * mu;
        }
        const double mean = sum / n, se = std::sqrt((sum2 / n - mean * mean) / n);
        EXPECT_NEAR(mean, g, 5 * se) << "g = " << g;
    }
}

TEST(Phase, HGMatchesMitsubaConvention) {
    // Mitsuba 0.6: p = (1 - g^2) / (4 pi (1 + g^2 + 2 g dot(wi, wo))^{3/2}).
    HGPhase p(0.9);
    const Vec3 wo = normalize(Vec3(-0.2, 0.4, -0.7));
    const Float t = 1 + 0.81 + 2 * 0.9 * dot(kWi, wo);
    EXPECT_NEAR(p.eval(kWi, wo), Inv4Pi * (1 - 0.81) / (t * std::sqrt(t)), 1e-14);
    EXPECT_GT(p.eval(kWi, -kWi), 100 * p.eval(kWi, kWi)); // forward = continuing along -wi
    EXPECT_NEAR(p.eval(kWi, -kWi), Inv4Pi * (1 + 0.9) / ((1 - 0.9) * (1 - 0.9)), 1e-10);
    EXPECT_THROW(HGPhase(1.0), std::invalid_argument);
    EXPECT_THROW(HGPhase(-1.0), std::invalid_argument);
}

TEST(Phase, RayleighValues) {
    RayleighPhase p;
    EXPECT_NEAR(p.eval(kWi, kWi), 3 / (8 * Pi), 1e-14);
    const Frame f(kWi);
    EXPECT_NEAR(p.eval(kWi, f.s), 3 / (16 * Pi), 1e-14);
}

TEST(Phase, Reciprocal) {
    PCG32 rng(11, 2);
    for (const Model &m : models())
        for (int i = 0; i < 500; ++i) {
            const Vec3 a = normalize(
                Vec3(rng.next_double() - 0.5, rng.next_double() - 0.5, rng.next_double() - 0.5));
            const Vec3 b = normalize(
                Vec3(rng.next_double() - 0.5, rng.next_double() - 0.5, rng.next_double() - 0.5));
            EXPECT_NEAR(m.phase->eval(a, b), m.phase->eval(b, a), 1e-12 * m.phase->eval(a, b))
                << m.label;
        }
}

// The long version: ten times the samples on a finer grid (ctest label "long").
TEST(LongPhase, ChiSquareFine) {
    const auto ms = models();
    for (const Model &m : ms) {
        auto sample = [&](PCG32 &rng) -> std::optional<DirectionSample> {
            return DirectionSample{
                m.phase->sample(kWi, {rng.next_double(), rng.next_double()})->wo};
        };
        Chi2Options o;
        o.samples = 4000000;
        o.res_x = 40;
        o.res_y = 80;
        o.seed = 2;
        o.test_count = int(ms.size());
        const Chi2Result r = chi2_directions(
            sample, [&](const Vec3 &wo) -> double { return m.phase->pdf(kWi, wo); }, {}, o);
        EXPECT_TRUE(r.passed) << m.label << ": " << r.message;
        std::printf("%s: %s\n", m.label.c_str(), r.message.c_str());
    }
}
