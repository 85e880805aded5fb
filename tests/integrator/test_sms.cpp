// Specular manifold sampling as a bidirectional strategy (pathspace/sms.h): on a small caustic
// scene (an area light, large enough that bdpt and path find it often: with a tiny one their
// heavy-tailed estimates make the K-seed variance unreliable; a flat water-like interface, eta
// 1.33, over half of a diffuse floor, so the floor under it is lit through the interface and seen
// through it, L S D S E; a mirror sphere whose reflection caustic on the floor is seen directly, L
// S D E, which light tracing samples and SMS leaves to bdpt) bdpt with `sms` agrees with plain
// bdpt and with the path tracer per 4x4 region (also with smsProbability 0.5, and with smsMaxDepth
// 4) (the agreement suite's Welch t with Sidak correction over regions, K seeds each), and erpt
// and mlt seeded with it agree with bdpt. The path sampler's SMS records replay (rebuild) to the
// same value and a path that Path::assign accepts, with the vertex layout emitter, specular,
// camera subpath. The sensor end (L S E: a light seen in a mirror sphere and in water,
// glint_scene) agrees with path and bdpt, also on a crop window.

#include "speculum/integrator/integrator.h"
#include "speculum/pathspace/path.h"
#include "speculum/pathspace/path_sampler.h"
#include "speculum/pathspace/sms.h"
#include "speculum/sampler/sampler.h"
#include "speculum/scene/loader.h"
#include "speculum/scene/scene.h"
#include "support/agreement.h"

#include <cmath>
#include <utility>

#include <fmt/format.h>
#include <gtest/gtest.h>

using namespace speculum;
using namespace speculum::test;

namespace {

std::string sms_scene(const std::string &integ, int w, int h) {
    return header(integ, w, h, "", "perspective", "0, 1.2, -3.2", "0, -0.5, 0") + R"(
  <shape type="rectangle"><transform name="toWorld"><scale x="3" y="3"/><rotate x="1" angle="-90"/><translate y="-1"/></transform>
    <bsdf type="diffuse"><rgb name="reflectance" value="0.6, 0.6, 0.6"/></bsdf></shape>
  <shape type="rectangle"><transform name="toWorld"><scale x="0.8" y="1.5"/><rotate x="1" angle="-90"/><translate x="-0.7" y="-0.6"/></transform>
    <bsdf type="dielectric"><float name="intIOR" value="1.33"/><float name="extIOR" value="1"/></bsdf></shape>
  <shape type="sphere"><point name="center" x="0.6" y="-0.6" z="0.1"/><float name="radius" value="0.3"/>
    <bsdf type="conductor"><string name="material" value="none"/></bsdf></shape>
  <shape type="rectangle"><transform name="toWorld"><scale x="0.4" y="0.4"/><rotate x="1" angle="90"/><translate x="0.1" y="1.4" z="0.1"/></transform>
    <emitter type="area"><rgb name="radiance" value="8, 8, 8"/></emitter></shape>
</scene>)";
}

/// The sensor end's scene: a small area light above a flat water-like interface (eta 1.33) over
/// a diffuse floor and a mirror sphere; the camera sees the light's reflections in both
/// (L S E), and the light itself.
std::string glint_scene(const std::string &integ, int w, int h) {
    return header(integ, w, h, "", "perspective", "0, 1, -3", "0, -0.3, 0") + R"(
  <shape type="rectangle"><transform name="toWorld"><scale x="3" y="3"/><rotate x="1" angle="-90"/><translate y="-1"/></transform>
    <bsdf type="diffuse"><rgb name="reflectance" value="0.5, 0.6, 0.5"/></bsdf></shape>
  <shape type="rectangle"><transform name="toWorld"><scale x="1.5" y="1.5"/><rotate x="1" angle="-90"/><translate y="-0.5"/></transform>
    <bsdf type="dielectric"><float name="intIOR" value="1.33"/><float name="extIOR" value="1"/></bsdf></shape>
  <shape type="sphere"><point name="center" x="0.55" y="-0.15" z="0.2"/><float name="radius" value="0.3"/>
    <bsdf type="conductor"><string name="material" value="none"/></bsdf></shape>
  <shape type="rectangle"><transform name="toWorld"><scale x="0.15" y="0.15"/><lookat origin="0, 1.2, 1" target="0, -0.5, -1.1" up="0, 1, 0"/></transform>
    <emitter type="area"><rgb name="radiance" value="10, 10, 10"/></emitter></shape>
</scene>)";
}

/// glint_scene on a 2w x 2h film cropped to a w x h window off its centre (over the reflection
/// in the water).
std::string cropped_glint_scene(const std::string &integ, int w, int h) {
    return crop_film(glint_scene(integ, 2 * w, 2 * h), w / 2, h, w, h);
}

/// A camera that sees a diffuse wall (x = -2) in a mirror: the start of interior_scene and
/// ball_scene.
std::string mirror_wall(const std::string &integ, int w, int h) {
    return header(integ, w, h, "", "perspective", "0, 0, -1", "0, 0, 1") + R"(
  <shape type="rectangle"><transform name="toWorld"><scale x="1.2" y="1.2"/><lookat origin="0, 0, 1.5" target="-1, 0, 0.5" up="0, 1, 0"/></transform>
    <bsdf type="conductor"><string name="material" value="none"/></bsdf></shape>
  <shape type="rectangle"><transform name="toWorld"><scale x="1.5" y="1.5"/><lookat origin="-2, 0, 1.5" target="0, 0, 1.5" up="0, 1, 0"/></transform>
    <bsdf type="diffuse"><rgb name="reflectance" value="0.7, 0.7, 0.7"/></bsdf></shape>)";
}

/// The interior strategy's scene: the camera sees a diffuse wall in a mirror (E S D); the wall
/// sees a diffuse floor in a mirror ceiling (D S D); a light facing the ceiling lights the floor
/// through it (L S D). So L S D S D S E, which no (s, t) strategy connects, is part of the
/// wall's image; with smsMaxDepth 4 the light-end strategy leaves it to the interior one.
std::string interior_scene(const std::string &integ, int w, int h) {
    return mirror_wall(integ, w, h) + R"(
  <shape type="rectangle"><transform name="toWorld"><scale x="1.5" y="1.5"/><lookat origin="-1, 1.5, 1.5" target="-1, 0, 1.5" up="0, 0, 1"/></transform>
    <bsdf type="conductor"><string name="material" value="none"/></bsdf></shape>
  <shape type="rectangle"><transform name="toWorld"><scale x="1.5" y="1.5"/><lookat origin="-1, -1.5, 1.5" target="-1, 0, 1.5" up="0, 0, 1"/></transform>
    <bsdf type="diffuse"><rgb name="reflectance" value="0.7, 0.7, 0.7"/></bsdf></shape>
  <shape type="rectangle"><transform name="toWorld"><scale x="0.8" y="0.8"/><lookat origin="-0.8, -1.3, 1.5" target="-0.8, 0, 1.5" up="0, 0, 1"/></transform>
    <emitter type="area"><rgb name="radiance" value="10, 10, 10"/></emitter></shape>
</scene>)";
}

std::string bdpt_sms(int max_depth, double probability = 1, int sms_depth = -1) {
    return fmt::format(R"(<integrator type="bdpt"><integer name="maxDepth" value="{}"/>
      <boolean name="sms" value="true"/><float name="smsProbability" value="{}"/>
      <integer name="smsMaxDepth" value="{}"/></integrator>)",
                       max_depth, probability, sms_depth);
}

} // namespace

// Proves: bdpt + sms converges to the same image as bdpt and path (no double counting, nothing
// missing). Turning the partition off (opts.sms_partition = false: SMS paths counted twice)
// fails it.
TEST(SMS, BDPTAgreesWithBDPTAndPath) {
    const int K = 16, w = 24, h = 24, depth = 5;
    uint64_t invalid = 0;
    const RegionStats b = render_stats(sms_scene, "bdpt", depth, 48, K, w, h, 11, &invalid);
    const RegionStats p = render_stats(sms_scene, "path", depth, 96, K, w, h, 23, &invalid);
    const RegionStats s = render_stats_xml(sms_scene, bdpt_sms(depth), 32, K, w, h, 37, &invalid);
    expect_agree(b, s, K, "bdpt vs bdpt+sms");
    expect_agree(p, s, K, "path vs bdpt+sms");
    // The roulette on the strategy (smsProbability 0.5, weight 2) keeps it unbiased.
    const RegionStats r =
        render_stats_xml(sms_scene, bdpt_sms(depth, 0.5), 32, K, w, h, 41, &invalid);
    expect_agree(p, r, K, "path vs bdpt+sms (smsProbability 0.5)");
    // The partition by depth: SMS owns L S D S E (4 edges), bdpt keeps L S D S S E (the floor
    // under the water seen in the sphere) and longer.
    const RegionStats d4 =
        render_stats_xml(sms_scene, bdpt_sms(depth, 1, 4), 32, K, w, h, 43, &invalid);
    expect_agree(p, d4, K, "path vs bdpt+sms (smsMaxDepth 4)");
    EXPECT_EQ(invalid, 0u);
}

// Proves: the sensor end of SMS (L S E, a light seen in a mirror and in water) splats the
// same image as the path tracer, which finds those paths only by hitting the light, and as bdpt
// whose s = 0 strategy the partition turns off for them; on the whole film and on a crop window
// (its per-pixel estimate is scaled by the window's pixel count). Giving L S E to both SMS and
// bdpt (sms_owns false for n = 3) fails it (doubled reflections), and so does the scale of the
// whole film instead of the window's on the crop.
TEST(SMS, SensorEndAgreesWithPath) {
    const int K = 16, w = 24, h = 24;
    uint64_t invalid = 0;
    const RegionStats p = render_stats(glint_scene, "path", 2, 128, K, w, h, 51, &invalid);
    const RegionStats b = render_stats(glint_scene, "bdpt", 2, 64, K, w, h, 53, &invalid);
    const RegionStats s = render_stats_xml(glint_scene, bdpt_sms(2), 32, K, w, h, 57, &invalid);
    expect_agree(p, s, K, "path vs bdpt+sms, L S E");
    expect_agree(b, s, K, "bdpt vs bdpt+sms, L S E");
    const RegionStats pc = render_stats(cropped_glint_scene, "path", 2, 128, K, 12, 12, 61, &invalid);
    const RegionStats sc =
        render_stats_xml(cropped_glint_scene, bdpt_sms(2), 32, K, 12, 12, 67, &invalid);
    expect_agree(pc, sc, K, "path vs bdpt+sms, L S E, crop window");
    EXPECT_EQ(invalid, 0u);
}

/// A Markov chain integrator block (seeded with sms) against bdpt on sms_scene, 16x16, K seeds.
void expect_seeded_agrees(const std::string &block, int K, int spp, const char *what) {
    uint64_t invalid = 0;
    const RegionStats b = render_stats(sms_scene, "bdpt", 5, 64, K, 16, 16, 101, &invalid);
    const RegionStats e = render_stats_xml(sms_scene, block, spp, K, 16, 16, 202, &invalid);
    expect_agree(b, e, K, what);
    EXPECT_EQ(invalid, 0u);
}

// Proves: erpt seeded by the path sampler with sms agrees with bdpt.
TEST(SMS, ERPTSeededWithSMSAgreesWithBDPT) {
    expect_seeded_agrees(R"(<integrator type="erpt"><integer name="maxDepth" value="5"/>
      <integer name="luminanceSamples" value="20000"/><integer name="chainLength" value="20"/>
      <boolean name="manifoldPerturbation" value="true"/><boolean name="sms" value="true"/></integrator>)",
                         12, 16, "bdpt vs erpt+sms");
}

// Proves: mlt whose seeds (and normalisation b) come from the path sampler with sms agrees with
// bdpt.
TEST(SMS, MLTSeededWithSMSAgreesWithBDPT) {
    expect_seeded_agrees(R"(<integrator type="mlt"><integer name="maxDepth" value="5"/>
      <integer name="luminanceSamples" value="20000"/><boolean name="sms" value="true"/></integrator>)",
                         8, 64, "bdpt vs mlt+sms");
}

// Proves: SMS records exist (s = SmsStrategy), replay to the same value, and their full path
// (emitter, Dirac vertex, non-specular camera vertex ... sensor; or emitter, Dirac vertex, sensor
// at the sensor end, t = 1, landing where the record splats) is a valid Markov chain state that
// the partition assigns to SMS.
TEST(SMS, PathSamplerRecordsReplay) {
    for (SceneFn scene_fn : {sms_scene, glint_scene}) {
        const auto scene = load_scene_string(scene_fn(integrator_block("bdpt", 5), 16, 16), "s.xml");
        PathSamplerSettings st;
        st.max_depth = 5;
        st.sms = true;
        const BidirPathSampler ps(*scene, st);
        auto ws = ps.make_workspace();
        IndependentSampler sampler(1);
        std::vector<PathSampleRecord> records;
        int found = 0, sensor_end = 0;
        for (uint64_t i = 0; i < 20000 && (found < 40 || sensor_end < 20); ++i) {
            seed_sampler_start(sampler, 5, i);
            ps.sample(sampler, ws, records);
            for (const PathSampleRecord &r : records) {
                if (r.s != SmsStrategy) continue;
                ++found;
                sensor_end += r.t == 1;
                seed_sampler_start(sampler, 5, i);
                Spectrum v;
                const int n = ps.rebuild(sampler, ws, r.s, r.t, &v);
                ASSERT_EQ(n, r.t + 2);
                EXPECT_NEAR(v.luminance(), r.value.luminance(), 1e-9 * r.value.luminance());
                const PathVertex *x = ws.full.data();
                EXPECT_EQ(x[0].kind, VertexKind::Emitter);
                EXPECT_TRUE(x[1].delta);
                EXPECT_FALSE(x[2].delta);
                EXPECT_EQ(x[n - 1].kind, VertexKind::Sensor);
                EXPECT_TRUE(sms_light_end_owns(
                    n, [&](int k) { return &x[k]; }, [&](int k) { return x[k].delta; }, -1, 2));
                Path path;
                EXPECT_TRUE(path.assign(*scene, x, n));
                if (r.t == 1) {
                    EXPECT_NEAR(path.film_pos().x, r.film_pos.x, 1e-3);
                    EXPECT_NEAR(path.film_pos().y, r.film_pos.y, 1e-3);
                }
            }
        }
        EXPECT_GE(found, 40);
        if (scene_fn == glint_scene) EXPECT_GE(sensor_end, 20);
    }
}

namespace {

/// Mean and standard error of per-sample luminance sums.
struct MeanSe {
    double mean = 0, se = 0;
};
MeanSe mean_se(const std::vector<double> &x) {
    double m = 0, v = 0;
    for (double a : x) m += a;
    m /= double(x.size());
    for (double a : x) v += (a - m) * (a - m);
    return {m, std::sqrt(v / double(x.size() - 1) / double(x.size()))};
}

/// Sample i of `ps` from stream `stream`, then fn(record, full path, vertex count) for each of
/// its s = 0 records, with the record's path rebuilt.
template <class Fn>
void for_each_hit(const BidirPathSampler &ps, BidirPathSampler::Workspace &ws,
                  IndependentSampler &sampler, std::vector<PathSampleRecord> &records,
                  uint64_t stream, uint64_t i, Fn fn) {
    seed_sampler_start(sampler, stream, i);
    ps.sample(sampler, ws, records);
    for (const PathSampleRecord &r : records) {
        if (r.s != 0) continue;
        seed_sampler_start(sampler, stream, i);
        const int n = ps.rebuild(sampler, ws, 0, r.t);
        fn(r, ws.full.data(), n);
    }
}

/// Whether the full path x[0, n) belongs to the interior strategy.
bool interior_owned(const PathVertex *x, int n, int light_end_depth) {
    return sms_interior_index(
               n, [&](int i) { return &x[i]; }, [&](int i) { return x[i].delta; },
               light_end_depth, 2) >= 0;
}

/// One SMS strategy (records whose label satisfies `is_label`) against the s = 0 hits on the
/// paths it owns (`owned`), per sample over M samples of `scene`: the strategy with settings
/// `with`, the hits with `without` (the strategy off). Checks that with it on no s = 0 record
/// it owns remains, that its records replay (n vertices: `vertices(label, t)`) to the same value
/// and to a path Path::assign accepts that it owns, and that both means agree within 4.5
/// standard errors; returns the two standard errors (strategy, hits). `restrict_strategy`:
/// count only the strategy's records on paths `owned` selects (each is rebuilt), for a strategy
/// that also samples other paths.
template <class LabelFn, class OwnedFn, class VerticesFn>
std::pair<double, double> expect_agrees_with_hits(const Scene &scene,
                                                  const PathSamplerSettings &with_settings,
                                                  const PathSamplerSettings &without_settings,
                                                  LabelFn is_label, OwnedFn owned,
                                                  VerticesFn vertices, uint64_t M,
                                                  bool restrict_strategy = false) {
    const BidirPathSampler with(scene, with_settings), without(scene, without_settings);
    auto ws = with.make_workspace();
    IndependentSampler sampler(1);
    std::vector<PathSampleRecord> records;
    std::vector<double> strategy(M, 0), hits(M, 0);
    int replayed = 0;
    for (uint64_t i = 0; i < M; ++i) {
        seed_sampler_start(sampler, 7, i);
        with.sample(sampler, ws, records);
        for (const PathSampleRecord &r : records) {
            if (r.s == 0) {
                seed_sampler_start(sampler, 7, i);
                const int n = with.rebuild(sampler, ws, 0, r.t);
                EXPECT_EQ(n, r.t);
                EXPECT_FALSE(owned(ws.full.data(), n)) << "sample " << i;
                continue;
            }
            if (!is_label(r.s)) continue;
            if (restrict_strategy) {
                // Only the strategy's records on the paths `owned` selects
                seed_sampler_start(sampler, 7, i);
                const int n = with.rebuild(sampler, ws, r.s, r.t);
                if (owned(ws.full.data(), n)) strategy[i] += r.value.luminance();
                continue;
            }
            strategy[i] += r.value.luminance();
            if (replayed >= 50) continue;
            ++replayed;
            seed_sampler_start(sampler, 7, i);
            Spectrum v;
            const int n = with.rebuild(sampler, ws, r.s, r.t, &v);
            EXPECT_EQ(n, vertices(r.s, r.t));
            EXPECT_NEAR(v.luminance(), r.value.luminance(), 1e-9 * r.value.luminance());
            const PathVertex *x = ws.full.data();
            EXPECT_EQ(x[0].kind, VertexKind::Emitter);
            EXPECT_EQ(x[n - 1].kind, VertexKind::Sensor);
            EXPECT_TRUE(owned(x, n));
            Path path;
            EXPECT_TRUE(path.assign(scene, x, n));
        }
        for_each_hit(without, ws, sampler, records, 7, i,
                     [&](const PathSampleRecord &r, const PathVertex *x, int n) {
                         if (owned(x, n)) hits[i] += r.value.luminance();
                     });
    }
    if (!restrict_strategy) EXPECT_GE(replayed, 50);
    const MeanSe a = mean_se(strategy), b = mean_se(hits);
    const double z = std::abs(a.mean - b.mean) / std::hypot(a.se, b.se);
    EXPECT_LT(z, 4.5) << "strategy " << a.mean << " +- " << a.se << ", s = 0 " << b.mean
                      << " +- " << b.se;
    EXPECT_GT(b.mean, 0);
    return {a.se, b.se};
}

} // namespace

// Proves: the interior strategy (D S D connections) estimates the same energy as the only
// (s, t) strategy that samples its paths without it, s = 0 (hitting the light after
// L S D S D S E), per sample (means over M samples agree within 4.5 standard errors); no s = 0
// record it owns remains with it on (no double counting); its records replay to the same value
// and to a path that Path::assign accepts, that the partition gives to it. Dropping the
// 1 / |cos y| of its value fails the first part (z 6.2); dropping its ownership in connect()
// fails the second.
TEST(SMS, InteriorAgreesWithHits) {
    const auto scene =
        load_scene_string(interior_scene(integrator_block("bdpt", 6), 16, 16), "i.xml");
    PathSamplerSettings st;
    st.max_depth = 6;
    st.sms = true;
    st.sms_max_depth = 4;
    PathSamplerSettings off = st;
    off.sms_interior = false;
    const auto [se_strategy, se_hits] = expect_agrees_with_hits(
        *scene, st, off, [](int label) { return is_sms_interior_label(label); },
        [](const PathVertex *x, int n) { return interior_owned(x, n, 4); },
        [](int label, int t) { return sms_interior_light_vertices(label) + t + 1; }, 600000);
    EXPECT_LT(se_strategy, se_hits) << "the interior strategy should have the lower variance";
}

namespace {

/// The two-vertex chains' scene: the camera sees a diffuse wall in a mirror (E S D); a glass
/// ball between a small light and the wall casts its caustic on the wall (L S S D). So
/// L S S D S E, which no (s, t) strategy connects, is part of the wall's image.
std::string ball_scene(const std::string &integ, int w, int h) {
    return mirror_wall(integ, w, h) + R"(
  <shape type="sphere"><point name="center" x="-1.1" y="0.4" z="1.5"/><float name="radius" value="0.3"/>
    <bsdf type="dielectric"><float name="intIOR" value="1.5"/><float name="extIOR" value="1"/></bsdf></shape>
  <shape type="rectangle"><transform name="toWorld"><scale x="0.3" y="0.3"/><lookat origin="-0.3, 0.9, 1.5" target="-2, -0.2, 1.5" up="0, 1, 0"/></transform>
    <emitter type="area"><rgb name="radiance" value="10, 10, 10"/></emitter></shape>
</scene>)";
}

} // namespace

namespace {

/// The light-end paths of ball_scene with two specular vertices that SMS owns by its pattern
/// (sms_light_end_owns), split by the density ratio: `taken` (sms_light_end_takes with
/// `hit_ratio`) or, when false, the ones it leaves to the hit.
bool ball_chain(const Scene &scene, const PathVertex *x, int n, Float hit_ratio, bool taken) {
    auto vertex = [&](int i) { return &x[i]; };
    auto dirac = [&](int i) { return x[i].delta; };
    if (sms_light_end_pattern(n, vertex, dirac) != 2 ||
        !sms_light_end_owns(n, vertex, dirac, -1, 2))
        return false;
    return sms_light_end_takes(scene, n, vertex, dirac, -1, 2, hit_ratio) == taken;
}

/// The path sampler at `max_depth` with the light-end SMS strategy (`sms`; chains of up to
/// `max_specular` vertices, density-ratio threshold `hit_ratio`), the interior one off.
PathSamplerSettings light_end_settings(int max_depth, bool sms, Float hit_ratio,
                                       int max_specular) {
    PathSamplerSettings st;
    st.max_depth = max_depth;
    st.sms = sms;
    st.sms_interior = false;
    st.sms_hit_ratio = hit_ratio;
    st.sms_max_specular = max_specular;
    return st;
}

/// The path sampler on ball_scene with the two-vertex chains (`k2`) or without them.
PathSamplerSettings ball_settings(Float hit_ratio, bool k2) {
    return light_end_settings(5, true, hit_ratio, k2 ? 2 : 1);
}

} // namespace

// Proves: SMS chains with two specular vertices (smsMaxSpecular 2: light -> glass ball, in
// and out -> wall -> mirror -> camera) estimate the same energy as the s = 0 hits they
// replace, without double counting, and replay, as InteriorAgreesWithHits; with the default
// smsHitRatio the paths SMS takes are those whose density ratio is at most it, and the s = 0
// hits keep the others (7 in 10^4 samples find one). Dropping the second vertex's Dirac
// weight fails it (z 11.4); so does leaving k = 2 paths to the (s, t) strategies too
// (StrategyOptions::sms_max_specular 1: the double-count check); ignoring the ratio in SMS fails
// the ownership of its records (and z 9.6: the paths it leaves hold 37 % of the k = 2 energy),
// ignoring it in connect() leaves no hit on them.
TEST(SMS, TwoVertexChainsAgreeWithHits) {
    const auto scene = load_scene_string(ball_scene(integrator_block("bdpt", 5), 16, 16), "b.xml");
    ASSERT_EQ(PathSamplerSettings().sms_hit_ratio, DefaultSmsHitRatio);
    const PathSamplerSettings st = ball_settings(DefaultSmsHitRatio, true),
                              off = ball_settings(DefaultSmsHitRatio, false);
    const Scene &sc = *scene;
    expect_agrees_with_hits(
        sc, st, off, [](int label) { return label == sms_light_end_label(2); },
        [&](const PathVertex *x, int n) { return ball_chain(sc, x, n, st.sms_hit_ratio, true); },
        [](int, int t) { return t + 3; }, 400000);

    // The hits SMS leaves (with it on)
    const BidirPathSampler with(sc, st);
    auto ws = with.make_workspace();
    IndependentSampler sampler(1);
    std::vector<PathSampleRecord> records;
    const uint64_t M = 100000;
    int left = 0;
    for (uint64_t i = 0; i < M; ++i)
        for_each_hit(with, ws, sampler, records, 8, i,
                     [&](const PathSampleRecord &, const PathVertex *x, int n) {
                         left += ball_chain(sc, x, n, st.sms_hit_ratio, false);
                     });
    EXPECT_GE(left, 20) << "too few hits on the paths SMS leaves";
}

// Proves: on the paths SMS leaves to the hits (density ratio above smsHitRatio), SMS that takes
// them all (smsHitRatio 0) estimates the same energy as the hits: the split gives each path to
// one unbiased strategy. (This light is large, 0.36 m^2, and the two standard errors are
// about equal here; the split's gain is in the heavy tail of small lights: bench/README.md.)
TEST(SMS, HitRatioSplitAgreesWithSMS) {
    const auto scene = load_scene_string(ball_scene(integrator_block("bdpt", 5), 16, 16), "b.xml");
    const PathSamplerSettings st = ball_settings(0, true), off = ball_settings(0, false);
    const Scene &sc = *scene;
    expect_agrees_with_hits(
        sc, st, off, [](int label) { return label == sms_light_end_label(2); },
        [&](const PathVertex *x, int n) {
            return ball_chain(sc, x, n, DefaultSmsHitRatio, false);
        },
        [](int, int t) { return t + 3; }, 400000, true);
}

namespace {

/// The path sampler on two_glint_scene's paths of at most 2 edges, with SMS (its sensor end)
/// and density-ratio threshold `hit_ratio`, or without SMS.
PathSamplerSettings glint_settings(bool sms, Float hit_ratio) {
    return light_end_settings(2, sms, hit_ratio, 2);
}

/// Whether the full path x[0, n) is an L S E path SMS owns by its pattern whose density ratio
/// is above (`above`) or at most DefaultSmsHitRatio.
bool glint_path(const Scene &scene, const PathVertex *x, int n, bool above) {
    auto vertex = [&](int i) { return &x[i]; };
    auto dirac = [&](int i) { return x[i].delta; };
    if (n != 3 || !sms_light_end_owns(n, vertex, dirac, -1, 2)) return false;
    return sms_light_end_takes(scene, n, vertex, dirac, -1, 2, DefaultSmsHitRatio) != above;
}

} // namespace

// Proves: at the sensor end (L S E) SMS takes the light images whose density ratio (a camera
// ray's density of the emitter point given the pixel over SMS's) is at most smsHitRatio, and the
// s = 0 hits keep the others: SMS's records are exactly the first kind and agree in energy with
// the hits on them; hits remain on the second kind (the large light's image, which the camera
// rays cover), and there SMS taking them all (smsHitRatio 0) agrees with the hits too. Ignoring
// the ratio in connect_sensor fails the ownership of its records; ignoring it in connect()
// leaves no hit on the large light's image.
TEST(SMS, SensorEndLeavesCoveredLightImagesToHits) {
    const auto scene =
        load_scene_string(two_glint_scene(integrator_block("bdpt", 2), 16, 16), "g.xml");
    const Scene &sc = *scene;
    const PathSamplerSettings st = glint_settings(true, DefaultSmsHitRatio),
                              off = glint_settings(false, DefaultSmsHitRatio);
    auto sensor_end = [](int label) { return label == SmsStrategy; };
    auto vertices = [](int, int t) { return t + 2; };
    expect_agrees_with_hits(
        sc, st, off, sensor_end,
        [&](const PathVertex *x, int n) { return glint_path(sc, x, n, false); }, vertices,
        200000);

    // The hits SMS leaves (with it on)
    const BidirPathSampler with(sc, st);
    auto ws = with.make_workspace();
    IndependentSampler sampler(1);
    std::vector<PathSampleRecord> records;
    int left = 0;
    for (uint64_t i = 0; i < 50000; ++i)
        for_each_hit(with, ws, sampler, records, 8, i,
                     [&](const PathSampleRecord &, const PathVertex *x, int n) {
                         left += glint_path(sc, x, n, true);
                     });
    EXPECT_GE(left, 50) << "too few hits on the light images SMS leaves";

    // SMS on them (smsHitRatio 0) against the hits
    expect_agrees_with_hits(
        sc, glint_settings(true, 0), off, sensor_end,
        [&](const PathVertex *x, int n) { return glint_path(sc, x, n, true); }, vertices,
        200000, true);
}
