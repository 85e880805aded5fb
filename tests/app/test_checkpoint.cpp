// `speculum render --checkpoint / --resume` through the real binary: a render killed (SIGKILL)
// after a checkpoint leaves a valid image and a state from which --resume finishes the render
// with the uninterrupted image bit for bit (checkpoints lie at pass boundaries and the sampler
// is seeded per pixel and sample); a resumed render also agrees in expectation with an
// independent render; SIGTERM in the middle of a pass saves the last complete pass; the same for
// the splatting integrators (bdpt, ptracer), whose state includes the light image. Also: the
// shipped scenes render without invalid (NaN/Inf/negative) samples.

#include "speculum/image/image.h"
#include "support/paths.h"
#include "support/process.h"

#include <gtest/gtest.h>

#include <cmath>
#include <csignal>
#include <cstring>
#include <fstream>
#include <sys/wait.h>
#include <thread>
#include <unistd.h>

namespace fs = std::filesystem;
using namespace speculum;

namespace {

fs::path binary() { return test::binary_dir() / "src" / "speculum"; }

const char *scene_xml = R"(<scene version="0.6.0">
  <sensor type="perspective"><float name="fov" value="60"/>
    <transform name="toWorld"><lookat origin="0, 0, -3" target="0, 0, 0" up="0, 1, 0"/></transform>
    <sampler type="independent"><integer name="sampleCount" value="4"/></sampler>
    <film type="hdrfilm"><integer name="width" value="32"/><integer name="height" value="24"/>
      <rfilter type="box"/></film>
  </sensor>
  <shape type="sphere"><bsdf type="diffuse"/></shape>
  <shape type="rectangle">
    <transform name="toWorld"><rotate x="1" angle="90"/><translate y="3"/></transform>
    <emitter type="area"><rgb name="radiance" value="4, 4, 4"/></emitter></shape>
</scene>)";

/// The test scene, with `integrator` (an <integrator> element) inserted when given.
fs::path write_scene(const fs::path &dir, const std::string &integrator = {}) {
    std::string xml = scene_xml;
    if (!integrator.empty()) xml.insert(xml.find('\n') + 1, "  " + integrator + "\n");
    std::ofstream(dir / "s.xml") << xml;
    return dir / "s.xml";
}

std::vector<std::string> render_args(const fs::path &scene, const fs::path &out,
                                     const std::string &spp, const std::string &seed,
                                     std::vector<std::string> extra = {}) {
    std::vector<std::string> a{"render", scene.string(), "-q", "--spp", spp, "--seed", seed,
                               "--threads", "2", "-o", out.string()};
    a.insert(a.end(), extra.begin(), extra.end());
    return a;
}

bool same_pixels(const Image &a, const Image &b) {
    return a.size() == b.size() && std::memcmp(a.data(), b.data(), a.size() * sizeof(float)) == 0;
}

/// Starts a render with checkpoints every ~6 ms and waits (polling, up to a minute) until its
/// state file exists, then sends `sig`. Returns the wait status.
int interrupt_after_checkpoint(const fs::path &scene, const fs::path &out, int sig,
                               const std::string &spp) {
    const fs::path state = out.string() + ".state";
    const pid_t pid =
        test::start_process(binary(), render_args(scene, out, spp, "3", {"--checkpoint", "0.0001"}),
                            out.string() + ".log");
    const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(60);
    int st = 0;
    while (!fs::exists(state) && std::chrono::steady_clock::now() < deadline) {
        if (waitpid(pid, &st, WNOHANG) == pid) return st; // ended before any checkpoint
        std::this_thread::sleep_for(std::chrono::milliseconds(1));
    }
    kill(pid, sig);
    waitpid(pid, &st, 0);
    return st;
}

} // namespace

TEST(Checkpoint, KilledRenderResumesToTheSameImage) {
    const fs::path dir = test::temp_dir("ckpt_kill");
    const fs::path scene = write_scene(dir);
    const std::string spp = "1600"; // 400 passes: far more than the first checkpoint needs

    // --- The uninterrupted render ----------------------------------------------------------
    auto full = test::run_process(binary(), render_args(scene, dir / "full.exr", spp, "3"),
                                  std::chrono::minutes(5));
    ASSERT_EQ(full.status, 0) << full.output;

    // --- Killed after a checkpoint: the image on disk is complete and valid ----------------
    const fs::path out = dir / "part.exr";
    const int st = interrupt_after_checkpoint(scene, out, SIGKILL, spp);
    ASSERT_TRUE(WIFSIGNALED(st) && WTERMSIG(st) == SIGKILL) << "the render ended before a checkpoint";
    ASSERT_TRUE(fs::exists(out.string() + ".state"));
    const Image checkpoint_image = read_image(out.string());
    EXPECT_EQ(checkpoint_image.width(), 32);
    EXPECT_EQ(checkpoint_image.count_nonfinite(), 0u);
    EXPECT_GT(checkpoint_image.mean().average(), 0);
    for (const auto &e : fs::directory_iterator(dir))
        EXPECT_EQ(e.path().string().find(".tmp-"), std::string::npos) << e.path();

    // --- Resume (with another --seed, which the state overrides) ---------------------------
    auto resumed = test::run_process(binary(), render_args(scene, out, spp, "77", {"--resume"}),
                                     std::chrono::minutes(5));
    ASSERT_EQ(resumed.status, 0) << resumed.output;
    EXPECT_FALSE(fs::exists(out.string() + ".state")) << "a finished render keeps no state";
    const Image a = read_image((dir / "full.exr").string()), b = read_image(out.string());
    EXPECT_TRUE(same_pixels(a, b)) << "resumed render differs from the uninterrupted one";

    // --- In expectation: against an independent render (another seed) -----------------------
    // Box filter, so pixels are independent; per-pixel differences of two unbiased renders have
    // mean zero: a z-test on their average.
    auto other = test::run_process(binary(), render_args(scene, dir / "other.exr", spp, "8"),
                                   std::chrono::minutes(5));
    ASSERT_EQ(other.status, 0) << other.output;
    const Image c = read_image((dir / "other.exr").string());
    double sum = 0, sum2 = 0;
    const size_t n = size_t(b.width()) * b.height();
    for (int y = 0; y < b.height(); ++y)
        for (int x = 0; x < b.width(); ++x) {
            const double d = b.rgb(x, y).average() - c.rgb(x, y).average();
            sum += d;
            sum2 += d * d;
        }
    const double mean = sum / n, sd = std::sqrt(std::max(0.0, sum2 / n - mean * mean) / (n - 1));
    EXPECT_LT(std::abs(mean), 5 * sd + 1e-12) << "mean difference " << mean << ", sd " << sd;
    EXPECT_GT(sd, 0) << "independent renders should differ";
}

TEST(Checkpoint, SigtermSavesTheLastCompletePassAndResumes) {
    const fs::path dir = test::temp_dir("ckpt_term");
    const fs::path scene = write_scene(dir);
    const std::string spp = "1600";
    auto full = test::run_process(binary(), render_args(scene, dir / "full.exr", spp, "3"),
                                  std::chrono::minutes(5));
    ASSERT_EQ(full.status, 0) << full.output;

    const fs::path out = dir / "t.exr";
    const int st = interrupt_after_checkpoint(scene, out, SIGTERM, spp);
    ASSERT_TRUE(WIFEXITED(st));
    EXPECT_EQ(WEXITSTATUS(st), 130);
    ASSERT_TRUE(fs::exists(out.string() + ".state"));
    EXPECT_EQ(read_image(out.string()).count_nonfinite(), 0u);
    auto resumed = test::run_process(binary(), render_args(scene, out, spp, "3", {"--resume"}),
                                     std::chrono::minutes(5));
    ASSERT_EQ(resumed.status, 0) << resumed.output;
    EXPECT_TRUE(same_pixels(read_image((dir / "full.exr").string()), read_image(out.string())));
}

// The splatting integrators: the state holds the light image (splat buffer) too, so a killed
// bdpt or ptracer render resumes to the uninterrupted image bit for bit.
TEST(Checkpoint, KilledSplattingRenderResumesToTheSameImage) {
    for (const char *integrator : {R"(<integrator type="bdpt"><integer name="maxDepth" value="4"/></integrator>)",
                                   R"(<integrator type="ptracer"><integer name="maxDepth" value="4"/></integrator>)"}) {
        SCOPED_TRACE(integrator);
        const fs::path dir = test::temp_dir("ckpt_splat");
        const fs::path scene = write_scene(dir, integrator);
        const std::string spp = "800"; // 200 passes
        auto full = test::run_process(binary(), render_args(scene, dir / "full.exr", spp, "3"),
                                      std::chrono::minutes(5));
        ASSERT_EQ(full.status, 0) << full.output;
        const fs::path out = dir / "part.exr";
        const int st = interrupt_after_checkpoint(scene, out, SIGKILL, spp);
        ASSERT_TRUE(WIFSIGNALED(st) && WTERMSIG(st) == SIGKILL)
            << "the render ended before a checkpoint";
        ASSERT_TRUE(fs::exists(out.string() + ".state"));
        const Image checkpoint_image = read_image(out.string());
        EXPECT_EQ(checkpoint_image.count_nonfinite(), 0u);
        EXPECT_GT(checkpoint_image.mean().average(), 0);
        auto resumed = test::run_process(binary(), render_args(scene, out, spp, "77", {"--resume"}),
                                         std::chrono::minutes(5));
        ASSERT_EQ(resumed.status, 0) << resumed.output;
        EXPECT_FALSE(fs::exists(out.string() + ".state"));
        const Image a = read_image((dir / "full.exr").string()), b = read_image(out.string());
        EXPECT_GT(a.mean().average(), 0);
        EXPECT_TRUE(same_pixels(a, b)) << "resumed render differs from the uninterrupted one";
    }
}

TEST(Checkpoint, ResumeErrorsNameTheStateFile) {
    const fs::path dir = test::temp_dir("ckpt_errors");
    const fs::path scene = write_scene(dir);
    // No state.
    auto r = test::run_process(binary(), render_args(scene, dir / "x.exr", "8", "0", {"--resume"}),
                               std::chrono::minutes(1));
    EXPECT_EQ(r.status, 1) << r.output;
    EXPECT_NE(r.output.find("x.exr.state"), std::string::npos) << r.output;
    EXPECT_FALSE(fs::exists(dir / "x.exr"));
    // A state of another render (a different film size).
    const int st = interrupt_after_checkpoint(scene, dir / "y.exr", SIGKILL, "1600");
    ASSERT_TRUE(WIFSIGNALED(st));
    r = test::run_process(binary(),
                          render_args(scene, dir / "y.exr", "1600", "0", {"--resume", "--size", "16x8"}),
                          std::chrono::minutes(1));
    EXPECT_EQ(r.status, 1) << r.output;
    EXPECT_NE(r.output.find("belongs to another render"), std::string::npos) << r.output;
    // A corrupt state.
    { std::ofstream(dir / "y.exr.state", std::ios::binary) << "SPECKPT\ngarbage"; }
    r = test::run_process(binary(), render_args(scene, dir / "y.exr", "1600", "0", {"--resume"}),
                          std::chrono::minutes(1));
    EXPECT_EQ(r.status, 1) << r.output;
    EXPECT_NE(r.output.find("y.exr.state"), std::string::npos) << r.output;
}

TEST(ShippedScenes, RenderWithoutInvalidSamples) {
    // Every scene under scenes/, small and with few samples: no NaN, Inf or negative sample.
    const fs::path dir = test::temp_dir("shipped");
    int count = 0;
    for (const auto &e : fs::recursive_directory_iterator(test::source_dir() / "scenes")) {
        if (e.path().extension() != ".xml") continue;
        SCOPED_TRACE(e.path().string());
        ++count;
        const fs::path out = dir / (std::to_string(count) + ".exr");
        auto r = test::run_process(binary(),
                                   {"render", e.path().string(), "--size", "64x48", "--spp", "16",
                                    "-o", out.string()},
                                   std::chrono::minutes(5));
        ASSERT_EQ(r.status, 0) << r.output;
        EXPECT_NE(r.output.find(" 0 invalid samples dropped"), std::string::npos) << r.output;
        EXPECT_EQ(read_image(out.string()).count_nonfinite(), 0u);
    }
    EXPECT_GE(count, 1);
}

// The Markov chain integrators cannot resume, but --checkpoint keeps the output image current:
// a render killed mid-way leaves a valid image of the mutations so far. MLT normalises its image
// by the bootstrap estimate b (the same for a fixed seed) and every mutation splats a total
// weight of one, so the partial image has the final image's mean up to the splats still
// pending at the exchange (one per chain, out of thousands of mutations).
TEST(Checkpoint, KilledMarkovChainRenderLeavesItsLatestImage) {
    const fs::path dir = test::temp_dir("ckpt_mlt");
    const fs::path scene =
        write_scene(dir, R"(<integrator type="mlt"><integer name="maxDepth" value="4"/></integrator>)");
    auto full = test::run_process(binary(), render_args(scene, dir / "full.exr", "64", "3"),
                                  std::chrono::minutes(5));
    ASSERT_EQ(full.status, 0) << full.output;
    const fs::path out = dir / "part.exr";
    const pid_t pid = test::start_process(
        binary(), render_args(scene, out, "100000", "3", {"--checkpoint", "0.0001"}),
        out.string() + ".log");
    const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(60);
    int st = 0;
    bool ended = false;
    while (!fs::exists(out) && std::chrono::steady_clock::now() < deadline)
        if (waitpid(pid, &st, WNOHANG) == pid) {
            ended = true;
            break;
        } else {
            std::this_thread::sleep_for(std::chrono::milliseconds(1));
        }
    ASSERT_FALSE(ended) << "the render ended before writing an image";
    std::this_thread::sleep_for(std::chrono::milliseconds(200));
    kill(pid, SIGKILL);
    waitpid(pid, &st, 0);
    ASSERT_TRUE(WIFSIGNALED(st) && WTERMSIG(st) == SIGKILL) << "the render ended by itself";
    EXPECT_FALSE(fs::exists(out.string() + ".state")) << "MLT writes no resumable state";
    const Image part = read_image(out.string()), whole = read_image((dir / "full.exr").string());
    ASSERT_EQ(part.width(), 32);
    EXPECT_EQ(part.count_nonfinite(), 0u);
    const double a = part.mean().average(), b = whole.mean().average();
    EXPECT_GT(b, 0);
    EXPECT_NEAR(a / b, 1.0, 2e-3) << "partial mean " << a << ", final mean " << b;
}
