// plastic and roughplastic: the standard battery (chi-square, weights, energy, reciprocity),
// the diffuse Fresnel reflectance against a published fit and an exact identity, analytic
// albedos, Mitsuba's lobe-selection probability, and the XML parameters.

#include "speculum/bsdf/fresnel.h"
#include "speculum/bsdf/plastic.h"
#include "speculum/core/error.h"
#include "speculum/core/rng.h"
#include "speculum/core/warp.h"
#include "speculum/scene/loader.h"
#include "support/bsdf_check.h"

#include <fmt/format.h>
#include "support/snippets.h"

#include <gtest/gtest.h>

using namespace speculum;
using test::expect_load_error;
using test::load_bsdf;

namespace {

TexturePtr constant(const Spectrum &s) {
    return std::make_shared<ConstantTexture>(s);
}

Float fresnel(Float c, Float eta) {
    Float ct;
    return fresnel_dielectric(c, eta, ct);
}



/// Integral over the hemisphere of a function of cos(theta) only: 2 pi int_0^1 g(c) dc
/// (composite Simpson).
template <typename G>
double integrate_cos(G g, int n = 4000) {
    double sum = g(0.0) + g(1.0);
    for (int i = 1; i < n; ++i) sum += (i % 2 ? 4 : 2) * g(double(i) / n);
    return 2 * Pi * sum / (3 * n);
}

Vec3 direction(Float cos_theta, Float phi = 0.3) {
    const Float s = safe_sqrt(1 - cos_theta * cos_theta);
    return {s * std::cos(phi), s * std::sin(phi), cos_theta};
}

} // namespace

// --- Diffuse Fresnel reflectance ------------------------------------------------------------

TEST(FresnelDiffuse, MatchesFitAndReciprocityIdentity) {
    for (Float eta : {1.1, 1.33, 1.5, 1.9}) {
        SCOPED_TRACE(eta);
        // d'Eon & Irving 2011 fit for eta > 1, max. relative error 0.1% in [1, 2].
        const Float ie = 1 / eta;
        const Float fit = 0.919317 - 3.4793 * ie + 6.75335 * ie * ie - 7.80989 * std::pow(ie, 3) +
                          4.98554 * std::pow(ie, 4) - 1.36881 * std::pow(ie, 5);
        const Float ext = fresnel_diffuse_reflectance(eta),
                    inner = fresnel_diffuse_reflectance(1 / eta);
        EXPECT_NEAR(ext, fit, 2e-3 * fit);
        // Reciprocity of the interface: n^2 (1 - Fdr(1/n)) = 1 - Fdr(n) (exact).
        EXPECT_NEAR(eta * eta * (1 - inner), 1 - ext, 1e-8);
        // Inside, everything below the critical angle is reflected: Fdr_int > 1 - 1/eta^2.
        EXPECT_GT(inner, 1 - 1 / (eta * eta));
    }
    EXPECT_EQ(fresnel_diffuse_reflectance(1), 0);
}

// --- plastic --------------------------------------------------------------------------------

TEST(PlasticBattery, StandardChecks) {
    test::BSDFCheckOptions o;
    o.incident_cos = {0.95, 0.6, 0.2};
    o.test_count = 4;
    EXPECT_TRUE(test::check_bsdf(
        SmoothPlastic(1.49 / 1.000277, constant(Spectrum(1)), constant(Spectrum(0.5)), false),
        "plastic default", o));
    EXPECT_TRUE(test::check_bsdf(
        SmoothPlastic(1.9, constant(Spectrum(1)), constant(Spectrum(0.9, 0.4, 0.05)), true),
        "plastic nonlinear", o));
    EXPECT_TRUE(test::check_bsdf(
        SmoothPlastic(1.33, constant(Spectrum(0.5)), constant(Spectrum(0.0)), false),
        "plastic black base", o));
    EXPECT_TRUE(test::check_bsdf(
        SmoothPlastic(1.5, constant(Spectrum(0.0)), constant(Spectrum(0.8)), false),
        "plastic no specular", o));
}

TEST(Plastic, NormalIncidenceSpecularIsFresnel) {
    const SurfaceInteraction si = test::flat_interaction();
    for (Float eta : {1.3, 1.49, 2.0}) {
        SmoothPlastic p(eta, constant(Spectrum(1, 0.5, 0.25)), constant(Spectrum(0.5)), false);
        const Vec3 n(0, 0, 1);
        const Spectrum f = p.eval({}, si, n, n, Measure::Discrete);
        const Float R0 = ((eta - 1) / (eta + 1)) * ((eta - 1) / (eta + 1));
        EXPECT_NEAR(f.r, R0, 1e-12);
        EXPECT_NEAR(f.g, 0.5 * R0, 1e-12);
        EXPECT_NEAR(f.b, 0.25 * R0, 1e-12);
        // The delta lobe is invisible in solid angle, the diffuse one in the discrete measure.
        const Vec3 off = direction(0.99);
        EXPECT_TRUE(p.eval({}, si, n, off, Measure::Discrete).is_black());
        EXPECT_FALSE(p.eval({}, si, n, off).is_black());
    }
}

TEST(Plastic, AlbedoMatchesInternalScatteringSeries) {
    // The diffuse lobe integrates to rho (1 - Fi) / (1 - Fdr_int) / eta^2 (1 - Fdr_ext), which by
    // the identity above is rho (1 - Fi) (linear form) and rho (1 - Fi) (1 - Fdr_int) /
    // (1 - rho Fdr_int) (nonlinear form).
    const SurfaceInteraction si = test::flat_interaction();
    const Float eta = 1.6;
    const Spectrum rho(0.8, 0.4, 0.1);
    for (bool nonlinear : {false, true}) {
        SmoothPlastic p(eta, constant(Spectrum(1)), constant(rho), nonlinear);
        for (Float ci : {0.9, 0.5, 0.1}) {
            const Vec3 wi = direction(ci);
            const Float Fi = fresnel(ci, eta);
            const double a =
                integrate_cos([&](double c) { return p.eval({}, si, wi, direction(c, 1.1)).r; });
            const Float fdr = p.fdr_int();
            const Float expect =
                nonlinear ? rho.r * (1 - Fi) * (1 - fdr) / (1 - rho.r * fdr) : rho.r * (1 - Fi);
            EXPECT_NEAR(a, expect, 1e-6) << "nonlinear " << nonlinear << " cos " << ci;
            const Spectrum spec = p.eval({}, si, wi, reflect_local(wi), Measure::Discrete);
            EXPECT_NEAR(spec.r, Fi, 1e-12);
        }
    }
    // Mitsuba's getDiffuseReflectance: rho (1 - Fdr_ext).
    SmoothPlastic p(eta, constant(Spectrum(1)), constant(rho), false);
    EXPECT_NEAR(p.diffuse_reflectance(si).g, 0.4 * (1 - fresnel_diffuse_reflectance(eta)), 1e-12);
}

TEST(Plastic, SpecularChosenWithMitsubaProbability) {
    // w = sAvg / (sAvg + dAvg) from luminances; P(specular) = Fi w / (Fi w + (1 - Fi)(1 - w)).
    const Spectrum rho(0.2, 0.6, 0.3);
    SmoothPlastic p(1.5, constant(Spectrum(1)), constant(rho), false);
    const Float w = 1 / (1 + rho.luminance());
    EXPECT_NEAR(p.specular_sampling_weight(), w, 1e-12);
    const SurfaceInteraction si = test::flat_interaction();
    const Vec3 wi = direction(0.3);
    const Float Fi = fresnel(0.3, 1.5), ps = Fi * w / (Fi * w + (1 - Fi) * (1 - w));
    PCG32 rng(5, 7);
    const int n = 100000;
    int spec = 0;
    for (int i = 0; i < n; ++i) {
        auto s = p.sample({}, si, wi, rng.next_double(), {rng.next_double(), rng.next_double()});
        ASSERT_TRUE(s);
        spec += s->sampled_component == 0;
    }
    EXPECT_NEAR(spec, n * ps, 5 * std::sqrt(n * ps * (1 - ps)));
    EXPECT_NEAR(p.pdf({}, si, wi, reflect_local(wi), Measure::Discrete), ps, 1e-12);
    // A matched interface never samples the (empty) specular lobe.
    EXPECT_EQ(
        SmoothPlastic(1.0, constant(Spectrum(1)), constant(rho), false).specular_sampling_weight(),
        0);
}

TEST(Plastic, OneSided) {
    SmoothPlastic p(1.5, constant(Spectrum(1)), constant(Spectrum(0.5)), false);
    const SurfaceInteraction si = test::flat_interaction();
    const Vec3 below = direction(-0.5), above = direction(0.5);
    EXPECT_TRUE(p.eval({}, si, below, above).is_black());
    EXPECT_TRUE(p.eval({}, si, above, below).is_black());
    EXPECT_EQ(p.pdf({}, si, below, above), 0);
    EXPECT_FALSE(p.sample({}, si, below, 0.5, {0.5, 0.5}));
    // Component masks: only the diffuse lobe.
    BSDFContext diffuse_only;
    diffuse_only.component = 1;
    for (int i = 0; i < 10; ++i) {
        auto s = p.sample(diffuse_only, si, above, 0.01, {0.1 * i + 0.05, 0.3});
        ASSERT_TRUE(s);
        EXPECT_EQ(s->sampled_component, 1);
    }
}

TEST(PlasticXml, ParametersDefaultsAndErrors) {
    const SurfaceInteraction si = test::flat_interaction();
    auto def = std::dynamic_pointer_cast<SmoothPlastic>(load_bsdf(R"(<bsdf type="plastic"/>)"));
    ASSERT_TRUE(def);
    EXPECT_NEAR(def->interface_eta(), 1.49 / 1.000277, 1e-12); // polypropylene / air
    EXPECT_NEAR(def->diffuse_reflectance(si).r, 0.5 * (1 - def->fdr_ext()), 1e-12);

    auto named = std::dynamic_pointer_cast<SmoothPlastic>(load_bsdf(R"(<bsdf type="plastic">
  <string name="intIOR" value="bk7"/><string name="extIOR" value="water"/>
  <rgb name="diffuseReflectance" value="0.2, 0.3, 0.4"/><spectrum name="specularReflectance" value="0.5"/>
  <boolean name="nonlinear" value="true"/></bsdf>)"));
    ASSERT_TRUE(named);
    EXPECT_NEAR(named->interface_eta(), 1.5046 / 1.3330, 1e-12);
    const Vec3 n(0, 0, 1);
    Float ct;
    EXPECT_NEAR(named->eval({}, si, n, n, Measure::Discrete).r,
                0.5 * fresnel_dielectric(1, 1.5046 / 1.3330, ct), 1e-12);

    auto numeric = std::dynamic_pointer_cast<SmoothPlastic>(load_bsdf(
        R"(<bsdf type="plastic"><float name="intIOR" value="1.7"/><float name="extIOR" value="1.1"/></bsdf>)"));
    ASSERT_TRUE(numeric);
    EXPECT_NEAR(numeric->interface_eta(), 1.7 / 1.1, 1e-12);

    expect_load_error(R"(<bsdf type="plastic"><string name="intIOR" value="unobtainium"/></bsdf>)",
                      {"snippet.xml:", "intIOR", "unobtainium"});
    expect_load_error(R"(<bsdf type="plastic"><float name="extIOR" value="-1"/></bsdf>)",
                      {"extIOR", "-1"});
    expect_load_error(
        R"(<bsdf type="plastic"><float name="diffuseReflectance" value="-0.5"/></bsdf>)",
        {"diffuseReflectance"});
    expect_load_error(R"(<bsdf type="plastic"><float name="roughness" value="0.1"/></bsdf>)",
                      {"roughness"});
}

// --- rough-Fresnel transmittance ------------------------------------------------------------

TEST(RoughTransmittance, SmoothLimitIsFresnel) {
    const Float eta = 1.5;
    for (MicrofacetType type :
         {MicrofacetType::Beckmann, MicrofacetType::GGX, MicrofacetType::Phong}) {
        SCOPED_TRACE(microfacet_type_name(type));
        RoughTransmittance ext(type, eta, 0.005), inner(type, 1 / eta, 0.005);
        for (Float c : {0.95, 0.6, 0.3}) {
            EXPECT_NEAR(ext.eval(c, 0.005), 1 - fresnel(c, eta), 3e-3) << c;
            EXPECT_NEAR(inner.eval(c, 0.005), 1 - fresnel(c, 1 / eta), 3e-3) << c;
        }
        EXPECT_NEAR(ext.eval_diffuse(0.005), 1 - fresnel_diffuse_reflectance(eta), 3e-3);
        // Tabulated across the kink at the critical angle, the internal Td is less accurate.
        EXPECT_NEAR(inner.eval_diffuse(0.005), 1 - fresnel_diffuse_reflectance(1 / eta), 1e-2);
    }
}

TEST(RoughTransmittance, MatchesMonteCarloOfTheRoughDielectricBtdf) {
    // Independent estimate: uniform sampling of wo below the surface, Walter's transmission
    // BTDF with the generalised half vector h = -(wi + eta wo) [Walter07, Eqs. 16, 21].
    const Float eta = 1.5, alpha = 0.5;
    for (MicrofacetType type : {MicrofacetType::Beckmann, MicrofacetType::GGX}) {
        SCOPED_TRACE(microfacet_type_name(type));
        const MicrofacetDistribution distr(type, alpha, alpha, false);
        RoughTransmittance table(type, eta, alpha);
        for (Float c : {0.8, 0.35}) {
            const Vec3 wi = direction(c, 0);
            PCG32 rng(11, 3);
            const int n = 200000;
            double sum = 0, sum2 = 0;
            for (int i = 0; i < n; ++i) {
                Vec3 wo =
                    warp::square_to_uniform_hemisphere({rng.next_double(), rng.next_double()});
                wo.z = -wo.z;
                Vec3 h = normalize(wi + wo * eta) * -1;
                if (h.z < 0) h = h * -1;
                const Float ih = dot(wi, h), oh = dot(wo, h);
                double v = 0;
                if (ih > 0 && oh < 0) {
                    const Float den = ih + eta * oh;
                    v = ih * std::abs(oh) * (1 - fresnel(ih, eta)) * distr.D(h) *
                        distr.G(wi, wo, h) * eta * eta /
                        (c * den * den); // f_t |cos wo|, importance form
                }
                v *= 2 * Pi;
                sum += v;
                sum2 += v * v;
            }
            const double mean = sum / n, se = std::sqrt((sum2 / n - mean * mean) / n);
            EXPECT_NEAR(table.eval(c, alpha), mean, 5 * se + 2e-3) << "cos " << c << " se " << se;
            EXPECT_NEAR(RoughTransmittance::integrate(type, eta, alpha, c, 96), mean,
                        5 * se + 1e-3);
        }
    }
}

TEST(RoughTransmittance, TableOverRoughnessInterpolates) {
    RoughTransmittance table(MicrofacetType::GGX, 1.5, 0, 4);
    for (Float alpha : {0.07, 0.3, 0.9})
        for (Float c : {0.9, 0.45, 0.12})
            EXPECT_NEAR(table.eval(c, alpha),
                        RoughTransmittance::integrate(MicrofacetType::GGX, 1.5, alpha, c, 64), 5e-3)
                << alpha << " " << c;
    // Reciprocity of the rough interface: Td(1/eta) = Td(eta) / eta^2 (what roughplastic uses
    // for its internal diffuse reflectance).
    for (MicrofacetType type : {MicrofacetType::Beckmann, MicrofacetType::GGX}) {
        const Float eta = 1.5, alpha = 0.3;
        EXPECT_NEAR(RoughTransmittance(type, 1 / eta, alpha).eval_diffuse(alpha),
                    RoughTransmittance(type, eta, alpha).eval_diffuse(alpha) / (eta * eta), 5e-3);
    }
}

// --- roughplastic ---------------------------------------------------------------------------

namespace {
MicrofacetParams microfacet(MicrofacetType type, Float alpha, bool visible = true) {
    MicrofacetParams mf;
    mf.type = type;
    mf.alpha_u = mf.alpha_v = constant(Spectrum(alpha));
    mf.sample_visible = visible && type != MicrofacetType::Phong;
    return mf;
}
} // namespace

TEST(RoughPlasticBattery, EveryDistributionAndRoughness) {
    test::BSDFCheckOptions o;
    o.incident_cos = {0.9, 0.5, 0.15};
    o.samples = 100000;
    o.test_count = 9;
    o.integration_res = 32;
    for (MicrofacetType type :
         {MicrofacetType::Beckmann, MicrofacetType::GGX, MicrofacetType::Phong}) {
        for (Float alpha : {0.05, 0.3, 0.7}) {
            RoughPlastic p(1.49 / 1.000277, microfacet(type, alpha), constant(Spectrum(1)),
                           constant(Spectrum(0.7, 0.4, 0.1)), alpha > 0.5);
            EXPECT_TRUE(test::check_bsdf(
                p, fmt::format("roughplastic {} {}", microfacet_type_name(type), alpha), o));
        }
    }
    // All-normals sampling.
    o.test_count = 1;
    EXPECT_TRUE(
        test::check_bsdf(RoughPlastic(1.8, microfacet(MicrofacetType::Beckmann, 0.2, false),
                                      constant(Spectrum(0.8)), constant(Spectrum(0.5)), false),
                         "roughplastic beckmann all normals", o));
}

TEST(RoughPlastic, SmoothLimitAndLobeProbability) {
    const SurfaceInteraction si = test::flat_interaction();
    const Float eta = 1.6;
    const Spectrum rho(0.6, 0.3, 0.2);
    RoughPlastic rough(eta, microfacet(MicrofacetType::GGX, 0.002), constant(Spectrum(1)),
                       constant(rho), false);
    SmoothPlastic smooth(eta, constant(Spectrum(1)), constant(rho), false);
    BSDFContext diffuse_only;
    diffuse_only.component = 1;
    for (Float ci : {0.9, 0.4})
        for (Float co : {0.8, 0.2}) {
            const Vec3 wi = direction(ci, 0.1), wo = direction(co, 2.5);
            EXPECT_NEAR(rough.eval(diffuse_only, si, wi, wo).r,
                        smooth.eval(diffuse_only, si, wi, wo).r,
                        5e-3 * smooth.eval(diffuse_only, si, wi, wo).r);
        }
    // P(glossy) = reallocated (1 - T(cos wi)).
    RoughPlastic p(eta, microfacet(MicrofacetType::Beckmann, 0.3), constant(Spectrum(1)),
                   constant(rho), false);
    const Float w = 1 / (1 + rho.luminance());
    EXPECT_NEAR(p.specular_sampling_weight(), w, 1e-12);
    const Vec3 wi = direction(0.5);
    const Float r = 1 - p.external_transmittance().eval(0.5, 0.3);
    const Float ps = r * w / (r * w + (1 - r) * (1 - w));
    PCG32 rng(2, 9);
    const int n = 50000;
    int glossy = 0;
    for (int i = 0; i < n; ++i) {
        auto s = p.sample({}, si, wi, rng.next_double(), {rng.next_double(), rng.next_double()});
        if (s)
            glossy += s->sampled_component == 0;
        else
            glossy += 1; // a glossy sample below the horizon is dropped
    }
    EXPECT_NEAR(glossy, n * ps, 5 * std::sqrt(n * ps * (1 - ps)) + 0.01 * n);
    EXPECT_NEAR(p.diffuse_reflectance(si).r, rho.r * p.external_transmittance().eval_diffuse(0.3),
                1e-12);
    EXPECT_NEAR(p.lobes()[0].roughness, 0.3, 1e-12);
}

TEST(RoughPlasticXml, ParametersDefaultsAndErrors) {
    auto def = std::dynamic_pointer_cast<RoughPlastic>(load_bsdf(R"(<bsdf type="roughplastic"/>)"));
    ASSERT_TRUE(def);
    EXPECT_NEAR(def->interface_eta(), 1.49 / 1.000277, 1e-12);
    EXPECT_EQ(def->microfacet().type, MicrofacetType::Beckmann);
    EXPECT_NEAR(def->microfacet().nominal_alpha(), 0.1, 1e-12);
    EXPECT_TRUE(def->microfacet().sample_visible);

    auto g = std::dynamic_pointer_cast<RoughPlastic>(load_bsdf(R"(<bsdf type="roughplastic">
  <string name="distribution" value="ggx"/><float name="alpha" value="0.4"/><boolean name="sampleVisible" value="false"/>
  <string name="intIOR" value="pet"/><rgb name="diffuseReflectance" value="0.1, 0.2, 0.3"/>
  <spectrum name="specularReflectance" value="0.9"/><boolean name="nonlinear" value="true"/></bsdf>)"));
    ASSERT_TRUE(g);
    EXPECT_EQ(g->microfacet().type, MicrofacetType::GGX);
    EXPECT_NEAR(g->microfacet().nominal_alpha(), 0.4, 1e-12);
    EXPECT_FALSE(g->microfacet().sample_visible);
    EXPECT_NEAR(g->interface_eta(), 1.575 / 1.000277, 1e-12);

    expect_load_error(R"(<bsdf type="roughplastic"><float name="alpha" value="-0.1"/></bsdf>)",
                      {"alpha", "-0.1"});
    expect_load_error(
        R"(<bsdf type="roughplastic"><string name="distribution" value="cauchy"/></bsdf>)",
        {"distribution", "cauchy"});
    expect_load_error(
        R"(<bsdf type="roughplastic"><float name="alphaU" value="0.1"/><float name="alphaV" value="0.3"/></bsdf>)",
        {"alphaU", "anisotropic"});
    expect_load_error(
        R"(<bsdf type="roughplastic"><string name="intIOR" value="adamantium"/></bsdf>)",
        {"intIOR", "adamantium"});
    expect_load_error(
        R"(<bsdf type="roughplastic"><float name="intIOR" value="1"/><float name="extIOR" value="1"/></bsdf>)",
        {"intIOR", "differ"});
}
