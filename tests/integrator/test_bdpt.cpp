// ptracer and bdpt: bit-exact reproducibility for a fixed seed across thread counts (splats
// included), time budgets and cancellation, parameter errors, strategy images, and
// checkpoint/resume (bit-identical to the uninterrupted render).

#include "speculum/core/error.h"
#include "speculum/integrator/integrator.h"
#include "speculum/scene/loader.h"
#include "speculum/scene/scene.h"
#include "support/agreement.h"

#include <fmt/format.h>
#include <gtest/gtest.h>

#include <atomic>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <unistd.h>

using namespace speculum;

namespace {

std::string scene_xml(const std::string &integrator) {
    return fmt::format(R"(<scene version="0.6.0">
  {}
  <sensor type="perspective"><float name="fov" value="45"/>
    <transform name="toWorld"><lookat origin="0, 0, -3.4" target="0, 0, 0" up="0, 1, 0"/></transform>
    <sampler type="independent"><integer name="sampleCount" value="4"/></sampler>
    <film type="hdrfilm"><integer name="width" value="40"/><integer name="height" value="36"/>
      <rfilter type="tent"/></film>
  </sensor>
  <shape type="rectangle"><transform name="toWorld"><rotate x="1" angle="-90"/><translate y="-1"/></transform>
    <bsdf type="diffuse"/></shape>
  <shape type="rectangle"><transform name="toWorld"><rotate y="1" angle="180"/><translate z="1"/></transform>
    <bsdf type="diffuse"/></shape>
  <shape type="sphere"><point name="center" x="0" y="-0.5" z="0"/><float name="radius" value="0.5"/>
    <bsdf type="dielectric"/></shape>
  <shape type="rectangle"><transform name="toWorld"><scale x="0.3" y="0.3"/><rotate x="1" angle="90"/><translate y="0.9"/></transform>
    <emitter type="area"><rgb name="radiance" value="10, 10, 10"/></emitter></shape>
  <emitter type="point"><point name="position" x="0.5" y="0.5" z="-0.5"/><rgb name="intensity" value="1, 1, 1"/></emitter>
</scene>)",
                       integrator);
}

RenderResult render(const std::string &integ, int threads, RenderOptions opts = {}) {
    auto scene = load_scene_string(scene_xml(integ), "bdpt.xml");
    opts.threads = threads;
    opts.progress = false;
    if (!opts.seed) opts.seed = 17;
    return scene->integrator()->render(*scene, opts);
}

bool bit_equal(const Image &a, const Image &b) {
    if (a.width() != b.width() || a.height() != b.height()) return false;
    for (int y = 0; y < a.height(); ++y)
        for (int x = 0; x < a.width(); ++x) {
            const Spectrum p = a.rgb(x, y), q = b.rgb(x, y);
            if (std::memcmp(&p, &q, sizeof(Spectrum)) != 0) return false;
        }
    return true;
}

const char *bdpt = R"(<integrator type="bdpt"><integer name="maxDepth" value="6"/></integrator>)";
const char *ptracer =
    R"(<integrator type="ptracer"><integer name="maxDepth" value="6"/></integrator>)";

std::string bdpt_depth(int depth) {
    return fmt::format(
        R"(<integrator type="bdpt"><integer name="maxDepth" value="{}"/></integrator>)", depth);
}

} // namespace

TEST(BDPTDeterminism, SameSeedSameImageForAnyThreadCount) {
    for (const char *integ : {bdpt, ptracer}) {
        const RenderResult a = render(integ, 1), b = render(integ, 2), c = render(integ, 2);
        EXPECT_TRUE(bit_equal(a.image, b.image)) << integ;
        EXPECT_TRUE(bit_equal(b.image, c.image)) << integ;
        EXPECT_EQ(a.invalid_samples, 0u);
        RenderOptions other;
        other.seed = 18;
        EXPECT_FALSE(bit_equal(a.image, render(integ, 2, other).image)) << integ;
    }
}

TEST(BDPTDriver, TimeBudgetAndCancellation) {
    RenderOptions opts;
    opts.time_limit = 0.3;
    const RenderResult r = render(bdpt, 2, opts);
    EXPECT_TRUE(r.time_limited);
    EXPECT_GT(r.samples, 0u);
    double sum = 0;
    for (int y = 0; y < r.image.height(); ++y)
        for (int x = 0; x < r.image.width(); ++x) sum += r.image.rgb(x, y).average();
    EXPECT_TRUE(std::isfinite(sum));
    EXPECT_GT(sum, 0);

    std::atomic<bool> cancel{true};
    RenderOptions c;
    c.cancel = &cancel;
    c.spp = 64;
    const RenderResult rc = render(ptracer, 2, c);
    EXPECT_TRUE(rc.cancelled);
    EXPECT_EQ(rc.samples, 0u);
}

TEST(BDPTParameters, BadValuesNameTheParameter) {
    for (const char *bad :
         {R"(<integrator type="bdpt"><integer name="maxDepth" value="0"/></integrator>)",
          R"(<integrator type="bdpt"><integer name="rrDepth" value="-2"/></integrator>)",
          R"(<integrator type="ptracer"><integer name="maxDepth" value="-5"/></integrator>)"}) {
        try {
            load_scene_string(scene_xml(bad), "bad.xml");
            ADD_FAILURE() << "accepted " << bad;
        } catch (const SceneError &e) {
            const std::string what = e.what();
            EXPECT_TRUE(what.find("Depth") != std::string::npos) << what;
        }
    }
}

// visualizeStrategies: one image per (s, t) of every depth up to maxDepth, named s<S>_t<T>, and
// the strategy images sum to the main image (camera estimates and splats alike). The scene has
// glass (only some strategies), a point light (no s = 0) and an area light, lit by all.
TEST(BDPTStrategyImages, SumToTheMainImage) {
    const int depth = 4;
    const std::string integ =
        fmt::format(R"(<integrator type="bdpt"><integer name="maxDepth" value="{}"/>
      <boolean name="visualizeStrategies" value="true"/></integrator>)",
                    depth);
    RenderOptions opts;
    opts.spp = 4;
    const RenderResult r = render(integ, 2, opts);
    ASSERT_EQ(int(r.aux_images.size()), depth * (depth + 3) / 2);
    EXPECT_EQ(r.aux_images.front().first, "s0_t2");
    EXPECT_EQ(r.aux_images.back().first, fmt::format("s{}_t1", depth));
    double main_sum = 0, max_rel = 0;
    std::vector<double> layer_sum(r.aux_images.size());
    for (int y = 0; y < r.image.height(); ++y)
        for (int x = 0; x < r.image.width(); ++x) {
            Spectrum sum;
            for (size_t i = 0; i < r.aux_images.size(); ++i) {
                const Spectrum v = r.aux_images[i].second.rgb(x, y);
                sum += v;
                layer_sum[i] += v.average();
            }
            const Spectrum m = r.image.rgb(x, y);
            main_sum += m.average();
            for (int c = 0; c < 3; ++c)
                max_rel = std::max(max_rel, std::abs(double(sum[c]) - m[c]) /
                                                std::max(1e-6, std::abs(double(m[c]))));
        }
    EXPECT_LT(max_rel, 1e-4);
    EXPECT_GT(main_sum, 0);
    // Several strategies contribute (not everything in one image), camera-side and splats.
    int nonzero = 0;
    for (size_t i = 0; i < layer_sum.size(); ++i) nonzero += layer_sum[i] > 1e-3 * main_sum;
    EXPECT_GE(nonzero, 6);
    EXPECT_GT(layer_sum.back(), 0);  // s = depth, t = 1: a light path splatted
    EXPECT_GT(layer_sum.front(), 0); // s = 0, t = 2: the camera sees the area light
    // Without the option there are no strategy images, and the main image is the same.
    const RenderResult plain = render(bdpt_depth(depth), 2, opts);
    EXPECT_TRUE(plain.aux_images.empty());
    EXPECT_TRUE(bit_equal(plain.image, r.image));
}

// --- Checkpoints and resume of the splatting integrators ------------------------------------
// The state holds the camera-sample film and the splat buffer: a render resumed from any
// checkpoint (or from the state a cancelled render left) equals the uninterrupted one bit for
// bit, for bdpt (both images) and ptracer (splats only).

TEST(SplatResume, FromEveryCheckpointIsBitIdentical) {
    for (const char *integ : {bdpt, ptracer}) {
        SCOPED_TRACE(integ);
        RenderOptions ro;
        ro.spp = 20; // 5 passes of 4
        const RenderResult full = render(integ, 2, ro);
        ASSERT_GT(full.image.mean().average(), 0);

        std::vector<RenderCheckpoint> states;
        ro.checkpoint_interval = 1e-12;
        ro.on_checkpoint = [&](const RenderCheckpoint &c) { states.push_back(c); };
        const RenderResult again = render(integ, 2, ro);
        ASSERT_TRUE(bit_equal(full.image, again.image)) << "checkpoints change the render";
        ASSERT_EQ(states.size(), 4u); // after passes 1..4 (none after the last)

        for (const RenderCheckpoint &s : states) {
            SCOPED_TRACE(fmt::format("resumed after pass {}", s.passes_done));
            EXPECT_EQ(s.samples, s.passes_done * 4 * 40 * 36);
            ASSERT_EQ(s.splats.size(), 3u * 40 * 36);
            double splat_sum = 0;
            for (double v : s.splats) splat_sum += v;
            EXPECT_GT(splat_sum, 0) << "the light image is part of the state";
            EXPECT_EQ(s.image.count_nonfinite(), 0u);
            EXPECT_GT(s.image.mean().average(), 0);
            RenderOptions rr;
            rr.spp = 20;
            rr.seed = 999; // ignored: the checkpoint's seed is used
            rr.resume = &s;
            const RenderResult resumed = render(integ, 1, rr);
            EXPECT_EQ(resumed.samples, full.samples);
            EXPECT_TRUE(bit_equal(resumed.image, full.image));
        }
        // A state without the splat buffer (the path tracer's) is refused.
        RenderCheckpoint no_splats = states.front();
        no_splats.splats.clear();
        RenderOptions rr;
        rr.spp = 20;
        rr.resume = &no_splats;
        EXPECT_THROW(render(integ, 1, rr), SceneError);
    }
}

TEST(SplatResume, CancelledRenderLeavesStateAtAPassBoundary) {
    for (const char *integ : {bdpt, ptracer}) {
        SCOPED_TRACE(integ);
        RenderOptions ro;
        ro.spp = 24;
        ro.seed = 5;
        const RenderResult full = render(integ, 2, ro);

        std::atomic<bool> cancel{false};
        std::vector<RenderCheckpoint> states;
        ro.cancel = &cancel;
        ro.checkpoint_interval = 1e-12;
        ro.on_checkpoint = [&](const RenderCheckpoint &c) {
            states.push_back(c);
            if (c.passes_done == 3) cancel = true;
        };
        const RenderResult stopped = render(integ, 2, ro);
        EXPECT_TRUE(stopped.cancelled);
        ASSERT_EQ(states.size(), 4u); // periodic after passes 1, 2, 3, then the final one
        EXPECT_EQ(states.back().passes_done, 3u);
        EXPECT_TRUE(bit_equal(states.back().image, stopped.image));

        // Through the state file, as the command line resumes.
        const auto path = std::filesystem::temp_directory_path() /
                          fmt::format("speculum_splat_resume_{}.state", ::getpid());
        write_checkpoint(states.back(), path);
        const RenderCheckpoint read = read_checkpoint(path);
        std::filesystem::remove(path);
        EXPECT_EQ(read.splats, states.back().splats);
        RenderOptions rr;
        rr.spp = 24;
        rr.resume = &read;
        EXPECT_TRUE(bit_equal(render(integ, 2, rr).image, full.image));
    }
}

TEST(SplatResume, StrategyImagesDoNotResume) {
    const std::string integ = R"(<integrator type="bdpt"><integer name="maxDepth" value="3"/>
      <boolean name="visualizeStrategies" value="true"/></integrator>)";
    auto scene = load_scene_string(scene_xml(integ), "layers.xml");
    EXPECT_FALSE(scene->integrator()->supports_resume());
    auto plain = load_scene_string(scene_xml(bdpt), "plain.xml");
    EXPECT_TRUE(plain->integrator()->supports_resume());
}

// --- ptracer and the environment seen directly ------------------------------------------------
// Light tracing reaches the environment the camera sees through the s = 1, t = 1 connection of
// the emitter at infinity to a lens point (StrategyOptions::infinite_light_image), as Mitsuba
// 0.6's ptracer does through its bounding-sphere emission: ptracer agrees with path per region
// on scenes where the environment fills part of the view (pinhole and thin lens), and the
// sky-only region is not black. No smooth (delta) surfaces: their mirror images of the
// environment are out of light tracing's reach by construction.

namespace {

const char *constant_emitter =
    R"(<emitter type="constant"><rgb name="radiance" value="1.5, 1.2, 1"/></emitter>)";

std::string constant_visible(const std::string &integ, int w, int h) {
    return test::outdoor_scene(integ, w, h, constant_emitter, false);
}

std::string envmap_visible(const std::string &integ, int w, int h) {
    static const std::string file = test::write_envmap();
    return test::outdoor_scene(
        integ, w, h,
        fmt::format(R"(<emitter type="envmap"><string name="filename" value="{}"/>
    <transform name="toWorld"><rotate y="1" angle="30"/></transform></emitter>)",
                    file),
        false);
}

/// A thin lens looking at a sphere against the constant environment (most of the view is sky).
std::string constant_thinlens(const std::string &integ, int w, int h) {
    return test::header(
               integ, w, h,
               R"(<float name="apertureRadius" value="0.2"/><float name="focusDistance" value="3"/>)",
               "thinlens") +
           R"(
  <shape type="sphere"><point name="center" x="0.2" y="-0.2" z="0.3"/><float name="radius" value="0.6"/>
    <bsdf type="roughplastic"><float name="alpha" value="0.2"/><rgb name="diffuseReflectance" value="0.7, 0.4, 0.3"/></bsdf></shape>
  )" + std::string(constant_emitter) +
           "\n</scene>";
}

void check_ptracer_against_path(test::SceneFn fn, uint64_t seed, int spp, int K) {
    uint64_t invalid = 0;
    const test::RegionStats p = test::render_stats(fn, "path", 5, spp, K, 32, 32, seed, &invalid);
    const test::RegionStats l =
        test::render_stats(fn, "ptracer", 5, spp, K, 32, 32, seed + 101, &invalid);
    test::expect_agree(p, l, K, "path vs ptracer");
    EXPECT_EQ(invalid, 0u);
    // The top-left region is sky in these views (without the strategy ptracer leaves it black,
    // which the region test above catches too).
    EXPECT_GT(p.mean[0], 0.1);
    EXPECT_GT(l.mean[0], 0);
}

} // namespace

TEST(PTracerEnvironment, ConstantSeenDirectlyAgreesWithPath) {
    check_ptracer_against_path(constant_visible, 31000, 8, 16);
}
TEST(PTracerEnvironment, EnvmapSeenDirectlyAgreesWithPath) {
    check_ptracer_against_path(envmap_visible, 32000, 8, 16);
}
TEST(PTracerEnvironment, ThinLensSeenDirectlyAgreesWithPath) {
    check_ptracer_against_path(constant_thinlens, 33000, 8, 16);
}
TEST(LongPTracerEnvironment, ConstantAndEnvmapSeenDirectly) {
    check_ptracer_against_path(constant_visible, 34000, 64, 32);
    check_ptracer_against_path(envmap_visible, 35000, 64, 32);
    check_ptracer_against_path(constant_thinlens, 36000, 64, 32);
}

TEST(SplatResume, CheckpointFileVersion1IsStillRead) {
    // A version-1 file (before the splat buffer): the same fields, no splats, FNV-1a 64 checksum.
    std::string bytes("SPECKPT\n", 8);
    auto put = [&](const auto &v) { bytes.append(reinterpret_cast<const char *>(&v), sizeof(v)); };
    put(uint32_t(1));
    put(uint64_t(9));  // seed
    put(uint64_t(4));  // samples per pass
    put(uint64_t(2));  // passes done
    put(uint64_t(64)); // samples
    put(uint64_t(0));  // invalid samples
    put(double(0.25)); // seconds
    put(int32_t(0));
    put(int32_t(0));
    put(int32_t(2));
    put(int32_t(2));
    const std::string fp = "scene v1";
    put(uint64_t(fp.size()));
    bytes += fp;
    put(uint64_t(16));
    for (int i = 0; i < 16; ++i) put(double(i));
    uint64_t h = 0xcbf29ce484222325ull;
    for (unsigned char c : bytes) h = (h ^ c) * 0x100000001b3ull;
    put(h);
    const auto path = std::filesystem::temp_directory_path() /
                      fmt::format("speculum_ckpt_v1_{}.state", ::getpid());
    {
        FILE *f = std::fopen(path.c_str(), "wb");
        ASSERT_TRUE(f);
        std::fwrite(bytes.data(), 1, bytes.size(), f);
        std::fclose(f);
    }
    const RenderCheckpoint c = read_checkpoint(path);
    EXPECT_EQ(c.seed, 9u);
    EXPECT_EQ(c.passes_done, 2u);
    EXPECT_EQ(c.fingerprint, fp);
    EXPECT_EQ(c.film.size(), 16u);
    EXPECT_TRUE(c.splats.empty());
    // Written again, it is a version-2 file with its splats.
    RenderCheckpoint d = c;
    d.splats.assign(12, 0.5);
    write_checkpoint(d, path);
    EXPECT_EQ(read_checkpoint(path).splats, d.splats);
    // A splat buffer of the wrong size is a corrupt file.
    d.splats.assign(5, 0.5);
    write_checkpoint(d, path);
    EXPECT_THROW(read_checkpoint(path), SceneError);
    std::filesystem::remove(path);
}
