// The block-parallel driver shared by the sampling integrators (SamplingIntegrator::render):
// NaN, infinite and negative samples are dropped and counted; checkpoints round-trip through
// their file; a render resumed from any checkpoint equals the uninterrupted one bit for bit.

#include "speculum/core/error.h"
#include "speculum/integrator/checkpoint.h"
#include "speculum/integrator/integrator.h"
#include "speculum/sampler/sampler.h"
#include "speculum/scene/loader.h"
#include "support/paths.h"

#include <fmt/format.h>
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <fstream>
#include <limits>

using namespace speculum;
namespace fs = std::filesystem;

namespace {

std::string small_scene(int spp, const std::string &integrator = R"(<integrator type="path"/>)") {
    return fmt::format(R"(<scene version="0.6.0">
  {1}
  <sensor type="perspective"><float name="fov" value="60"/>
    <transform name="toWorld"><lookat origin="0, 0, -3" target="0, 0, 0" up="0, 1, 0"/></transform>
    <sampler type="independent"><integer name="sampleCount" value="{0}"/></sampler>
    <film type="hdrfilm"><integer name="width" value="40"/><integer name="height" value="30"/></film>
  </sensor>
  <shape type="sphere"><bsdf type="diffuse"/></shape>
  <shape type="rectangle">
    <transform name="toWorld"><rotate x="1" angle="90"/><translate y="3"/></transform>
    <emitter type="area"><rgb name="radiance" value="4, 4, 4"/></emitter></shape>
</scene>)",
                       spp, integrator);
}

/// Returns NaN, +Inf, a negative value or 1, chosen by the first sampler dimension after the
/// camera's, so about a quarter of the samples of each kind is invalid.
class FaultyIntegrator final : public SamplingIntegrator {
public:
    Spectrum Li(const Scene &, Sampler &sampler, const Ray &) const override {
        const Float u = sampler.next_1d();
        if (u < 0.25) return Spectrum(std::numeric_limits<Float>::quiet_NaN(), 0, 0);
        if (u < 0.5) return Spectrum(0, std::numeric_limits<Float>::infinity(), 0);
        if (u < 0.75) return Spectrum(0, 0, -1);
        return Spectrum(1, 1, 1);
    }
    std::string to_string() const override { return "faulty"; }
};

bool same_pixels(const Image &a, const Image &b) {
    return a.size() == b.size() && std::memcmp(a.data(), b.data(), a.size() * sizeof(float)) == 0;
}

} // namespace

TEST(SamplingDriver, InvalidSamplesAreDroppedAndCounted) {
    auto scene = load_scene_string(small_scene(16), "faulty.xml");
    FaultyIntegrator faulty;
    RenderOptions ro;
    ro.progress = false;
    const RenderResult r = faulty.render(*scene, ro);
    const uint64_t n = 40 * 30 * 16;
    EXPECT_EQ(r.samples, n);
    // Each of the three invalid kinds has probability 1/4: the count is Binomial(n, 3/4).
    const double expected = 0.75 * n, sigma = std::sqrt(n * 0.75 * 0.25);
    EXPECT_NEAR(double(r.invalid_samples), expected, 5 * sigma);
    // Dropped samples count as zero: the image stays finite and non-negative, with mean 1/4.
    EXPECT_EQ(r.image.count_nonfinite(), 0u);
    double lo = 1e30, sum = 0;
    for (size_t i = 0; i < r.image.size(); ++i) {
        lo = std::min(lo, double(r.image.data()[i]));
        sum += r.image.data()[i];
    }
    EXPECT_GE(lo, 0.0);
    EXPECT_NEAR(sum / r.image.size(), 0.25, 0.05);
}

TEST(SamplingDriver, PathTracerHasNoInvalidSamplesOnTheTestScene) {
    auto scene = load_scene_string(small_scene(16), "clean.xml");
    RenderOptions ro;
    ro.progress = false;
    const RenderResult r = scene->integrator()->render(*scene, ro);
    EXPECT_EQ(r.invalid_samples, 0u);
    EXPECT_GT(r.image.mean().average(), 0);
}

TEST(SamplingDriver, CheckpointFileRoundTrips) {
    const fs::path dir = test::temp_dir("ckpt_roundtrip");
    RenderCheckpoint c;
    c.fingerprint = "scene x; integrator path";
    c.seed = 42;
    c.samples_per_pass = 4;
    c.passes_done = 7;
    c.samples = 12345;
    c.invalid_samples = 3;
    c.seconds = 1.5;
    c.crop_offset = Vec2i(1, 2);
    c.crop_size = Vec2i(3, 2);
    for (int i = 0; i < 24; ++i) c.film.push_back(i * 0.1 + 1e-17);
    write_checkpoint(c, dir / "s.state");
    EXPECT_FALSE(fs::exists(dir / ("s.state.tmp-" + std::to_string(getpid()))));
    const RenderCheckpoint d = read_checkpoint(dir / "s.state");
    EXPECT_EQ(d.fingerprint, c.fingerprint);
    EXPECT_EQ(d.seed, 42u);
    EXPECT_EQ(d.samples_per_pass, 4u);
    EXPECT_EQ(d.passes_done, 7u);
    EXPECT_EQ(d.samples, 12345u);
    EXPECT_EQ(d.invalid_samples, 3u);
    EXPECT_EQ(d.seconds, 1.5);
    EXPECT_EQ(d.crop_offset, c.crop_offset);
    EXPECT_EQ(d.crop_size, c.crop_size);
    EXPECT_EQ(d.film, c.film);

    // Truncated, corrupted and foreign files are errors naming the file.
    std::string bytes;
    {
        std::ifstream in(dir / "s.state", std::ios::binary);
        bytes.assign(std::istreambuf_iterator<char>(in), {});
    }
    auto expect_error = [&](const std::string &content, const char *what) {
        { std::ofstream(dir / "bad.state", std::ios::binary) << content; }
        try {
            read_checkpoint(dir / "bad.state");
            ADD_FAILURE() << "no error for " << what;
        } catch (const SceneError &e) {
            EXPECT_NE(std::string(e.what()).find("bad.state"), std::string::npos) << e.what();
            EXPECT_NE(std::string(e.what()).find(what), std::string::npos) << e.what();
        }
    };
    expect_error(bytes.substr(0, 30), "corrupt");
    expect_error(bytes.substr(0, 5), "truncated");
    std::string flipped = bytes;
    flipped[100] ^= 1;
    expect_error(flipped, "checksum");
    expect_error("P6\n1 1\n255\n...", "not a Speculum checkpoint");
}

TEST(SamplingDriver, ResumeFromEveryCheckpointIsBitIdentical) {
    // 24 spp = 6 passes of 4; a checkpoint after every pass (interval ~0).
    auto scene = load_scene_string(small_scene(24), "resume.xml");
    RenderOptions ro;
    ro.progress = false;
    ro.seed = 11;
    ro.threads = 2;
    const RenderResult full = scene->integrator()->render(*scene, ro);

    std::vector<RenderCheckpoint> states;
    ro.checkpoint_interval = 1e-12;
    ro.on_checkpoint = [&](const RenderCheckpoint &c) { states.push_back(c); };
    const RenderResult again = scene->integrator()->render(*scene, ro);
    ASSERT_TRUE(same_pixels(full.image, again.image)) << "checkpoints change the render";
    ASSERT_EQ(states.size(), 5u); // after passes 1..5 (none after the last)

    for (const RenderCheckpoint &s : states) {
        SCOPED_TRACE(fmt::format("resumed after pass {}", s.passes_done));
        EXPECT_EQ(s.samples, s.passes_done * 4 * 40 * 30);
        EXPECT_EQ(s.image.count_nonfinite(), 0u);
        RenderOptions rr;
        rr.progress = false;
        rr.seed = 999; // ignored: the checkpoint's seed is used
        rr.threads = 1;
        rr.resume = &s;
        const RenderResult resumed = scene->integrator()->render(*scene, rr);
        EXPECT_EQ(resumed.samples, full.samples);
        EXPECT_TRUE(same_pixels(resumed.image, full.image));
    }
}

TEST(SamplingDriver, CancelledRenderLeavesStateAtAPassBoundary) {
    // Cancel from inside a checkpoint callback: the final state is at the last complete pass,
    // and resuming from it gives the uninterrupted image.
    auto scene = load_scene_string(small_scene(40), "cancel.xml");
    RenderOptions ro;
    ro.progress = false;
    ro.seed = 5;
    const RenderResult full = scene->integrator()->render(*scene, ro);

    std::atomic<bool> cancel{false};
    std::vector<RenderCheckpoint> states;
    ro.cancel = &cancel;
    ro.checkpoint_interval = 1e-12;
    ro.on_checkpoint = [&](const RenderCheckpoint &c) {
        states.push_back(c);
        if (c.passes_done == 3) cancel = true;
    };
    const RenderResult stopped = scene->integrator()->render(*scene, ro);
    EXPECT_TRUE(stopped.cancelled);
    ASSERT_EQ(states.size(), 4u); // periodic after passes 1, 2, 3, then the final one
    EXPECT_EQ(states.back().passes_done, 3u);
    RenderOptions rr;
    rr.progress = false;
    rr.resume = &states.back();
    EXPECT_TRUE(same_pixels(scene->integrator()->render(*scene, rr).image, full.image));
}

TEST(SamplingDriver, ResumeRejectsAStateOfAnotherFilm) {
    auto scene = load_scene_string(small_scene(8), "mismatch.xml");
    RenderCheckpoint s;
    s.samples_per_pass = 4;
    s.crop_size = Vec2i(10, 10);
    s.film.assign(400, 0.0);
    RenderOptions rr;
    rr.progress = false;
    rr.resume = &s;
    EXPECT_THROW(scene->integrator()->render(*scene, rr), SceneError);
}

namespace {

/// Radiance from the sampler alone (deterministic per sample), and a cancel request after
/// `cancel_after` samples, so that a render stops in the middle of a pass.
class CancellingIntegrator final : public SamplingIntegrator {
public:
    Spectrum Li(const Scene &, Sampler &sampler, const Ray &) const override {
        if (m_cancel && ++m_count == m_cancel_after) *m_cancel = true;
        return Spectrum(sampler.next_1d(), sampler.next_1d(), 1);
    }
    std::string to_string() const override { return "cancelling"; }
    std::atomic<bool> *m_cancel = nullptr;
    uint64_t m_cancel_after = 0;
    mutable std::atomic<uint64_t> m_count{0};
};

} // namespace

TEST(SamplingDriver, CancelInsideAPassSavesTheLastCompletePass) {
    auto scene = load_scene_string(small_scene(24), "midpass.xml");
    CancellingIntegrator integrator;
    RenderOptions ro;
    ro.progress = false;
    ro.threads = 1;
    const RenderResult full = integrator.render(*scene, ro);

    // Cancel inside the first of the two 32x32 blocks of pass 3 (0-based 2).
    std::atomic<bool> cancel{false};
    integrator.m_cancel = &cancel;
    integrator.m_cancel_after = 2 * 4 * 40 * 30 + 100;
    std::vector<RenderCheckpoint> states;
    ro.cancel = &cancel;
    ro.on_checkpoint = [&](const RenderCheckpoint &c) { states.push_back(c); };
    const RenderResult stopped = integrator.render(*scene, ro);
    EXPECT_TRUE(stopped.cancelled);
    ASSERT_EQ(states.size(), 1u); // no periodic checkpoints, one final state
    EXPECT_EQ(states[0].passes_done, 2u);
    EXPECT_EQ(states[0].samples, 2u * 4 * 40 * 30);
    // The written image holds the partial pass too (one block more than the state).
    EXPECT_GT(stopped.samples, states[0].samples);

    integrator.m_cancel = nullptr;
    RenderOptions rr;
    rr.progress = false;
    rr.resume = &states[0];
    EXPECT_TRUE(same_pixels(integrator.render(*scene, rr).image, full.image));
}
