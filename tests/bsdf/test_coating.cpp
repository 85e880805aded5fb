// coating and roughcoating: the standard battery over a diffuse and a rough base, analytic
// values (Fresnel at normal incidence, refraction and Beer-Lambert absorption, the albedo over a
// white diffuse base), component indexing, and the XML parameters.

#include "speculum/bsdf/coating.h"
#include "speculum/bsdf/diffuse.h"
#include "speculum/bsdf/fresnel.h"
#include "speculum/bsdf/plastic.h"
#include "speculum/core/error.h"
#include "speculum/core/rng.h"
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

std::shared_ptr<BSDF> diffuse(const Spectrum &rho) {
    return std::make_shared<Diffuse>(constant(rho));
}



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

/// Cosine of the direction refracted into a medium of relative index eta.
Float refracted_cos(Float c, Float eta) {
    return std::sqrt(1 - (1 - c * c) / (eta * eta));
}

} // namespace

// --- coating --------------------------------------------------------------------------------

TEST(CoatingBattery, StandardChecks) {
    test::BSDFCheckOptions o;
    o.incident_cos = {0.95, 0.6, 0.2, -0.6};
    o.test_count = 3;
    const Float eta = 1.5046 / 1.000277;
    EXPECT_TRUE(test::check_bsdf(SmoothCoating(eta, 1, constant(Spectrum(0)), constant(Spectrum(1)),
                                               diffuse(Spectrum(0.8, 0.5, 0.2))),
                                 "coating over diffuse", o));
    EXPECT_TRUE(test::check_bsdf(SmoothCoating(1.7, 2, constant(Spectrum(0.1, 0.3, 0.9)),
                                               constant(Spectrum(0.7)), diffuse(Spectrum(0.9))),
                                 "tinted coating over diffuse", o));
}

TEST(Coating, AnalyticValues) {
    const SurfaceInteraction si = test::flat_interaction();
    const Float eta = 1.6, thickness = 0.5;
    const Spectrum sigma(0.2, 0.5, 1.0), rho(0.8, 0.6, 0.4);
    SmoothCoating clear(eta, thickness, constant(Spectrum(0)), constant(Spectrum(1)), diffuse(rho));
    SmoothCoating tinted(eta, thickness, constant(sigma), constant(Spectrum(0.5)), diffuse(rho));

    // Normal incidence: the coating reflects ((eta - 1) / (eta + 1))^2 (times
    // specularReflectance); seen from below as well (Mitsuba's coating is two-sided).
    const Vec3 n(0, 0, 1);
    const Float R0 = std::pow((eta - 1) / (eta + 1), 2);
    EXPECT_NEAR(clear.eval({}, si, n, n, Measure::Discrete).r, R0, 1e-12);
    EXPECT_NEAR(tinted.eval({}, si, n, n, Measure::Discrete).r, 0.5 * R0, 1e-12);
    EXPECT_NEAR(clear.eval({}, si, -n, -n, Measure::Discrete).r, R0, 1e-12);

    // The base through the layer: rho / pi (1 - Fi)(1 - Fo) / eta^2 |cos wo| exp(-sigma d (1 / ci'
    // + 1 / co')), with ci', co' the refracted cosines.
    for (Float ci : {0.9, 0.4}) {
        for (Float co : {0.8, 0.15}) {
            const Vec3 wi = direction(ci, 0.2), wo = direction(co, 2.0);
            const Float cti = refracted_cos(ci, eta), cto = refracted_cos(co, eta);
            const Float base =
                InvPi * (1 - fresnel(ci, eta)) * (1 - fresnel(co, eta)) / (eta * eta) * co;
            const Spectrum f0 = clear.eval({}, si, wi, wo), f1 = tinted.eval({}, si, wi, wo);
            EXPECT_NEAR(f0.r, rho.r * base, 1e-12);
            for (int ch = 0; ch < 3; ++ch)
                EXPECT_NEAR(f1[ch],
                            rho[ch] * base * std::exp(-sigma[ch] * thickness * (1 / cti + 1 / cto)),
                            1e-12);
        }
    }

    // Over a white diffuse base, light reflected inside the layer is lost: the albedo is
    // F(ci) + (1 - F(ci)) (1 - Fdr_ext) / eta^2 = F(ci) + (1 - F(ci)) (1 - Fdr_int).
    SmoothCoating white(eta, 1, constant(Spectrum(0)), constant(Spectrum(1)), diffuse(Spectrum(1)));
    for (Float ci : {0.95, 0.5, 0.1}) {
        const Vec3 wi = direction(ci);
        const double a =
            integrate_cos([&](double c) { return white.eval({}, si, wi, direction(c, 1.7)).g; });
        const Float Fi = fresnel(ci, eta);
        EXPECT_NEAR(a + white.eval({}, si, wi, reflect_local(wi), Measure::Discrete).g,
                    Fi + (1 - Fi) * (1 - fresnel_diffuse_reflectance(1 / eta)), 2e-6);
    }
}

TEST(Coating, ComponentsAndSamplingWeight) {
    const SurfaceInteraction si = test::flat_interaction();
    SmoothCoating c(1.5, 1, constant(Spectrum(0)), constant(Spectrum(1)), diffuse(Spectrum(0.5)));
    ASSERT_EQ(c.component_count(), 2u);
    EXPECT_EQ(c.lobes()[0].flags, BSDFFlags::DiffuseReflection); // nested first, as Mitsuba
    EXPECT_EQ(c.lobes()[1].flags, BSDFFlags::DeltaReflection);
    EXPECT_NEAR(c.specular_sampling_weight(), 0.5, 1e-12);
    SmoothCoating tinted(1.5, 2, constant(Spectrum(0.1, 0.2, 0.3)), constant(Spectrum(1)),
                         diffuse(Spectrum(0.5)));
    const Float avg = (std::exp(-0.4) + std::exp(-0.8) + std::exp(-1.2)) / 3;
    EXPECT_NEAR(tinted.specular_sampling_weight(), 1 / (1 + avg), 1e-12);

    const Vec3 wi = direction(0.7);
    BSDFContext nested_only, coat_only;
    nested_only.component = 0;
    coat_only.component = 1;
    for (Float ul : {0.01, 0.5, 0.99}) {
        auto a = c.sample(nested_only, si, wi, ul, {0.3, 0.6});
        ASSERT_TRUE(a);
        EXPECT_EQ(a->sampled_component, 0);
        EXPECT_EQ(a->measure, Measure::SolidAngle);
        auto b = c.sample(coat_only, si, wi, ul, {0.3, 0.6});
        ASSERT_TRUE(b);
        EXPECT_EQ(b->sampled_component, 1);
        EXPECT_NEAR(dot(b->wo, reflect_local(wi)), 1, 1e-12);
        EXPECT_NEAR(b->weight.r, fresnel(0.7, 1.5), 1e-12);
    }
    EXPECT_TRUE(c.eval(coat_only, si, wi, direction(0.5)).is_black());
    EXPECT_TRUE(c.eval(nested_only, si, wi, reflect_local(wi), Measure::Discrete).is_black());
}

TEST(CoatingXml, ParametersDefaultsAndErrors) {
    const SurfaceInteraction si = test::flat_interaction();
    const Vec3 n(0, 0, 1);
    auto def = load_bsdf(R"(<bsdf type="coating"><bsdf type="diffuse"/></bsdf>)");
    ASSERT_TRUE(std::dynamic_pointer_cast<SmoothCoating>(def));
    const Float eta = 1.5046 / 1.000277; // bk7 / air
    EXPECT_NEAR(def->eval({}, si, n, n, Measure::Discrete).r, std::pow((eta - 1) / (eta + 1), 2),
                1e-12);

    auto c = load_bsdf(
        R"(<bsdf type="coating"><float name="intIOR" value="1.8"/><string name="extIOR" value="vacuum"/>
  <float name="thickness" value="2"/><rgb name="sigmaA" value="0.5, 0, 0"/>
  <spectrum name="specularReflectance" value="0.5"/><bsdf type="diffuse"><spectrum name="reflectance" value="1"/></bsdf></bsdf>)");
    EXPECT_NEAR(c->eval({}, si, n, n, Measure::Discrete).r, 0.5 * std::pow(0.8 / 2.8, 2), 1e-12);
    const Spectrum f = c->eval({}, si, n, n);
    EXPECT_NEAR(f.r / f.g, std::exp(-0.5 * 2 * 2), 1e-12); // absorbed along two vertical paths

    expect_load_error(R"(<bsdf type="coating"/>)", {"snippet.xml:", "nested BSDF"});
    expect_load_error(R"(<bsdf type="coating"><bsdf type="diffuse"/><bsdf type="diffuse"/></bsdf>)",
                      {"nested BSDF", "2"});
    expect_load_error(
        R"(<bsdf type="coating"><string name="intIOR" value="kryptonite"/><bsdf type="diffuse"/></bsdf>)",
        {"intIOR", "kryptonite"});
    expect_load_error(
        R"(<bsdf type="coating"><float name="intIOR" value="1.000277"/><bsdf type="diffuse"/></bsdf>)",
        {"intIOR", "differ"});
    expect_load_error(
        R"(<bsdf type="coating"><float name="thickness" value="-1"/><bsdf type="diffuse"/></bsdf>)",
        {"thickness", "-1"});
    expect_load_error(
        R"(<bsdf type="coating"><float name="sigmaA" value="-1"/><bsdf type="diffuse"/></bsdf>)",
        {"sigmaA"});
}

// --- coating over rough models, roughcoating ------------------------------------------------

namespace {
MicrofacetParams microfacet(MicrofacetType type, Float alpha) {
    MicrofacetParams mf;
    mf.type = type;
    mf.alpha_u = mf.alpha_v = constant(Spectrum(alpha));
    mf.sample_visible = type != MicrofacetType::Phong;
    return mf;
}

std::shared_ptr<BSDF> rough_plastic(MicrofacetType type, Float alpha) {
    return std::make_shared<RoughPlastic>(1.4, microfacet(type, alpha), constant(Spectrum(1)),
                                          constant(Spectrum(0.6, 0.4, 0.2)), false);
}
} // namespace

TEST(CoatingBattery, OverRoughModels) {
    test::BSDFCheckOptions o;
    o.incident_cos = {0.9, 0.5, 0.15};
    o.samples = 100000;
    o.test_count = 2;
    o.integration_res = 32;
    EXPECT_TRUE(
        test::check_bsdf(SmoothCoating(1.5, 1, constant(Spectrum(0.2)), constant(Spectrum(1)),
                                       rough_plastic(MicrofacetType::GGX, 0.3)),
                         "coating over roughplastic", o));
    EXPECT_TRUE(test::check_bsdf(RoughCoating(1.5, microfacet(MicrofacetType::Beckmann, 0.2), 1,
                                              constant(Spectrum(0)), constant(Spectrum(1)),
                                              rough_plastic(MicrofacetType::Beckmann, 0.5)),
                                 "roughcoating over roughplastic", o));
}

TEST(RoughCoatingBattery, EveryDistributionAndRoughness) {
    test::BSDFCheckOptions o;
    o.incident_cos = {0.9, 0.5, 0.15, -0.5};
    o.samples = 100000;
    o.test_count = 5;
    o.integration_res = 32;
    struct Case {
        MicrofacetType type;
        Float alpha;
    };
    for (Case c : {Case{MicrofacetType::Beckmann, 0.05}, Case{MicrofacetType::Beckmann, 0.3},
                   Case{MicrofacetType::Beckmann, 0.7}, Case{MicrofacetType::GGX, 0.3},
                   Case{MicrofacetType::Phong, 0.3}}) {
        RoughCoating rc(1.6, microfacet(c.type, c.alpha), 0.5, constant(Spectrum(0.1, 0.4, 0.8)),
                        constant(Spectrum(0.9)), diffuse(Spectrum(0.8, 0.5, 0.3)));
        EXPECT_TRUE(test::check_bsdf(
            rc, fmt::format("roughcoating {} {}", microfacet_type_name(c.type), c.alpha), o));
    }
}

TEST(RoughCoating, SmoothLimitAndComponents) {
    const SurfaceInteraction si = test::flat_interaction();
    const Float eta = 1.5;
    auto base = diffuse(Spectrum(0.7));
    RoughCoating rough(eta, microfacet(MicrofacetType::GGX, 0.002), 1, constant(Spectrum(0.3)),
                       constant(Spectrum(1)), base);
    SmoothCoating smooth(eta, 1, constant(Spectrum(0.3)), constant(Spectrum(1)), base);
    BSDFContext nested_only;
    nested_only.component = 0;
    for (Float ci : {0.9, 0.4})
        for (Float co : {0.8, 0.3}) {
            const Vec3 wi = direction(ci, 0.1), wo = direction(co, 2.5);
            const Float a = rough.eval(nested_only, si, wi, wo).r,
                        b = smooth.eval(nested_only, si, wi, wo).r;
            EXPECT_NEAR(a, b, 5e-3 * b) << ci << " " << co;
        }
    ASSERT_EQ(rough.component_count(), 2u);
    EXPECT_EQ(rough.lobes()[1].flags, BSDFFlags::GlossyReflection);
    EXPECT_NEAR(rough.lobes()[1].roughness, 0.002, 1e-12);
    // The glossy lobe near the mirror direction carries about the Fresnel reflectance.
    RoughCoating r2(eta, microfacet(MicrofacetType::Beckmann, 0.1), 1, constant(Spectrum(0)),
                    constant(Spectrum(1)), base);
    BSDFContext coat_only;
    coat_only.component = 1;
    const Vec3 wi = direction(0.8);
    PCG32 rng(3, 3);
    double sum = 0;
    const int n = 20000;
    for (int i = 0; i < n; ++i) {
        auto s =
            r2.sample(coat_only, si, wi, rng.next_double(), {rng.next_double(), rng.next_double()});
        if (s) sum += s->weight.r;
    }
    EXPECT_NEAR(sum / n, fresnel(0.8, eta), 0.01);
    // Nothing from the interface below the horizon (Mitsuba's distribution vanishes there).
    EXPECT_TRUE(r2.eval(coat_only, si, direction(-0.5), direction(-0.6, 2)).is_black());
}

TEST(RoughCoatingXml, ParametersDefaultsAndErrors) {
    auto def = std::dynamic_pointer_cast<RoughCoating>(
        load_bsdf(R"(<bsdf type="roughcoating"><bsdf type="diffuse"/></bsdf>)"));
    ASSERT_TRUE(def);
    EXPECT_EQ(def->microfacet().type, MicrofacetType::Beckmann);
    EXPECT_NEAR(def->microfacet().nominal_alpha(), 0.1, 1e-12);
    EXPECT_NEAR(def->transmittance().eta(), 1.5046 / 1.000277, 1e-12);
    EXPECT_NEAR(def->specular_sampling_weight(), 0.5, 1e-12);

    auto c = std::dynamic_pointer_cast<RoughCoating>(load_bsdf(R"(<bsdf type="roughcoating">
  <string name="distribution" value="ggx"/><float name="alpha" value="0.25"/><float name="intIOR" value="1.7"/>
  <float name="thickness" value="3"/><spectrum name="sigmaA" value="0.1"/><spectrum name="specularReflectance" value="0.8"/>
  <boolean name="sampleVisible" value="false"/>
  <bsdf type="roughplastic"><float name="alpha" value="0.4"/></bsdf></bsdf>)"));
    ASSERT_TRUE(c);
    EXPECT_EQ(c->microfacet().type, MicrofacetType::GGX);
    EXPECT_FALSE(c->microfacet().sample_visible);
    EXPECT_NEAR(c->specular_sampling_weight(), 1 / (1 + std::exp(-0.6)), 1e-12);
    EXPECT_EQ(c->component_count(), 3u);

    expect_load_error(
        R"(<bsdf type="roughcoating"><float name="alpha" value="-0.2"/><bsdf type="diffuse"/></bsdf>)",
        {"snippet.xml:", "alpha", "-0.2"});
    expect_load_error(
        R"(<bsdf type="roughcoating"><string name="distribution" value="gauss"/><bsdf type="diffuse"/></bsdf>)",
        {"distribution", "gauss"});
    expect_load_error(R"(<bsdf type="roughcoating"/>)", {"nested BSDF"});
    expect_load_error(
        R"(<bsdf type="roughcoating"><string name="extIOR" value="mithril"/><bsdf type="diffuse"/></bsdf>)",
        {"extIOR", "mithril"});
}
