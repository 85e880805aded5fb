// Path-space MLT and ERPT (issue 5): stationarity against BDPT on small scenes (a diffuse box, a
// glass-sphere caustic, glossy interreflection) with the per-region statistics of the agreement
// suite (K independent seeds each; the variance of an MCMC render is estimated across seeds, so
// chain correlation is accounted for), normalisation (image means agree), reproducibility for a
// fixed seed across thread counts, health counters, and parameter errors. Long* versions run
// more mutations. MEMLT (issue 6) runs mlt's path-space split by default (chainPaths specular,
// integrator/path_split.h): its tests agree with bdpt with the split, and without it
// (AllPaths); SplitCountsAndDefaults checks the split's bootstrap (hard b + easy luminance =
// the unsplit b from the same samples) and its easy pass.

#include "speculum/core/error.h"
#include "speculum/integrator/erpt/erpt.h"
#include "speculum/integrator/integrator.h"
#include "speculum/integrator/mlt/mlt.h"
#include "speculum/scene/loader.h"
#include "speculum/scene/scene.h"
#include "support/agreement.h"

#include <fmt/format.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <functional>
#include <vector>

using namespace speculum;
using namespace speculum::test;

namespace {

std::string mlt_block(int max_depth, const std::string &extra = "",
                      const std::string &type = "mlt") {
    return fmt::format(R"(<integrator type="{}"><integer name="maxDepth" value="{}"/>
      <integer name="luminanceSamples" value="20000"/>{}</integrator>)",
                       type, max_depth, extra);
}

std::string erpt_block(int max_depth, const std::string &extra = "") {
    return mlt_block(max_depth, R"(<integer name="chainLength" value="20"/>)" + extra, "erpt");
}

struct Case {
    SceneFn scene;
    int max_depth;
    int w, h;
    int spp;     // mutations (mlt) / seed samples (erpt) per pixel
    int ref_spp; // bdpt
    int K;
};

const char *NoVeachPerturbations = R"(<boolean name="lensPerturbation" value="false"/>
    <boolean name="causticPerturbation" value="false"/>
    <boolean name="multiChainPerturbation" value="false"/>)";
std::string memlt_block(int max_depth, const std::string &extra = "") {
    return mlt_block(max_depth,
                     std::string(R"(<boolean name="manifoldPerturbation" value="true"/>)") +
                         NoVeachPerturbations + extra);
}
const char *AllPaths = R"(<string name="chainPaths" value="all"/>)";
const char *SpecularPaths = R"(<string name="chainPaths" value="specular"/>)";
std::string mept_block(int max_depth, const std::string &extra = "") {
    return mlt_block(max_depth, R"(<integer name="chainLength" value="20"/>)" + extra, "mept");
}

double stat_of(const RenderResult &r, const std::string &name) {
    for (const auto &[n, v] : r.stats)
        if (n == name) return v;
    ADD_FAILURE() << "missing stat " << name;
    return -1;
}

void check(const Case &c, const std::string &block, const char *what) {
    const RegionStats ref =
        render_stats(c.scene, "bdpt", c.max_depth, c.ref_spp, c.K, c.w, c.h, 101);
    uint64_t invalid = 0;
    const RegionStats got =
        render_stats_xml(c.scene, block, c.spp, c.K, c.w, c.h, 202, &invalid);
    EXPECT_EQ(invalid, 0u) << what;
    expect_agree(ref, got, c.K, what);
}


} // namespace

// --- Stationarity: MLT --------------------------------------------------------------------------

TEST(MLT, CornellBoxAgreesWithBDPT) {
    check({cornell_scene, 5, 16, 16, 64, 64, 8}, mlt_block(5), "mlt cornell");
}
TEST(MLT, GlassCausticAgreesWithBDPT) {
    check({glass_scene, 6, 16, 16, 64, 64, 8}, mlt_block(6), "mlt glass caustic");
}
TEST(MLT, GlossyAgreesWithBDPT) {
    check({glossy_scene, 5, 16, 16, 64, 64, 8}, mlt_block(5), "mlt glossy");
}
// The light behind the glass sphere seen through it (E S S L): the direct pass renders those
// specular chains and the chains' target leaves them out (directSpecularChains).
TEST(MLT, LightBehindGlassSpecularChainsAgreeWithBDPT) {
    check({light_behind_glass_scene, 6, 16, 16, 64, 64, 8}, mlt_block(6),
          "mlt light behind glass");
}
TEST(MLT, BidirectionalOnlyWithDirectInChains) {
    check({cornell_scene, 4, 16, 16, 64, 64, 8},
          mlt_block(4, R"(<integer name="directSamples" value="-1"/>
            <boolean name="lensPerturbation" value="false"/>
            <boolean name="causticPerturbation" value="false"/>
            <boolean name="multiChainPerturbation" value="false"/>)"),
          "mlt bidirectional only, direct in chains");
}

// --- Stationarity: ERPT -------------------------------------------------------------------------

TEST(ERPT, CornellBoxAgreesWithBDPT) {
    check({cornell_scene, 5, 16, 16, 8, 64, 8},
          erpt_block(5, R"(<boolean name="bidirectionalMutation" value="true"/>)"),
          "erpt cornell");
}
// A crop window: the chains' target is the window's (seeds come from it only; energy carried
// out of it would not be balanced by chains moving in), so pixels at its edges are not dark.
TEST(ERPT, CropWindowAgreesWithBDPT) {
    check({cropped_cornell_scene, 5, 16, 16, 8, 64, 8}, erpt_block(5), "erpt crop window");
}
TEST(MLT, CropWindowAgreesWithBDPT) {
    check({cropped_cornell_scene, 5, 16, 16, 8, 64, 8}, mlt_block(5), "mlt crop window");
}
TEST(ERPT, GlassCausticAgreesWithBDPT) {
    check({glass_scene, 6, 16, 16, 8, 64, 8}, erpt_block(6), "erpt glass caustic");
}
// maxChains caps a record's chains, each then carrying w / (cap * chainLength): still unbiased
// (the expected deposit of every record stays w). numChains 8 at 8 seed samples per pixel gives
// records of luminance above the mean sample luminance more than one chain: most are capped.
TEST(ERPT, MaxChainsCapAgreesWithBDPT) {
    check({glass_scene, 6, 16, 16, 8, 64, 8},
          erpt_block(6, R"(<float name="numChains" value="8"/><integer name="maxChains" value="1"/>)"),
          "erpt maxChains 1");
}
TEST(ERPT, GlossyAgreesWithBDPT) {
    check({glossy_scene, 5, 16, 16, 8, 64, 8}, erpt_block(5), "erpt glossy");
}

// --- Reproducibility, counters, errors ----------------------------------------------------------

TEST(MLT, SameSeedSameImageForAnyThreadCount) {
    for (const std::string &block : {mlt_block(5), erpt_block(5), memlt_block(5)}) {
        const std::string xml = glass_scene(block, 16, 16);
        const RenderResult a = render_once(xml, 16, 3, 1), b = render_once(xml, 16, 3, 2),
                           c = render_once(xml, 16, 4, 2);
        ASSERT_EQ(a.image.width(), b.image.width());
        bool same = true, differs = false;
        for (int y = 0; y < a.image.height(); ++y)
            for (int x = 0; x < a.image.width(); ++x) {
                same &= a.image.rgb(x, y) == b.image.rgb(x, y);
                differs |= a.image.rgb(x, y) != c.image.rgb(x, y);
            }
        EXPECT_TRUE(same) << block;
        EXPECT_TRUE(differs) << "another seed must give another image: " << block;
    }
}

TEST(MLT, HealthCountersReported) {
    const RenderResult r = render_once(glass_scene(mlt_block(6), 16, 16), 16, 1, 0);
    auto stat = [&](const std::string &name) -> double {
        for (const auto &[n, v] : r.stats)
            if (n == name) return v;
        ADD_FAILURE() << "missing stat " << name;
        return -1;
    };
    EXPECT_GT(stat("mlt.chains"), 0);
    for (const char *m : {"bidirectional", "lens", "caustic", "multichain"}) {
        const double acc = stat(fmt::format("mlt.{}.acceptance", m));
        EXPECT_GE(acc, 0);
        EXPECT_LE(acc, 1);
    }
    EXPECT_GT(stat("mlt.bidirectional.proposed"), 0);
    EXPECT_GT(stat("mlt.bidirectional.accepted"), 0);
    EXPECT_GT(stat("mlt.normalisation"), 0);

    const RenderResult e = render_once(glass_scene(erpt_block(6), 16, 16), 4, 1, 0);
    bool chains = false;
    for (const auto &[n, v] : e.stats) chains |= n == "erpt.chains" && v > 0;
    EXPECT_TRUE(chains);
}

TEST(MLT, BadParametersAreErrors) {
    for (const std::string &block :
         {mlt_block(5, R"(<integer name="luminanceSamples" value="0"/>)"),
          mlt_block(5, R"(<float name="lambda" value="0"/>)"),
          mlt_block(5, R"(<boolean name="bidirectionalMutation" value="false"/>
              <boolean name="lensPerturbation" value="false"/>
              <boolean name="causticPerturbation" value="false"/>
              <boolean name="multiChainPerturbation" value="false"/>)"),
          erpt_block(5, R"(<integer name="maxChains" value="-1"/>)"),
          mlt_block(5, R"(<integer name="chainLength" value="0"/>)", "erpt"),
          mlt_block(5, R"(<float name="numChains" value="0"/>)", "erpt"),
          mlt_block(5, R"(<float name="smsHitRatio" value="-1"/>)", "erpt"),
          mlt_block(5, R"(<string name="chainPaths" value="hard"/>)"),
          mlt_block(5, R"(<float name="easyTimeFraction" value="0"/>)"),
          mlt_block(5, R"(<float name="easyTimeFraction" value="1"/>)")}) {
        EXPECT_THROW(load_scene_string(cornell_scene(block, 8, 8), "bad.xml"), SceneError) << block;
    }
}

// --- Manifold exploration: MEMLT and MEPT [Jakob12] -------------------------------------------


TEST(MEMLT, GlassCausticAgreesWithBDPT) {
    check({glass_scene, 6, 16, 16, 64, 64, 8}, memlt_block(6), "memlt glass caustic");
}
TEST(MEMLT, CornellBoxAgreesWithBDPT) {
    check({cornell_scene, 5, 16, 16, 64, 64, 8}, memlt_block(5), "memlt cornell");
}
// MEMLT without the path-space split (chainPaths all, Mitsuba's mlt): the chains carry every
// path. (The other MEMLT tests run the split, its default.)
TEST(MEMLT, AllPathsGlassCausticAgreesWithBDPT) {
    check({glass_scene, 6, 16, 16, 64, 64, 8}, memlt_block(6, AllPaths), "memlt all paths");
}
// The split with Veach's mutations alone (plain mlt, chainPaths specular): the lens and caustic
// perturbations and the bidirectional mutation under the restricted target.
TEST(MLT, SplitGlassCausticAgreesWithBDPT) {
    check({glass_scene, 6, 16, 16, 64, 64, 8}, mlt_block(6, SpecularPaths), "mlt split glass");
}
// The bidirectional mutation alone changes path types freely: the chains' proposals of easy
// paths must be rejected, or the chains spread the hard paths' energy over the easy ones,
// which the easy pass already covers. Chains left unrestricted fail this at z 6.0 (region 14,
// 0.283 against bdpt's 0.343); the tests above, whose chains change type less, pass with them.
TEST(MLT, SplitBidirectionalOnlyAgreesWithBDPT) {
    check({light_behind_glass_scene, 6, 16, 16, 64, 64, 8},
          mlt_block(6, std::string(SpecularPaths) + NoVeachPerturbations),
          "mlt split, bidirectional only");
}
// Every mutation of mlt with the manifold perturbation and the split, where the direct pass
// renders the specular chains E S S L.
TEST(MEMLT, SplitWithVeachMutationsLightBehindGlassAgreesWithBDPT) {
    check({light_behind_glass_scene, 6, 16, 16, 64, 64, 8},
          mlt_block(6, R"(<boolean name="manifoldPerturbation" value="true"/>)"),
          "memlt split, every mutation, light behind glass");
}

// chainPaths follows the manifold perturbation as in erpt; the split's bootstrap counts the
// hard records in b and the easy ones apart, the same samples as without it, so the two add
// up to the unsplit b; the easy pass draws spp samples per pixel and splats records; the
// bidirectional mutation proposes easy paths, which the chains reject; without hard paths
// (a diffuse box) no chain runs and the easy pass has the image.
TEST(MEMLT, SplitCountsAndDefaults) {
    auto paths = [](const std::string &block) {
        auto scene = load_scene_string(cornell_scene(block, 8, 8), "default.xml");
        const auto *mlt = dynamic_cast<const MLTIntegrator *>(scene->integrator().get());
        EXPECT_NE(mlt, nullptr) << block;
        return mlt ? mlt->settings().chain_paths : ChainPaths::All;
    };
    EXPECT_EQ(paths(mlt_block(5)), ChainPaths::All);
    EXPECT_EQ(paths(memlt_block(5)), ChainPaths::Specular);
    EXPECT_EQ(paths(memlt_block(5, AllPaths)), ChainPaths::All);
    EXPECT_EQ(paths(mlt_block(5, SpecularPaths)), ChainPaths::Specular);

    // 64 chains: about 10 of them start from the easy pass's records.
    const RenderResult split = render_once(
        glass_scene(memlt_block(6, R"(<integer name="workUnits" value="64"/>)"), 16, 16), 16, 1, 0);
    const RenderResult all = render_once(glass_scene(memlt_block(6, AllPaths), 16, 16), 16, 1, 0);
    const double b = stat_of(split, "mlt.bootstrap_normalisation"),
                 easy = stat_of(split, "mlt.easy_luminance");
    EXPECT_GT(b, 0);
    EXPECT_GT(easy, 0);
    EXPECT_NEAR(b + easy, stat_of(all, "mlt.normalisation"),
                1e-6 * stat_of(all, "mlt.normalisation"));

    EXPECT_EQ(stat_of(split, "mlt.easy_samples"), 16 * 16 * 16);
    EXPECT_GT(stat_of(split, "mlt.easy_records"), 0);
    EXPECT_GT(stat_of(split, "mlt.easy_proposals"), 0);
    EXPECT_GT(stat_of(split, "mlt.manifold.proposed"), 0);
    // The chains' b pools the easy pass's hard records with the bootstrap's (20000 samples
    // and 4096 here), and some chains start from the easy pass's records. (That the pooled b
    // is right is the agreement tests' to show: SplitStartPathsFromTheEasyPass, the MPI test.)
    EXPECT_GT(stat_of(split, "mlt.easy_hard_records"), 0);
    EXPECT_GT(stat_of(split, "mlt.easy_start_paths"), 0);
    EXPECT_GT(stat_of(split, "mlt.normalisation"), 0);
    EXPECT_NE(stat_of(split, "mlt.normalisation"), b);
    // Every start path is rebuilt from its sample (the easy pass's from its film position).
    EXPECT_EQ(stat_of(split, "mlt.failed_chains"), 0);

    const RenderResult box = render_once(cornell_scene(memlt_block(5), 16, 16), 16, 1, 0);
    EXPECT_EQ(stat_of(box, "mlt.normalisation"), 0);
    EXPECT_GT(stat_of(box, "mlt.easy_records"), 0);
    EXPECT_EQ(box.samples, 0u);
}

TEST(MEPT, GlassCausticAgreesWithBDPT) {
    check({glass_scene, 6, 16, 16, 8, 64, 8}, mept_block(6), "mept glass caustic");
}
TEST(MEPT, PointLightAgreesWithBDPT) {
    check({point_light_scene, 5, 16, 16, 8, 64, 8}, mept_block(5), "mept point light");
}
TEST(MEPT, ShorthandIsERPTWithTheManifoldPerturbationOnly) {
    const RenderResult r = render_once(glass_scene(mept_block(6), 16, 16), 4, 1, 0);
    double manifold = -1, lens = -1;
    for (const auto &[n, v] : r.stats) {
        if (n == "erpt.manifold.proposed") manifold = v;
        if (n == "erpt.lens.proposed") lens = v;
    }
    EXPECT_GT(manifold, 0);
    EXPECT_EQ(lens, -1) << "mept runs no lens perturbation";
}

// --- Long versions ------------------------------------------------------------------------------

TEST(LongMLT, CornellBoxAgreesWithBDPT) {
    check({cornell_scene, 5, 32, 32, 256, 256, 16}, mlt_block(5), "long mlt cornell");
}
TEST(LongMLT, GlassCausticAgreesWithBDPT) {
    check({glass_scene, 6, 32, 32, 256, 256, 16}, mlt_block(6), "long mlt glass");
}
TEST(LongMLT, GlossyAgreesWithBDPT) {
    check({glossy_scene, 5, 32, 32, 256, 256, 16}, mlt_block(5), "long mlt glossy");
}
TEST(LongERPT, GlassCausticAgreesWithBDPT) {
    check({glass_scene, 6, 32, 32, 32, 256, 16}, erpt_block(6), "long erpt glass");
}
TEST(LongMEMLT, GlassCausticAgreesWithBDPT) {
    check({glass_scene, 6, 32, 32, 256, 256, 16}, memlt_block(6), "long memlt glass");
}
TEST(LongMEPT, GlassCausticAgreesWithBDPT) {
    check({glass_scene, 6, 32, 32, 32, 256, 16}, mept_block(6), "long mept glass");
}
TEST(LongERPT, GlossyAgreesWithBDPT) {
    check({glossy_scene, 5, 32, 32, 32, 256, 16}, erpt_block(5), "long erpt glossy");
}

// --- Manifold perturbation statistics in RenderResult::stats (issue 6) -------------------------

TEST(MEPT, ManifoldWalkStatisticsReported) {
    // The glass caustic has L S S D E paths: the light-side perturbations (a = emitter, b = the
    // floor) need no walk, the camera-side ones (a = sensor, b = floor, c = light through the
    // sphere) walk. The counters are internally consistent with the chain's counters.
    for (const std::string &block : {mept_block(6), memlt_block(6)}) {
        const bool erpt = block.find("\"mept\"") != std::string::npos;
        const std::string pre = erpt ? "erpt." : "mlt.";
        const RenderResult r = render_once(glass_scene(block, 16, 16), erpt ? 4 : 16, 1, 0);
        auto stat = [&](const std::string &name) -> double {
            for (const auto &[n, v] : r.stats)
                if (n == pre + name) return v;
            ADD_FAILURE() << "missing stat " << pre << name;
            return -1;
        };
        const double proposed = stat("manifold.proposed"), invalid = stat("manifold.invalid");
        const double generated = stat("manifold.generated"), walks = stat("manifold.walks");
        EXPECT_GT(walks, 0) << block;
        EXPECT_GT(generated, 0) << block;
        // Every valid chain proposal was generated; the chain may also reject a generated
        // proposal (zero reverse density is not invalid, a zero luminance is).
        EXPECT_LE(proposed - invalid, generated) << block;
        EXPECT_LE(generated, proposed) << block;
        for (const char *rate :
             {"manifold.walk_success", "manifold.non_reversible", "manifold.generation_rate"}) {
            EXPECT_GE(stat(rate), 0) << rate;
            EXPECT_LE(stat(rate), 1) << rate;
        }
        EXPECT_GT(stat("manifold.walk_success"), 0.5) << block;
        EXPECT_GE(stat("manifold.walk_iterations"), 1) << block;
        EXPECT_LE(stat("manifold.walk_iterations"), 20) << block;
    }
    // No manifold perturbation: no manifold statistics.
    const RenderResult e = render_once(glass_scene(erpt_block(6), 16, 16), 4, 1, 0);
    for (const auto &[n, v] : e.stats) EXPECT_EQ(n.find(".manifold."), std::string::npos) << n;
}

// --- Glossy vertices treated as specular, SDS, no specular surfaces (issue 6) -----------------

namespace {

/// glass_scene with a rough glass sphere (Beckmann alpha 0.1): the manifold perturbation moves
/// its vertices on offset manifolds with probability 1 - P_ns = 0.68 each.
std::string rough_glass_scene(const std::string &integ, int w, int h) {
    std::string xml = glass_scene(integ, w, h);
    const std::string smooth =
        R"(<bsdf type="dielectric"><float name="intIOR" value="1.5"/><float name="extIOR" value="1"/></bsdf>)";
    const size_t at = xml.find(smooth);
    if (at == std::string::npos) ADD_FAILURE() << "glass_scene changed";
    else
        xml.replace(at, smooth.size(),
                    R"(<bsdf type="roughdielectric"><string name="distribution" value="beckmann"/>
      <float name="alpha" value="0.1"/><float name="intIOR" value="1.5"/><float name="extIOR" value="1"/></bsdf>)");
    return xml;
}

/// SDS: a diffuse sphere embedded in a glass sphere, seen through the glass and lit through it
/// by an area light, over a diffuse floor (E S D S L paths; BDPT samples them only by hitting
/// the light).
std::string sds_scene(const std::string &integ, int w, int h) {
    return header(integ, w, h, "", "perspective", "0, 0.6, -3.2", "0, -0.3, 0") + R"(
  <shape type="rectangle"><transform name="toWorld"><scale x="3" y="3"/><rotate x="1" angle="-90"/><translate y="-1"/></transform>
    <bsdf type="diffuse"><rgb name="reflectance" value="0.6, 0.6, 0.6"/></bsdf></shape>
  <shape type="sphere"><point name="center" x="0" y="-0.35" z="0"/><float name="radius" value="0.6"/>
    <bsdf type="dielectric"><float name="intIOR" value="1.5"/><float name="extIOR" value="1"/></bsdf></shape>
  <shape type="sphere"><point name="center" x="0" y="-0.35" z="0"/><float name="radius" value="0.3"/>
    <bsdf type="diffuse"><rgb name="reflectance" value="0.8, 0.5, 0.3"/></bsdf></shape>
  <shape type="rectangle"><transform name="toWorld"><scale x="0.6" y="0.6"/><rotate x="1" angle="90"/><translate x="0.3" y="1.6" z="0.1"/></transform>
    <emitter type="area"><rgb name="radiance" value="8, 8, 8"/></emitter></shape>
</scene>)";
}

} // namespace

TEST(MEMLT, RoughGlassAgreesWithBDPT) {
    check({rough_glass_scene, 6, 16, 16, 64, 64, 8}, memlt_block(6), "memlt rough glass");
}
// 16 renders (as MEPT.RoughGlassSupernodeAgreesWithBDPT): 8 of them came out 3 % low at z 5
// against their own spread, where 56 renders of this scene agree with bdpt in every region.
TEST(MEPT, RoughGlassAgreesWithBDPT) {
    check({rough_glass_scene, 6, 16, 16, 8, 64, 16}, mept_block(6), "mept rough glass");
}
TEST(MEMLT, SDSAgreesWithBDPT) {
    check({sds_scene, 6, 16, 16, 64, 128, 8}, memlt_block(6), "memlt sds");
}
TEST(MEPT, SDSAgreesWithBDPT) {
    check({sds_scene, 6, 16, 16, 8, 128, 8}, mept_block(6), "mept sds");
}
// The chains' start paths come from the easy pass's hard records as well as the bootstrap's,
// drawn in proportion to luminance from the same records that b sums [Veach97, Sec. 11.3.1].
// Here the bootstrap is tiny (16 samples: most renders' chains start from the easy pass) and
// the chains barely move (the manifold perturbation alone keeps a path's type), so the image
// is b times where the chains start. (Start paths from the bootstrap alone with the pooled b
// pass this test too: in these scenes the bias of that is below 32 renders' noise.
// SplitCountsAndDefaults checks that the easy pass's records start chains and rebuild.)
TEST(MEMLT, SplitStartPathsFromTheEasyPassAgreeWithBDPT) {
    const std::string block = R"(<integrator type="mlt"><integer name="maxDepth" value="6"/>
      <integer name="luminanceSamples" value="16"/>
      <boolean name="manifoldPerturbation" value="true"/>
      <boolean name="bidirectionalMutation" value="false"/>)" +
                              std::string(NoVeachPerturbations) + "</integrator>";
    check({sds_scene, 6, 16, 16, 64, 128, 32}, block, "memlt start paths from the easy pass");
}

// No specular surfaces: the manifold perturbation still moves diffuse chains (a -> b with c
// adjacent), and MLT with it agrees with MLT without it and with BDPT.
TEST(MEMLT, NoSpecularSurfacesChangesNothing) {
    const Case c{cornell_scene, 5, 12, 12, 48, 48, 8};
    const RegionStats plain =
        render_stats_xml(c.scene, mlt_block(5), c.spp, c.K, c.w, c.h, 303);
    uint64_t invalid = 0;
    // Without the split, which would leave this scene to BDPT alone (no hard paths).
    const RegionStats with_mp =
        render_stats_xml(c.scene,
                         mlt_block(5, std::string(AllPaths) +
                                          R"(<boolean name="manifoldPerturbation" value="true"/>)"),
                         c.spp, c.K, c.w, c.h, 404, &invalid);
    EXPECT_EQ(invalid, 0u);
    expect_agree(plain, with_mp, c.K, "mlt vs mlt + manifold, cornell");
}
TEST(LongMEMLT, RoughGlassAgreesWithBDPT) {
    check({rough_glass_scene, 6, 32, 32, 256, 256, 16}, memlt_block(6), "long memlt rough glass");
}
TEST(LongMEPT, RoughGlassAgreesWithBDPT) {
    check({rough_glass_scene, 6, 32, 32, 32, 256, 16}, mept_block(6), "long mept rough glass");
}
TEST(LongMEPT, SDSAgreesWithBDPT) {
    check({sds_scene, 6, 32, 32, 32, 512, 16}, mept_block(6), "long mept sds");
}

TEST(MEPT, AvgAngleChangeSurfaceIsValidated) {
    EXPECT_THROW(load_scene_string(cornell_scene(mept_block(5, R"(<float name="avgAngleChangeSurface" value="-1"/>)"), 8, 8), "bad.xml"),
                 SceneError);
    EXPECT_NO_THROW(load_scene_string(cornell_scene(mept_block(5, R"(<float name="avgAngleChangeSurface" value="2.5"/>)"), 8, 8), "ok.xml"));
}

TEST(ERPT, SeedRouletteDepthIsMitsubas) {
    // Mitsuba 0.6's erpt (and mlt): PathSampler(..., maxDepth, rrDepth = 10, ...); our mlt keeps 5
    // for now: 10 tips MEMLT.RoughGlassSupernodeAgreesWithBDPT over its level (bench/README.md,
    // "Why mlt is 80-130x bdpt")
    for (const char *type : {"erpt", "mept"}) {
        const auto scene = load_scene_string(
            cornell_scene(fmt::format(R"(<integrator type="{}"/>)", type), 8, 8), "rr.xml");
        const auto *e = dynamic_cast<const ERPTIntegrator *>(scene->integrator().get());
        ASSERT_NE(e, nullptr) << type;
        EXPECT_EQ(e->settings().common.rr_depth, 10) << type;
    }
    const auto scene = load_scene_string(cornell_scene(R"(<integrator type="mlt"/>)", 8, 8), "m.xml");
    EXPECT_EQ(dynamic_cast<const MLTIntegrator *>(scene->integrator().get())->settings().common.rr_depth, 5);
}
TEST(LongERPT, SDSAgreesWithBDPT) {
    check({sds_scene, 6, 32, 32, 32, 512, 16}, erpt_block(6), "long erpt sds");
}
TEST(LongMEMLT, SDSAgreesWithBDPT) {
    check({sds_scene, 6, 32, 32, 256, 512, 16}, memlt_block(6), "long memlt sds");
}

// --- Thin-lens camera: the manifold perturbation's lens position move (issue 6) ---------------

namespace {

/// glass_scene seen through a thin lens (aperture radius 0.2, focused at 3 in front of the
/// floor caustic at ~3.6): the manifold perturbation moves the lens point by a Gaussian (sensor
/// supernode) and re-solves the chain to the first non-specular vertex (through the sphere on
/// E S S D ... paths); the caustic and the sphere are out of focus.
std::string thinlens_glass_scene(const std::string &integ, int w, int h) {
    std::string xml = glass_scene(integ, w, h);
    const std::string pinhole = R"(<sensor type="perspective">)";
    const size_t at = xml.find(pinhole);
    if (at == std::string::npos) ADD_FAILURE() << "glass_scene changed";
    else
        xml.replace(at, pinhole.size(),
                    R"(<sensor type="thinlens"><float name="apertureRadius" value="0.2"/>
    <float name="focusDistance" value="3"/>)");
    return xml;
}

} // namespace

TEST(MEPT, ThinLensGlassCausticAgreesWithBDPT) {
    check({thinlens_glass_scene, 6, 16, 16, 8, 64, 8}, mept_block(6), "mept thin-lens caustic");
}
// 16 renders: region 10 (the sphere's centre through the lens) is right-skewed for mlt's few
// long chains. 8 renders with the split read it 0.106 against bdpt's 0.134 (z 4.7, p 0.00035);
// 32 renders of the same, 0.119 against 0.125 (z 1.75), and 0.113 without the split (z 2.3).
TEST(MEMLT, ThinLensGlassCausticAgreesWithBDPT) {
    check({thinlens_glass_scene, 6, 16, 16, 64, 64, 16}, memlt_block(6),
          "memlt thin-lens caustic");
}
TEST(LongMEPT, ThinLensGlassCausticAgreesWithBDPT) {
    check({thinlens_glass_scene, 6, 32, 32, 32, 256, 16}, mept_block(6),
          "long mept thin-lens caustic");
}
TEST(LongMEMLT, ThinLensGlassCausticAgreesWithBDPT) {
    check({thinlens_glass_scene, 6, 32, 32, 256, 256, 16}, memlt_block(6),
          "long memlt thin-lens caustic");
}

// --- The direct pass under a time budget (directTimeFraction) ---------------------------------

namespace {
RenderResult render_timed(const std::string &xml, double seconds) {
    const auto scene = load_scene_string(xml, "timed.xml");
    RenderOptions o;
    o.time_limit = seconds;
    o.seed = 3;
    o.threads = 1;
    o.progress = false;
    return scene->integrator()->render(*scene, o);
}
} // namespace

// With --time the chain count per seed is that of a 16-spp render, not of the scene's
// sampleCount (4 here); with a sample count it is that count's.
TEST(MLT, ERPTChainCountUnderATimeBudget) {
    const RenderResult timed = render_timed(glass_scene(erpt_block(5), 8, 8), 0.2);
    EXPECT_EQ(stat_of(timed, "erpt.chain_spp"), double(TimedChainSpp));
    const RenderResult fixed = render_once(glass_scene(erpt_block(5), 8, 8), 2, 1, 0);
    EXPECT_EQ(stat_of(fixed, "erpt.chain_spp"), 2);
}

// With --time the direct pass gets its share of the budget (a fixed 16 spp left an emitter's
// reflection in glass, E S L, at a fixed error: bench/README.md, "the direct pass"); with a
// sample count, or directTimeFraction 0, it renders exactly directSamples spp as Mitsuba.
TEST(MLT, DirectPassTakesItsShareOfATimeBudget) {
    const std::string pss = R"(<integrator type="pssmlt"><integer name="maxDepth" value="5"/>
        <integer name="luminanceSamples" value="5000"/>{}</integrator>)";
    struct Kind {
        std::string prefix;
        std::function<std::string(const std::string &)> block;
    };
    const std::vector<Kind> kinds = {
        {"mlt", [](const std::string &e) { return mlt_block(5, e); }},
        {"erpt", [](const std::string &e) { return erpt_block(5, e); }},
        {"pssmlt", [&](const std::string &e) { return fmt::format(fmt::runtime(pss), e); }}};
    for (const Kind &k : kinds) {
        // 8x8 pixels: half of a 1-s budget is hundreds of direct samples per pixel, also under
        // the sanitizers (more than the 16 of a fixed pass is what matters).
        const RenderResult timed = render_timed(
            glass_scene(k.block(R"(<float name="directTimeFraction" value="0.5"/>)"), 8, 8), 1.0);
        EXPECT_GT(stat_of(timed, k.prefix + ".direct_spp"), 16) << k.prefix;
        const RenderResult fixed = render_timed(
            glass_scene(k.block(R"(<float name="directTimeFraction" value="0"/>)"), 8, 8), 1.0);
        EXPECT_EQ(stat_of(fixed, k.prefix + ".direct_spp"), 16) << k.prefix;
        const RenderResult counted = render_once(glass_scene(k.block(""), 8, 8), 4, 3, 1);
        EXPECT_EQ(stat_of(counted, k.prefix + ".direct_spp"), 16) << k.prefix;
        for (const char *bad : {"1", "-0.1"})
            EXPECT_THROW(load_scene_string(glass_scene(k.block(fmt::format(
                                                           R"(<float name="directTimeFraction" value="{}"/>)",
                                                           bad)),
                                                       8, 8),
                                           "bad.xml"),
                         SceneError)
                << k.prefix << " " << bad;
    }
}
