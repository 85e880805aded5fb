// pssmlt: stationarity — on small scenes (diffuse Cornell box, glass caustic, glossy
// interreflection) pssmlt converges to bdpt within statistics (K independent seeds per
// integrator, per-region Welch t-test with Sidak correction, the agreement suite's test), in
// every variant (Kelemen or expected-value weights, direct component separate or in the chains,
// multiplexed, unidirectional, two-stage); normalisation (the image mean is bdpt's, within the
// same test); reproducibility (same seed -> the same image bit for bit, for any thread count);
// parameter errors; health counters. Long* versions run more mutations on larger images.

#include "speculum/core/error.h"
#include "speculum/integrator/integrator.h"
#include "speculum/integrator/pssmlt/pssmlt.h"
#include "speculum/sampler/pss_sampler.h"
#include "speculum/scene/loader.h"
#include "speculum/scene/scene.h"
#include "support/agreement.h"
#include "support/fixed_sampler.h"

#include <fmt/format.h>
#include <gtest/gtest.h>

#include <cmath>
#include <map>

using namespace speculum;
using namespace speculum::test;

namespace {

std::string pssmlt_block(int max_depth, const std::string &extra, int lum_samples = 5000) {
    return fmt::format(R"(<integrator type="pssmlt"><integer name="maxDepth" value="{}"/>)"
                       R"(<integer name="luminanceSamples" value="{}"/>{}</integrator>)",
                       max_depth, lum_samples, extra);
}

struct Case {
    int K, w, h, bdpt_spp, mlt_spp;
};
const Case Short{8, 16, 16, 16, 64};
const Case Long{16, 32, 32, 64, 512};

/// pssmlt (with `extra` parameters) against bdpt on one scene.
void check_against_bdpt(SceneFn fn, int max_depth, const std::string &extra, uint64_t seed,
                        const Case &c, const char *what) {
    uint64_t invalid = 0;
    const RegionStats b = render_stats(fn, "bdpt", max_depth, c.bdpt_spp, c.K, c.w, c.h, seed);
    const RegionStats m = render_stats_xml(fn, pssmlt_block(max_depth, extra), c.mlt_spp, c.K, c.w,
                                           c.h, seed + 101, &invalid);
    expect_agree(b, m, c.K, what);
    EXPECT_EQ(invalid, 0u);
}

const char *NoDirect = R"(<integer name="directSamples" value="-1"/>)";
const char *Expected = R"(<boolean name="kelemenStyleWeights" value="false"/>)";
const char *Multiplexed = R"(<boolean name="multiplexed" value="true"/>)";
const char *Unidirectional = R"(<boolean name="bidirectional" value="false"/>)";
const char *TwoStage =
    R"(<boolean name="twoStage" value="true"/><integer name="firstStageSizeReduction" value="4"/>)";

} // namespace

TEST(PSSMLT, AgreesWithBDPTCornell) {
    check_against_bdpt(cornell_scene, 5, "", 100, Short, "bdpt vs pssmlt (cornell)");
}
// A crop window (light-image samples are scaled by film / window pixels and only those landing
// in the window count: BidirPathSampler).
TEST(PSSMLT, AgreesWithBDPTCropWindow) {
    check_against_bdpt(cropped_cornell_scene, 5, NoDirect, 150, Short,
                       "bdpt vs pssmlt (crop window, direct in chains)");
}
TEST(PSSMLT, AgreesWithBDPTCornellDirectInChains) {
    check_against_bdpt(cornell_scene, 5, NoDirect, 200, Short, "bdpt vs pssmlt, directSamples -1");
}
TEST(PSSMLT, AgreesWithBDPTGlassCaustic) {
    check_against_bdpt(glass_scene, 6, "", 300, Short, "bdpt vs pssmlt (glass)");
}
TEST(PSSMLT, AgreesWithBDPTGlassExpectedValues) {
    check_against_bdpt(glass_scene, 6, std::string(NoDirect) + Expected, 400, Short,
                       "bdpt vs pssmlt, expected-value weights (glass)");
}
TEST(PSSMLT, AgreesWithBDPTGlossy) {
    check_against_bdpt(glossy_scene, 5, "", 500, Short, "bdpt vs pssmlt (glossy)");
}
TEST(PSSMLT, MultiplexedAgreesWithBDPTGlass) {
    check_against_bdpt(glass_scene, 6, std::string(NoDirect) + Multiplexed, 600, Short,
                       "bdpt vs multiplexed pssmlt (glass)");
}
TEST(PSSMLT, MultiplexedAgreesWithBDPTCornell) {
    check_against_bdpt(cornell_scene, 5, Multiplexed, 700, Short,
                       "bdpt vs multiplexed pssmlt (cornell)");
}
TEST(PSSMLT, UnidirectionalAgreesWithBDPTCornell) {
    check_against_bdpt(cornell_scene, 5, std::string(NoDirect) + Unidirectional, 800, Short,
                       "bdpt vs unidirectional pssmlt (cornell)");
}
TEST(PSSMLT, TwoStageAgreesWithBDPTGlossy) {
    check_against_bdpt(glossy_scene, 5, TwoStage, 900, Short, "bdpt vs two-stage pssmlt (glossy)");
}
TEST(PSSMLT, TwoStageAgreesWithBDPTCornellDirectInChains) {
    // With the direct component in the chains the importance map varies most (the light).
    check_against_bdpt(cornell_scene, 5, std::string(TwoStage) + NoDirect, 950, Short,
                       "bdpt vs two-stage pssmlt, directSamples -1 (cornell)");
}

TEST(LongPSSMLT, AgreesWithBDPTCornell) {
    check_against_bdpt(cornell_scene, -1, "", 1100, Long, "bdpt vs pssmlt (cornell)");
}
TEST(LongPSSMLT, AgreesWithBDPTGlassCaustic) {
    check_against_bdpt(glass_scene, 8, NoDirect, 1200, Long, "bdpt vs pssmlt (glass)");
}
TEST(LongPSSMLT, AgreesWithBDPTGlossy) {
    check_against_bdpt(glossy_scene, 8, "", 1300, Long, "bdpt vs pssmlt (glossy)");
}
TEST(LongPSSMLT, MultiplexedAgreesWithBDPTGlass) {
    check_against_bdpt(glass_scene, 8, std::string(NoDirect) + Multiplexed, 1400, Long,
                       "bdpt vs multiplexed pssmlt (glass)");
}
TEST(LongPSSMLT, UnidirectionalAgreesWithBDPTGlossy) {
    check_against_bdpt(glossy_scene, 6, Unidirectional, 1500, Long,
                       "bdpt vs unidirectional pssmlt (glossy)");
}
TEST(LongPSSMLT, TwoStageAgreesWithBDPTGlass) {
    check_against_bdpt(glass_scene, 6, TwoStage, 1600, Long, "bdpt vs two-stage pssmlt (glass)");
}

namespace {

RenderResult render_once(const std::string &integrator, uint64_t seed, int threads, int spp = 32) {
    return speculum::test::render_once(glass_scene(integrator, 16, 16), uint64_t(spp), seed,
                                       threads);
}

void expect_identical(const Image &a, const Image &b) {
    ASSERT_EQ(a.width(), b.width());
    ASSERT_EQ(a.height(), b.height());
    int diff = 0;
    for (int y = 0; y < a.height(); ++y)
        for (int x = 0; x < a.width(); ++x) diff += !(a.rgb(x, y) == b.rgb(x, y));
    EXPECT_EQ(diff, 0);
}

} // namespace

TEST(PSSMLT, ReproducibleForAnyThreadCount) {
    for (const std::string &extra : {std::string(""), std::string(Multiplexed)}) {
        const std::string block = pssmlt_block(6, extra, 5000);
        const RenderResult a = render_once(block, 5, 1), b = render_once(block, 5, 2),
                           c = render_once(block, 5, 2), d = render_once(block, 6, 2);
        expect_identical(a.image, b.image);
        expect_identical(b.image, c.image);
        EXPECT_EQ(a.samples, 32u * 256u); // mutations = spp * pixels
        int diff = 0;
        for (int y = 0; y < 16; ++y)
            for (int x = 0; x < 16; ++x) diff += !(a.image.rgb(x, y) == d.image.rgb(x, y));
        EXPECT_GT(diff, 100) << "another seed gives another image";
    }
}

TEST(PSSMLT, HealthCounters) {
    const RenderResult r = render_once(pssmlt_block(6, "", 5000), 3, 2, 64);
    std::map<std::string, double> m(r.stats.begin(), r.stats.end());
    const double large = m["pssmlt.large.proposed"], small = m["pssmlt.small.proposed"];
    std::printf("chains %.0f, large %.0f (acceptance %.3f), small %.0f (acceptance %.3f), b %.4f\n",
                m["pssmlt.chains"], large, m["pssmlt.large.acceptance"], small,
                m["pssmlt.small.acceptance"], m["pssmlt.b"]);
    EXPECT_EQ(large + small, 64.0 * 256);
    EXPECT_NEAR(large / (large + small), 0.3, 0.02);
    EXPECT_GT(m["pssmlt.small.acceptance"], m["pssmlt.large.acceptance"]);
    EXPECT_GT(m["pssmlt.large.acceptance"], 0.0);
    EXPECT_EQ(m["pssmlt.chains"], 16);
    EXPECT_EQ(m["pssmlt.seed_mismatches"], 0);
    EXPECT_GT(m["pssmlt.b"], 0);
}

TEST(PSSMLT, ParameterErrors) {
    auto expect_error = [](const std::string &extra, const std::string &name) {
        try {
            load_scene_string(glass_scene(pssmlt_block(6, extra), 8, 8), "bad.xml");
            ADD_FAILURE() << "no error for " << extra;
        } catch (const SceneError &e) {
            EXPECT_NE(std::string(e.what()).find(name), std::string::npos) << e.what();
            EXPECT_NE(std::string(e.what()).find("bad.xml"), std::string::npos) << e.what();
        }
    };
    expect_error(R"(<float name="pLarge" value="1.5"/>)", "pLarge");
    expect_error(R"(<integer name="directSamples" value="-2"/>)", "directSamples");
    expect_error(R"(<float name="mutationSizeHigh" value="0.0001"/>)", "mutationSizeHigh");
    expect_error(R"(<integer name="rrDepth" value="0"/>)", "rrDepth");
    expect_error(
        R"(<boolean name="multiplexed" value="true"/><boolean name="bidirectional" value="false"/>)",
        "multiplexed");
}

// --- The Metropolis step on a toy target with a known answer --------------------------------

namespace {

/// A dim floor, a smooth ramp and a bright narrow band over the unit square.
double toy_f(double x, double y) {
    return 0.05 + 4 * x * x * y + (x > 0.7 && x < 0.75 ? 6 : 0);
}
constexpr double ToyIntegral = 0.05 + 4.0 / 6 + 6 * 0.05;
/// Exact integral of toy_f over [x0, x1] x [0, 1].
double toy_integral(double x0, double x1) {
    const double band = std::max(0.0, std::min(x1, 0.75) - std::max(x0, 0.7));
    return 0.05 * (x1 - x0) + 4 * (x1 * x1 * x1 - x0 * x0 * x0) / 6 + 6 * band;
}

/// One chain on toy_f with the integrator's step weights: the integral of f over `bins` bins
/// in x, normalised like pssmlt (the estimates sum to the known total).
std::vector<double> toy_chain(bool kelemen, uint64_t seed, int steps, int bins) {
    PCG32 rng(seed, 17);
    PSSSampler s(&rng);
    const double p_large = 0.3;
    // Start state exactly proportional to f (rejection), replayed into the sampler.
    double x, y;
    do {
        x = rng.next_double();
        y = rng.next_double();
    } while (rng.next_double() * 10.3 > toy_f(x, y));
    FixedSampler start({x, y});
    s.set_replay(&start);
    Vec2 cur = s.next_2d();
    s.set_replay(nullptr);
    s.accept();
    double Ic = toy_f(cur.x, cur.y), cumulative = 0;
    std::vector<double> acc(bins);
    auto bin = [&](const Vec2 &u) { return std::min(bins - 1, int(u.x * bins)); };
    for (int i = 0; i < steps; ++i) {
        const bool large = rng.next_double() < p_large;
        s.set_large_step(large);
        const Vec2 prop = s.next_2d();
        const double I = toy_f(prop.x, prop.y);
        const double a = std::min(1.0, I / Ic);
        const StepWeights w = pssmlt_step_weights(a, Ic, I, ToyIntegral, p_large, large, kelemen);
        cumulative += w.current;
        // The record's value is f itself: a splat value / I * weight is the weight.
        if (a == 1 || rng.next_double() < a) {
            acc[bin(cur)] += cumulative;
            cumulative = w.proposed;
            cur = prop;
            Ic = I;
            s.accept();
        } else {
            acc[bin(prop)] += w.proposed;
            s.reject();
        }
    }
    acc[bin(cur)] += cumulative;
    double sum = 0;
    for (double v : acc) sum += v;
    for (double &v : acc) v *= ToyIntegral / sum;
    return acc;
}

void check_toy(bool kelemen) {
    const int chains = 32, steps = 20000, bins = 20;
    std::vector<double> mean(bins), m2(bins);
    for (int c = 0; c < chains; ++c) {
        const auto e = toy_chain(kelemen, 1000 + c, steps, bins);
        for (int b = 0; b < bins; ++b) {
            mean[b] += e[b] / chains;
            m2[b] += e[b] * e[b] / chains;
        }
    }
    const double alpha = 1 - std::pow(1 - 0.01, 1.0 / bins);
    const double zmax = normal_quantile_two_sided(alpha) * 1.1; // t with 31 dof, roughly
    double worst = 0;
    for (int b = 0; b < bins; ++b) {
        const double exact = toy_integral(double(b) / bins, double(b + 1) / bins);
        const double se = std::sqrt(std::max(0.0, m2[b] - mean[b] * mean[b]) / (chains - 1));
        const double z = std::abs(mean[b] - exact) / se;
        worst = std::max(worst, z);
        EXPECT_LT(z, zmax) << "bin " << b << ": " << mean[b] << " vs exact " << exact;
    }
    std::printf("toy target (%s weights): worst bin z %.2f (bound %.2f)\n",
                kelemen ? "Kelemen" : "expected-value", worst, zmax);
}

} // namespace

TEST(PSSMLT, StepWeightsAreUnbiasedOnToyTarget) {
    check_toy(true);
    check_toy(false);
}
