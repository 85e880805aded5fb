// conductor and roughconductor: the conductor Fresnel term against analytic values and complex
// arithmetic, the named-material table, the standard battery (chi-square, weights, energy,
// reciprocity) at several roughnesses and distributions, analytic limits, and the XML
// parameters, defaults and errors; the shared veach-mis scene loads with no fallback.

#include "speculum/bsdf/conductor.h"
#include "speculum/bsdf/conductor_data.h"
#include "speculum/bsdf/fresnel.h"
#include "speculum/core/error.h"
#include "speculum/core/rng.h"
#include "speculum/core/warp.h"
#include "speculum/scene/loader.h"
#include "speculum/scene/scene.h"
#include "support/bsdf_check.h"
#include "support/paths.h"

#include <fmt/format.h>
#include "support/snippets.h"

#include <gtest/gtest.h>

#include <complex>

using namespace speculum;
using test::expect_load_error;
using test::load_bsdf;

namespace {

TexturePtr constant(const Spectrum &s) {
    return std::make_shared<ConstantTexture>(s);
}

MicrofacetParams microfacet(MicrofacetType type, Float au, Float av, bool visible = true) {
    MicrofacetParams mp;
    mp.type = type;
    mp.alpha_u = constant(Spectrum(au));
    mp.alpha_v = au == av ? mp.alpha_u : constant(Spectrum(av));
    mp.sample_visible = visible && type != MicrofacetType::Phong;
    return mp;
}

/// Fresnel reflectance of an absorbing medium by complex arithmetic (s and p amplitudes with
/// the complex refraction cosine), independent of the closed form under test.
double fresnel_complex(double cos_i, double eta, double k) {
    using C = std::complex<double>;
    const C n(eta, k);
    const double sin2 = 1 - cos_i * cos_i;
    const C cos_t = std::sqrt(C(1) - sin2 / (n * n));
    const C rs = (cos_i - n * cos_t) / (cos_i + n * cos_t);
    const C rp = (n * cos_i - cos_t) / (n * cos_i + cos_t);
    return 0.5 * (std::norm(rs) + std::norm(rp));
}



void expect_spectrum_near(const Spectrum &a, const Spectrum &b, double tol,
                          const std::string &what) {
    for (int c = 0; c < 3; ++c) EXPECT_NEAR(a[c], b[c], tol) << what << " channel " << c;
}

} // namespace

TEST(ConductorFresnel, AnalyticValues) {
    // Normal incidence: ((n - 1)^2 + k^2) / ((n + 1)^2 + k^2).
    for (auto [n, k] : {std::pair{0.2, 3.9}, {1.5, 0.0}, {2.87, 3.03}, {0.05, 2.1}}) {
        const double expect = ((n - 1) * (n - 1) + k * k) / ((n + 1) * (n + 1) + k * k);
        EXPECT_NEAR(fresnel_conductor(1.0, n, k), expect, 1e-12) << n << " " << k;
        // Every angle against complex arithmetic.
        for (double c = 0.01; c <= 1.0; c += 0.07)
            EXPECT_NEAR(fresnel_conductor(c, n, k), fresnel_complex(c, n, k), 1e-10)
                << "n " << n << " k " << k << " cos " << c;
        // Grazing incidence reflects everything.
        EXPECT_NEAR(fresnel_conductor(1e-9, n, k), 1, 1e-6);
    }
    // k = 0 reduces to the dielectric Fresnel term.
    Float ct;
    for (double c : {0.1, 0.5, 0.9})
        EXPECT_NEAR(fresnel_conductor(c, 1.5, 0), fresnel_dielectric(c, 1.5, ct), 1e-12);
    // "none": eta 0, k 1 is a perfect mirror at every angle.
    for (double c : {1e-3, 0.3, 1.0}) EXPECT_NEAR(fresnel_conductor(c, 0, 1), 1, 1e-12);
    // Per channel.
    const Spectrum F = fresnel_conductor(0.4, Spectrum(0.2, 0.9, 1.1), Spectrum(3.9, 2.4, 2.1));
    EXPECT_DOUBLE_EQ(F.g, fresnel_conductor(0.4, 0.9, 2.4));
}

TEST(ConductorData, NamedMaterials) {
    const auto cu = lookup_conductor("Cu");
    ASSERT_TRUE(cu);
    // Mitsuba's RGB Cu, as the shared veach-mis scene spells it out.
    expect_spectrum_near(cu->eta, Spectrum(0.200438, 0.924033, 1.10221), 5e-6, "Cu eta");
    expect_spectrum_near(cu->k, Spectrum(3.91295, 2.45285, 2.14219), 1e-5, "Cu k");
    const auto none = lookup_conductor("None");
    ASSERT_TRUE(none);
    EXPECT_EQ(none->eta.g, 0);
    EXPECT_EQ(none->k.g, 1);
    for (const char *n : {"Au", "Ag", "Al", "Cr", "W", "a-C", "d-C", "Na_palik", "Ni_palik",
                          "V_palik", "TiO2-e", "Cu_palik"})
        EXPECT_TRUE(lookup_conductor(n)) << n;
    EXPECT_FALSE(lookup_conductor("unobtainium"));
    EXPECT_FALSE(lookup_conductor("cu")); // Mitsuba's file names are case-sensitive
    EXPECT_EQ(conductor_names().front(), "none");
    EXPECT_EQ(conductor_names().size(), 72u);
    // Gold is yellow: red reflects more than blue at normal incidence.
    const auto au = lookup_conductor("Au");
    const Spectrum F = fresnel_conductor(1.0, au->eta, au->k);
    EXPECT_GT(F.r, F.b + 0.3);
}

TEST(Conductor, SmoothBatteryAndValues) {
    const auto cu = *lookup_conductor("Cu");
    SmoothConductor c(cu.eta, cu.k, constant(Spectrum(0.5, 1, 1)));
    test::BSDFCheckOptions o;
    o.test_count = 2;
    EXPECT_TRUE(test::check_bsdf(c, "conductor Cu", o));
    // The weight is the reflectance times Fresnel at cos(theta_i); below the surface, nothing.
    const SurfaceInteraction si = test::flat_interaction();
    const Vec3 wi = normalize(Vec3(0.3, -0.2, 0.7));
    auto s = c.sample({}, si, wi, 0.5, {0.5, 0.5});
    ASSERT_TRUE(s);
    EXPECT_EQ(s->measure, Measure::Discrete);
    EXPECT_NEAR(s->weight.r, 0.5 * fresnel_conductor(wi.z, cu.eta.r, cu.k.r), 1e-12);
    EXPECT_NEAR(dot(s->wo, reflect_local(wi)), 1, 1e-12);
    EXPECT_FALSE(c.sample({}, si, Vec3(0, 0.6, -0.8), 0.5, {0.5, 0.5}));
    EXPECT_TRUE(c.eval({}, si, wi, s->wo).is_black()); // delta lobes only in Measure::Discrete
    // Perfect mirror.
    SmoothConductor mirror(Spectrum(0), Spectrum(1), constant(Spectrum(1)));
    EXPECT_TRUE(test::check_bsdf(mirror, "conductor none", o));
}

TEST(RoughConductor, Battery) {
    const auto cu = *lookup_conductor("Cu");
    struct Case {
        MicrofacetType type;
        Float au, av;
        bool visible;
    };
    const std::vector<Case> cases = {
        {MicrofacetType::Beckmann, 0.05, 0.05, true}, {MicrofacetType::Beckmann, 0.2, 0.2, true},
        {MicrofacetType::Beckmann, 0.6, 0.6, true},   {MicrofacetType::GGX, 0.05, 0.05, true},
        {MicrofacetType::GGX, 0.2, 0.2, true},        {MicrofacetType::GGX, 0.6, 0.6, true},
        {MicrofacetType::Phong, 0.2, 0.2, false},     {MicrofacetType::Phong, 0.6, 0.6, false},
        {MicrofacetType::GGX, 0.1, 0.4, true},        {MicrofacetType::Beckmann, 0.5, 0.15, true},
        {MicrofacetType::Phong, 0.3, 0.1, false},     {MicrofacetType::Beckmann, 0.3, 0.3, false},
        {MicrofacetType::GGX, 0.3, 0.3, false},
    };
    for (const Case &c : cases) {
        RoughConductor b(microfacet(c.type, c.au, c.av, c.visible), cu.eta, cu.k,
                         constant(Spectrum(1, 0.8, 0.5)));
        test::BSDFCheckOptions o;
        o.samples = 100000;
        o.test_count = int(cases.size());
        // Narrow lobes need finer cells and quadrature.
        const Float a = std::min(c.au, c.av);
        o.res_theta = a < 0.1 ? 40 : a < 0.3 ? 20 : 10;
        o.res_phi = 2 * o.res_theta;
        o.integration_res = a < 0.1 ? 16 : 12;
        EXPECT_TRUE(
            test::check_bsdf(b,
                             fmt::format("roughconductor {} ({}, {}) visible {}",
                                         microfacet_type_name(c.type), c.au, c.av, c.visible),
                             o));
    }
}

TEST(RoughConductor, AnalyticLimits) {
    const SurfaceInteraction si = test::flat_interaction();
    // A mirror (F = 1) of GGX: the albedo is int G1(wo) over visible normals, below 1 but near
    // 1 for low roughness; the mean sample weight estimates it (importance mode, no
    // corrections on flat geometry).
    RoughConductor smooth(microfacet(MicrofacetType::GGX, 0.01, 0.01), Spectrum(0), Spectrum(1),
                          constant(Spectrum(1)));
    PCG32 rng(1, 2);
    const Vec3 wi = normalize(Vec3(0.3, 0.1, 0.9));
    double sum = 0;
    const int n = 20000;
    for (int i = 0; i < n; ++i) {
        auto s = smooth.sample({TransportMode::Importance}, si, wi, 0.5,
                               {rng.next_double(), rng.next_double()});
        if (s) sum += s->weight.g;
    }
    EXPECT_NEAR(sum / n, 1.0, 2e-3);
    // eval at the mirror direction against the formula F D G / (4 cos wi).
    const auto cu = *lookup_conductor("Cu");
    RoughConductor b(microfacet(MicrofacetType::Beckmann, 0.3, 0.3), cu.eta, cu.k,
                     constant(Spectrum(1)));
    const Vec3 wo = normalize(Vec3(-0.5, 0.2, 0.6));
    const Vec3 h = normalize(wi + wo);
    const MicrofacetDistribution d(MicrofacetType::Beckmann, 0.3, 0.3);
    const Spectrum f = b.eval({}, si, wi, wo);
    EXPECT_NEAR(
        f.r, fresnel_conductor(dot(wi, h), cu.eta.r, cu.k.r) * d.D(h) * d.G(wi, wo, h) / (4 * wi.z),
        1e-12);
    // One-sided: nothing below the surface.
    EXPECT_TRUE(b.eval({}, si, wi, Vec3(0.1, 0.2, -0.97)).is_black());
    EXPECT_TRUE(b.eval({}, si, Vec3(0.1, 0.2, -0.97), wo).is_black());
    EXPECT_EQ(b.lobes().at(0).flags, BSDFFlags::GlossyReflection);
    EXPECT_NEAR(b.lobes().at(0).roughness, 0.3, 1e-12);
}

TEST(ConductorPlugins, XmlParameters) {
    // conductor defaults: Cu in air.
    auto c = std::dynamic_pointer_cast<SmoothConductor>(load_bsdf(R"(<bsdf type="conductor"/>)"));
    ASSERT_TRUE(c);
    const auto cu = *lookup_conductor("Cu");
    expect_spectrum_near(c->eta_rgb(), cu.eta / 1.000277, 1e-12, "default eta");
    expect_spectrum_near(c->k_rgb(), cu.k / 1.000277, 1e-12, "default k");
    // Named material, extEta as a number or a name.
    auto au = std::dynamic_pointer_cast<SmoothConductor>(load_bsdf(
        R"(<bsdf type="conductor"><string name="material" value="Au"/><string name="extEta" value="water"/></bsdf>)"));
    ASSERT_TRUE(au);
    expect_spectrum_near(au->eta_rgb(), lookup_conductor("Au")->eta / 1.333, 1e-12, "Au in water");
    auto none = std::dynamic_pointer_cast<SmoothConductor>(
        load_bsdf(R"(<bsdf type="conductor"><string name="material" value="none"/></bsdf>)"));
    ASSERT_TRUE(none);
    EXPECT_EQ(none->eta_rgb().r, 0);
    // eta / k override the material; specularReflectance scales.
    auto rc = std::dynamic_pointer_cast<RoughConductor>(load_bsdf(R"(<bsdf type="roughconductor">
        <float name="alpha" value="0.25"/><string name="distribution" value="ggx"/>
        <float name="extEta" value="1"/><rgb name="specularReflectance" value="0.3, 0.3, 0.3"/>
        <rgb name="eta" value="2.8656, 2.11918, 1.94008"/><rgb name="k" value="3.03233, 2.05611, 1.61629"/>
        <boolean name="sampleVisible" value="false"/></bsdf>)"));
    ASSERT_TRUE(rc);
    expect_spectrum_near(rc->eta_rgb(), Spectrum(2.8656, 2.11918, 1.94008), 1e-12, "eta");
    expect_spectrum_near(rc->k_rgb(), Spectrum(3.03233, 2.05611, 1.61629), 1e-12, "k");
    EXPECT_EQ(rc->microfacet().type, MicrofacetType::GGX);
    EXPECT_FALSE(rc->microfacet().sample_visible);
    const SurfaceInteraction si = test::flat_interaction();
    EXPECT_DOUBLE_EQ(rc->microfacet().at(si).alpha_u(), 0.25);
    const Vec3 wi(0, 0, 1);
    auto s = rc->sample({}, si, wi, 0.5, {0.3, 0.3});
    ASSERT_TRUE(s);
    EXPECT_LE(s->weight.r, 0.3 * fresnel_conductor(1, 2.8656, 3.03233) * 1.5);
    // roughconductor defaults: beckmann, alpha 0.1, visible normals, Cu.
    auto rd =
        std::dynamic_pointer_cast<RoughConductor>(load_bsdf(R"(<bsdf type="roughconductor"/>)"));
    ASSERT_TRUE(rd);
    EXPECT_EQ(rd->microfacet().type, MicrofacetType::Beckmann);
    EXPECT_TRUE(rd->microfacet().sample_visible);
    EXPECT_DOUBLE_EQ(rd->microfacet().at(si).alpha_u(), 0.1);
    expect_spectrum_near(rd->eta_rgb(), cu.eta / 1.000277, 1e-12, "roughconductor default eta");
    // Anisotropic roughness.
    auto an = std::dynamic_pointer_cast<RoughConductor>(load_bsdf(R"(<bsdf type="roughconductor">
        <float name="alphaU" value="0.05"/><float name="alphaV" value="0.3"/></bsdf>)"));
    ASSERT_TRUE(an);
    EXPECT_DOUBLE_EQ(an->microfacet().at(si).alpha_v(), 0.3);

    // Bad input.
    expect_load_error(
        R"(<bsdf type="conductor"><string name="material" value="Unobtainium"/></bsdf>)",
        {"material", "Unobtainium", "Cu", "Au", "none", "snippet.xml:"});
    expect_load_error(
        R"(<bsdf type="roughconductor"><string name="material" value="gold"/></bsdf>)",
        {"material", "gold"});
    expect_load_error(R"(<bsdf type="roughconductor"><float name="alpha" value="-0.1"/></bsdf>)",
                      {"alpha", "-0.1"});
    expect_load_error(
        R"(<bsdf type="roughconductor"><string name="distribution" value="blinn"/></bsdf>)",
        {"distribution", "blinn"});
    expect_load_error(R"(<bsdf type="roughconductor"><float name="alphaU" value="0.1"/></bsdf>)",
                      {"alphaV"});
    expect_load_error(R"(<bsdf type="conductor"><float name="extEta" value="-1"/></bsdf>)",
                      {"extEta"});
    expect_load_error(R"(<bsdf type="conductor"><string name="extEta" value="vacuum2"/></bsdf>)",
                      {"extEta", "vacuum2"});
    expect_load_error(
        R"(<bsdf type="conductor"><rgb name="specularReflectance" value="-1, 0, 0"/></bsdf>)",
        {"specularReflectance"});
    expect_load_error(R"(<bsdf type="conductor"><float name="alpha" value="0.1"/></bsdf>)",
                      {"alpha"});
}

TEST(ConductorPlugins, SharedScenesUseNoFallback) {
    const auto dir = test::shared_scenes_dir();
    if (!dir) GTEST_SKIP() << "../shared/scenes not present";
    for (const char *name : {"veach-mis", "veach-bidir"}) {
        SCOPED_TRACE(name);
        auto scene = load_scene(*dir / name / "scene.xml");
        EXPECT_EQ(scene->stats().fallbacks.count("bsdf:roughconductor"), 0u);
        EXPECT_GT(scene->stats().plugin_counts.count("bsdf:roughconductor"), 0u);
        size_t rough = 0;
        for (auto &s : scene->shapes())
            if (s->bsdf() && s->bsdf()->to_string().find("roughconductor") != std::string::npos)
                ++rough;
        EXPECT_GT(rough, 0u);
    }
}
