// difftrans and null: the standard battery, the symmetry of difftrans across the sheet (which
// the battery's reciprocity check, restricted to reflection, cannot see), null's pass-through,
// and the XML parameters.

#include "speculum/bsdf/difftrans.h"
#include "speculum/bsdf/fresnel.h"
#include "speculum/bsdf/null.h"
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

TexturePtr constant(const Spectrum &s) {
    return std::make_shared<ConstantTexture>(s);
}


} // namespace

// --- difftrans ------------------------------------------------------------------------------

TEST(DiffTransBattery, StandardChecks) {
    test::BSDFCheckOptions o;
    o.incident_cos = {0.9, 0.3, -0.5};
    // The battery's reciprocity check only looks at reflection; the symmetry of this
    // transmissive model is checked below.
    o.reciprocal = false;
    EXPECT_TRUE(
        test::check_bsdf(DiffuseTransmitter(constant(Spectrum(0.9, 0.5, 0.1))), "difftrans", o));
}

TEST(DiffTrans, SymmetricAcrossTheSheetAndAlbedo) {
    const SurfaceInteraction si = test::flat_interaction();
    DiffuseTransmitter d(constant(Spectrum(0.7, 0.5, 0.3)));
    PCG32 rng(1, 2);
    for (TransportMode mode : {TransportMode::Radiance, TransportMode::Importance}) {
        const BSDFContext ctx{mode};
        for (int i = 0; i < 200; ++i) {
            const Vec3 a = warp::square_to_uniform_sphere({rng.next_double(), rng.next_double()});
            const Vec3 b = warp::square_to_uniform_sphere({rng.next_double(), rng.next_double()});
            // f(a, b) = f(b, a), with eval = f |cos wo|.
            const Spectrum fab = d.eval(ctx, si, a, b) / std::abs(b.z);
            const Spectrum fba = d.eval(ctx, si, b, a) / std::abs(a.z);
            EXPECT_NEAR(fab.g, fba.g, 1e-12);
            if (a.z * b.z < 0)
                EXPECT_NEAR(fab.g, 0.5 * InvPi, 1e-12);
            else
                EXPECT_EQ(fab.g, 0);
        }
    }
    // Samples land on the far side with weight = transmittance (the albedo, exactly).
    for (Float c : {0.8, -0.4}) {
        const Vec3 wi(std::sqrt(1 - c * c), 0, c);
        for (int i = 0; i < 50; ++i) {
            auto s = d.sample({}, si, wi, 0.5, {rng.next_double(), rng.next_double()});
            ASSERT_TRUE(s);
            EXPECT_LT(s->wo.z * wi.z, 0);
            EXPECT_NEAR(s->weight.r, 0.7, 1e-12);
            EXPECT_EQ(s->sampled_flags, BSDFFlags::DiffuseTransmission);
        }
    }
    EXPECT_TRUE(d.diffuse_reflectance(si).is_black());
}

TEST(DiffTransXml, ParametersAndDefaults) {
    const SurfaceInteraction si = test::flat_interaction();
    const Vec3 up(0, 0, 1), down(0, 0, -1);
    auto def = load_bsdf(R"(<bsdf type="difftrans"/>)");
    ASSERT_TRUE(std::dynamic_pointer_cast<DiffuseTransmitter>(def));
    EXPECT_NEAR(def->eval({}, si, up, down).r, 0.5 * InvPi, 1e-12); // default 0.5
    auto t = load_bsdf(
        R"(<bsdf type="difftrans"><rgb name="transmittance" value="0.1, 0.2, 0.3"/></bsdf>)");
    EXPECT_NEAR(t->eval({}, si, up, down).b, 0.3 * InvPi, 1e-12);
    EXPECT_THROW(
        load_bsdf(R"(<bsdf type="difftrans"><float name="reflectance" value="0.3"/></bsdf>)"),
        SceneError);
    EXPECT_THROW(
        load_bsdf(R"(<bsdf type="difftrans"><float name="transmittance" value="-0.3"/></bsdf>)"),
        SceneError);
}

// --- null -----------------------------------------------------------------------------------

TEST(NullBattery, StandardChecks) {
    test::BSDFCheckOptions o;
    o.incident_cos = {0.9, 0.2, -0.6};
    o.reciprocal = false;
    EXPECT_TRUE(test::check_bsdf(NullBSDF(), "null", o));
}

TEST(Null, PassesStraightThrough) {
    NullBSDF n;
    EXPECT_EQ(n.flags(), BSDFFlags::Null);
    SurfaceInteraction si = test::flat_interaction();
    // A tilted geometric normal: the adjoint correction must still be 1 for wo = -wi.
    si.n_g = normalize(Vec3(0.3, 0, 1));
    PCG32 rng(4, 4);
    for (TransportMode mode : {TransportMode::Radiance, TransportMode::Importance}) {
        const BSDFContext ctx{mode};
        for (int i = 0; i < 100; ++i) {
            const Vec3 wi = warp::square_to_uniform_sphere({rng.next_double(), rng.next_double()});
            auto s =
                n.sample(ctx, si, wi, rng.next_double(), {rng.next_double(), rng.next_double()});
            ASSERT_TRUE(s);
            EXPECT_EQ(s->wo, -wi);
            EXPECT_EQ(s->measure, Measure::Discrete);
            EXPECT_EQ(s->pdf, 1);
            EXPECT_EQ(s->eta, 1);
            EXPECT_NEAR(s->weight.r, 1, 1e-12);
            EXPECT_NEAR(n.eval(ctx, si, wi, -wi, Measure::Discrete).g, 1, 1e-12);
            EXPECT_EQ(n.pdf(ctx, si, wi, -wi, Measure::Discrete), 1);
            // Nothing in solid angle, nothing in other directions.
            EXPECT_TRUE(n.eval(ctx, si, wi, -wi).is_black());
            EXPECT_EQ(n.pdf(ctx, si, wi, -wi), 0);
            EXPECT_TRUE(n.eval(ctx, si, wi, reflect_local(wi), Measure::Discrete).is_black());
        }
    }
    // Masked out: no sample.
    BSDFContext refl_only;
    refl_only.type_mask = BSDFFlags::Reflection;
    EXPECT_FALSE(n.sample(refl_only, si, Vec3(0, 0, 1), 0.5, {0.5, 0.5}));
}

TEST(NullXml, Loads) {
    EXPECT_TRUE(std::dynamic_pointer_cast<NullBSDF>(load_bsdf(R"(<bsdf type="null"/>)")));
    EXPECT_THROW(load_bsdf(R"(<bsdf type="null"><float name="alpha" value="0.3"/></bsdf>)"),
                 SceneError);
}
