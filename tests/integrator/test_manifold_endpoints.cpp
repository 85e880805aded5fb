// Manifold exploration with endpoint variants (mutation/manifold.h, MANIFOLD.md Sec. 5 item
// 13), image level: MEPT (erpt with the manifold perturbation only) and MEMLT (mlt with the
// manifold perturbation and the bidirectional mutation) against bdpt per 4x4 region (the
// agreement suite's Welch t-test with Sidak correction over regions, K seeds each) on
// (a) a directional light through a glass sphere onto a diffuse plane: caustics L S S D E whose
//     light end is a pinned direction, and
// (b) an area light over a rough glass sphere (alpha 0.05: its vertices are treated as specular
//     with probability 1 - P_ns ~ 0.94), so the emitter supernode moves are followed by offset
//     manifolds through the sphere;
// (c) a `constant` environment (and a procedural `sky`, an envmap-backed emitter) over a glass
//     sphere on a diffuse floor: floor -> sphere -> sky and camera -> sphere -> floor -> sphere
//     -> sky (L S S D S S E, reference strategy 0: the camera-side conversion
//     infinite_camera_factor); the moves with x_c at infinity are used (the integrators'
//     counter), the camera-side ones counted on paths of the scene through ManifoldPerturbation;
// and the moves in question are used (the integrators' counters).

#include "speculum/integrator/integrator.h"
#include "speculum/mutation/manifold.h"
#include "speculum/pathspace/bidir.h"
#include "speculum/pathspace/path.h"
#include "speculum/sampler/sampler.h"
#include "speculum/sensor/sensor.h"
#include "speculum/scene/loader.h"
#include "speculum/scene/scene.h"
#include "support/agreement.h"

#include <fmt/format.h>
#include <gtest/gtest.h>

using namespace speculum;
using namespace speculum::test;

namespace {

std::string replace_once(std::string xml, const std::string &what, const std::string &with) {
    const size_t at = xml.find(what);
    if (at == std::string::npos) ADD_FAILURE() << "scene changed: " << what;
    else xml.replace(at, what.size(), with);
    return xml;
}

/// glass_scene lit by a directional light instead of its area light (the caustic lands in
/// front of the sphere, in view).
std::string directional_glass_scene(const std::string &integ, int w, int h) {
    const std::string xml = glass_scene(integ, w, h);
    const size_t light = xml.rfind("<shape type=\"rectangle\">");
    return xml.substr(0, light) +
           R"(<emitter type="directional"><vector name="direction" x="0.2" y="-1" z="-0.6"/>
    <rgb name="irradiance" value="3, 3, 3"/></emitter>
</scene>)";
}

/// glass_scene with a rough glass sphere (Beckmann alpha 0.05).
std::string rough_glass_05_scene(const std::string &integ, int w, int h) {
    return replace_once(
        glass_scene(integ, w, h),
        R"(<bsdf type="dielectric"><float name="intIOR" value="1.5"/><float name="extIOR" value="1"/></bsdf>)",
        R"(<bsdf type="roughdielectric"><string name="distribution" value="beckmann"/>
      <float name="alpha" value="0.05"/><float name="intIOR" value="1.5"/><float name="extIOR" value="1"/></bsdf>)");
}

/// glass_scene with its area light replaced by `emitter` (XML).
std::string glass_scene_lit_by(const std::string &integ, int w, int h, const std::string &emitter) {
    const std::string xml = glass_scene(integ, w, h);
    return xml.substr(0, xml.rfind("<shape type=\"rectangle\">")) + emitter + "\n</scene>";
}

/// glass_scene lit by a uniform environment instead of its area light.
std::string constant_glass_scene(const std::string &integ, int w, int h) {
    return glass_scene_lit_by(
        integ, w, h, R"(<emitter type="constant"><rgb name="radiance" value="1, 1, 1"/></emitter>)");
}

/// constant_glass_scene seen from above: the sphere fills the middle of the image, which shows
/// the floor under it, lit mostly through the sphere (L S S D S S E: no valid connection,
/// reference strategy 0, the camera-side conversion).
std::string constant_sphere_top_scene(const std::string &integ, int w, int h) {
    return replace_once(constant_glass_scene(integ, w, h),
                        R"(origin="0, 1.2, -3.2" target="0, -0.5, 0")",
                        R"(origin="0, 1.4, -0.4" target="0, -0.45, 0")");
}

/// glass_scene lit by a procedural sky (a small lat-long envmap rasterised at load time).
std::string sky_glass_scene(const std::string &integ, int w, int h) {
    return glass_scene_lit_by(integ, w, h, R"(<emitter type="sky"><integer name="resolution" value="64"/>
    <vector name="sunDirection" x="0.3" y="0.8" z="0.2"/></emitter>)");
}

std::string mept_block(int max_depth) {
    return fmt::format(R"(<integrator type="mept"><integer name="maxDepth" value="{}"/>
      <integer name="luminanceSamples" value="20000"/><integer name="chainLength" value="20"/></integrator>)",
                       max_depth);
}
std::string memlt_block(int max_depth) {
    return fmt::format(R"(<integrator type="mlt"><integer name="maxDepth" value="{}"/>
      <integer name="luminanceSamples" value="20000"/><boolean name="manifoldPerturbation" value="true"/>
      <boolean name="lensPerturbation" value="false"/><boolean name="causticPerturbation" value="false"/>
      <boolean name="multiChainPerturbation" value="false"/></integrator>)",
                       max_depth);
}

double stat(const RenderResult &r, const std::string &name) {
    for (const auto &[k, v] : r.stats)
        if (k == name) return v;
    ADD_FAILURE() << "no counter " << name;
    return -1;
}

/// bdpt (ref_spp) against `block` (spp) on `scene_fn`, 16x16, K seeds; then one render of
/// `block` whose counter `counter` (prefix.manifold.<counter>) must be at least `min_fraction`
/// of the generated manifold proposals.
void check(SceneFn scene_fn, const std::string &block, const std::string &prefix, int spp,
           int ref_spp, int K, const std::string &counter, double min_fraction, const char *what) {
    uint64_t invalid = 0;
    const RegionStats ref = render_stats(scene_fn, "bdpt", 6, ref_spp, K, 16, 16, 101);
    const RegionStats got = render_stats_xml(scene_fn, block, spp, K, 16, 16, 202, &invalid);
    EXPECT_EQ(invalid, 0u) << what;
    expect_agree(ref, got, K, what);
    const RenderResult r = render_once(scene_fn(block, 16, 16), uint64_t(spp), 9, 0);
    const double gen = stat(r, prefix + ".manifold.generated");
    const double used = stat(r, prefix + ".manifold." + counter);
    std::printf("%s: %.0f manifold proposals generated, %.0f (%.1f%%) %s\n", what, gen, used,
                100 * used / std::max(1.0, gen), counter.c_str());
    EXPECT_GE(used, min_fraction * gen) << what;
    EXPECT_GT(used, 0) << what;
}

} // namespace

// (a) Directional light through glass: every caustic path's sensor-side move walks back to the
// light's fixed direction.
TEST(MEPT, DirectionalCausticAgreesWithBDPT) {
    check(directional_glass_scene, mept_block(6), "erpt", 8, 64, 8, "generated_infinite_end", 0.1,
          "mept directional caustic");
}
TEST(MEMLT, DirectionalCausticAgreesWithBDPT) {
    check(directional_glass_scene, memlt_block(6), "mlt", 64, 64, 8, "generated_infinite_end",
          0.1, "memlt directional caustic");
}
// (b) Area light over rough glass: emitter supernode moves followed by offset manifolds.
// chainPaths all: the split leaves this scene's paths to bdpt (the rough caustic is seen
// directly, L G G D E, which light tracing samples; integrator/path_split.h), and the test
// is of the moves.
// 16 renders: erpt's image means over 8 spread by about 2 % of the mean, and 8 renders' own
// spread is a poor estimate of it (with the seeds stratified by pixel one set of 8 came out
// 3 % low at z 6 against their spread, while 56 renders agreed with bdpt).
TEST(MEPT, RoughGlassSupernodeAgreesWithBDPT) {
    check(rough_glass_05_scene,
          replace_once(mept_block(6), "</integrator>",
                       R"(<string name="chainPaths" value="all"/></integrator>)"),
          "erpt", 8, 64, 16, "generated_supernode_glossy", 0.01,
          "mept rough glass (alpha 0.05), supernode moves");
}
TEST(MEMLT, RoughGlassSupernodeAgreesWithBDPT) {
    check(rough_glass_05_scene, memlt_block(6), "mlt", 64, 64, 8, "generated_supernode_glossy",
          0.01, "memlt rough glass (alpha 0.05), supernode moves");
}
// (c) Environment emitters through glass.
namespace {

/// Camera-side moves with x_c at infinity: on `paths` camera paths of scene_fn's scene (pure
/// camera strategy s = 0, up to `max_depth` edges) that hit the environment through a specular
/// run ending at the environment, a non-specular interior vertex and reference strategy 0
/// (L S+ D S+ E: no connection is valid, so f_M holds
/// infinite_camera_factor), `tries` manifold proposals each; returns the generated proposals
/// whose kept end x_c is the environment vertex x_0 (record l = 0), and the number of such paths.
std::pair<uint64_t, int> camera_side_infinite_moves(SceneFn scene_fn, int max_depth, int paths,
                                                    int tries) {
    const auto scene = load_scene_string(scene_fn(mept_block(max_depth), 16, 16), "env.xml");
    IndependentSampler rng(1);
    rng.start(17, Vec2i(0, 0), 0);
    WalkSettings cfg;
    cfg.max_vertices = max_depth + 1;
    cfg.rr_depth = 1 << 30;
    Subpath light, camera;
    std::vector<PathVertex> full(max_depth + 2);
    const Vec2i size = scene->sensor().film().size();
    ManifoldPerturbation mut(*scene);
    uint64_t moves = 0;
    int found = 0;
    for (int k = 0; k < 200 * paths && found < paths; ++k) {
        // --- A camera path hitting the environment (s = 0) ---------------------------------------
        const Vec2 u = rng.next_2d();
        const int nc = camera_subpath(*scene, rng, Vec2(u.x * size.x, u.y * size.y), cfg, camera);
        if (nc < 3) continue;
        const Connection c = connect(*scene, rng, light, 0, camera, nc, false,
                                     Path::strategy_options(), nullptr, full.data());
        Path x;
        if (!c.valid || c.value.is_black() || !x.assign(*scene, full.data(), nc)) continue;
        // --- Reference strategy 0 with a specular run at the environment end ---------------------
        bool interior = false; // a non-specular vertex for x_b (not the case on L S+ E)
        for (int i = 2; i + 1 < x.n; ++i) interior |= !x.is_specular(i);
        if (!x.x[0].infinite || x.reference_strategy() != 0 || !x.is_specular(1) || !interior)
            continue;
        ++found;
        for (int t = 0; t < tries; ++t) {
            Path y;
            MutationRecord rec;
            if (mut.sample(*scene, rng, x, y, rec) && rec.l == 0) ++moves;
        }
    }
    return {moves, found};
}

/// Large steps and long chains (lambda 5; MEPT chains of 200 mutations), so that the chains
/// cross the L S S D S S E region under the sphere and a wrong camera-side factor shows.
std::string large_steps(const std::string &block) {
    std::string b = replace_once(block, "</integrator>",
                                 R"(<float name="lambda" value="5"/></integrator>)");
    if (b.find("chainLength") != std::string::npos)
        b = replace_once(b, R"(name="chainLength" value="20")", R"(name="chainLength" value="200")");
    return b;
}

/// Sample counts of an environment test: `spp` for MEPT (MEMLT: 8 spp), bdpt `ref_spp`, K seeds.
struct EnvSizes {
    int spp, ref_spp, K;
};

/// check() of MEPT (`memlt` false) or MEMLT, with large_steps when `large`, on an environment
/// scene; then the camera-side infinite-end moves on its paths. The printed fractions: moves
/// with x_c at infinity among the integrator's manifold proposals (mostly x_b adjacent to the
/// environment, L D E), and among the proposals on L S+ D S+ E paths the camera-side ones
/// (x_c = x_0, a walk through the glass).
void check_environment(SceneFn scene_fn, bool memlt, bool large, EnvSizes n, const char *what) {
    std::string block = memlt ? memlt_block(6) : mept_block(6);
    if (large) block = large_steps(block);
    check(scene_fn, block, memlt ? "mlt" : "erpt", memlt ? 8 * n.spp : n.spp, n.ref_spp, n.K,
          "generated_infinite_end", 0.05, what);
    const auto [moves, found] = camera_side_infinite_moves(scene_fn, 6, 40, 50);
    std::printf("%s: %d camera paths L S+ D .. E with reference strategy 0, "
                "%llu of %d proposals moved with x_c at infinity (camera side)\n",
                what, found, (unsigned long long)moves, 50 * found);
    EXPECT_EQ(found, 40) << what;
    EXPECT_GT(moves, uint64_t(50 * found / 20)) << what;
}

} // namespace

// The brief's view of the sphere (L S S D S S E covers little of the image): the moves in use.
TEST(MEPT, ConstantEnvironmentGlassAgreesWithBDPT) {
    check_environment(constant_glass_scene, false, false, {8, 64, 8}, "mept constant, glass");
}
TEST(MEMLT, ConstantEnvironmentGlassAgreesWithBDPT) {
    check_environment(constant_glass_scene, true, false, {8, 64, 8}, "memlt constant, glass");
}
TEST(MEPT, SkyEnvmapGlassAgreesWithBDPT) {
    check_environment(sky_glass_scene, false, false, {8, 64, 8}, "mept sky envmap, glass");
}
// The sphere from above (L S S D S S E fills the middle): the test that a wrong camera-side
// factor fails: with infinite_camera_factor replaced by 1 the worst region has z 6.1 (MEPT),
// 5.7 (MEMLT); Long: 9.4, 14.1. Dropping only its |n0.n1| is not detected here (worst z 3.1
// and 2.0; Long 2.0 and 3.3).
TEST(MEPT, ConstantEnvironmentSphereTopAgreesWithBDPT) {
    check_environment(constant_sphere_top_scene, false, true, {16, 256, 16}, "mept constant, top");
}
TEST(MEMLT, ConstantEnvironmentSphereTopAgreesWithBDPT) {
    check_environment(constant_sphere_top_scene, true, true, {16, 256, 16}, "memlt constant, top");
}
TEST(LongMEPT, ConstantEnvironmentGlassAgreesWithBDPT) {
    check_environment(constant_glass_scene, false, false, {64, 512, 16}, "long mept constant");
}
TEST(LongMEMLT, ConstantEnvironmentGlassAgreesWithBDPT) {
    check_environment(constant_glass_scene, true, false, {64, 512, 16}, "long memlt constant");
}
TEST(LongMEPT, SkyEnvmapGlassAgreesWithBDPT) {
    check_environment(sky_glass_scene, false, false, {64, 512, 16}, "long mept sky envmap");
}
TEST(LongMEPT, ConstantEnvironmentSphereTopAgreesWithBDPT) {
    check_environment(constant_sphere_top_scene, false, true, {128, 1024, 32}, "long mept top");
}
TEST(LongMEMLT, ConstantEnvironmentSphereTopAgreesWithBDPT) {
    check_environment(constant_sphere_top_scene, true, true, {128, 1024, 32}, "long memlt top");
}

TEST(LongMEPT, DirectionalCausticAgreesWithBDPT) {
    check(directional_glass_scene, mept_block(6), "erpt", 64, 512, 16, "generated_infinite_end",
          0.1, "long mept directional caustic");
}
TEST(LongMEMLT, RoughGlassSupernodeAgreesWithBDPT) {
    check(rough_glass_05_scene, memlt_block(6), "mlt", 512, 512, 16,
          "generated_supernode_glossy", 0.01, "long memlt rough glass, supernode moves");
}

// --- avgAngleChangeSurface = 0: theta_diff learned in a pilot before the chains ----------------

namespace {

std::string with_angle(const std::string &block, const std::string &angle) {
    return replace_once(block, "</integrator>",
                        R"(<float name="avgAngleChangeSurface" value=")" + angle +
                            R"("/></integrator>)");
}

} // namespace

// Proves the pilot leaves the render a fixed-kernel Metropolis-Hastings sampler: with
// avgAngleChangeSurface 0 (learned: a value other than Mitsuba's 1-degree guess, from pilot
// proposals) the image is bit-identical to the render of the same seed with that value given
// explicitly, on 1 and 2 threads; so conditional on the learned value the render is the
// unbiased fixed-theta render (the pilot's random numbers are its own), and the learned value
// does not depend on the thread count. A given value skips the pilot.
TEST(MEPT, LearnedAngleChangeIsAFixedKernel) {
    for (const std::string &block : {mept_block(6), memlt_block(6)}) {
        const std::string prefix = block.find("mept") != std::string::npos ? "erpt" : "mlt";
        const RenderResult learned = render_once(rough_glass_05_scene(block, 16, 16), 8, 5, 2);
        const double deg = stat(learned, prefix + ".manifold.avg_angle_change_surface");
        EXPECT_GT(stat(learned, prefix + ".manifold.pilot_proposals"), 1000) << prefix;
        EXPECT_GT(std::abs(deg - 1), 0.05) << prefix << ": learned " << deg;
        const RenderResult fixed = render_once(
            rough_glass_05_scene(with_angle(block, fmt::format("{:.17g}", deg)), 16, 16), 8, 5, 1);
        EXPECT_EQ(stat(fixed, prefix + ".manifold.avg_angle_change_surface"), deg);
        for (const auto &[k, v] : fixed.stats) EXPECT_NE(k, prefix + ".manifold.pilot_proposals");
        bool same = learned.image.width() == fixed.image.width();
        for (int y = 0; same && y < fixed.image.height(); ++y)
            for (int x = 0; x < fixed.image.width(); ++x)
                same &= learned.image.rgb(x, y) == fixed.image.rgb(x, y);
        EXPECT_TRUE(same) << prefix << ": learned " << deg;
        std::printf("%s: learned avgAngleChangeSurface %.4f degrees\n", prefix.c_str(), deg);
    }
}
