// Path: the contribution f_k = C_k p_k in the measure of strategy k equals path_contribution()
// for every valid k on paths without delta vertices; with delta vertices f_j / f_k is colourless
// (a Jacobian between the light-side and camera-side Dirac measures, the same in every channel)
// and 1 when no delta vertex changes side between the two strategies; relative_weight() is the
// colour.

#include "mutation_support.h"

#include "speculum/bsdf/bsdf.h"

#include "support/agreement.h"

#include <gtest/gtest.h>

using namespace speculum;
using namespace speculum::test;

namespace {

void check_pool(const std::string &xml, int samples, bool expect_delta) {
    auto scene = load(xml);
    const auto pool = path_pool(*scene, samples, 6, 7);
    ASSERT_GT(pool.size(), 100u);
    int with_delta = 0, multi = 0;
    double worst_area = 0, worst_k = 0, worst_colour = 0, worst_bdpt = 0;
    int refracted = 0;
    for (const PooledPath &pp : pool) {
        const Path &p = pp.path;
        bool delta = false;
        for (int i = 0; i < p.n; ++i) delta |= p.is_specular(i);
        with_delta += delta;
        // --- f~ from every valid strategy ----------------------------------------------------
        int valid = 0;
        const Spectrum f0 = p.contribution();
        for (int k = 0; k < p.n; ++k) {
            if (!p.strategy_valid(k)) continue;
            ++valid;
            const Spectrum f = p.contribution_in(*scene, k);
            const double ratio = f[0] / f0[0];
            for (int ch = 1; ch < 3; ++ch)
                worst_colour = std::max(worst_colour, rel_diff(f[ch] / f0[ch], ratio));
            // Delta vertices that change sides between strategy k and k0 change the measure.
            bool refraction = false;
            for (int i = std::min(k, p.reference_strategy()) - 1;
                 i <= std::max(k, p.reference_strategy()); ++i)
                if (i >= 0 && i < p.n && p.is_specular(i)) refraction = true;
            if (!refraction)
                worst_k = std::max(worst_k, rel_diff(ratio, 1));
            else
                ++refracted;
        }
        multi += valid >= 2;
        // --- C_s against the BDPT connection that produced the path (independent code) ------
        const Spectrum c = p.strategy_contribution(*scene, pp.s);
        for (int ch = 0; ch < 3; ++ch)
            worst_bdpt = std::max(worst_bdpt, rel_diff(c[ch], pp.value[ch]));
        if (!delta)
            worst_area =
                std::max(worst_area, rel_diff(area_contribution(*scene, p), p.luminance()));
        const Spectrum w = p.relative_weight();
        EXPECT_NEAR(w.luminance(), 1, 1e-9);
    }
    EXPECT_LT(worst_k, 1e-6) << "C_k p_k differs between strategies";
    EXPECT_LT(worst_colour, 1e-6) << "f_j / f_k is not colourless";
    // BDPT's throughputs use the sampled directions, C_s the directions between the stored
    // positions (which carry the ray offsets' rounding): verify()'s tolerance.
    EXPECT_LT(worst_bdpt, 1e-4) << "C_s differs from BDPT's unweighted contribution";
    EXPECT_LT(worst_area, 1e-6) << "f~ differs from path_contribution";
    EXPECT_GT(multi, int(pool.size()) / 4);
    if (expect_delta) {
        EXPECT_GT(with_delta, 20);
        EXPECT_GT(refracted, 0);
    }
}

} // namespace

TEST(Path, ContributionAgreesDiffuse) {
    check_pool(diffuse_box_scene(), 400, false);
}
TEST(Path, ContributionAgreesGlassPoint) {
    check_pool(glass_point_scene(), 1500, true);
}
TEST(Path, ContributionAgreesGlassBox) {
    check_pool(glass_box_scene(), 800, true);
}
TEST(Path, ContributionAgreesGlossy) {
    check_pool(glossy_scene(R"(<integrator type="bdpt"/>)", 16, 16), 400, false);
}
TEST(Path, ContributionAgreesEnvironment) {
    check_pool(constant_scene(R"(<integrator type="bdpt"/>)", 16, 16), 400, false);
}
TEST(Path, ContributionAgreesDirectional) {
    check_pool(directional_scene(R"(<integrator type="bdpt"/>)", 16, 16), 400, false);
}
