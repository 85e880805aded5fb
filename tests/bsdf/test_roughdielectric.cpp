// roughdielectric and thindielectric: the standard battery (chi-square with the lobes of both
// sides, weights, energy) at several roughnesses, distributions and anisotropy; the transport
// symmetry of Walter's BTDF (radiance mode is the adjoint of importance mode, generalised
// reciprocity f(i, o) / eta_o^2 = f(o, i) / eta_i^2); the smooth limit (Fresnel split); the
// thin slab's reflectance 2R / (1 + R) and straight-through transmission; XML parameters,
// defaults and errors.

#include "speculum/bsdf/fresnel.h"
#include "speculum/bsdf/roughdielectric.h"
#include "speculum/bsdf/thindielectric.h"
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

MicrofacetParams microfacet(MicrofacetType type, Float au, Float av, bool visible = true) {
    MicrofacetParams mp;
    mp.type = type;
    mp.alpha_u = constant(Spectrum(au));
    mp.alpha_v = au == av ? mp.alpha_u : constant(Spectrum(av));
    mp.sample_visible = visible && type != MicrofacetType::Phong;
    return mp;
}

RoughDielectric rough(MicrofacetType type, Float au, Float av, Float eta, bool visible = true) {
    return RoughDielectric(microfacet(type, au, av, visible), eta, constant(Spectrum(1)),
                           constant(Spectrum(1)));
}

Float fresnel(Float c, Float eta) {
    Float ct;
    return fresnel_dielectric(c, eta, ct);
}



} // namespace

TEST(RoughDielectric, Battery) {
    struct Case {
        MicrofacetType type;
        Float au, av, eta;
        bool visible;
    };
    const std::vector<Case> cases = {
        {MicrofacetType::Beckmann, 0.05, 0.05, 1.5, true},
        {MicrofacetType::Beckmann, 0.2, 0.2, 1.5, true},
        {MicrofacetType::GGX, 0.6, 0.6, 1.5, true},
        {MicrofacetType::GGX, 0.05, 0.05, 1.5, true},
        {MicrofacetType::GGX, 0.2, 0.2, 1 / 1.33, true},
        {MicrofacetType::Phong, 0.3, 0.3, 1.5, false},
        {MicrofacetType::GGX, 0.1, 0.4, 1.5, true},
        {MicrofacetType::Beckmann, 0.3, 0.3, 1.33, false},
        {MicrofacetType::Beckmann, 0.6, 0.2, 1.5, false},
    };
    for (const Case &c : cases) {
        const RoughDielectric b = rough(c.type, c.au, c.av, c.eta, c.visible);
        test::BSDFCheckOptions o;
        o.incident_cos = {0.9, 0.4, -0.3, -0.9};
        o.reciprocal = false;
        o.samples = 100000;
        o.test_count = int(cases.size());
        const Float a = std::min(c.au, c.av);
        // Narrow lobes (the transmitted one is narrower than the reflected one by about
        // (eta - 1) / eta) need finer cells and quadrature.
        o.res_theta = a < 0.1 ? 60 : a <= 0.3 ? 30 : 16;
        o.res_phi = 2 * o.res_theta;
        o.integration_res = a < 0.1 ? 16 : 12;
        EXPECT_TRUE(test::check_bsdf(b,
                                     fmt::format("roughdielectric {} ({}, {}) eta {} visible {}",
                                                 microfacet_type_name(c.type), c.au, c.av, c.eta,
                                                 c.visible),
                                     o));
    }
}

TEST(RoughDielectric, TransportSymmetry) {
    // With flat geometry the importance-mode value is Walter's BSDF times |cos wo| with the
    // light arriving along wi, and the radiance-mode value is its adjoint:
    //   eval_rad(wi, wo) / |cos wo| = eval_imp(wo, wi) / |cos wi|,
    // and Walter's BTDF obeys f(i, o) / eta_o^2 = f(o, i) / eta_i^2 [Veach97, Eq. 5.14].
    const Float eta = 1.5;
    const RoughDielectric b = rough(MicrofacetType::GGX, 0.3, 0.3, eta);
    const SurfaceInteraction si = test::flat_interaction();
    const BSDFContext rad{TransportMode::Radiance}, imp{TransportMode::Importance};
    PCG32 rng(3, 9);
    int transmissive = 0;
    for (int i = 0; i < 2000; ++i) {
        const Vec3 wi = warp::square_to_uniform_sphere({rng.next_double(), rng.next_double()});
        const Vec3 wo = warp::square_to_uniform_sphere({rng.next_double(), rng.next_double()});
        const Float f_io = b.eval(imp, si, wi, wo).g / std::abs(wo.z);
        const Float f_oi = b.eval(imp, si, wo, wi).g / std::abs(wi.z);
        const Float r_io = b.eval(rad, si, wi, wo).g / std::abs(wo.z);
        EXPECT_NEAR(r_io, f_oi, 1e-9 * std::max(Float(1), f_oi));
        const Float n_i = wi.z > 0 ? 1 : eta, n_o = wo.z > 0 ? 1 : eta;
        EXPECT_NEAR(f_io / (n_o * n_o), f_oi / (n_i * n_i), 1e-9 * std::max(Float(1), f_io));
        if (wi.z * wo.z < 0 && f_io > 0) ++transmissive;
    }
    EXPECT_GT(transmissive, 100);
    // Lobes, their roughness, and the interface's eta.
    EXPECT_EQ(b.lobes().at(0).flags, BSDFFlags::GlossyReflection);
    EXPECT_EQ(b.lobes().at(1).flags, BSDFFlags::GlossyTransmission);
    EXPECT_NEAR(b.lobes().at(1).roughness, 0.3, 1e-12);
    EXPECT_EQ(b.eta(), eta);
}

TEST(RoughDielectric, SmoothLimitSplitsByFresnel) {
    // At alpha = 0.005 (Beckmann: no long tails) the reflected and transmitted energies (importance
    // mode, whose transmission weight has no eta^2) approach F(wi) and 1 - F(wi); sampled
    // directions approach the mirror and Snell directions.
    const SurfaceInteraction si = test::flat_interaction();
    for (Float eta : {1.5, 1 / 1.5}) {
        const RoughDielectric b = rough(MicrofacetType::Beckmann, 0.005, 0.005, eta);
        for (Float c : {0.8, 0.3, -0.5, -0.95}) {
            const Vec3 wi(safe_sqrt(1 - c * c), 0, c);
            const Float F = fresnel(c, eta);
            PCG32 rng(7, 1);
            double refl = 0, trans = 0;
            const int n = 20000;
            for (int i = 0; i < n; ++i) {
                auto s = b.sample({TransportMode::Importance}, si, wi, rng.next_double(),
                                  {rng.next_double(), rng.next_double()});
                if (!s) continue;
                if (s->sampled_component == 0) {
                    refl += s->weight.g;
                    EXPECT_GT(dot(s->wo, reflect_local(wi)), 0.999);
                } else {
                    trans += s->weight.g;
                    Float ct;
                    fresnel_dielectric(c, eta, ct);
                    EXPECT_GT(dot(s->wo, refract_local(wi, ct, eta)), 0.999);
                    EXPECT_NEAR(s->eta, c > 0 ? eta : 1 / eta, 1e-12);
                }
            }
            const double tol = 5 * std::sqrt(F * (1 - F) / n) + 0.01;
            EXPECT_NEAR(refl / n, F, tol) << "eta " << eta << " cos " << c;
            EXPECT_NEAR(trans / n, 1 - F, tol) << "eta " << eta << " cos " << c;
        }
    }
    // Radiance mode scales transmission by (eta_i / eta_o)^2.
    const RoughDielectric b = rough(MicrofacetType::GGX, 0.2, 0.2, 1.5);
    const Vec3 wi = normalize(Vec3(0.3, 0.2, 0.8)), wo = normalize(Vec3(-0.2, -0.1, -0.9));
    EXPECT_NEAR(b.eval({TransportMode::Radiance}, si, wi, wo).g,
                b.eval({TransportMode::Importance}, si, wi, wo).g / (1.5 * 1.5), 1e-12);
    // A lobe mask restricts sampling and densities to one component.
    BSDFContext only_t;
    only_t.component = 1;
    PCG32 rng(2, 2);
    for (int i = 0; i < 200; ++i) {
        auto s =
            b.sample(only_t, si, wi, rng.next_double(), {rng.next_double(), rng.next_double()});
        if (s) {
            EXPECT_LT(s->wo.z, 0);
        }
    }
    EXPECT_EQ(b.pdf(only_t, si, wi, reflect_local(wi)), 0);
}

TEST(ThinDielectric, SlabReflectanceAndBattery) {
    const SurfaceInteraction si = test::flat_interaction();
    ThinDielectric t(1.5, constant(Spectrum(1)), constant(Spectrum(1, 0.5, 0.25)));
    // R' = R + T^2 R / (1 - R^2) = 2R / (1 + R).
    for (Float c : {1.0, 0.7, 0.2, -0.4}) {
        const Float R = fresnel(std::abs(c), 1.5);
        EXPECT_NEAR(t.reflectance(c), 2 * R / (1 + R), 1e-12);
    }
    EXPECT_NEAR(t.reflectance(1), 2 * 0.04 / 1.04, 1e-12);
    // Straight through, no radiance scaling (no net refraction), from either side.
    for (Float c : {0.8, -0.6}) {
        const Vec3 wi(safe_sqrt(1 - c * c), 0, c);
        BSDFContext only_t{TransportMode::Radiance};
        only_t.type_mask = BSDFFlags::DeltaTransmission;
        auto s = t.sample(only_t, si, wi, 0.5, {0.5, 0.5});
        ASSERT_TRUE(s);
        EXPECT_NEAR(dot(s->wo, -wi), 1, 1e-12);
        EXPECT_NEAR(s->weight.b, 0.25 * (1 - t.reflectance(c)), 1e-12);
        EXPECT_EQ(s->eta, 1);
        EXPECT_EQ(t.eta(), 1);
        EXPECT_EQ(s->measure, Measure::Discrete);
    }
    test::BSDFCheckOptions o;
    o.incident_cos = {0.9, 0.4, -0.3, -0.9};
    o.reciprocal = false;
    o.samples = 100000;
    EXPECT_TRUE(test::check_bsdf(t, "thindielectric", o));
}

TEST(DielectricPlugins, XmlParameters) {
    const SurfaceInteraction si = test::flat_interaction();
    // roughdielectric defaults: beckmann, alpha 0.1, bk7 in air, visible normals.
    auto d =
        std::dynamic_pointer_cast<RoughDielectric>(load_bsdf(R"(<bsdf type="roughdielectric"/>)"));
    ASSERT_TRUE(d);
    EXPECT_NEAR(d->eta(), 1.5046 / 1.000277, 1e-12);
    EXPECT_EQ(d->microfacet().type, MicrofacetType::Beckmann);
    EXPECT_TRUE(d->microfacet().sample_visible);
    EXPECT_DOUBLE_EQ(d->microfacet().at(si).alpha_u(), 0.1);
    auto g = std::dynamic_pointer_cast<RoughDielectric>(load_bsdf(R"(<bsdf type="roughdielectric">
        <string name="distribution" value="ggx"/><float name="alphaU" value="0.1"/><float name="alphaV" value="0.3"/>
        <string name="intIOR" value="water"/><float name="extIOR" value="1"/>
        <boolean name="sampleVisible" value="false"/>
        <rgb name="specularTransmittance" value="0.5, 0.6, 0.7"/><spectrum name="specularReflectance" value="0.9"/></bsdf>)"));
    ASSERT_TRUE(g);
    EXPECT_NEAR(g->eta(), 1.333, 1e-12);
    EXPECT_EQ(g->microfacet().type, MicrofacetType::GGX);
    EXPECT_FALSE(g->microfacet().sample_visible);
    EXPECT_DOUBLE_EQ(g->microfacet().at(si).alpha_v(), 0.3);
    // specularTransmittance scales transmission.
    const Vec3 wi = normalize(Vec3(0.2, 0.1, 0.9)), wo = normalize(Vec3(-0.1, 0.0, -0.95));
    const Spectrum f = g->eval({TransportMode::Importance}, si, wi, wo);
    ASSERT_GT(f.r, 0);
    EXPECT_NEAR(f.b / f.r, 0.7 / 0.5, 1e-9);

    // thindielectric.
    auto t =
        std::dynamic_pointer_cast<ThinDielectric>(load_bsdf(R"(<bsdf type="thindielectric"/>)"));
    ASSERT_TRUE(t);
    EXPECT_NEAR(t->slab_eta(), 1.5046 / 1.000277, 1e-12);
    auto t2 = std::dynamic_pointer_cast<ThinDielectric>(load_bsdf(
        R"(<bsdf type="thindielectric"><float name="intIOR" value="1.33"/><string name="extIOR" value="vacuum"/></bsdf>)"));
    ASSERT_TRUE(t2);
    EXPECT_NEAR(t2->slab_eta(), 1.33, 1e-12);

    // Bad input.
    expect_load_error(R"(<bsdf type="roughdielectric"><float name="alpha" value="-0.2"/></bsdf>)",
                      {"alpha", "-0.2"});
    expect_load_error(
        R"(<bsdf type="roughdielectric"><string name="distribution" value="cook"/></bsdf>)",
        {"distribution", "cook", "snippet.xml:"});
    expect_load_error(
        R"(<bsdf type="roughdielectric"><string name="intIOR" value="glass?"/></bsdf>)",
        {"intIOR", "glass?"});
    expect_load_error(
        R"(<bsdf type="roughdielectric"><float name="intIOR" value="1.2"/><float name="extIOR" value="1.2"/></bsdf>)",
        {"intIOR", "differ"});
    expect_load_error(R"(<bsdf type="thindielectric"><float name="extIOR" value="0"/></bsdf>)",
                      {"extIOR"});
    expect_load_error(R"(<bsdf type="thindielectric"><float name="alpha" value="0.1"/></bsdf>)",
                      {"alpha"});
    expect_load_error(
        R"(<bsdf type="roughdielectric"><rgb name="specularTransmittance" value="0.5, -1, 0"/></bsdf>)",
        {"specularTransmittance"});
}
