#include "speculum/bsdf/diffuse.h"
#include "speculum/core/warp.h"
#include "support/bsdf_check.h"

#include <gtest/gtest.h>

using namespace speculum;

TEST(DiffuseBattery, StandardChecks) {
    auto tex = std::make_shared<ConstantTexture>(Spectrum(0.8, 0.5, 0.2));
    auto d = std::make_shared<Diffuse>(tex);
    EXPECT_TRUE(test::check_bsdf(*d, "diffuse"));
    test::BSDFCheckOptions o;
    o.incident_cos = {0.7, -0.7};
    EXPECT_TRUE(test::check_bsdf(TwoSided(d, d), "twosided diffuse", o));
}

namespace {
/// A diffuse model whose pdf lies (uniform instead of cosine): the battery must reject it.
class LyingDiffuse final : public BSDF {
public:
    LyingDiffuse() { add_lobe(BSDFFlags::DiffuseReflection); }
protected:
    Spectrum eval_model(const BSDFContext &, const SurfaceInteraction &, const Vec3 &wi,
                        const Vec3 &wo, Measure m) const override {
        return m == Measure::SolidAngle && wi.z > 0 && wo.z > 0 ? Spectrum(wo.z * InvPi) : Spectrum();
    }
    Float pdf_model(const BSDFContext &, const SurfaceInteraction &, const Vec3 &wi, const Vec3 &wo,
                    Measure m) const override {
        return m == Measure::SolidAngle && wi.z > 0 && wo.z > 0 ? Inv2Pi : 0;
    }
    std::optional<BSDFSample> sample_model(const BSDFContext &, const SurfaceInteraction &,
                                           const Vec3 &wi, Float, const Vec2 &u) const override {
        if (wi.z <= 0) return std::nullopt;
        BSDFSample s;
        s.wo = warp::square_to_cosine_hemisphere(u);
        s.pdf = Inv2Pi;
        s.weight = Spectrum(s.wo.z * InvPi / Inv2Pi);
        s.sampled_flags = BSDFFlags::DiffuseReflection;
        s.sampled_component = 0;
        return s;
    }
};
} // namespace

TEST(BSDFBattery, RejectsAModelWhosePdfDoesNotMatchItsSampling) {
    test::BSDFCheckOptions o;
    o.report = false;
    o.incident_cos = {0.8};
    EXPECT_FALSE(test::check_bsdf(LyingDiffuse(), "lying diffuse", o));
}
