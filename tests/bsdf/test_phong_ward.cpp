// phong and ward: the standard battery (several exponents; Ward's three variants, anisotropic),
// values against independent formulas, anisotropy orientation, lobe selection, the
// energy-conservation rescaling, and the scene-file parameters.

#include "speculum/bsdf/fresnel.h"
#include "speculum/bsdf/phong.h"
#include "speculum/bsdf/ward.h"
#include "speculum/core/error.h"
#include "speculum/core/rng.h"
#include "speculum/core/warp.h"
#include "speculum/scene/loader.h"
#include "support/bsdf_check.h"

#include "support/snippets.h"

#include <gtest/gtest.h>

using namespace speculum;
using test::expect_load_error;
using test::load_bsdf;

namespace {

TexturePtr constant(Float v) {
    return std::make_shared<ConstantTexture>(Spectrum(v));
}
TexturePtr constant(const Spectrum &v) {
    return std::make_shared<ConstantTexture>(v);
}



void expect_same_eval(const BSDF &a, const BSDF &b) {
    const SurfaceInteraction si = test::flat_interaction();
    PCG32 rng(5, 7);
    for (int i = 0; i < 200; ++i) {
        const Vec3 wi = warp::square_to_uniform_hemisphere({rng.next_double(), rng.next_double()});
        const Vec3 wo = warp::square_to_uniform_hemisphere({rng.next_double(), rng.next_double()});
        const Spectrum fa = a.eval({}, si, wi, wo), fb = b.eval({}, si, wi, wo);
        for (int c = 0; c < 3; ++c) ASSERT_NEAR(fa[c], fb[c], 1e-12 * (1 + std::abs(fb[c])));
        ASSERT_NEAR(a.pdf({}, si, wi, wo), b.pdf({}, si, wi, wo),
                    1e-12 * (1 + b.pdf({}, si, wi, wo)));
    }
}

Vec3 spherical(Float theta, Float phi) {
    return {std::sin(theta) * std::cos(phi), std::sin(theta) * std::sin(phi), std::cos(theta)};
}

/// Ward's specular term from the half vector's spherical angles [Ward92; Duer06; Geisler10].
Float ward_reference(WardVariant v, Float au, Float av, const Vec3 &wi, const Vec3 &wo) {
    const Vec3 h = normalize(wi + wo);
    const Float th = std::acos(h.z), ph = std::atan2(h.y, h.x);
    const Float e = std::exp(-std::pow(std::tan(th), 2) *
                             (std::pow(std::cos(ph) / au, 2) + std::pow(std::sin(ph) / av, 2)));
    switch (v) {
    case WardVariant::Ward:
        return e / (4 * Pi * au * av * std::sqrt(wi.z * wo.z));
    case WardVariant::WardDuer:
        return e / (4 * Pi * au * av * wi.z * wo.z);
    case WardVariant::Balanced: {
        // 2 (1 + wi.wo) / (pi au av (wi + wo).n^4)
        const Vec3 hu = wi + wo;
        return dot(hu, hu) * e / (Pi * au * av * std::pow(hu.z, 4));
    }
    }
    return 0;
}

} // namespace

// --- phong ---------------------------------------------------------------------------------

TEST(Phong, StandardChecks) {
    test::BSDFCheckOptions o;
    o.test_count = 4;
    for (Float n : {5.0, 50.0, 500.0}) {
        Phong b(constant(n), constant(Spectrum(0.3, 0.4, 0.5)), constant(Spectrum(0.5, 0.3, 0.1)));
        o.integration_res = n > 100 ? 64 : 24;
        EXPECT_TRUE(test::check_bsdf(b, fmt::format("phong n = {}", n), o));
    }
    // A white glossy lobe alone: at most the incident energy.
    Phong white(constant(20.0), constant(1.0), constant(0.0));
    EXPECT_TRUE(test::check_bsdf(white, "phong white", o));
}

TEST(Phong, ValuesAndLobes) {
    const SurfaceInteraction si = test::flat_interaction();
    const Float n = 40, ks = 0.3, kd = 0.5;
    Phong b(constant(n), constant(ks), constant(kd));
    PCG32 rng(2, 9);
    for (int i = 0; i < 300; ++i) {
        const Vec3 wi = warp::square_to_uniform_hemisphere({rng.next_double(), rng.next_double()});
        const Vec3 wo = warp::square_to_uniform_hemisphere({rng.next_double(), rng.next_double()});
        // Angle between wo and the mirror direction of wi, from the angles themselves.
        const Float a = std::acos(std::clamp(dot(wo, Vec3(-wi.x, -wi.y, wi.z)), -1.0, 1.0));
        const Float spec = a < Pi / 2 ? ks * (n + 2) / (2 * Pi) * std::pow(std::cos(a), n) : 0;
        EXPECT_NEAR(b.eval({}, si, wi, wo).r, (kd / Pi + spec) * wo.z, 1e-10);
        // Component 0 is the glossy lobe, component 1 the diffuse one (Mitsuba's order).
        BSDFContext c0, c1;
        c0.component = 0;
        c1.component = 1;
        EXPECT_NEAR(b.eval(c0, si, wi, wo).r, spec * wo.z, 1e-10);
        EXPECT_NEAR(b.eval(c1, si, wi, wo).r, kd / Pi * wo.z, 1e-12);
    }
    EXPECT_EQ(b.lobes().at(0).flags, BSDFFlags::GlossyReflection);
    EXPECT_EQ(b.lobes().at(1).flags, BSDFFlags::DiffuseReflection);
    EXPECT_NEAR(b.lobes()[0].roughness, std::sqrt(2 / (2 + n)), 1e-12);
    // Lobe selection in proportion to the mean luminances.
    EXPECT_NEAR(b.specular_sampling_weight(), ks / (ks + kd), 1e-12);
    int glossy = 0;
    const int trials = 20000;
    const Vec3 wi = spherical(0.5, 0.3);
    for (int i = 0; i < trials; ++i) {
        auto s = b.sample({}, si, wi, rng.next_double(), {rng.next_double(), rng.next_double()});
        if (!s) continue;
        EXPECT_EQ(s->sampled_flags, b.lobes()[size_t(s->sampled_component)].flags);
        glossy += s->sampled_component == 0;
    }
    // Glossy samples below the horizon fail, so at most (and close to) the weight.
    EXPECT_LT(glossy, trials * b.specular_sampling_weight() + 4 * std::sqrt(trials * 0.25));
    EXPECT_GT(glossy, trials * b.specular_sampling_weight() * 0.9);
    // One-sided.
    EXPECT_TRUE(b.eval({}, si, spherical(2.0, 0), spherical(0.3, 1)).is_black());
}

TEST(Phong, EnergyConservationRescaling) {
    Phong scaled(constant(10.0), constant(0.6), constant(0.6), true);
    EXPECT_NEAR(scaled.energy_scale(), 0.99 / 1.2, 1e-12);
    Phong kept(constant(10.0), constant(0.6), constant(0.6), false);
    EXPECT_EQ(kept.energy_scale(), 1);
    Phong fine(constant(10.0), constant(0.3), constant(0.6), true);
    EXPECT_EQ(fine.energy_scale(), 1);
}

TEST(Phong, SceneParameters) {
    // Defaults: exponent 30, specularReflectance 0.2, diffuseReflectance 0.5.
    expect_same_eval(*load_bsdf(R"(<bsdf type="phong"/>)"),
                     Phong(constant(30.0), constant(0.2), constant(0.5)));
    expect_same_eval(*load_bsdf(R"(<bsdf type="phong"><float name="exponent" value="7"/>
        <spectrum name="specularReflectance" value="0.4"/><rgb name="diffuseReflectance" value="0.1, 0.2, 0.3"/></bsdf>)"),
                     Phong(constant(7.0), constant(0.4), constant(Spectrum(0.1, 0.2, 0.3))));
    expect_same_eval(
        *load_bsdf(R"(<bsdf type="phong"><spectrum name="specularReflectance" value="0.8"/>
        <boolean name="ensureEnergyConservation" value="false"/></bsdf>)"),
        Phong(constant(30.0), constant(0.8), constant(0.5), false));
    expect_load_error(R"(<bsdf type="phong"><float name="exponent" value="-3"/></bsdf>)",
                      {"snippet.xml:", "phong", "exponent", "-3"});
    expect_load_error(
        R"(<bsdf type="phong"><spectrum name="diffuseReflectance" value="-0.5"/></bsdf>)",
        {"snippet.xml:", "diffuseReflectance"});
    expect_load_error(R"(<bsdf type="phong"><float name="alpha" value="0.1"/></bsdf>)",
                      {"snippet.xml:", "alpha"});
}

// --- ward ----------------------------------------------------------------------------------

TEST(Ward, StandardChecks) {
    test::BSDFCheckOptions o;
    o.test_count = 4;
    for (WardVariant v : {WardVariant::Ward, WardVariant::WardDuer, WardVariant::Balanced}) {
        Ward b(v, constant(0.1), constant(0.3), constant(Spectrum(0.2, 0.3, 0.4)), constant(0.5));
        // Incidence kept 35 degrees off the normal: the lobe then stays clear of the pole, where
        // the chi-square integration in cos(theta) is too coarse to see the ~1e-5 mass of
        // samples below the horizon (the isotropic case below covers near-normal incidence).
        o.incident_cos = {0.8, 0.5, 0.2};
        o.integration_res = 32;
        EXPECT_TRUE(test::check_bsdf(b, fmt::format("ward variant {} (0.1, 0.3)", int(v)), o));
    }
    Ward iso(WardVariant::Balanced, constant(0.25), constant(0.25), constant(0.6), constant(0.3));
    o.incident_cos = {0.95, 0.6, 0.2};
    EXPECT_TRUE(test::check_bsdf(iso, "ward isotropic 0.25", o));
}

TEST(Ward, ValuesAndAnisotropy) {
    const SurfaceInteraction si = test::flat_interaction();
    const Float au = 0.08, av = 0.3, ks = 0.4, kd = 0.2;
    PCG32 rng(4, 1);
    for (WardVariant v : {WardVariant::Ward, WardVariant::WardDuer, WardVariant::Balanced}) {
        Ward b(v, constant(au), constant(av), constant(ks), constant(kd));
        for (int i = 0; i < 300; ++i) {
            const Vec3 wi =
                warp::square_to_uniform_hemisphere({rng.next_double(), rng.next_double()});
            const Vec3 wo =
                warp::square_to_uniform_hemisphere({rng.next_double(), rng.next_double()});
            Float spec = ks * ward_reference(v, au, av, wi, wo);
            if (spec <= 1e-10) spec = 0;
            const Float expect = (kd / Pi + spec) * wo.z;
            EXPECT_NEAR(b.eval({}, si, wi, wo).r, expect, 1e-9 * (1 + expect));
        }
        // Swapping alphaU and alphaV is a quarter turn about the normal.
        Ward swapped(v, constant(av), constant(au), constant(ks), constant(kd));
        auto quarter = [](const Vec3 &w) { return Vec3(-w.y, w.x, w.z); };
        for (int i = 0; i < 100; ++i) {
            const Vec3 wi =
                warp::square_to_uniform_hemisphere({rng.next_double(), rng.next_double()});
            const Vec3 wo =
                warp::square_to_uniform_hemisphere({rng.next_double(), rng.next_double()});
            EXPECT_NEAR(b.eval({}, si, wi, wo).r, swapped.eval({}, si, quarter(wi), quarter(wo)).r,
                        1e-9 * (1 + b.eval({}, si, wi, wo).r));
        }
    }
    // alphaU is the roughness along the tangent (x): with alphaU < alphaV the highlight
    // spreads along y.
    Ward b(WardVariant::Balanced, constant(au), constant(av), constant(ks), constant(0.0));
    const Vec3 wi = spherical(0.4, Pi), mirror = spherical(0.4, 0);
    const Vec3 off_x = normalize(mirror + Vec3(0.15, 0, 0)),
               off_y = normalize(mirror + Vec3(0, 0.15, 0));
    EXPECT_GT(b.eval({}, si, wi, off_y).r, 1.5 * b.eval({}, si, wi, off_x).r);
    Ward turned(WardVariant::Balanced, constant(av), constant(au), constant(ks), constant(0.0));
    EXPECT_GT(turned.eval({}, si, wi, off_x).r, 1.5 * turned.eval({}, si, wi, off_y).r);
    EXPECT_EQ(b.lobes().at(0).flags, BSDFFlags::GlossyReflection);
    EXPECT_EQ(b.lobes().at(1).flags, BSDFFlags::DiffuseReflection);
    EXPECT_NEAR(b.lobes()[0].roughness, 0.5 * (au + av), 1e-12);
    // Sampled components name the lobe they came from (0 glossy, 1 diffuse).
    Ward both(WardVariant::Balanced, constant(au), constant(av), constant(ks), constant(kd));
    EXPECT_NEAR(both.specular_sampling_weight(), ks / (ks + kd), 1e-12);
    for (int i = 0; i < 2000; ++i) {
        auto s = both.sample({}, si, spherical(0.6, 0.2), rng.next_double(),
                             {rng.next_double(), rng.next_double()});
        if (s) {
            EXPECT_EQ(s->sampled_flags, both.lobes()[size_t(s->sampled_component)].flags);
        }
    }
}

TEST(Ward, SceneParameters) {
    // Defaults: balanced, alpha 0.1, specularReflectance 0.2, diffuseReflectance 0.5.
    expect_same_eval(
        *load_bsdf(R"(<bsdf type="ward"/>)"),
        Ward(WardVariant::Balanced, constant(0.1), constant(0.1), constant(0.2), constant(0.5)));
    expect_same_eval(
        *load_bsdf(R"(<bsdf type="ward"><string name="variant" value="ward-duer"/>
        <float name="alphaU" value="0.05"/><float name="alphaV" value="0.2"/>
        <spectrum name="specularReflectance" value="0.3"/><spectrum name="diffuseReflectance" value="0.4"/></bsdf>)"),
        Ward(WardVariant::WardDuer, constant(0.05), constant(0.2), constant(0.3), constant(0.4)));
    // `alpha` sets both; alphaU / alphaV override it.
    expect_same_eval(
        *load_bsdf(R"(<bsdf type="ward"><string name="variant" value="Ward"/>
        <float name="alpha" value="0.3"/><float name="alphaV" value="0.15"/></bsdf>)"),
        Ward(WardVariant::Ward, constant(0.3), constant(0.15), constant(0.2), constant(0.5)));
    expect_load_error(R"(<bsdf type="ward"><string name="variant" value="ashikhmin"/></bsdf>)",
                      {"snippet.xml:", "variant", "ashikhmin"});
    expect_load_error(R"(<bsdf type="ward"><float name="alphaU" value="0"/></bsdf>)",
                      {"snippet.xml:", "alphaU"});
    expect_load_error(R"(<bsdf type="ward"><float name="alpha" value="-0.2"/></bsdf>)",
                      {"snippet.xml:", "alpha", "-0.2"});
    expect_load_error(R"(<bsdf type="ward"><float name="alphaX" value="0.2"/></bsdf>)",
                      {"snippet.xml:", "alphaX"});
}
