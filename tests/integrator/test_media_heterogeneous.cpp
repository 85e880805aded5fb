// Heterogeneous media (Mitsuba's `heterogeneous` with a `gridvolume` density) in the
// bidirectional core (issue 7). The core takes a heterogeneous medium's edge densities from
// Medium::eval_density (the exact optical depth of the trilinear grid) while its distances come
// from delta tracking (method "woodcock") or from inverting the optical depth ("simpson"), and
// its connection transmittances from ratio tracking or the exact optical depth. A wrong density
// or a transmittance estimator with the wrong mean biases the MIS-weighted sum, so:
//   - HeterogeneousMedia.BDPTAgreesWithVolpath*: bdpt against volpath (an independent
//     implementation: unidirectional sampling with next-event estimation) per 4x4 region
//     (tests/support/agreement.h) on the null-bounded fog box with a random density grid and
//     coloured albedo, for both tracking methods;
//   - HeterogeneousMedia.BDPTAgreesWithPtracer: bdpt against light tracing on the same scene
//     with forward-scattering HG fog;
//   - HeterogeneousMedia.ERPTAgreesWithBDPT: Markov chains whose states carry the stochastic
//     (ratio-tracking) transmittances of their edges.
// Long* versions run more samples.

#include "support/agreement.h"
#include "support/volume_grid.h"

#include <fmt/format.h>
#include <gtest/gtest.h>

#include <cmath>

using namespace speculum;
using namespace speculum::test;

namespace {

constexpr const char *Isotropic = R"(<phase type="isotropic"/>)";
constexpr const char *ForwardHG = R"(<phase type="hg"><float name="g" value="0.7"/></phase>)";

std::string woodcock_box(const std::string &integ, int w, int h) {
    return heterogeneous_box(fog_box_scene, integ, w, h, "woodcock", Isotropic);
}
std::string simpson_box(const std::string &integ, int w, int h) {
    return heterogeneous_box(fog_box_scene, integ, w, h, "simpson", Isotropic);
}
std::string woodcock_hg_box(const std::string &integ, int w, int h) {
    return heterogeneous_box(fog_box_scene, integ, w, h, "woodcock", ForwardHG);
}

void print_means(const char *a_name, const RegionStats &a, const char *b_name,
                 const RegionStats &b) {
    fmt::print("image means: {} {:.5f} +- {:.5f}, {} {:.5f} +- {:.5f}\n", a_name, a.image_mean,
               std::sqrt(a.image_var), b_name, b.image_mean, std::sqrt(b.image_var));
}

/// bdpt against volpath at unbounded depth (volpath counts index-matched crossings as depth
/// steps, as the core does, but a bound would cut both at the same place only by construction).
void check_bdpt_volpath(SceneFn fn, int bdpt_spp, int volpath_spp, int K, uint64_t seed) {
    uint64_t invalid = 0;
    const RegionStats b = render_stats(fn, "bdpt", -1, bdpt_spp, K, 32, 32, seed, &invalid);
    const RegionStats v =
        render_stats(fn, "volpath", -1, volpath_spp, K, 32, 32, seed + 1, &invalid);
    print_means("bdpt", b, "volpath", v);
    EXPECT_GT(b.image_mean, 0);
    EXPECT_EQ(invalid, 0u);
    expect_agree(b, v, K, "bdpt vs volpath");
}

void check_bdpt_ptracer(SceneFn fn, int spp, int K, uint64_t seed) {
    uint64_t invalid = 0;
    const RegionStats b = render_stats(fn, "bdpt", 6, spp, K, 32, 32, seed, &invalid);
    const RegionStats p = render_stats(fn, "ptracer", 6, spp, K, 32, 32, seed + 1, &invalid);
    print_means("bdpt", b, "ptracer", p);
    EXPECT_EQ(invalid, 0u);
    expect_agree(b, p, K, "bdpt vs ptracer");
}

void check_erpt_bdpt(int spp, int K, uint64_t seed) {
    const std::string erpt = R"(<integrator type="erpt"><integer name="maxDepth" value="5"/>)"
                             R"(<integer name="luminanceSamples" value="5000"/></integrator>)";
    uint64_t invalid = 0;
    const RegionStats e = render_stats_xml(woodcock_box, erpt, spp, K, 32, 32, seed, &invalid);
    const RegionStats b = render_stats(woodcock_box, "bdpt", 5, 8, K, 32, 32, seed + 1, &invalid);
    print_means("erpt", e, "bdpt", b);
    EXPECT_EQ(invalid, 0u);
    expect_agree(e, b, K, "erpt vs bdpt");
}

} // namespace

TEST(HeterogeneousMedia, BDPTAgreesWithVolpathWoodcock) {
    check_bdpt_volpath(woodcock_box, 8, 16, 8, 700);
}
TEST(HeterogeneousMedia, BDPTAgreesWithVolpathSimpson) {
    check_bdpt_volpath(simpson_box, 8, 16, 8, 710);
}
TEST(HeterogeneousMedia, BDPTAgreesWithPtracer) {
    check_bdpt_ptracer(woodcock_hg_box, 8, 8, 720);
}
TEST(HeterogeneousMedia, ERPTAgreesWithBDPT) {
    check_erpt_bdpt(8, 8, 730);
}

TEST(LongHeterogeneousMedia, BDPTAgreesWithVolpathWoodcock) {
    check_bdpt_volpath(woodcock_box, 64, 128, 16, 800);
}
TEST(LongHeterogeneousMedia, BDPTAgreesWithVolpathSimpson) {
    check_bdpt_volpath(simpson_box, 64, 128, 16, 810);
}
TEST(LongHeterogeneousMedia, BDPTAgreesWithPtracer) {
    check_bdpt_ptracer(woodcock_hg_box, 64, 16, 820);
}
TEST(LongHeterogeneousMedia, ERPTAgreesWithBDPT) {
    check_erpt_bdpt(64, 16, 830);
}
