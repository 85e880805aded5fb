// roughdiffuse (Oren–Nayar): the standard battery at several roughnesses, exact agreement with
// `diffuse` at alpha = 0, values against an independent transcription of [Oren94], and the
// scene-file parameters.

#include "speculum/bsdf/diffuse.h"
#include "speculum/bsdf/roughdiffuse.h"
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



/// Both BSDFs give the same values (relative 1e-12) for random directions, both modes.
void expect_same_eval(const BSDF &a, const BSDF &b) {
    const SurfaceInteraction si = test::flat_interaction();
    PCG32 rng(5, 7);
    for (int i = 0; i < 200; ++i) {
        const Vec3 wi = warp::square_to_uniform_sphere({rng.next_double(), rng.next_double()});
        const Vec3 wo = warp::square_to_uniform_sphere({rng.next_double(), rng.next_double()});
        for (TransportMode mode : {TransportMode::Radiance, TransportMode::Importance}) {
            const Spectrum fa = a.eval({mode}, si, wi, wo), fb = b.eval({mode}, si, wi, wo);
            for (int c = 0; c < 3; ++c) EXPECT_NEAR(fa[c], fb[c], 1e-12 * (1 + std::abs(fb[c])));
            EXPECT_NEAR(a.pdf({mode}, si, wi, wo), b.pdf({mode}, si, wi, wo), 1e-12);
        }
    }
}

Vec3 spherical(Float theta, Float phi) {
    return {std::sin(theta) * std::cos(phi), std::sin(theta) * std::sin(phi), std::cos(theta)};
}

/// [Oren94]'s model written from the paper's angles (theta, phi) rather than cosines, with
/// sigma = alpha / sqrt(2): f = rho / pi (L1 + L2), L1 the direct term with C1..C3, L2 the
/// interreflection term.
Float oren_nayar_reference(Float rho, Float alpha, Float ti, Float pi_, Float to, Float po,
                           bool fast) {
    const Float s2 = alpha * alpha / 2;
    const Float a = std::max(ti, to), b = std::min(ti, to), dphi = std::cos(po - pi_);
    if (fast) {
        const Float A = 1 - 0.5 * s2 / (s2 + 0.33), B = 0.45 * s2 / (s2 + 0.09);
        return rho / Pi * (A + B * std::max(Float(0), dphi) * std::sin(a) * std::tan(b));
    }
    const Float C1 = 1 - 0.5 * s2 / (s2 + 0.33);
    const Float C2 = dphi >= 0 ? 0.45 * s2 / (s2 + 0.09) * std::sin(a)
                               : 0.45 * s2 / (s2 + 0.09) * (std::sin(a) - std::pow(2 * b / Pi, 3));
    const Float C3 = 0.125 * s2 / (s2 + 0.09) * std::pow(4 * a * b / (Pi * Pi), 2);
    const Float L1 =
        C1 + dphi * C2 * std::tan(b) + (1 - std::abs(dphi)) * C3 * std::tan((a + b) / 2);
    const Float L2 = 0.17 * rho * s2 / (s2 + 0.13) * (1 - dphi * std::pow(2 * b / Pi, 2));
    return rho / Pi * (L1 + L2);
}

} // namespace

TEST(RoughDiffuse, StandardChecks) {
    test::BSDFCheckOptions o;
    o.test_count = 5;
    for (Float alpha : {0.0, 0.3, 1.0}) {
        RoughDiffuse b(constant(Spectrum(0.8, 0.5, 0.2)), constant(alpha), false);
        EXPECT_TRUE(test::check_bsdf(b, fmt::format("roughdiffuse alpha {}", alpha), o));
    }
    RoughDiffuse fast(constant(0.9), constant(0.6), true);
    EXPECT_TRUE(test::check_bsdf(fast, "roughdiffuse fast", o));
    // White, very rough: still no more energy out than in.
    RoughDiffuse white(constant(1.0), constant(1.0), false);
    o.incident_cos = {0.1};
    EXPECT_TRUE(test::check_bsdf(white, "roughdiffuse white", o));
}

TEST(RoughDiffuse, AlphaZeroIsDiffuseExactly) {
    const Spectrum rho(0.7, 0.4, 0.1);
    Diffuse d(constant(rho));
    const SurfaceInteraction si = test::flat_interaction();
    for (bool fast : {false, true}) {
        RoughDiffuse r(constant(rho), constant(0.0), fast);
        PCG32 rng(1, 2);
        for (int i = 0; i < 1000; ++i) {
            const Vec3 wi = warp::square_to_uniform_sphere({rng.next_double(), rng.next_double()});
            const Vec3 wo = warp::square_to_uniform_sphere({rng.next_double(), rng.next_double()});
            EXPECT_EQ(r.eval({}, si, wi, wo), d.eval({}, si, wi, wo));
            EXPECT_EQ(r.pdf({}, si, wi, wo), d.pdf({}, si, wi, wo));
            const Vec2 u(rng.next_double(), rng.next_double());
            auto sr = r.sample({}, si, wi, 0.5, u);
            auto sd = d.sample({}, si, wi, 0.5, u);
            ASSERT_EQ(bool(sr), bool(sd));
            if (sr) {
                EXPECT_EQ(sr->wo, sd->wo);
                EXPECT_EQ(sr->weight, sd->weight);
            }
        }
    }
}

TEST(RoughDiffuse, MatchesOrenNayarFromAngles) {
    const SurfaceInteraction si = test::flat_interaction();
    PCG32 rng(3, 3);
    for (bool fast : {false, true})
        for (Float alpha : {0.1, 0.5, 1.0}) {
            RoughDiffuse b(constant(0.6), constant(alpha), fast);
            for (int i = 0; i < 300; ++i) {
                const Float ti = 1.5 * rng.next_double(), to = 1.5 * rng.next_double();
                const Float pi_ = 2 * Pi * rng.next_double(), po = 2 * Pi * rng.next_double();
                const Vec3 wi = spherical(ti, pi_), wo = spherical(to, po);
                const Float expect = oren_nayar_reference(0.6, alpha, ti, pi_, to, po, fast) * wo.z;
                EXPECT_NEAR(b.eval({}, si, wi, wo).g, expect, 1e-9 * (1 + expect))
                    << "alpha " << alpha << " fast " << fast << " ti " << ti << " to " << to;
            }
        }
    // Retro-reflection grows with roughness (the hallmark of the model); the forward direction
    // darkens.
    const Vec3 wi = spherical(1.2, 0), retro = spherical(1.0, 0), fwd = spherical(1.0, Pi);
    RoughDiffuse smooth(constant(0.6), constant(0.0), false),
        rough(constant(0.6), constant(0.8), false);
    EXPECT_GT(rough.eval({}, si, wi, retro).g, 1.2 * smooth.eval({}, si, wi, retro).g);
    EXPECT_LT(rough.eval({}, si, wi, fwd).g, smooth.eval({}, si, wi, fwd).g);
    // One-sided: black from below.
    EXPECT_TRUE(rough.eval({}, si, spherical(2.5, 0), retro).is_black());
    EXPECT_FALSE(rough.sample({}, si, spherical(2.5, 0), 0.5, {0.3, 0.3}));
    // Lobe masks: the lobe is glossy (as Mitsuba labels it).
    BSDFContext diffuse_only;
    diffuse_only.type_mask = BSDFFlags::Diffuse;
    EXPECT_TRUE(rough.eval(diffuse_only, si, wi, retro).is_black());
    EXPECT_EQ(rough.lobes().at(0).flags, BSDFFlags::GlossyReflection);
}

TEST(RoughDiffuse, SceneParameters) {
    // Defaults: reflectance 0.5, alpha 0.2, full model.
    expect_same_eval(*load_bsdf(R"(<bsdf type="roughdiffuse"/>)"),
                     RoughDiffuse(constant(0.5), constant(0.2), false));
    expect_same_eval(
        *load_bsdf(R"(<bsdf type="roughdiffuse"><rgb name="reflectance" value="0.2, 0.3, 0.4"/>
        <float name="alpha" value="0.7"/><boolean name="useFastApprox" value="true"/></bsdf>)"),
        RoughDiffuse(constant(Spectrum(0.2, 0.3, 0.4)), constant(0.7), true));
    // `diffuseReflectance` is accepted as a synonym.
    expect_same_eval(
        *load_bsdf(
            R"(<bsdf type="roughdiffuse"><spectrum name="diffuseReflectance" value="0.3"/></bsdf>)"),
        RoughDiffuse(constant(0.3), constant(0.2), false));
    // A reflectance above one is scaled by 0.99 / max unless energy conservation is off.
    expect_same_eval(
        *load_bsdf(R"(<bsdf type="roughdiffuse"><spectrum name="reflectance" value="2"/></bsdf>)"),
        RoughDiffuse(constant(0.99), constant(0.2), false));
    expect_same_eval(
        *load_bsdf(R"(<bsdf type="roughdiffuse"><spectrum name="reflectance" value="2"/>
        <boolean name="ensureEnergyConservation" value="false"/></bsdf>)"),
        RoughDiffuse(constant(2.0), constant(0.2), false));
    // Bad input names the parameter, the value and the file.
    expect_load_error(R"(<bsdf type="roughdiffuse"><float name="alpha" value="-0.1"/></bsdf>)",
                      {"snippet.xml:", "roughdiffuse", "alpha", "-0.1"});
    expect_load_error(
        R"(<bsdf type="roughdiffuse"><spectrum name="reflectance" value="-1"/></bsdf>)",
        {"snippet.xml:", "reflectance"});
    expect_load_error(R"(<bsdf type="roughdiffuse"><float name="roughness" value="0.1"/></bsdf>)",
                      {"snippet.xml:", "roughness"});
    expect_load_error(
        R"(<bsdf type="roughdiffuse"><string name="useFastApprox" value="yes"/></bsdf>)",
        {"snippet.xml:", "useFastApprox"});
}
