// Manifold exploration with endpoint variants (mutation/manifold.h, MANIFOLD.md Sec. 5 item
// 13), image level: MEPT (erpt with the manifold perturbation only) and MEMLT (mlt with the
// manifold perturbation and the bidirectional mutation) against bdpt per 4x4 region (the
// agreement suite's Welch t-test with Sidak correction over regions, K seeds each) on
// (a) a directional light through a glass sphere onto a diffuse plane: caustics L S S D E whose
//     light end is a pinned direction, and
// (b) an area light over a rough glass sphere (alpha 0.05: its vertices are treated as specular
//     with probability 1 - P_ns ~ 0.94), so the emitter supernode moves are followed by offset
//     manifolds through the sphere;
// and the moves in question are used (the integrators' counters).

#include "speculum/integrator/integrator.h"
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
TEST(MEPT, RoughGlassSupernodeAgreesWithBDPT) {
    check(rough_glass_05_scene, mept_block(6), "erpt", 8, 64, 8, "generated_supernode_glossy",
          0.01, "mept rough glass (alpha 0.05), supernode moves");
}
TEST(MEMLT, RoughGlassSupernodeAgreesWithBDPT) {
    check(rough_glass_05_scene, memlt_block(6), "mlt", 64, 64, 8, "generated_supernode_glossy",
          0.01, "memlt rough glass (alpha 0.05), supernode moves");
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
