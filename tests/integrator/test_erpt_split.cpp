// erpt's path-space split, chainPaths = "specular" (integrator/path_split.h): easy paths
// are plain BDPT, hard paths (a connectible interior vertex next to a Dirac one, unless the
// emitter lights a connectible x_1 directly, or with the manifold perturbation a glossy path
// without an edge joining two smooth vertices) are the chains' with target f * 1_hard.
//   - the classification of a seed record from the sample's subpaths (what erpt uses, no
//     rebuild) equals the classification of the rebuilt full path and of that path as the
//     chains hold it (Path), so it depends on the path only; both classes occur; in a glossy
//     scene a record whose connection joins two diffuse vertices is never hard; a record whose
//     path is seen through a Dirac vertex and lit directly (E S S D L) is never hard either;
//   - erpt with the split agrees with bdpt per 4x4 region (support/agreement.h: t-tests with
//     Sidak correction, thresholds from the seeds' spread) on a diffuse box with a glass sphere
//     (caustic: hard; diffuse interreflection and the light seen in the sphere: easy), with the
//     manifold perturbation, on glossy spheres with it, and with the bidirectional mutation, which moves between the
//     classes (so proposals of easy paths occur and must be rejected); and in a fog box behind
//     glass with anisotropic fog (the manifold perturbation's specular media: near-specular
//     medium vertices are hard); and on glossy-chain's caustic seen through its rough window
//     (bench/scenes), whose chains start at glossyChains times the density of Dirac paths'.
// Deliberate bugs (see the report of the split branch): without the easy splats the box's
// regions are dark (every test below fails); with easy proposals accepted, the bidirectional
// test fails (the chains carry hard energy onto easy paths, which the easy splats already
// cover).

#include "speculum/core/error.h"
#include "speculum/integrator/erpt/erpt.h"
#include "speculum/integrator/path_split.h"
#include "speculum/integrator/integrator.h"
#include "speculum/mutation/chain.h"
#include "speculum/mutation/mutation.h"
#include "speculum/pathspace/path.h"
#include "speculum/pathspace/path_sampler.h"
#include "speculum/sampler/sampler.h"
#include "speculum/scene/loader.h"
#include "speculum/scene/scene.h"
#include "support/agreement.h"
#include "support/paths.h"

#include <fmt/format.h>
#include <gtest/gtest.h>

#include <fstream>
#include <map>
#include <sstream>

using namespace speculum;
using namespace speculum::test;

namespace {

/// The diffuse box with a glass sphere under the light.
std::string glass_box_scene(const std::string &integ, int w, int h) {
    return header(integ, w, h, "") + box_walls() + area_light(0.5, 12) + R"(
  <shape type="sphere"><point name="center" x="0.1" y="-0.45" z="0"/><float name="radius" value="0.45"/>
    <bsdf type="dielectric"><float name="intIOR" value="1.5"/><float name="extIOR" value="1"/></bsdf></shape>
</scene>)";
}

/// glossy_scene seen through a rough glass window (alpha 0.05) in front of the camera: the floor
/// lit through the gold sphere's glossy reflection, seen through it, is E G G D G L (hard);
/// the floor lit directly, E G G D L, is easy.
std::string glossy_window_scene(const std::string &integ, int w, int h) {
    std::string xml = glossy_scene(integ, w, h);
    const size_t end = xml.rfind("</scene>");
    xml.insert(end, R"(  <shape type="cube"><transform name="toWorld"><scale x="1.5" y="1.5" z="0.02"/>
      <translate x="0" y="0" z="-2.6"/></transform>
    <bsdf type="roughdielectric"><float name="alpha" value="0.05"/><float name="intIOR" value="1.5"/>
      <float name="extIOR" value="1"/></bsdf></shape>
)");
    return xml;
}

/// The bench scene glossy-chain (bench/scenes, ours) cropped to the 16x16 pixels at (82, 76):
/// its plate's caustic on the floor seen through the rough window, E G G D G L, hard by the
/// glossy rule alone, most of the window's light; w and h must be 16.
std::string glossy_chain_core(const std::string &integ, int w, int h) {
    EXPECT_EQ(w, 16);
    EXPECT_EQ(h, 16);
    std::ifstream f(source_dir() / "bench/scenes/glossy-chain/scene.xml");
    std::stringstream ss;
    ss << f.rdbuf();
    std::string xml = ss.str();
    const size_t i0 = xml.find("<integrator"), i1 = xml.find("</integrator>");
    EXPECT_NE(i0, std::string::npos);
    EXPECT_NE(i1, std::string::npos);
    if (i0 == std::string::npos || i1 == std::string::npos) return xml;
    xml.replace(i0, i1 + 13 - i0, integ);
    return crop_film(xml, 82, 76, 16, 16);
}

std::string split_block(int max_depth, const std::string &extra, int chain_length = 20) {
    return fmt::format(R"(<integrator type="erpt"><integer name="maxDepth" value="{}"/>)"
                       R"(<integer name="luminanceSamples" value="20000"/>)"
                       R"(<integer name="chainLength" value="{}"/>)"
                       R"(<string name="chainPaths" value="specular"/>{}</integrator>)",
                       max_depth, chain_length, extra);
}

/// Record classification == rebuilt path's == Path's, over `count` samples; returns the
/// numbers of easy and hard records, and in `lit_seen` the number of records whose path is
/// seen through a Dirac vertex (a connectible interior vertex with an interior Dirac neighbour)
/// and lit directly (x_1 connectible), which must be easy without glossy vertices.
void check_classification(const std::string &xml, bool near_specular, bool sms, int count,
                          uint64_t *easy, uint64_t *hard, bool no_dirac = false,
                          uint64_t *lit_seen = nullptr) {
    auto scene = load_scene_string(xml, "split.xml");
    PathSamplerSettings pss;
    pss.max_depth = 6;
    pss.rr_depth = 10;
    pss.exclude_direct = true;
    pss.sms = sms;
    pss.sms_max_depth = 4;
    const BidirPathSampler ps(*scene, pss);
    MutatorSettings ms;
    ms.max_depth = 6;
    ms.exclude_direct = true;
    const HardPathRule rule(*scene, ms, near_specular);
    auto ws = ps.make_workspace();
    std::vector<PathSampleRecord> records;
    std::vector<char> classes;
    IndependentSampler sampler(1);
    Path path;
    *easy = *hard = 0;
    uint64_t mismatches = 0, path_mismatches = 0, diffuse_joins = 0, hard_diffuse_joins = 0;
    uint64_t lit = 0, lit_hard = 0;
    // A vertex whose smooth lobes are all diffuse (no glossy lobe), or an endpoint.
    auto diffuse = [](const PathVertex &v, bool endpoint) {
        if (endpoint) return true;
        if (v.kind != VertexKind::Surface || !v.si.bsdf()) return false;
        for (const BSDFLobe &l : v.si.bsdf()->lobes())
            if (!(l.flags & BSDFFlags::Diffuse)) return false;
        return true;
    };
    for (int i = 0; i < count; ++i) {
        seed_sampler_start(sampler, 77, uint64_t(i));
        ps.sample(sampler, ws, records);
        classes.clear();
        for (const PathSampleRecord &rec : records) classes.push_back(rule.record_hard(ws, rec));
        for (size_t r = 0; r < records.size(); ++r) {
            // A record joining two diffuse vertices samples its path well: never a hard glossy
            // path (in scenes without Dirac vertices; the glossy rule of path_split.h).
            const PathSampleRecord &rec = records[r];
            if (rec.s >= 1 && rec.t >= 1 && diffuse(ws.light.v[rec.s - 1], rec.s == 1) &&
                diffuse(ws.camera.v[rec.t - 1], rec.t == 1)) {
                ++diffuse_joins;
                if (classes[r]) ++hard_diffuse_joins;
            }
            seed_sampler_start(sampler, 77, uint64_t(i));
            const int n = ps.rebuild(sampler, ws, records[r].s, records[r].t);
            ASSERT_GT(n, 0) << "sample " << i << " record " << r;
            const bool h = rule.vertices_hard(ws.full.data(), n);
            ++(h ? *hard : *easy);
            // Seen through a Dirac vertex and lit directly: next-event estimation's (easy).
            const PathVertex *v = ws.full.data();
            bool seen_through = false;
            for (int k = 1; k + 1 < n; ++k)
                seen_through |= !v[k].delta && v[k].connectible() &&
                                ((k > 1 && v[k - 1].delta) || (k + 2 < n && v[k + 1].delta));
            if (!near_specular && seen_through && n >= 3 && !v[1].delta && v[1].connectible()) {
                ++lit;
                lit_hard += h;
            }
            if (h != bool(classes[r])) ++mismatches;
            if (path.assign(*scene, ws.full.data(), n) && rule.contains(path) != h)
                ++path_mismatches;
        }
    }
    fmt::print("classification: {} easy, {} hard records; {} record / {} path mismatches; {} "
               "records join two diffuse vertices, {} of them hard\n",
               *easy, *hard, mismatches, path_mismatches, diffuse_joins, hard_diffuse_joins);
    fmt::print("{} records seen through a Dirac vertex and lit directly, {} of them hard\n", lit,
               lit_hard);
    EXPECT_EQ(mismatches, 0u);
    EXPECT_EQ(path_mismatches, 0u);
    EXPECT_EQ(lit_hard, 0u);
    if (lit_seen) *lit_seen = lit;
    if (no_dirac) {
        EXPECT_GT(diffuse_joins, 0u);
        EXPECT_EQ(hard_diffuse_joins, 0u);
    }
}

/// bdpt against erpt with `block` (16x16, K = 8); returns the statistics of one more erpt
/// render.
std::map<std::string, double> check_agreement(SceneFn fn, int max_depth, const std::string &block,
                                              int spp, uint64_t seed, const char *what) {
    const RegionStats b = render_stats(fn, "bdpt", max_depth, 64, 8, 16, 16, seed);
    uint64_t invalid = 0;
    const RegionStats e = render_stats_xml(fn, block, spp, 8, 16, 16, seed + 1, &invalid);
    fmt::print("image means: bdpt {:.5f} +- {:.5f}, erpt split {:.5f} +- {:.5f}\n", b.image_mean,
               std::sqrt(b.image_var), e.image_mean, std::sqrt(e.image_var));
    expect_agree(b, e, 8, what);
    EXPECT_EQ(invalid, 0u);
    std::map<std::string, double> stats;
    // The counters from one render with 16 chains per pixel (erpt's chain count does not grow
    // with spp; with one, the glossy scene's hard records, a few percent of the energy at
    // glossyChains 0.2, started no chain in some renders).
    std::string counted = block;
    if (const size_t end = counted.find("</integrator>");
        end != std::string::npos && counted.find("numChains") == std::string::npos)
        counted.insert(end, R"(<float name="numChains" value="16"/>)");
    for (const auto &[name, value] : render_once(fn(counted, 16, 16), spp, seed + 2, 0).stats)
        stats[name] = value;
    EXPECT_GT(stats["erpt.easy_records"], 0) << what;
    EXPECT_GT(stats["erpt.chains"], 0) << what;
    return stats;
}

} // namespace

TEST(ERPTSplit, RecordClassificationIsThePaths) {
    uint64_t easy = 0, hard = 0, lit = 0;
    check_classification(glass_box_scene(split_block(6, ""), 16, 16), false, true, 3000, &easy,
                         &hard, false, &lit);
    EXPECT_GT(easy, 0u);
    EXPECT_GT(hard, 0u);
    EXPECT_GT(lit, 100u);
    // Glossy vertices are hard with the manifold perturbation's rule, not without it.
    uint64_t easy_g = 0, hard_g = 0;
    check_classification(glossy_window_scene(split_block(5, ""), 16, 16), true, false, 1500,
                         &easy_g, &hard_g, true);
    EXPECT_GT(easy_g, 0u);
    EXPECT_GT(hard_g, 0u);
    check_classification(glossy_scene(split_block(5, ""), 16, 16), false, false, 300, &easy_g,
                         &hard_g);
    EXPECT_EQ(hard_g, 0u);
}

// A chain with the hard region never splats an easy path, and the bidirectional mutation does
// propose easy ones (the restriction is exercised).
TEST(ERPTSplit, RestrictedChainStaysOnHardPaths) {
    auto scene = load_scene_string(glass_box_scene(split_block(6, ""), 16, 16), "split.xml");
    PathSamplerSettings pss;
    pss.max_depth = 6;
    pss.rr_depth = 10;
    pss.exclude_direct = true;
    const BidirPathSampler ps(*scene, pss);
    MutatorSettings ms;
    ms.max_depth = 6;
    ms.exclude_direct = true;
    const HardPathRule rule(*scene, ms, false);
    MutatorSet set;
    set.mutators.push_back(make_mutator("bidirectional", *scene, ms));
    auto ws = ps.make_workspace();
    std::vector<PathSampleRecord> records;
    IndependentSampler sampler(1), rng(1);
    rng.start(5, Vec2i(0, 0), 0);
    uint64_t chains = 0, easy_splats = 0, splats = 0, outside = 0;
    for (int i = 0; i < 4000 && chains < 20; ++i) {
        seed_sampler_start(sampler, 91, uint64_t(i));
        ps.sample(sampler, ws, records);
        for (const PathSampleRecord &rec : records) {
            if (!rule.record_hard(ws, rec)) continue;
            seed_sampler_start(sampler, 91, uint64_t(i));
            const int n = ps.rebuild(sampler, ws, rec.s, rec.t);
            MutationChain chain;
            chain.set_region(&rule);
            if (n == 0 || !chain.start(*scene, ws.full.data(), n)) continue;
            auto splat = [&](const Path &p, Float) {
                ++splats;
                if (!rule.contains(p)) ++easy_splats;
            };
            for (int k = 0; k < 200; ++k) chain.step(*scene, rng, set, splat);
            chain.flush(splat);
            outside += chain.outside_region();
            ++chains;
            break;
        }
    }
    fmt::print("{} chains: {} splats, {} of easy paths; {} easy proposals rejected\n", chains,
               splats, easy_splats, outside);
    EXPECT_EQ(chains, 20u);
    EXPECT_EQ(easy_splats, 0u);
    EXPECT_GT(outside, 0u);
}

TEST(ERPTSplit, GlassBoxManifoldAgreesWithBDPT) {
    check_agreement(glass_box_scene, 6,
                    split_block(6, R"(<boolean name="manifoldPerturbation" value="true"/>)"), 8,
                    1300, "erpt split, manifold, glass box");
}

// The light behind the glass sphere is seen through it (E S S L): the direct pass renders those
// specular chains (DirectChains) and the seeds and the chains leave them out. With the
// bidirectional mutation too, which proposes them from other paths.
TEST(ERPTSplit, LightBehindGlassSpecularChainsAgreeWithBDPT) {
    const auto stats = check_agreement(
        light_behind_glass_scene, 6,
        split_block(6, R"(<boolean name="manifoldPerturbation" value="true"/>)"
                       R"(<boolean name="bidirectionalMutation" value="true"/>)"),
        8, 1300, "erpt split, manifold, light behind glass");
    EXPECT_GT(stats.at("erpt.direct_chains_spp"), 16);
}

// The bidirectional mutation changes path types: chains started on hard paths propose easy
// ones, which the restricted target rejects. Alone and in chains of 100 steps it moves them far
// from their seeds' type, so a chain that kept easy proposals would spread the caustic's
// energy over the diffuse paths.
TEST(ERPTSplit, GlassBoxBidirectionalAgreesWithBDPT) {
    const auto stats = check_agreement(
        glass_box_scene, 6,
        split_block(6,
                    R"(<boolean name="bidirectionalMutation" value="true"/>)"
                    R"(<boolean name="lensPerturbation" value="false"/>)"
                    R"(<boolean name="causticPerturbation" value="false"/>)"
                    R"(<boolean name="multiChainPerturbation" value="false"/>)",
                    100),
        8, 1400, "erpt split, bidirectional, glass box");
    EXPECT_GT(stats.at("erpt.easy_proposals"), 0);
}

// Glossy surfaces only: the hard paths are those no connection of two smooth (non-glossy)
// vertices samples, e.g. E G G D G L (window, floor, gold sphere, light); the manifold
// perturbation treats the glossy vertices as specular with probability 1 - P_ns.
TEST(ERPTSplit, GlossyManifoldAgreesWithBDPT) {
    const auto stats = check_agreement(
        glossy_window_scene, 7,
        split_block(7, R"(<boolean name="manifoldPerturbation" value="true"/>)"), 8, 1600,
        "erpt split, manifold, glossy spheres through a rough window");
    EXPECT_GT(stats.at("erpt.manifold.proposed"), 0);
}

// The window's caustic (chains at glossyChains times the Dirac paths' density, each carrying
// the energy of its count): giving those chains the energy of the unscaled count fails it.
// Region 4's per-render values are right-skewed (over 40 CLI renders at 128 seed samples per
// pixel: median 0.176, mean 0.187 +- 0.015, largest 0.51; a 60-s bdpt render 0.193), so 8
// renders at 128 read it 0.28-0.31 with and without the seeds' direct paths (directSeeds);
// at 256 the suite's bound holds.
TEST(ERPTSplit, GlossyChainCausticAgreesWithBDPT) {
    const std::string block =
        split_block(10, R"(<boolean name="manifoldPerturbation" value="true"/>)");
    const RegionStats b = render_stats(glossy_chain_core, "bdpt", 10, 512, 8, 16, 16, 1700);
    uint64_t invalid = 0;
    const RegionStats e = render_stats_xml(glossy_chain_core, block, 256, 8, 16, 16, 1701, &invalid);
    expect_agree(b, e, 8, "erpt split, manifold, glossy-chain's caustic through the window");
    EXPECT_EQ(invalid, 0u);
    std::map<std::string, double> stats;
    for (const auto &[name, value] : render_once(glossy_chain_core(block, 16, 16), 128, 1702, 0).stats)
        stats[name] = value;
    EXPECT_GT(stats["erpt.chains"], 0);
    EXPECT_GT(stats["erpt.manifold.proposed"], 0);
}

TEST(ERPTSplit, HGFogBehindGlassAgreesWithBDPT) {
    check_agreement(hg_glass_fog_scene, 5,
                    split_block(5, R"(<integer name="directSamples" value="-1"/>)"
                                   R"(<boolean name="manifoldPerturbation" value="true"/>)"),
                    8, 1500, "erpt split, manifold, HG fog behind glass");
}

TEST(ERPTSplit, BadChainPathsIsAnError) {
    EXPECT_THROW(
        load_scene_string(
            cornell_scene(R"(<integrator type="erpt"><string name="chainPaths" value="hard"/>)"
                          R"(</integrator>)",
                          8, 8),
            "bad.xml"),
        SceneError);
}

// Mitsuba's behaviour for plain erpt; the split with the manifold perturbation (and mept).
TEST(ERPTSplit, DefaultFollowsTheManifoldPerturbation) {
    auto paths = [](const std::string &block) {
        auto scene = load_scene_string(cornell_scene(block, 8, 8), "default.xml");
        const auto *erpt = dynamic_cast<const ERPTIntegrator *>(scene->integrator().get());
        EXPECT_NE(erpt, nullptr) << block;
        return erpt ? erpt->settings().chain_paths : ChainPaths::All;
    };
    const std::string manifold = R"(<boolean name="manifoldPerturbation" value="true"/>)";
    EXPECT_EQ(paths(R"(<integrator type="erpt"/>)"), ChainPaths::All);
    EXPECT_EQ(paths(R"(<integrator type="erpt">)" + manifold + "</integrator>"),
              ChainPaths::Specular);
    EXPECT_EQ(paths(R"(<integrator type="mept"/>)"), ChainPaths::Specular);
    EXPECT_EQ(paths(R"(<integrator type="erpt"><string name="chainPaths" value="all"/>)" +
                    manifold + "</integrator>"),
              ChainPaths::All);
    EXPECT_EQ(paths(R"(<integrator type="erpt"><string name="chainPaths" value="specular"/>)"
                    R"(</integrator>)"),
              ChainPaths::Specular);
}

const char *DirectSeeds = R"(<boolean name="directSeeds" value="true"/>)";

// Proves: with the split, a direct pass and directSeeds the seeds' records of paths of <= 2
// edges are splatted with weight 1 - directSamples / (directSamples + spp) (the direct pass's
// image of them gets the rest), and with none without the switch or the direct pass.
TEST(ERPTSplit, SeedsDirectWeightFollowsTheSampleCounts) {
    auto weight = [](const std::string &extra, int spp) {
        const std::string xml = glass_box_scene(split_block(5, extra), 8, 8);
        for (const auto &[name, value] : render_once(xml, spp, 3, 1).stats)
            if (name == "erpt.seed_direct_weight") return value;
        return -1.0;
    };
    const std::string on = DirectSeeds;
    EXPECT_NEAR(weight(on, 16), 0.5, 1e-6); // directSamples 16, Mitsuba's default
    EXPECT_NEAR(weight(on + R"(<integer name="directSamples" value="48"/>)", 16), 0.25, 1e-6);
    EXPECT_NEAR(weight(on + R"(<integer name="directSamples" value="16"/>)", 48), 0.75, 1e-6);
    EXPECT_EQ(weight("", 16), 0);
    EXPECT_EQ(weight(on + R"(<integer name="directSamples" value="-1"/>)", 16), 0);
}

// Proves: with directSeeds the two weighted estimates of the paths of <= 2 edges add up to the
// image: the glass box and the light behind glass (the direct pass's specular chains beside it,
// which keep weight 1) agree with bdpt. Splatting the seeds' records with weight 1 fails both
// (and the manifold and bidirectional glass-box tests above when it is the default). The
// paths L S E are the pass's alone (weight 1; the seeds skip them and SMS's sensor end): a
// mirror sphere reflecting a large light and a tiny one (two_glint_scene) agrees too, and
// leaving that class at the pass's weight alpha fails it.
TEST(ERPTSplit, DirectSeedsAgreeWithBDPT) {
    const std::string block = split_block(
        6, std::string(R"(<boolean name="manifoldPerturbation" value="true"/>)") + DirectSeeds);
    const auto glints =
        check_agreement(two_glint_scene, 6, block, 8, 1300, "erpt split, direct seeds, two glints");
    EXPECT_EQ(glints.at("erpt.direct_specular_to_pass"), 1);
    EXPECT_GT(glints.at("erpt.seed_direct_weight"), 0);
    check_agreement(glass_box_scene, 6, block, 8, 1300, "erpt split, direct seeds, glass box");
    const auto stats = check_agreement(light_behind_glass_scene, 6, block, 8, 1300,
                                       "erpt split, direct seeds, light behind glass");
    EXPECT_GT(stats.at("erpt.direct_chains_spp"), 16);
    EXPECT_GT(stats.at("erpt.seed_direct_weight"), 0);
}
