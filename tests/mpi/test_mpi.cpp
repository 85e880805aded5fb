// Distributed rendering (issue 11) through the real binary under `mpirun --oversubscribe -n 3`
// on this machine: one rank renders bit for bit as a single process; the block-parallel
// integrators (path, bdpt, ptracer) render the single-process image with 3 ranks (the ranks share
// the passes, so the samples are the same; only the summation order differs); the Markov chain
// integrators (mlt, pssmlt, erpt, mept) agree with the single-process render in expectation
// (per-region Welch t-test over K seeds, Sidak-corrected, tests/support/agreement.h); a fixed
// seed gives the same image bit for bit for a fixed rank count; a rank killed (SIGKILL) in the
// middle of a render leaves a valid image of the work exchanged so far, and the job ends
// non-zero with a message naming the dead rank. Skipped in builds without SPECULUM_MPI or
// without mpirun.

#include "speculum/core/distributed.h"
#include "speculum/image/image.h"
#include "support/agreement.h"
#include "support/paths.h"
#include "support/process.h"

#include <fmt/format.h>
#include <gtest/gtest.h>

#include <chrono>
#include <cmath>
#include <csignal>
#include <cstdlib>
#include <fstream>
#include <sstream>
#include <sys/wait.h>
#include <thread>
#include <unistd.h>

namespace fs = std::filesystem;
using namespace speculum;

namespace {

fs::path binary() { return test::binary_dir() / "src" / "speculum"; }

/// mpirun from $SPECULUM_MPIRUN or the PATH (empty if none).
fs::path mpirun() {
    if (const char *e = std::getenv("SPECULUM_MPIRUN")) return e;
    const char *path = std::getenv("PATH");
    std::stringstream ss(path ? path : "/usr/bin");
    std::string dir;
    while (std::getline(ss, dir, ':'))
        if (!dir.empty() && access((fs::path(dir) / "mpirun").c_str(), X_OK) == 0)
            return fs::path(dir) / "mpirun";
    return {};
}

/// Open MPI 4.1 creates its session directory (/tmp/ompi.<host>.<uid>) racily: concurrent jobs
/// (ctest -j) can fail in orte_init with "mkdir ... File exists". Each test process gets its own.
void use_own_session_dir() {
    static const std::string dir = test::temp_dir("ompi").string();
    setenv("OMPI_MCA_orte_tmpdir_base", dir.c_str(), 1);
}

// Sanitizer builds: Open MPI's threads are not instrumented (TSan would report them: skipped)
// and it leaks at exit by design (LeakSanitizer off in the children under ASan).
#if defined(__SANITIZE_THREAD__)
constexpr bool ThreadSanitizer = true;
#else
constexpr bool ThreadSanitizer = false;
#endif
#if defined(__SANITIZE_ADDRESS__)
constexpr bool AddressSanitizer = true;
#else
constexpr bool AddressSanitizer = false;
#endif

void sanitizer_environment() {
    static bool done = false;
    if (!AddressSanitizer || done) return;
    done = true;
    const char *o = std::getenv("ASAN_OPTIONS");
    const std::string opts = std::string(o ? o : "") + (o && *o ? ":" : "") + "detect_leaks=0";
    setenv("ASAN_OPTIONS", opts.c_str(), 1);
}

#define REQUIRE_MPI()                                                                              \
    do {                                                                                           \
        if (!dist::compiled_with_mpi()) GTEST_SKIP() << "built without SPECULUM_MPI";              \
        if (mpirun().empty()) GTEST_SKIP() << "no mpirun on the PATH";                             \
        if (ThreadSanitizer) GTEST_SKIP() << "Open MPI is not instrumented for ThreadSanitizer";   \
        sanitizer_environment();                                                                   \
        setenv("OMPI_ALLOW_RUN_AS_ROOT", "1", 0);                                                  \
        setenv("OMPI_ALLOW_RUN_AS_ROOT_CONFIRM", "1", 0);                                          \
        use_own_session_dir();                                                                     \
    } while (0)

fs::path write_scene(const std::string &name, const std::string &xml) {
    const fs::path dir = test::temp_dir("mpi");
    std::ofstream(dir / (name + ".xml")) << xml;
    return dir / (name + ".xml");
}

std::vector<std::string> render_args(const fs::path &scene, const fs::path &out, int spp,
                                     uint64_t seed, std::vector<std::string> extra = {}) {
    std::vector<std::string> a{"render", scene.string(), "-q", "--spp", std::to_string(spp),
                               "--seed", std::to_string(seed), "--threads", "1",
                               "-o", out.string()};
    a.insert(a.end(), extra.begin(), extra.end());
    return a;
}

/// `speculum ARGS` with `ranks` ranks (0: a plain process, no mpirun).
test::ProcessResult run(int ranks, const std::vector<std::string> &args) {
    if (ranks == 0) return test::run_process(binary(), args, std::chrono::seconds(300));
    std::vector<std::string> a{"--oversubscribe", "--bind-to", "none", "-n", std::to_string(ranks),
                               binary().string()};
    a.insert(a.end(), args.begin(), args.end());
    return test::run_process(mpirun(), a, std::chrono::seconds(300));
}

Image render(int ranks, const fs::path &scene, const std::string &tag, int spp, uint64_t seed,
             std::vector<std::string> extra = {}) {
    const fs::path out = scene.parent_path() / fmt::format("{}_{}_{}.exr", tag, ranks, seed);
    fs::remove(out);
    const auto r = run(ranks, render_args(scene, out, spp, seed, extra));
    EXPECT_EQ(r.status, 0) << r.output;
    if (r.status != 0) return Image(1, 1);
    return read_image(out.string());
}

bool same_pixels(const Image &a, const Image &b) {
    return a.width() == b.width() && a.height() == b.height() && a.size() == b.size() &&
           std::equal(a.data(), a.data() + a.size(), b.data());
}

/// Largest |a - b| / max(|b|, 1e-3) over the pixels.
double max_relative_difference(const Image &a, const Image &b) {
    if (a.size() != b.size()) return INFINITY;
    double m = 0;
    for (size_t i = 0; i < a.size(); ++i)
        m = std::max(m, std::abs(double(a.data()[i]) - b.data()[i]) /
                            std::max(std::abs(double(b.data()[i])), 1e-3));
    return m;
}

/// Region statistics (4x4 regions, channel average) of K renders, as test::render_stats.
test::RegionStats region_stats(const std::vector<Image> &imgs) {
    test::RegionStats st;
    const int w = imgs[0].width(), h = imgs[0].height(), K = int(imgs.size());
    st.rw = (w + 3) / 4;
    st.rh = (h + 3) / 4;
    const size_t n = size_t(st.rw) * st.rh;
    std::vector<double> sum(n, 0), sum2(n, 0);
    double isum = 0, isum2 = 0;
    for (const Image &img : imgs) {
        std::vector<double> reg(n, 0), cnt(n, 0);
        double mean = 0;
        for (int y = 0; y < h; ++y)
            for (int x = 0; x < w; ++x) {
                const Spectrum v = img.rgb(x, y);
                const double a = (v[0] + v[1] + v[2]) / 3;
                const size_t i = size_t(y / 4) * st.rw + x / 4;
                reg[i] += a;
                cnt[i] += 1;
                mean += a;
            }
        mean /= double(w) * h;
        isum += mean;
        isum2 += mean * mean;
        for (size_t i = 0; i < n; ++i) {
            sum[i] += reg[i] / cnt[i];
            sum2[i] += (reg[i] / cnt[i]) * (reg[i] / cnt[i]);
        }
    }
    st.mean.resize(n);
    st.var.resize(n);
    for (size_t i = 0; i < n; ++i) {
        st.mean[i] = sum[i] / K;
        st.var[i] = std::max(0.0, (sum2[i] - K * st.mean[i] * st.mean[i]) / (K - 1)) / K;
    }
    st.image_mean = isum / K;
    st.image_var = std::max(0.0, (isum2 - K * st.image_mean * st.image_mean) / (K - 1)) / K;
    return st;
}

/// Whether `type` is a Markov chain integrator (else block-parallel).
bool mcmc(const std::string &type) { return type != "path" && type != "bdpt" && type != "ptracer"; }

std::string mcmc_block(const std::string &type) {
    return fmt::format(R"(<integrator type="{}"><integer name="maxDepth" value="5"/>
      <integer name="luminanceSamples" value="20000"/></integrator>)",
                       type);
}

/// 1-rank and 3-rank renders of scene `xml` over K seeds agree in expectation.
void expect_agreement(const std::string &tag, const std::string &xml, int K, int spp) {
    const fs::path scene = write_scene("agree_" + tag, xml);
    std::vector<Image> one, three;
    for (int k = 0; k < K; ++k) {
        // (One rank is the single-process render bit for bit: OneRankIsTheSingleProcessRender.)
        one.push_back(render(0, scene, tag, spp, 1000 + 7919 * k));
        three.push_back(render(3, scene, tag, spp, 1000 + 7919 * k));
    }
    test::expect_agree(region_stats(one), region_stats(three), K,
                       (tag + ": 1 rank vs 3 ranks").c_str());
}

/// The same for integrator `type` on the Cornell box.
void expect_mcmc_agreement(const std::string &type, int K, int spp, int size) {
    expect_agreement(type, test::cornell_scene(mcmc_block(type), size, size), K, spp);
}

} // namespace

// One rank under mpirun is the single-process render, bit for bit (the rank's stream is the
// seed's, and the collectives are no-ops).
TEST(Mpi, OneRankIsTheSingleProcessRender) {
    REQUIRE_MPI();
    for (const std::string type : {"path", "bdpt", "mlt", "erpt"}) {
        const std::string integ = mcmc(type) ? mcmc_block(type) : test::integrator_block(type, 5);
        const fs::path scene = write_scene("one_" + type, test::cornell_scene(integ, 16, 16));
        const Image plain = render(0, scene, type, 8, 7), mpi = render(1, scene, type, 8, 7);
        EXPECT_TRUE(same_pixels(plain, mpi)) << type;
    }
}

// The block-parallel integrators deal the passes over the ranks: 3 ranks draw the samples of
// one process, so the images agree up to the order of floating-point sums (relative 1e-5).
TEST(Mpi, ThreeRanksRenderTheSamplesOfOneProcess) {
    REQUIRE_MPI();
    for (const std::string type : {"path", "bdpt", "ptracer"}) {
        const fs::path scene =
            write_scene("samples_" + type, test::cornell_scene(test::integrator_block(type, 5), 20, 16));
        const Image one = render(0, scene, type, 12, 11), three = render(3, scene, type, 12, 11);
        const double d = max_relative_difference(three, one);
        std::printf("%s: 3 ranks vs 1 process, largest relative pixel difference %.3g\n",
                    type.c_str(), d);
        EXPECT_LT(d, 1e-5) << type;
    }
}

// A fixed seed gives the same image bit for bit for a fixed rank and thread count (sums at rank
// 0 in rank order; Markov chain rounds split by step counts only).
namespace {

void expect_reproducible(const std::vector<std::string> &types) {
    for (const std::string &type : types) {
        const std::string integ = mcmc(type) ? mcmc_block(type) : test::integrator_block(type, 5);
        // The glass sphere: its hard paths give erpt's split (mept) chains too. (In the Cornell
        // box mept runs no chain, and its image is the seeds', which 3 ranks draw exactly as
        // one process does.)
        const fs::path scene = write_scene("repro_" + type, test::glass_scene(integ, 16, 16));
        const Image a = render(3, scene, type + "a", 16, 5), b = render(3, scene, type + "b", 16, 5);
        EXPECT_TRUE(same_pixels(a, b)) << type;
        // The 3-rank MCMC render uses other bootstrap streams than one process: not the same.
        if (mcmc(type)) {
            EXPECT_FALSE(same_pixels(a, render(0, scene, type, 16, 5))) << type;
        }
    }
}

} // namespace

TEST(Mpi, FixedSeedIsReproducible) {
    REQUIRE_MPI();
    expect_reproducible({"path", "mlt"});
}

TEST(LongMpi, FixedSeedIsReproducible) {
    REQUIRE_MPI();
    expect_reproducible({"bdpt", "pssmlt", "erpt", "mept"});
}

// MLT's 3-rank image (bootstrap over the ranks, chains dealt over the ranks) is the 1-rank
// image in expectation.
TEST(Mpi, MltThreeRanksAgreeInExpectation) {
    REQUIRE_MPI();
    expect_mcmc_agreement("mlt", 6, 32, 16);
}

// MEMLT's split over 3 ranks: the easy pass's streams are dealt over the ranks, and their
// reservoirs of hard records gathered, so that every rank has the same b and start paths.
TEST(Mpi, MemltSplitThreeRanksAgreeInExpectation) {
    REQUIRE_MPI();
    // A small bootstrap: b and the start paths come mostly from the easy pass's records. On
    // the light behind glass, ranks that used only their own streams' records read region 13
    // 27 % low (0.244 against 0.334), and the test fails.
    const std::string block = R"(<integrator type="mlt"><integer name="maxDepth" value="6"/>
      <integer name="luminanceSamples" value="200"/>
      <boolean name="manifoldPerturbation" value="true"/>
      <boolean name="lensPerturbation" value="false"/>
      <boolean name="causticPerturbation" value="false"/>
      <boolean name="multiChainPerturbation" value="false"/></integrator>)";
    const std::string xml = test::light_behind_glass_scene(block, 16, 16);
    expect_agreement("memlt", xml, 6, 32);
    const fs::path scene = write_scene("repro_memlt", xml);
    EXPECT_TRUE(same_pixels(render(3, scene, "memlt_a", 16, 5), render(3, scene, "memlt_b", 16, 5)));
}

TEST(LongMpi, MarkovChainIntegratorsAgreeInExpectation) {
    REQUIRE_MPI();
    for (const std::string type : {"mlt", "pssmlt", "erpt", "mept"})
        expect_mcmc_agreement(type, 16, 64, 16);
}

namespace {

/// The pid of rank `rank` of the job rendering to `out` (its environment and command line).
pid_t find_rank(int rank, const std::string &out) {
    for (const auto &e : fs::directory_iterator("/proc")) {
        const std::string name = e.path().filename().string();
        if (name.empty() || !std::all_of(name.begin(), name.end(), ::isdigit)) continue;
        std::ifstream cmd(e.path() / "cmdline"), env(e.path() / "environ");
        std::string c((std::istreambuf_iterator<char>(cmd)), {});
        std::string v((std::istreambuf_iterator<char>(env)), {});
        if (c.find(out) == std::string::npos || c.find("mpirun") != std::string::npos) continue;
        if (v.find(std::string(1, '\0') + "OMPI_COMM_WORLD_RANK=" + std::to_string(rank) + '\0') !=
                std::string::npos ||
            v.rfind("OMPI_COMM_WORLD_RANK=" + std::to_string(rank) + '\0', 0) == 0)
            return pid_t(std::stoi(name));
    }
    return 0;
}

/// Kills rank 1 of a 3-rank `type` render once rank 0 has written a partial image; checks the
/// job's failure and the image.
void kill_one_rank(const std::string &type, const std::string &integ) {
    const fs::path scene = write_scene("kill_" + type, test::cornell_scene(integ, 24, 24));
    const fs::path out = scene.parent_path() / ("kill_" + type + ".exr");
    const fs::path log = scene.parent_path() / ("kill_" + type + ".log");
    fs::remove(out);
    std::vector<std::string> a{"--oversubscribe", "--bind-to", "none", "-n", "3",
                               binary().string()};
    for (const std::string &s :
         render_args(scene, out, 0, 3, {"--time", "120", "--reduce-interval", "0.5"}))
        a.push_back(s);
    const pid_t job = test::start_process(mpirun(), a, log);
    ASSERT_GT(job, 0);
    // Wait (up to a minute) for rank 0's first combined image, then kill rank 1.
    pid_t victim = 0;
    for (int i = 0; i < 600 && !(fs::exists(out) && (victim = find_rank(1, out.string()))); ++i)
        std::this_thread::sleep_for(std::chrono::milliseconds(100));
    if (victim == 0) {
        kill(job, SIGKILL);
        waitpid(job, nullptr, 0);
        FAIL() << "no partial image or no rank 1 within a minute";
    }
    // One more exchange so that rank 1's work is in it.
    std::this_thread::sleep_for(std::chrono::milliseconds(1500));
    ASSERT_EQ(kill(victim, SIGKILL), 0);
    int status = 0;
    for (int i = 0; i < 600; ++i) {
        if (waitpid(job, &status, WNOHANG) == job) break;
        std::this_thread::sleep_for(std::chrono::milliseconds(100));
        if (i == 599) {
            kill(job, SIGKILL);
            waitpid(job, &status, 0);
            FAIL() << "the job did not end within a minute of the kill";
        }
    }
    std::ifstream lf(log);
    const std::string text((std::istreambuf_iterator<char>(lf)), {});
    EXPECT_FALSE(WIFEXITED(status) && WEXITSTATUS(status) == 0) << text;
    EXPECT_NE(text.find("rank 1 "), std::string::npos) << text;
    EXPECT_NE(text.find("MPI render failed"), std::string::npos) << text;
    // The image: complete, finite, non-negative, and about as bright as a normal render.
    const Image img = read_image(out.string());
    ASSERT_EQ(img.width(), 24);
    ASSERT_EQ(img.height(), 24);
    double mean = 0;
    for (size_t i = 0; i < img.size(); ++i) {
        ASSERT_TRUE(std::isfinite(img.data()[i]));
        ASSERT_GE(img.data()[i], 0);
        mean += img.data()[i];
    }
    mean /= double(img.size());
    const Image ref = render(0, scene, type + "_ref", 64, 9);
    double ref_mean = 0;
    for (size_t i = 0; i < ref.size(); ++i) ref_mean += ref.data()[i];
    ref_mean /= double(ref.size());
    std::printf("%s: partial image mean %.5f, reference %.5f\n%s\n", type.c_str(), mean, ref_mean,
                text.c_str());
    EXPECT_NEAR(mean, ref_mean, 0.1 * ref_mean);
}

} // namespace

// A rank SIGKILLed in the middle of a render: mpirun ends the job (SIGTERM to the others),
// rank 0 names the rank that did not take part in the final reduction, and the output file is
// the image combined at the last exchange (every --reduce-interval seconds).
TEST(Mpi, KilledRankLeavesAPartialImage) {
    REQUIRE_MPI();
    kill_one_rank("path", test::integrator_block("path", 5));
}

TEST(Mpi, KilledRankLeavesAPartialImageMlt) {
    REQUIRE_MPI();
    kill_one_rank("mlt", mcmc_block("mlt"));
}
