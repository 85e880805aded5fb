// mlt and erpt with the lens, caustic, multi-chain and distance perturbations in scenes with
// participating media (issue 7), against bdpt per 4x4 region (support/agreement.h: t-tests with
// Sidak correction over the regions, thresholds from the seeds' spread):
//   - erpt with the perturbations only (bidirectionalMutation false, Mitsuba's erpt default):
//     each chain starts from a seed path distributed as f and moves only by perturbations, so
//     any error in their acceptance ratios (transmittance, edge densities, kept distances,
//     distance densities) biases the image; null-bounded isotropic fog, HG fog, a volumetric
//     caustic, fog behind a dielectric boundary;
//   - mlt with all mutations (the bidirectional mutation makes the chain ergodic) on the HG box,
//     the dielectric-bounded fog and the volumetric caustic;
//   - mlt with long chains on the fog box (the lens perturbation's vertices as starting points of
//     the bidirectional mutation);
//   - the perturbations are used: each one that applies to the scene's paths has accepted
//     proposals in these renders (the integrators' <type>.<mutation>.accepted counters).
// The direct component stays in the chains (directSamples = -1).

#include "speculum/image/image.h"
#include "speculum/integrator/integrator.h"
#include "speculum/scene/loader.h"
#include "speculum/scene/scene.h"
#include "support/agreement.h"

#include <fmt/format.h>
#include <gtest/gtest.h>

#include <cmath>
#include <map>

using namespace speculum;
using namespace speculum::test;

namespace {

std::string mcmc_block(const std::string &type, const std::string &extra) {
    return fmt::format(R"(<integrator type="{}"><integer name="maxDepth" value="5"/>)"
                       R"(<integer name="luminanceSamples" value="20000"/>)"
                       R"(<integer name="directSamples" value="-1"/>{}</integrator>)",
                       type, extra);
}

const std::string ERPTPerturbationsOnly =
    R"(<integer name="chainLength" value="20"/>)"
    R"(<boolean name="bidirectionalMutation" value="false"/>)";

/// The integrator's <type>.<mutation>.accepted counters of one render (and all its statistics
/// in `all`, if given).
std::map<std::string, double> accepted_counts(SceneFn fn, const std::string &type,
                                              const std::string &extra, int spp, uint64_t seed,
                                              std::map<std::string, double> *all = nullptr) {
    // erpt's chain count is numChains per pixel whatever the spp: 16 here (unless `extra` sets
    // it), so that mutations of the rarer medium paths are seen (with 1, the distance
    // perturbation of the fog behind glass had no proposal in 5 of 8 renders).
    const std::string block = type == "erpt" && extra.find("numChains") == std::string::npos
                                  ? extra + R"(<float name="numChains" value="16"/>)"
                                  : extra;
    auto scene = load_scene_string(fn(mcmc_block(type, block), 16, 16), "counters.xml");
    RenderOptions opts;
    opts.seed = seed;
    opts.spp = spp;
    opts.progress = false;
    const RenderResult r = scene->integrator()->render(*scene, opts);
    if (all)
        for (const auto &[name, value] : r.stats) (*all)[name] = value;
    std::map<std::string, double> acc;
    const std::string prefix = type + ".", suffix = ".accepted";
    for (const auto &[name, value] : r.stats)
        if (name.rfind(prefix, 0) == 0 && name.size() > suffix.size() &&
            name.compare(name.size() - suffix.size(), suffix.size(), suffix) == 0)
            acc[name.substr(prefix.size(), name.size() - prefix.size() - suffix.size())] = value;
    return acc;
}

/// `nonzero`: statistics of the counter render that must be positive (e.g. the manifold
/// perturbation's proposals through media, <type>.manifold.generated_media).
void check_agreement(SceneFn fn, const std::string &type, const std::string &extra, int spp,
                     uint64_t seed, const std::vector<std::string> &used,
                     const std::vector<std::string> &nonzero = {}) {
    uint64_t invalid = 0;
    const RegionStats b = render_stats(fn, "bdpt", 5, 16, 8, 16, 16, seed);
    const RegionStats m =
        render_stats_xml(fn, mcmc_block(type, extra), spp, 8, 16, 16, seed + 1, &invalid);
    fmt::print("image means: bdpt {:.5f} +- {:.5f}, {} {:.5f} +- {:.5f}\n", b.image_mean,
               std::sqrt(b.image_var), type, m.image_mean, std::sqrt(m.image_var));
    expect_agree(b, m, 8, ("bdpt vs " + type).c_str());
    EXPECT_EQ(invalid, 0u);
    std::map<std::string, double> all;
    const auto acc = accepted_counts(fn, type, extra, spp, seed + 2, &all);
    std::string line;
    for (const auto &[name, count] : acc) line += fmt::format(" {} {:.0f}", name, count);
    fmt::print("{} accepted:{}\n", type, line);
    for (const std::string &name : nonzero) {
        const auto it = all.find(name);
        fmt::print("{} = {}\n", name, it == all.end() ? -1.0 : it->second);
        EXPECT_TRUE(it != all.end() && it->second > 0) << name;
    }
    for (const std::string &u : used) {
        const auto it = acc.find(u);
        EXPECT_TRUE(it != acc.end() && it->second > 0) << type << ": no accepted " << u;
    }
}

} // namespace

TEST(MediaMCMC, ERPTPerturbationsFogBox) {
    check_agreement(fog_box_scene, "erpt", ERPTPerturbationsOnly, 8, 800, {"lens", "distance"});
}
TEST(MediaMCMC, ERPTPerturbationsHGBox) {
    check_agreement(hg_box_scene, "erpt", ERPTPerturbationsOnly, 8, 810, {"lens", "distance"});
}
TEST(MediaMCMC, ERPTPerturbationsVolumetricCaustic) {
    check_agreement(volumetric_caustic_scene, "erpt", ERPTPerturbationsOnly, 8, 820,
                    {"lens", "caustic", "distance"});
}
TEST(MediaMCMC, ERPTPerturbationsFogBehindGlass) {
    check_agreement(glass_fog_scene, "erpt", ERPTPerturbationsOnly, 8, 830,
                    {"lens", "multichain", "distance"});
}
TEST(MediaMCMC, MLTHGBox) {
    check_agreement(hg_box_scene, "mlt", "", 64, 840, {"bidirectional", "lens", "distance"});
}
// Medium-vertex paths are a few percent of this image's luminance: mlt's 16 chains need not
// visit them, so only the mutations every chain uses are required here.
TEST(MediaMCMC, MLTFogBehindGlass) {
    check_agreement(glass_fog_scene, "mlt", "", 64, 850, {"bidirectional", "lens"});
}
// (The caustic perturbation's L S S M E paths are a small part too; erpt above uses it.)
TEST(MediaMCMC, MLTVolumetricCaustic) {
    check_agreement(volumetric_caustic_scene, "mlt", "", 64, 860,
                    {"bidirectional", "lens", "distance"});
}

// The lens perturbation with the bidirectional mutation in long chains (4 chains of 64k steps):
// the retraced vertices must be usable starting points of the bidirectional mutation's walks.
// With their throughput left at zero (PathVertex::beta) this was 21-23% too dark in a region
// (z 8.2 here); the 64-spp tests above do not see it.
TEST(MediaMCMC, MLTLensAndBidirectionalLongChainsFogBox) {
    check_agreement(fog_box_scene, "mlt", R"(<integer name="workUnits" value="4"/>)", 1024, 870,
                    {"bidirectional", "lens", "distance"});
}

// --- The manifold perturbation through media (mutation/manifold.h) ---------------------------
// MEPT (erpt with the manifold perturbation as its only mutation: any error in its acceptance
// ratio in media biases the image) and MEMLT (mlt with the bidirectional mutation and the
// manifold perturbation) against bdpt; the manifold move must be accepted and must have
// proposed paths with medium vertices (manifold.generated_media).

namespace {
// chainPaths all: every seed starts chains (the split, the default with the manifold
// perturbation, would leave the isotropic-fog paths to the seeds and the perturbation unused).
const std::string ERPTManifoldOnly = R"(<integer name="chainLength" value="20"/>)"
                                     R"(<string name="chainPaths" value="all"/>)"
                                     R"(<boolean name="bidirectionalMutation" value="false"/>)"
                                     R"(<boolean name="lensPerturbation" value="false"/>)"
                                     R"(<boolean name="causticPerturbation" value="false"/>)"
                                     R"(<boolean name="multiChainPerturbation" value="false"/>)"
                                     R"(<boolean name="distancePerturbation" value="false"/>)"
                                     R"(<boolean name="manifoldPerturbation" value="true"/>)";
const std::string MLTManifold = R"(<boolean name="lensPerturbation" value="false"/>)"
                                R"(<boolean name="causticPerturbation" value="false"/>)"
                                R"(<boolean name="multiChainPerturbation" value="false"/>)"
                                R"(<boolean name="distancePerturbation" value="false"/>)"
                                R"(<boolean name="manifoldPerturbation" value="true"/>)";
} // namespace

TEST(MediaManifoldMCMC, MEPTFogBox) {
    check_agreement(fog_box_scene, "erpt", ERPTManifoldOnly, 8, 900, {"manifold"},
                    {"erpt.manifold.generated_media"});
}
TEST(MediaManifoldMCMC, MEPTHGFogBehindGlass) {
    check_agreement(hg_glass_fog_scene, "erpt", ERPTManifoldOnly, 8, 910, {"manifold"},
                    {"erpt.manifold.generated_media", "erpt.manifold.generated_specular_media"});
}
TEST(MediaManifoldMCMC, MEPTVolumetricCaustic) {
    check_agreement(volumetric_caustic_scene, "erpt", ERPTManifoldOnly, 8, 920, {"manifold"},
                    {"erpt.manifold.generated_media"});
}
// Large steps (lambda 5) in longer chains: the chains move far enough from their seeds for an
// error in the acceptance ratio to show in the image.
// Four chains per pixel (erpt's chain count does not grow with spp): with one, a region's
// value came from a few long chains, and the eight renders' spread underestimated its error
// (seed 1000 gave p 0.0005 in a corner region; with four, twelve other seeds gave p >= 0.014,
// and 24 renders of eight chains per pixel agree with bdpt in every region within z 1.7).
const std::string ERPTManifoldLargeStepsChains =
    R"(<integer name="chainLength" value="200"/>)"
    R"(<string name="chainPaths" value="all"/>)"
    R"(<boolean name="bidirectionalMutation" value="false"/>)"
    R"(<boolean name="lensPerturbation" value="false"/>)"
    R"(<boolean name="causticPerturbation" value="false"/>)"
    R"(<boolean name="multiChainPerturbation" value="false"/>)"
    R"(<boolean name="distancePerturbation" value="false"/>)"
    R"(<boolean name="manifoldPerturbation" value="true"/><float name="lambda" value="5"/>)";
const std::string ERPTManifoldLargeSteps =
    ERPTManifoldLargeStepsChains + R"(<float name="numChains" value="4"/>)";
TEST(MediaManifoldMCMC, MEPTLargeStepsFogBox) {
    check_agreement(fog_box_scene, "erpt", ERPTManifoldLargeSteps, 8, 1000, {"manifold"},
                    {"erpt.manifold.generated_media"});
}
// HG g = 0.9 fog: medium vertices treated as specular (learned avgAngleChangeMedium) in long
// chains of large steps, so the chains travel along the offset manifolds through the fog.
TEST(MediaManifoldMCMC, MEPTLargeStepsHGBox) {
    check_agreement(hg_box_scene, "erpt", ERPTManifoldLargeSteps, 8, 1040, {"manifold"},
                    {"erpt.manifold.generated_specular_media",
                     "erpt.manifold.pilot_medium_proposals"});
}
TEST(MediaManifoldMCMC, MEPTLargeStepsVolumetricCaustic) {
    check_agreement(volumetric_caustic_scene, "erpt", ERPTManifoldLargeSteps, 8, 1010, {"manifold"},
                    {"erpt.manifold.generated_media"});
}

// Heterogeneous fog: the length perturbation's densities at x_b and x'_b differ (sigma_t).
std::string heterogeneous_fog_box(const std::string &integ, int w, int h) {
    return heterogeneous_box(fog_box_scene, integ, w, h, "woodcock",
                             R"(<phase type="isotropic"/>)");
}
TEST(MediaManifoldMCMC, MEPTHeterogeneousFogBox) {
    check_agreement(heterogeneous_fog_box, "erpt", ERPTManifoldOnly, 8, 990, {"manifold"},
                    {"erpt.manifold.generated_media"});
}
// Without the path-space split: isotropic fog between diffuse walls holds no hard path, so with
// it (MEMLT's default) no chain would run and BDPT would render everything.
TEST(MediaManifoldMCMC, MEMLTFogBox) {
    check_agreement(fog_box_scene, "mlt",
                    MLTManifold + R"(<string name="chainPaths" value="all"/>)", 64, 930,
                    {"bidirectional", "manifold"}, {"mlt.manifold.generated_media"});
}
TEST(MediaManifoldMCMC, MEMLTHGFogBehindGlass) {
    check_agreement(hg_glass_fog_scene, "mlt", MLTManifold, 64, 940, {"bidirectional", "manifold"},
                    {"mlt.manifold.generated_media"});
}
TEST(MediaManifoldMCMC, MEMLTVolumetricCaustic) {
    check_agreement(volumetric_caustic_scene, "mlt", MLTManifold, 64, 950,
                    {"bidirectional", "manifold"}, {"mlt.manifold.generated_media"});
}
// More chains (erpt's chain count is numChains per pixel whatever the spp: these ran 512 spp
// with the short tests' chains, so they were no longer in the chains, and one came out 3
// standard errors high in a region where 16 renders of it agree with bdpt).
const std::string ERPTManifoldLargeStepsLong =
    ERPTManifoldLargeStepsChains + R"(<float name="numChains" value="32"/>)";
TEST(LongMediaManifoldMCMC, MEPTLargeStepsFogBox) {
    check_agreement(fog_box_scene, "erpt", ERPTManifoldLargeStepsLong, 8, 1020, {"manifold"},
                    {"erpt.manifold.generated_media"});
}
TEST(LongMediaManifoldMCMC, MEPTLargeStepsHGBox) {
    check_agreement(hg_box_scene, "erpt", ERPTManifoldLargeStepsLong, 8, 1050, {"manifold"},
                    {"erpt.manifold.generated_specular_media"});
}
TEST(LongMediaManifoldMCMC, MEPTLargeStepsHeterogeneousFogBox) {
    check_agreement(heterogeneous_fog_box, "erpt", ERPTManifoldLargeStepsLong, 8, 1030,
                    {"manifold"}, {"erpt.manifold.generated_media"});
}
TEST(LongMediaManifoldMCMC, MEPTVolumetricCaustic) {
    check_agreement(volumetric_caustic_scene, "erpt", ERPTManifoldOnly, 64, 960, {"manifold"},
                    {"erpt.manifold.generated_media"});
}
TEST(LongMediaManifoldMCMC, MEPTHGFogBehindGlass) {
    check_agreement(hg_glass_fog_scene, "erpt", ERPTManifoldOnly, 64, 970, {"manifold"},
                    {"erpt.manifold.generated_media"});
}
TEST(LongMediaManifoldMCMC, MEMLTVolumetricCaustic) {
    check_agreement(volumetric_caustic_scene, "mlt", MLTManifold, 512, 980,
                    {"bidirectional", "manifold"}, {"mlt.manifold.generated_media"});
}
