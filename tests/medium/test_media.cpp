// Media: the homogeneous slab's transmittance against exp(-sigma_t d); sample_distance's
// distances (histogram against the density eval_density reports, itself checked against the
// closed form) and its probability of passing, with the weights unbiased; heterogeneous grids:
// exact optical depth of a trilinear grid, delta tracking (pass probability, distance
// histogram, weights) and ratio tracking against the analytic transmittance of a linear ramp.

#include "speculum/medium/medium.h"
#include "speculum/sampler/sampler.h"
#include "support/chi2.h"

#include <fmt/format.h>
#include <gtest/gtest.h>

#include <cmath>
#include <functional>
#include <memory>

using namespace speculum;
using namespace speculum::test;

namespace {

/// Pearson chi-square of observed counts against expected probabilities (cells pooled until
/// the expected count reaches 5); returns the p-value.
double chi2_p(const std::vector<double> &observed, const std::vector<double> &prob, double n,
              std::string *msg) {
    double stat = 0, o = 0, e = 0;
    int cells = 0;
    for (size_t i = 0; i < observed.size(); ++i) {
        o += observed[i];
        e += prob[i] * n;
        if (e >= 5 || i + 1 == observed.size()) {
            stat += (o - e) * (o - e) / std::max(e, 1e-300);
            ++cells;
            o = e = 0;
        }
    }
    const double p = chi2_survival(stat, cells - 1);
    if (msg) *msg = fmt::format("chi2 = {:.2f}, dof = {}, p = {:.3g}", stat, cells - 1, p);
    return p;
}

struct DistanceStats {
    std::vector<double> hist;
    double passed = 0;
    Spectrum pass_weight{0}, pass_weight2{0};
    Spectrum scatter_weight{0}; // sum of weight / sigma_s (estimates integral of T)
};

/// Runs sample_distance n times on [0, tmax] along `ray`, histogramming scattering distances in
/// `bins` cells of [0, tmax].
DistanceStats run(const Medium &m, const Ray &ray, Float tmax, int n, int bins, uint64_t seed) {
    IndependentSampler sampler(1);
    sampler.start(seed, {0, 0}, 0);
    DistanceStats st;
    st.hist.assign(bins, 0);
    for (int i = 0; i < n; ++i) {
        const MediumSample s = m.sample_distance(ray, tmax, sampler);
        if (s.scattered) {
            EXPECT_GE(s.t, ray.tmin);
            EXPECT_LT(s.t, tmax);
            st.hist[std::min(int((s.t - ray.tmin) / (tmax - ray.tmin) * bins), bins - 1)] += 1;
            for (int c = 0; c < 3; ++c)
                if (s.sigma_s[c] > 0) st.scatter_weight[c] += s.weight[c] / s.sigma_s[c];
        } else {
            EXPECT_EQ(s.t, tmax);
            st.passed += 1;
            st.pass_weight += s.weight;
            st.pass_weight2 += s.weight * s.weight;
        }
    }
    return st;
}

/// Expected bin probabilities of scattering: pdf_failure is the probability of passing beyond
/// t, so a bin [a, b] has pdf_failure(a) - pdf_failure(b); the last cell is passing tmax.
std::vector<double> expected_bins(const Medium &m, const Ray &ray, Float tmax, int bins) {
    std::vector<double> p(bins + 1);
    const Float len = tmax - ray.tmin;
    for (int b = 0; b < bins; ++b)
        p[b] = m.eval_density(ray, ray.tmin + len * b / bins).pdf_failure -
               m.eval_density(ray, ray.tmin + len * (b + 1) / bins).pdf_failure;
    p[bins] = m.eval_density(ray, tmax).pdf_failure;
    return p;
}

/// pdf_success is the density of stopping: minus the derivative of pdf_failure (checked by
/// central differences at t where both are smooth).
void check_success_density(const Medium &m, const Ray &ray, std::initializer_list<Float> ts,
                           const char *label) {
    for (const Float t : ts) {
        const Float h = 1e-5;
        const Float deriv =
            (m.eval_density(ray, t - h).pdf_failure - m.eval_density(ray, t + h).pdf_failure) /
            (2 * h);
        EXPECT_NEAR(m.eval_density(ray, t).pdf_success, deriv, 1e-6) << label << " t = " << t;
    }
}

void check_distances(const Medium &m, const Ray &ray, Float tmax, int n, const char *label) {
    const int bins = 30;
    const DistanceStats st = run(m, ray, tmax, n, bins, 17);
    std::vector<double> obs = st.hist;
    obs.push_back(st.passed);
    const auto prob = expected_bins(m, ray, tmax, bins);
    EXPECT_NEAR(m.eval_density(ray, ray.tmin).pdf_failure, 1, 1e-12) << label;
    std::string msg;
    const double p = chi2_p(obs, prob, n, &msg);
    EXPECT_GT(p, 0.001) << label << ": " << msg;
    std::printf("%s: distances %s, passed %.5f (expected %.5f)\n", label, msg.c_str(),
                st.passed / n, prob[bins]);
    // Passing: the mean weight over all samples estimates T(tmax) (weight / pdf_failure times
    // the pass probability).
    const Spectrum T = m.eval_density(ray, tmax).transmittance;
    for (int c = 0; c < 3; ++c) {
        const double mean = st.pass_weight[c] / n;
        const double var = st.pass_weight2[c] / n - mean * mean;
        EXPECT_NEAR(mean, T[c], 5 * std::sqrt(var / n) + 1e-12) << label << " channel " << c;
    }
}

Ray x_ray() {
    return Ray(Vec3(0, 0, 0), Vec3(1, 0, 0));
}

} // namespace

TEST(Homogeneous, SlabTransmittanceIsExponential) {
    HomogeneousMedium::Params p;
    p.sigma_a = Spectrum(0.1, 0.5, 2.0);
    p.sigma_s = Spectrum(0.4, 0.0, 1.0);
    HomogeneousMedium m(p, std::make_shared<IsotropicPhase>());
    IndependentSampler sampler(1);
    sampler.start(1, {0, 0}, 0);
    for (const Float d : {0.0, 0.3, 1.0, 2.5}) {
        const Ray ray(Vec3(1, 2, 3), normalize(Vec3(1, 1, 0)), 0.7);
        const Spectrum T = m.eval_transmittance(ray, 0.7 + d, sampler);
        EXPECT_NEAR(T.r, std::exp(-0.5 * d), 1e-14);
        EXPECT_NEAR(T.g, std::exp(-0.5 * d), 1e-14);
        EXPECT_NEAR(T.b, std::exp(-3.0 * d), 1e-14);
        EXPECT_NEAR(m.eval_density(ray, 0.7 + d).transmittance.b, std::exp(-3.0 * d), 1e-14);
    }
    // An empty channel transmits everything, even over an infinite distance.
    HomogeneousMedium::Params q;
    q.sigma_s = Spectrum(1, 0, 0);
    HomogeneousMedium empty(q, std::make_shared<IsotropicPhase>());
    EXPECT_EQ(empty.eval_transmittance(x_ray(), Infinity, sampler).g, 1);
    EXPECT_EQ(empty.eval_transmittance(x_ray(), Infinity, sampler).r, 0);
}

TEST(Homogeneous, MitsubaSamplingWeightDefault) {
    HomogeneousMedium::Params p;
    p.sigma_a = Spectrum(1.5);
    p.sigma_s = Spectrum(0.5);
    EXPECT_EQ(HomogeneousMedium(p, std::make_shared<IsotropicPhase>()).medium_sampling_weight(),
              0.5); // albedo 0.25 raised to 1/2
    p.sigma_a = Spectrum(0.1, 0.5, 1);
    p.sigma_s = Spectrum(0.9, 0.5, 1);
    EXPECT_NEAR(HomogeneousMedium(p, std::make_shared<IsotropicPhase>()).medium_sampling_weight(),
                0.9, 1e-15);
    p.sigma_s = Spectrum(0);
    EXPECT_EQ(HomogeneousMedium(p, std::make_shared<IsotropicPhase>()).medium_sampling_weight(),
              0); // a pure absorber never scatters
}

TEST(Homogeneous, DensitiesMatchClosedForm) {
    HomogeneousMedium::Params p;
    p.sigma_a = Spectrum(0.5);
    p.sigma_s = Spectrum(1.5); // albedo 0.75 = sampling weight
    HomogeneousMedium m(p, std::make_shared<IsotropicPhase>());
    for (const Float d : {0.0, 0.4, 1.7}) {
        const MediumDensity md = m.eval_density(x_ray(), d);
        EXPECT_NEAR(md.pdf_success, 0.75 * 2 * std::exp(-2 * d), 1e-14);
        EXPECT_NEAR(md.pdf_success_rev, md.pdf_success, 1e-14);
        EXPECT_NEAR(md.pdf_failure, 0.75 * std::exp(-2 * d) + 0.25, 1e-14);
    }
}

TEST(Homogeneous, SampledDistancesGrey) {
    HomogeneousMedium::Params p;
    p.sigma_a = Spectrum(0.5);
    p.sigma_s = Spectrum(1.5);
    HomogeneousMedium m(p, std::make_shared<HGPhase>(0.5));
    check_distances(m, x_ray(), 1.0, 200000, "grey sigma_t = 2, d = 1");
    check_success_density(m, x_ray(), {0.1, 0.5, 0.9}, "grey");
}

TEST(Homogeneous, SampledDistancesSpectralBalance) {
    HomogeneousMedium::Params p;
    p.sigma_a = Spectrum(0.1, 0.2, 0.5);
    p.sigma_s = Spectrum(0.4, 0.8, 2.5);
    HomogeneousMedium m(p, std::make_shared<IsotropicPhase>());
    const Ray ray(Vec3(0, 1, 0), normalize(Vec3(0.3, -1, 0.2)), 0.5);
    check_distances(m, ray, 2.5, 200000, "balance sigma_t = (0.5, 1, 3), d = 2");
    check_success_density(m, ray, {0.6, 1.5, 2.4}, "balance");
}

TEST(Homogeneous, SampledDistancesSingleAndManual) {
    HomogeneousMedium::Params p;
    p.sigma_a = Spectrum(0.1, 0.2, 0.5);
    p.sigma_s = Spectrum(0.4, 0.8, 2.5);
    p.strategy = DistanceStrategy::Single;
    p.sampling_density = 0.5;
    check_distances(HomogeneousMedium(p, std::make_shared<IsotropicPhase>()), x_ray(), 2.0, 100000,
                    "single channel 0");
    p.strategy = DistanceStrategy::Manual;
    p.sampling_density = 1.3;
    p.medium_sampling_weight = 1;
    check_distances(HomogeneousMedium(p, std::make_shared<IsotropicPhase>()), x_ray(), 2.0, 100000,
                    "manual 1.3, weight 1");
}

// The scattering weights are unbiased: E[weight / sigma_s * 1{scattered}] = integral of T.
TEST(Homogeneous, ScatterWeightsUnbiased) {
    HomogeneousMedium::Params p;
    p.sigma_a = Spectrum(0.1, 0.2, 0.5);
    p.sigma_s = Spectrum(0.4, 0.8, 2.5);
    HomogeneousMedium m(p, std::make_shared<IsotropicPhase>());
    const int n = 200000;
    const Float d = 1.5;
    IndependentSampler sampler(1);
    sampler.start(5, {0, 0}, 0);
    Spectrum sum(0), sum2(0);
    for (int i = 0; i < n; ++i) {
        const MediumSample s = m.sample_distance(x_ray(), d, sampler);
        if (!s.scattered) continue;
        const Spectrum w = s.weight / s.sigma_s;
        sum += w;
        sum2 += w * w;
    }
    for (int c = 0; c < 3; ++c) {
        const Float st = p.sigma_a[c] + p.sigma_s[c];
        const double expected = (1 - std::exp(-st * d)) / st, mean = sum[c] / n;
        const double se = std::sqrt((sum2[c] / n - mean * mean) / n);
        EXPECT_NEAR(mean, expected, 5 * se) << "channel " << c;
    }
}

// --- Heterogeneous -----------------------------------------------------------------------------

namespace {

/// A 5 x 3 x 4 grid on [0, 1]^3 whose density is a + b x (trilinear interpolation reproduces it
/// exactly), placed in the world by x' = 2 x + 1 (so world x in [1, 3]).
std::shared_ptr<GridVolume> ramp_grid(Float a, Float b) {
    VolGrid g;
    g.res = Vec3i(5, 3, 4);
    g.channels = 1;
    g.box.min = Vec3(0, 0, 0);
    g.box.max = Vec3(1, 1, 1);
    for (int z = 0; z < 4; ++z)
        for (int y = 0; y < 3; ++y)
            for (int x = 0; x < 5; ++x) g.data.push_back(float(a + b * x / 4.0));
    Matrix4 m = Matrix4::identity();
    m.m[0][0] = 2;
    m.m[0][3] = 1;
    return std::make_shared<GridVolume>(std::move(g), Transform(m));
}

std::shared_ptr<HeterogeneousMedium> ramp_medium() {
    // density 0.25 + 0.75 x (x in the grid's [0, 1]), scale 1.5: sigma_t = 1.5 (0.25 + 0.75 u)
    // for world x = 1 + 2u. Along the x axis from 0 to 4 the optical depth is
    // 1.5 * 2 * (0.25 + 0.75 / 2) = 1.875 (float32 grid values are exact here).
    return std::make_shared<HeterogeneousMedium>(
        ramp_grid(0.25, 0.75), std::make_shared<ConstVolume>(Spectrum(0.8, 0.6, 0.4), false), 1.5,
        std::make_shared<IsotropicPhase>());
}

const Ray kRampRay(Vec3(0, 0.5, 0.5), Vec3(1, 0, 0));

} // namespace

TEST(Heterogeneous, OpticalDepthOfRampIsExact) {
    auto m = ramp_medium();
    EXPECT_NEAR(m->majorant(), 1.5, 1e-7);
    EXPECT_NEAR(m->optical_depth(kRampRay, 0, 4), 1.875, 1e-12);
    // Up to world x = 2 (u = 1/2): 1.5 * 2 * (0.25 u + 0.375 u^2) at u = 1/2.
    EXPECT_NEAR(m->optical_depth(kRampRay, 0, 2), 3 * (0.125 + 0.375 * 0.25), 1e-12);
    EXPECT_NEAR(m->eval_density(kRampRay, 4).transmittance.g, std::exp(-1.875), 1e-12);
    Spectrum ss, sa;
    m->coefficients(Vec3(2, 0.5, 0.5), ss, sa);
    EXPECT_NEAR(ss.r, 1.5 * 0.625 * 0.8, 1e-7);
    EXPECT_NEAR(sa.b, 1.5 * 0.625 * 0.6, 1e-7);
}

TEST(Heterogeneous, OpticalDepthOfTrilinearGridMatchesQuadrature) {
    // Random node values, an oblique ray through a rotated-and-scaled grid: the per-cell
    // Simpson rule must agree with a fine midpoint rule.
    VolGrid g;
    g.res = Vec3i(4, 5, 3);
    g.box.min = Vec3(-1, 0, 0);
    g.box.max = Vec3(1, 2, 1.5);
    PCG32 rng(1, 9);
    for (int i = 0; i < 4 * 5 * 3; ++i) g.data.push_back(float(rng.next_double()));
    Matrix4 rot = Matrix4::identity(); // rotation by 90 degrees about z, then scale 1.5
    rot.m[0][0] = 0;
    rot.m[0][1] = -1.5;
    rot.m[1][0] = 1.5;
    rot.m[1][1] = 0;
    rot.m[2][2] = 1.5;
    auto grid = std::make_shared<GridVolume>(std::move(g), Transform(rot));
    HeterogeneousMedium m(grid, std::make_shared<ConstVolume>(Spectrum(1), false), 2.0,
                          std::make_shared<IsotropicPhase>());
    const Ray ray(Vec3(-4, -1, 0.2), normalize(Vec3(1, 0.35, 0.4)));
    // The part of the ray inside the grid's nodes (found by scanning), shrunk a little so the
    // midpoint rule meets only the kinks between cells, not the jumps at the grid's faces.
    Float t_in = Infinity, t_out = -Infinity;
    for (int i = 0; i <= 90000; ++i) {
        const Float t = i * 1e-4;
        const Vec3 c = grid->to_grid(ray(t));
        if (c.x > 0 && c.x < 3 && c.y > 0 && c.y < 4 && c.z > 0 && c.z < 2) {
            t_in = std::min(t_in, t);
            t_out = std::max(t_out, t);
        }
    }
    ASSERT_LT(t_in + 0.5, t_out);
    const Float t0 = t_in + 0.01, t1 = t_out - 0.01;
    const int n = 400000;
    double sum = 0;
    for (int i = 0; i < n; ++i) sum += m.sigma_t(ray(t0 + (i + 0.5) * (t1 - t0) / n));
    const Float brute = sum * (t1 - t0) / n;
    ASSERT_GT(brute, 0.5);
    EXPECT_NEAR(m.optical_depth(ray, t0, t1), brute, 1e-8 * brute);
    // The whole ray: the grid faces are handled by the clipping and the cell splitting.
    const Float whole = m.optical_depth(ray, 0, 12);
    EXPECT_NEAR(whole, m.optical_depth(ray, 0, t0) + brute + m.optical_depth(ray, t1, 12),
                1e-8 * whole);
}

TEST(Heterogeneous, RatioTrackingUnbiased) {
    auto m = ramp_medium();
    const Float T = std::exp(-1.875);
    IndependentSampler sampler(1);
    sampler.start(3, {0, 0}, 0);
    const int n = 100000;
    double sum = 0, sum2 = 0;
    for (int i = 0; i < n; ++i) {
        const Float t = m->eval_transmittance(kRampRay, 4, sampler).g;
        sum += t;
        sum2 += t * t;
    }
    const double mean = sum / n, se = std::sqrt((sum2 / n - mean * mean) / n);
    std::printf("ratio tracking: %.5f +- %.5f (exact %.5f)\n", mean, se, T);
    EXPECT_NEAR(mean, T, 4 * se);
    EXPECT_LT(se, 0.003); // the estimator is useful, not only unbiased
}

TEST(Heterogeneous, DeltaTrackingDistancesAndPassProbability) {
    auto m = ramp_medium();
    check_distances(*m, kRampRay, 4, 200000, "delta tracking on the ramp");
    check_success_density(*m, kRampRay, {0.5, 1.3, 2.2, 2.9, 3.5}, "ramp");
    // The pass probability is the analytic transmittance.
    const DistanceStats st = run(*m, kRampRay, 4, 100000, 10, 99);
    const double T = std::exp(-1.875), n = 100000;
    EXPECT_NEAR(st.passed / n, T, 4 * std::sqrt(T * (1 - T) / n));
}

TEST(Heterogeneous, DeltaTrackingWeightIsAlbedo) {
    auto m = ramp_medium();
    IndependentSampler sampler(1);
    sampler.start(8, {0, 0}, 0);
    int scattered = 0;
    for (int i = 0; i < 1000; ++i) {
        const MediumSample s = m->sample_distance(kRampRay, 4, sampler);
        if (!s.scattered) {
            EXPECT_EQ(s.weight, Spectrum(1));
            continue;
        }
        ++scattered;
        EXPECT_GE(s.t, 1); // the density is zero before world x = 1
        EXPECT_LE(s.t, 3);
        EXPECT_EQ(s.weight, Spectrum(0.8, 0.6, 0.4));
        EXPECT_NEAR(s.sigma_s.r, m->sigma_t(kRampRay(s.t)) * 0.8, 1e-12);
    }
    EXPECT_GT(scattered, 700);
}

TEST(Heterogeneous, ConstantDensityMatchesHomogeneous) {
    HeterogeneousMedium het(std::make_shared<ConstVolume>(Spectrum(0.7), true),
                            std::make_shared<ConstVolume>(Spectrum(0.5), false), 2.0,
                            std::make_shared<IsotropicPhase>());
    EXPECT_NEAR(het.eval_density(x_ray(), 1.3).transmittance.r, std::exp(-1.4 * 1.3), 1e-14);
    IndependentSampler sampler(1);
    sampler.start(2, {0, 0}, 0);
    const int n = 50000;
    double sum = 0;
    for (int i = 0; i < n; ++i) sum += het.eval_transmittance(x_ray(), 1.3, sampler).r;
    // sigma_t equals the majorant: ratio tracking is exact, 0 once any collision happens.
    const double T = std::exp(-1.4 * 1.3);
    EXPECT_NEAR(sum / n, T, 4 * std::sqrt(T * (1 - T) / n));
}

// pdf_success_rev of a segment is the forward density of the reversed segment, so the
// bidirectional code can evaluate an edge from either end.
TEST(Heterogeneous, ReverseDensityIsForwardDensityOfReversedSegment) {
    auto m = ramp_medium();
    const Ray fwd(Vec3(1.2, 0.5, 0.5), normalize(Vec3(1, 0.1, -0.05)), 0.1);
    const Float tmax = 1.5;
    const Vec3 end = fwd(tmax);
    const Ray rev(end, -fwd.d, 0);
    const Float len = tmax - fwd.tmin;
    const MediumDensity a = m->eval_density(fwd, tmax), b = m->eval_density(rev, len);
    EXPECT_NEAR(a.pdf_success_rev, b.pdf_success, 1e-10);
    EXPECT_NEAR(a.pdf_success, b.pdf_success_rev, 1e-10);
    EXPECT_NEAR(a.pdf_failure, b.pdf_failure, 1e-10);
    EXPECT_NEAR(a.sigma_s_end.r, b.sigma_s_start.r, 1e-10);
    EXPECT_GT(a.pdf_success, a.pdf_success_rev); // the density rises along +x
}

TEST(Homogeneous, UnboundedSegment) {
    HomogeneousMedium::Params p;
    p.sigma_a = Spectrum(0.5);
    p.sigma_s = Spectrum(0.5); // sampling weight 0.5
    HomogeneousMedium m(p, std::make_shared<IsotropicPhase>());
    IndependentSampler sampler(1);
    sampler.start(4, {0, 0}, 0);
    int scattered = 0;
    const int n = 20000;
    for (int i = 0; i < n; ++i) {
        const MediumSample s = m.sample_distance(x_ray(), Infinity, sampler);
        if (s.scattered) {
            ++scattered;
            EXPECT_TRUE(std::isfinite(s.t));
            EXPECT_NEAR(s.weight.g, 0.5 / 0.5, 1e-12); // sigma_s T / (0.5 sigma_t T)
        } else {
            EXPECT_EQ(s.weight, Spectrum(0)); // nothing passes an infinite medium
        }
    }
    EXPECT_NEAR(double(scattered) / n, 0.5, 4 * std::sqrt(0.25 / n));
}

// The long version of the tracking tests: 20 times the samples (ctest label "long").
TEST(LongHeterogeneous, TrackingManySamples) {
    auto m = ramp_medium();
    check_distances(*m, kRampRay, 4, 4000000, "long delta tracking");
    IndependentSampler sampler(1);
    sampler.start(31, {0, 0}, 0);
    const int n = 2000000;
    double sum = 0, sum2 = 0;
    for (int i = 0; i < n; ++i) {
        const Float t = m->eval_transmittance(kRampRay, 4, sampler).g;
        sum += t;
        sum2 += t * t;
    }
    const double mean = sum / n, se = std::sqrt((sum2 / n - mean * mean) / n);
    EXPECT_NEAR(mean, std::exp(-1.875), 4 * se);
}

// --- The deterministic ("simpson") method ------------------------------------------------------

namespace {

std::shared_ptr<HeterogeneousMedium> ramp_medium_simpson() {
    return std::make_shared<HeterogeneousMedium>(
        ramp_grid(0.25, 0.75), std::make_shared<ConstVolume>(Spectrum(0.8, 0.6, 0.4), false), 1.5,
        std::make_shared<IsotropicPhase>(), TrackingMethod::Simpson);
}

} // namespace

TEST(HeterogeneousSimpson, ExactTransmittanceAndInversion) {
    auto m = ramp_medium_simpson();
    IndependentSampler sampler(1);
    sampler.start(1, {0, 0}, 0);
    EXPECT_NEAR(m->eval_transmittance(kRampRay, 4, sampler).r, std::exp(-1.875), 1e-12);
    // Inverting the optical depth: depth(0, t) = 3 (0.25 u + 0.375 u^2), u = (t - 1) / 2.
    for (const Float tau : {0.01, 0.3, 1.0, 1.87}) {
        auto t = m->invert_optical_depth(kRampRay, 0, 4, tau);
        ASSERT_TRUE(t) << tau;
        EXPECT_NEAR(m->optical_depth(kRampRay, 0, *t), tau, 1e-11) << tau;
        const Float u = (-0.75 + std::sqrt(0.5625 + 4.5 * tau)) / 2.25; // 1.125 u^2 + 0.75 u = tau
        EXPECT_NEAR(*t, 1 + 2 * u, 1e-10) << tau;
    }
    EXPECT_FALSE(m->invert_optical_depth(kRampRay, 0, 4, 1.9));
}

TEST(HeterogeneousSimpson, SampledDistancesMatchDensity) {
    auto m = ramp_medium_simpson();
    check_distances(*m, kRampRay, 4, 200000, "simpson on the ramp");
}

TEST(HeterogeneousSimpson, InversionOnATrilinearGrid) {
    VolGrid g;
    g.res = Vec3i(6, 4, 5);
    g.box.min = Vec3(0, 0, 0);
    g.box.max = Vec3(2, 1, 1.5);
    PCG32 rng(4, 4);
    for (int i = 0; i < 6 * 4 * 5; ++i) g.data.push_back(float(rng.next_double()));
    HeterogeneousMedium m(std::make_shared<GridVolume>(std::move(g), Transform()),
                          std::make_shared<ConstVolume>(Spectrum(1), false), 3.0,
                          std::make_shared<IsotropicPhase>(), TrackingMethod::Simpson);
    const Ray ray(Vec3(-0.5, 0.1, 0.2), normalize(Vec3(1, 0.3, 0.45)));
    const Float total = m.optical_depth(ray, 0, 10);
    ASSERT_GT(total, 1);
    for (int i = 1; i < 50; ++i) {
        const Float tau = total * i / 50;
        auto t = m.invert_optical_depth(ray, 0, 10, tau);
        ASSERT_TRUE(t);
        EXPECT_NEAR(m.optical_depth(ray, 0, *t), tau, 1e-10 * total);
    }
}
