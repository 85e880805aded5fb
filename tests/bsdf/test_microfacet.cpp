// Microfacet distributions: D is normalised over projected solid angle, the visible-normal
// density integrates to one, sampling matches the density (chi-square, both in plain
// directions and in a roughness-adapted warp of the hemisphere), G1 lies in [0, 1] and is 1 at
// normal incidence, and the Properties reader applies Mitsuba 0.6's names, defaults and errors.

#include "speculum/bsdf/microfacet.h"
#include "speculum/core/error.h"
#include "speculum/core/rng.h"
#include "speculum/core/warp.h"
#include "support/chi2.h"

#include <fmt/format.h>
#include <gtest/gtest.h>

#include <functional>

using namespace speculum;

namespace {

struct Case {
    MicrofacetType type;
    Float au, av;
};

std::vector<Case> all_cases() {
    std::vector<Case> cases;
    for (MicrofacetType t :
         {MicrofacetType::Beckmann, MicrofacetType::GGX, MicrofacetType::Phong}) {
        for (Float a : {0.05, 0.2, 0.5, 1.0}) cases.push_back({t, a, a});
        cases.push_back({t, 0.05, 0.3});
        cases.push_back({t, 0.6, 0.15});
    }
    return cases;
}

std::string label(const Case &c) {
    return fmt::format("{} alpha ({}, {})", microfacet_type_name(c.type), c.au, c.av);
}

/// Hemisphere parameterised by (t, phi) with tan(theta) = k t / (1 - t): resolves lobes of
/// width ~k. Returns the direction and the solid-angle Jacobian d(omega) / (dt dphi).
Vec3 warp_hemisphere(Float t, Float phi, Float k, Float &jacobian) {
    const Float r = k * t / (1 - t);
    const Float theta = std::atan(r);
    const Float dtheta_dt = k / ((1 - t) * (1 - t) * (1 + r * r));
    jacobian = std::sin(theta) * dtheta_dt;
    return Vec3(std::sin(theta) * std::cos(phi), std::sin(theta) * std::sin(phi), std::cos(theta));
}

/// Midpoint quadrature of f over the hemisphere in the warped parameterisation.
double integrate_hemisphere(const std::function<double(const Vec3 &)> &f, Float k, int nt = 3000,
                            int nphi = 240) {
    double sum = 0;
    for (int i = 0; i < nt; ++i) {
        const Float t = (i + 0.5) / nt;
        for (int j = 0; j < nphi; ++j) {
            const Float phi = 2 * Pi * (j + 0.5) / nphi;
            Float jac;
            const Vec3 m = warp_hemisphere(t, phi, k, jac);
            sum += f(m) * jac;
        }
    }
    return sum * (1.0 / nt) * (2 * Pi / nphi);
}

Vec3 incident(Float cos_theta) {
    const Float s = safe_sqrt(1 - cos_theta * cos_theta);
    return {s * std::cos(0.7), s * std::sin(0.7), cos_theta};
}

} // namespace

TEST(Microfacet, DistributionIsNormalised) {
    // integral of D(m) cos(m) dm = 1 [Walter07, Eq. 4].
    for (const Case &c : all_cases()) {
        const MicrofacetDistribution d(c.type, c.au, c.av);
        const double I =
            integrate_hemisphere([&](const Vec3 &m) { return d.D(m) * m.z; }, std::min(c.au, c.av));
        EXPECT_NEAR(I, 1.0, 2e-3) << label(c);
        // The projected area onto a tilted plane (v.m over the visible hemisphere of m) is
        // v.z as well: integral of D(m) (v.m) dm = v.z for any v.
        const Vec3 v = incident(0.5);
        const double Iv = integrate_hemisphere([&](const Vec3 &m) { return d.D(m) * dot(v, m); },
                                               std::min(c.au, c.av));
        EXPECT_NEAR(Iv, 0.5, 2e-3) << label(c);
    }
}

TEST(Microfacet, PointValuesAndPhongExponent) {
    // At m = z: Beckmann and GGX give 1 / (pi alpha_u alpha_v); Phong (e + 2) / 2pi.
    const Vec3 z(0, 0, 1);
    EXPECT_NEAR(MicrofacetDistribution(MicrofacetType::Beckmann, 0.3, 0.3).D(z), 1 / (Pi * 0.09),
                1e-12);
    EXPECT_NEAR(MicrofacetDistribution(MicrofacetType::GGX, 0.2, 0.5).D(z), 1 / (Pi * 0.1), 1e-12);
    const MicrofacetDistribution p(MicrofacetType::Phong, 0.25, 0.25);
    EXPECT_NEAR(p.exponent_u(), 2 / 0.0625 - 2, 1e-12);
    EXPECT_NEAR(p.D(z), (p.exponent_u() + 2) * Inv2Pi, 1e-9);
    // Beckmann at tan(theta) = alpha: exp(-1) / (pi alpha^2 cos^4).
    const Float a = 0.3, th = std::atan(a);
    const Vec3 m(std::sin(th), 0, std::cos(th));
    EXPECT_NEAR(MicrofacetDistribution(MicrofacetType::Beckmann, a, a).D(m),
                std::exp(-1.0) / (Pi * a * a * std::pow(std::cos(th), 4)), 1e-12);
    // Visible sampling is unavailable for Phong, as in Mitsuba 0.6; roughness is clamped.
    EXPECT_FALSE(MicrofacetDistribution(MicrofacetType::Phong, 0.2, 0.2, true).sample_visible());
    EXPECT_EQ(MicrofacetDistribution(MicrofacetType::GGX, 0, 0).alpha_u(),
              MicrofacetDistribution::MinAlpha);
    // The lower hemisphere has no microfacets.
    EXPECT_EQ(MicrofacetDistribution(MicrofacetType::GGX, 0.5, 0.5).D(Vec3(0, 0.6, -0.8)), 0);
}

TEST(Microfacet, VisibleNormalDensityIntegratesToOne) {
    // integral of G1(wi, m) |wi.m| D(m) / |cos wi| dm = 1 is the definition of Smith's G1
    // [Heitz14a, Eq. 43]; pdf_visible uses the exact G1, so this holds to quadrature accuracy.
    for (const Case &c : all_cases()) {
        if (c.type == MicrofacetType::Phong) continue;
        const MicrofacetDistribution d(c.type, c.au, c.av, true);
        for (Float ct : {0.99, 0.6, 0.2, 0.05}) {
            const Vec3 wi = incident(ct);
            const double I = integrate_hemisphere(
                [&](const Vec3 &m) { return d.pdf_visible(wi, m); }, std::min(c.au, c.av));
            EXPECT_NEAR(I, 1.0, 2e-3) << label(c) << " cos(theta_i) " << ct;
            // Walter's rational approximation stays within 0.35% (plus quadrature error) of
            // the exact G1.
            const Float g = d.G1(wi, Vec3(0, 0, 1)), ge = d.G1_exact(wi, Vec3(0, 0, 1));
            EXPECT_NEAR(g, ge, 4e-3 * ge) << label(c) << " cos(theta_i) " << ct;
        }
    }
}

TEST(Microfacet, ShadowingMaskingBounds) {
    PCG32 rng(5, 7);
    for (const Case &c : all_cases()) {
        const MicrofacetDistribution d(c.type, c.au, c.av);
        for (int i = 0; i < 2000; ++i) {
            const Vec3 v =
                warp::square_to_uniform_hemisphere({rng.next_double(), rng.next_double()});
            const Vec3 m =
                warp::square_to_uniform_hemisphere({rng.next_double(), rng.next_double()});
            const Float g = d.G1(v, m);
            ASSERT_GE(g, 0) << label(c);
            ASSERT_LE(g, 1 + 1e-3) << label(c);
            if (dot(v, m) <= 0) {
                EXPECT_EQ(g, 0);
            }
            // Normal incidence: no shadowing.
            if (m.z > 0) {
                EXPECT_EQ(d.G1(Vec3(0, 0, 1), m), 1);
            }
        }
        // Near-normal incidence tends to 1, grazing incidence to 0.
        EXPECT_NEAR(d.G1(incident(0.99999), Vec3(0, 0, 1)), 1, 1e-3) << label(c);
        EXPECT_LT(d.G1(incident(1e-4), Vec3(0, 0, 1)), 0.05) << label(c);
        // G is the product of the two G1.
        const Vec3 wi = incident(0.3), wo = normalize(Vec3(-0.4, 0.1, 0.5)), h = normalize(wi + wo);
        EXPECT_DOUBLE_EQ(d.G(wi, wo, h), d.G1(wi, h) * d.G1(wo, h));
    }
    // GGX's G1 is Smith's exact one: 2 / (1 + sqrt(1 + alpha^2 tan^2)).
    const MicrofacetDistribution g(MicrofacetType::GGX, 0.4, 0.4);
    const Vec3 v = incident(0.3);
    const Float t2 = (1 - 0.09) / 0.09;
    EXPECT_NEAR(g.G1(v, Vec3(0, 0, 1)), 2 / (1 + std::sqrt(1 + 0.16 * t2)), 1e-12);
}

TEST(Microfacet, SamplingMatchesDensity) {
    // Chi-square of sample() against pdf(): once over plain directions (chi2_directions), once
    // in the roughness-adapted warp of the hemisphere so narrow lobes spread over many cells.
    const auto cases = all_cases();
    const std::vector<Float> cosines = {0.95, 0.5, 0.1};
    const int n_tests = int(cases.size()) * int(cosines.size()) * 2 * 2;
    for (const Case &c : cases) {
        for (bool visible : {true, false}) {
            if (visible && c.type == MicrofacetType::Phong) continue;
            const MicrofacetDistribution d(c.type, c.au, c.av, visible);
            for (Float ct : cosines) {
                const Vec3 wi = incident(ct);
                const std::string where =
                    fmt::format("{} visible {} cos(theta_i) {}", label(c), visible, ct);
                int pdf_mismatch = 0;
                auto draw = [&](PCG32 &rng) -> std::optional<MicrofacetSample> {
                    const MicrofacetSample s = d.sample(wi, {rng.next_double(), rng.next_double()});
                    if (!(s.pdf > 0)) return std::nullopt;
                    const Float p = d.pdf(wi, s.m);
                    if (std::abs(p - s.pdf) > 1e-6 * p) ++pdf_mismatch;
                    return s;
                };
                test::Chi2Options o;
                o.samples = 100000;
                o.test_count = n_tests;
                // The direction grid (cells 0.2 wide in cos(theta)) only resolves broad lobes.
                // The visible-normal density is cut off where wi.m = 0, which needs fine
                // quadrature.
                const bool broad = std::min(c.au, c.av) >= 0.5;
                o.integration_res = 64;
                test::Chi2Result skipped;
                skipped.passed = true;
                const auto r1 = !broad
                                    ? skipped
                                    : test::chi2_directions(
                                          [&](PCG32 &rng) -> std::optional<test::DirectionSample> {
                                              auto s = draw(rng);
                                              if (!s) return std::nullopt;
                                              return test::DirectionSample{s->m};
                                          },
                                          [&](const Vec3 &m) { return d.pdf(wi, m); }, {}, o);
                EXPECT_TRUE(r1.passed) << where << " (directions): " << r1.message;

                const Float k = std::sqrt(c.au * c.av);
                o.seed = 2;
                o.integration_res = 24;
                const auto r2 = test::chi2_square(
                    [&](PCG32 &rng) -> std::optional<Vec2> {
                        auto s = draw(rng);
                        if (!s) return std::nullopt;
                        const Float tan_theta = safe_sqrt(1 - s->m.z * s->m.z) / s->m.z;
                        Float phi = std::atan2(s->m.y, s->m.x);
                        if (phi < 0) phi += 2 * Pi;
                        return Vec2(tan_theta / (k + tan_theta), phi / (2 * Pi));
                    },
                    [&](const Vec2 &p) {
                        Float jac;
                        const Vec3 m = warp_hemisphere(p.x, 2 * Pi * p.y, k, jac);
                        return d.pdf(wi, m) * jac * 2 * Pi;
                    },
                    o);
                EXPECT_TRUE(r2.passed) << where << " (warped): " << r2.message;
                EXPECT_EQ(pdf_mismatch, 0) << where;
            }
        }
    }
}

// --- Properties -----------------------------------------------------------------------------

namespace {
Properties props_with(std::initializer_list<std::pair<const char *, Float>> floats,
                      const char *distribution = nullptr) {
    Properties p("roughconductor");
    for (auto &[n, v] : floats) p.set_float(n, v);
    if (distribution) p.set_string("distribution", distribution);
    return p;
}

void expect_scene_error(const Properties &p, const std::string &part) {
    try {
        read_microfacet(p);
        FAIL() << "expected a SceneError mentioning " << part;
    } catch (const SceneError &e) {
        EXPECT_NE(std::string(e.what()).find(part), std::string::npos) << e.what();
    }
}
} // namespace

TEST(Microfacet, ReadsMitsubaParameters) {
    SurfaceInteraction si;
    // Defaults: beckmann, alpha 0.1, visible normals.
    const MicrofacetParams def = read_microfacet(Properties("roughconductor"));
    EXPECT_EQ(def.type, MicrofacetType::Beckmann);
    EXPECT_TRUE(def.sample_visible);
    EXPECT_DOUBLE_EQ(def.at(si).alpha_u(), 0.1);
    EXPECT_FALSE(def.is_anisotropic());

    const MicrofacetParams g = read_microfacet(props_with({{"alpha", 0.3}}, "GGX"));
    EXPECT_EQ(g.type, MicrofacetType::GGX);
    EXPECT_DOUBLE_EQ(g.at(si).alpha_v(), 0.3);

    Properties an = props_with({{"alphaU", 0.1}, {"alphaV", 0.4}}, "phong");
    an.set_bool("sampleVisible", true);
    const MicrofacetParams a = read_microfacet(an);
    EXPECT_EQ(a.type, MicrofacetType::Phong);
    EXPECT_FALSE(a.sample_visible); // Mitsuba 0.6 ignores it for Phong
    EXPECT_TRUE(a.is_anisotropic());
    EXPECT_DOUBLE_EQ(a.at(si).alpha_u(), 0.1);
    EXPECT_DOUBLE_EQ(a.at(si).alpha_v(), 0.4);
    EXPECT_NEAR(a.nominal_alpha(), 0.25, 1e-12);
    EXPECT_EQ(read_microfacet(props_with({}, "as")).type, MicrofacetType::Phong);

    Properties nv("roughconductor");
    nv.set_bool("sampleVisible", false);
    EXPECT_FALSE(read_microfacet(nv).sample_visible);

    expect_scene_error(props_with({{"alpha", -0.1}}), "'alpha'");
    expect_scene_error(props_with({{"alpha", std::nan("")}}), "'alpha'");
    expect_scene_error(props_with({{"alphaU", 0.1}, {"alphaV", -1}}), "'alphaV'");
    expect_scene_error(props_with({}, "blinn"), "'distribution'");
    expect_scene_error(props_with({}, "blinn"), "blinn");
    expect_scene_error(props_with({{"alpha", 0.1}, {"alphaU", 0.2}}), "alphaU");
    expect_scene_error(props_with({{"alphaU", 0.2}}), "alphaV");
}
