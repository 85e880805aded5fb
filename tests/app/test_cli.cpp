// The `speculum` command: outputs, error reporting (file, line, non-zero exit, no partial
// output), time budgets and interruption that keeps the image; `compare` with several scenes,
// unknown integrators, and Ctrl-C (SIGINT) that writes the report of the completed runs.

#include "speculum/image/image.h"
#include "support/paths.h"
#include "support/process.h"

#include <gtest/gtest.h>

#include <array>
#include <csignal>
#include <cstdio>
#include <fstream>
#include <sstream>
#include <sys/wait.h>
#include <thread>
#include <unistd.h>

namespace fs = std::filesystem;
using namespace speculum;

namespace {

fs::path binary() { return test::binary_dir() / "src" / "speculum"; }

struct CliRun {
    int status = -1;
    std::string output; // stdout and stderr
};

CliRun run(const std::string &args) {
    CliRun r;
    const std::string cmd = binary().string() + " " + args + " 2>&1";
    FILE *p = popen(cmd.c_str(), "r");
    std::array<char, 4096> buf;
    size_t n;
    while ((n = fread(buf.data(), 1, buf.size(), p)) > 0) r.output.append(buf.data(), n);
    const int st = pclose(p);
    r.status = WIFEXITED(st) ? WEXITSTATUS(st) : -1;
    return r;
}

fs::path write_file(const fs::path &dir, const std::string &name, const std::string &text) {
    std::ofstream(dir / name) << text;
    return dir / name;
}

const char *scene_xml = R"(<scene version="0.6.0">
  <default name="w" value="24"/>
  <sensor type="perspective"><float name="fov" value="60"/>
    <transform name="toWorld"><lookat origin="0, 0, -3" target="0, 0, 0" up="0, 1, 0"/></transform>
    <sampler type="independent"><integer name="sampleCount" value="$spp"/></sampler>
    <film type="hdrfilm"><integer name="width" value="$w"/><integer name="height" value="16"/></film>
  </sensor>
  <shape type="sphere"><bsdf type="diffuse"/></shape>
  <shape type="rectangle">
    <transform name="toWorld"><rotate x="1" angle="90"/><translate y="3"/></transform>
    <emitter type="area"><rgb name="radiance" value="4, 4, 4"/></emitter></shape>
</scene>)";

} // namespace

TEST(Cli, RenderWritesExrAndPng) {
    const fs::path dir = test::temp_dir("cli_render");
    const fs::path scene = write_file(dir, "s.xml", scene_xml);
    const CliRun r = run("render " + scene.string() + " -D spp=4 -D w=20 -q --png -o " +
                      (dir / "out.exr").string());
    ASSERT_EQ(r.status, 0) << r.output;
    const Image img = read_image((dir / "out.exr").string());
    EXPECT_EQ(img.width(), 20); // -D overrides the scene's <default>
    EXPECT_EQ(img.height(), 16);
    EXPECT_GT(img.mean().average(), 0);
    EXPECT_EQ(img.count_nonfinite(), 0u);
    EXPECT_TRUE(fs::exists(dir / "out.png"));
    EXPECT_NE(r.output.find("0 invalid samples"), std::string::npos) << r.output;
}

TEST(Cli, SizeOverride) {
    const fs::path dir = test::temp_dir("cli_size");
    const fs::path scene = write_file(dir, "s.xml", scene_xml);
    const CliRun r = run("render " + scene.string() + " -D spp=1 --size 10x6 -q -o " +
                      (dir / "o.exr").string());
    ASSERT_EQ(r.status, 0) << r.output;
    const Image img = read_image((dir / "o.exr").string());
    EXPECT_EQ(img.width(), 10);
    EXPECT_EQ(img.height(), 6);
}

TEST(Cli, BadInputFailsWithLocationAndNoOutput) {
    const fs::path dir = test::temp_dir("cli_bad");
    // Malformed XML (unclosed tag on line 3).
    const fs::path bad = write_file(dir, "bad.xml",
                                    "<scene version=\"0.6.0\">\n  <shape type=\"sphere\">\n  <bsdf type=\"diffuse\">\n</scene>\n");
    CliRun r = run("render " + bad.string() + " -q -o " + (dir / "bad.exr").string());
    EXPECT_EQ(r.status, 1) << r.output;
    EXPECT_NE(r.output.find("bad.xml:"), std::string::npos) << r.output;
    EXPECT_FALSE(fs::exists(dir / "bad.exr"));

    // A parameter of the wrong type names the file, line and value.
    std::string xml = scene_xml;
    xml.replace(xml.find("value=\"60\""), 10, "value=\"wide\"");
    const fs::path typed = write_file(dir, "typed.xml", xml);
    r = run("render " + typed.string() + " -D spp=1 -q -o " + (dir / "typed.exr").string());
    EXPECT_EQ(r.status, 1);
    EXPECT_NE(r.output.find("typed.xml:3:"), std::string::npos) << r.output;
    EXPECT_NE(r.output.find("wide"), std::string::npos) << r.output;
    EXPECT_FALSE(fs::exists(dir / "typed.exr"));

    // An undefined $parameter, an unknown output format, a missing scene file.
    const fs::path good = write_file(dir, "s.xml", scene_xml);
    r = run("render " + good.string() + " -q -o " + (dir / "x.exr").string());
    EXPECT_EQ(r.status, 1);
    EXPECT_NE(r.output.find("$spp"), std::string::npos) << r.output;
    r = run("render " + good.string() + " -D spp=1 -q -o " + (dir / "x.tiff").string());
    EXPECT_EQ(r.status, 1);
    EXPECT_NE(r.output.find("x.tiff"), std::string::npos) << r.output;
    EXPECT_FALSE(fs::exists(dir / "x.tiff"));
    r = run("render " + (dir / "nope.xml").string() + " -q");
    EXPECT_NE(r.status, 0);
    EXPECT_NE(r.output.find("nope.xml"), std::string::npos) << r.output;
}

TEST(Cli, TimeBudgetStopsAndWritesImage) {
    const fs::path dir = test::temp_dir("cli_time");
    const fs::path scene = write_file(dir, "s.xml", scene_xml);
    // A sample count that would take hours, and a budget of half a second.
    const CliRun r = run("render " + scene.string() + " -D spp=100000000 -D w=64 --spp 100000000 --time 0.5 -q -o " +
                      (dir / "t.exr").string());
    ASSERT_EQ(r.status, 0) << r.output;
    EXPECT_NE(r.output.find("time budget reached"), std::string::npos) << r.output;
    const Image img = read_image((dir / "t.exr").string());
    EXPECT_GT(img.mean().average(), 0);
    EXPECT_EQ(img.count_nonfinite(), 0u);
}

TEST(Cli, SigtermKeepsTheImage) {
    const fs::path dir = test::temp_dir("cli_sigterm");
    const fs::path scene = write_file(dir, "s.xml", scene_xml);
    const std::string out = (dir / "i.exr").string();
    const pid_t pid = fork();
    ASSERT_GE(pid, 0);
    if (pid == 0) {
        const std::string bin = binary().string(), sc = scene.string();
        execl(bin.c_str(), bin.c_str(), "render", sc.c_str(), "-D", "spp=100000000", "-D",
              "w=64", "-q", "-o", out.c_str(), (char *)nullptr);
        _exit(127);
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(1500));
    kill(pid, SIGTERM);
    int st = 0;
    waitpid(pid, &st, 0);
    ASSERT_TRUE(WIFEXITED(st));
    EXPECT_EQ(WEXITSTATUS(st), 130);
    const Image img = read_image(out);
    EXPECT_GT(img.mean().average(), 0);
    EXPECT_EQ(img.count_nonfinite(), 0u);
}

TEST(Cli, InfoPrintsCounts) {
    const fs::path dir = test::temp_dir("cli_info");
    const fs::path scene = write_file(dir, "s.xml", scene_xml);
    const CliRun r = run("info " + scene.string() + " -D spp=2");
    ASSERT_EQ(r.status, 0) << r.output;
    EXPECT_NE(r.output.find("shapes     2 (1 meshes, 2 triangles)"), std::string::npos) << r.output;
    EXPECT_NE(r.output.find("emitters   1"), std::string::npos) << r.output;
    EXPECT_NE(r.output.find("shape:sphere"), std::string::npos) << r.output;
}

// --- compare ------------------------------------------------------------------------------------

namespace {

std::string read_text(const fs::path &p) {
    std::ifstream f(p);
    std::stringstream s;
    s << f.rdbuf();
    return s.str();
}

/// A scene and a 16 spp reference of it in `dir` (scene "s.xml" at 24x16, reference "ref.exr").
fs::path scene_with_reference(const fs::path &dir) {
    const fs::path scene = write_file(dir, "s.xml", scene_xml);
    const CliRun r = run("render " + scene.string() + " -D spp=16 -q -o " + (dir / "ref.exr").string());
    EXPECT_EQ(r.status, 0) << r.output;
    return scene;
}

} // namespace

TEST(CliCompare, SeveralScenesAndTheirReferences) {
    const fs::path dir = test::temp_dir("cli_cmp_scenes");
    const fs::path scene = scene_with_reference(dir);
    const std::string ref = (dir / "ref.exr").string();
    fs::create_directories(dir / "other");
    fs::copy_file(scene, dir / "other" / "scene.xml");
    const std::string other = (dir / "other" / "scene.xml").string();
    // References one per scene, with ',' or a repeated --ref; a scene after --ref is a scene.
    CliRun r = run("compare " + scene.string() + " --ref " + ref + " " + other + " --ref " + ref +
                   " -D spp=1 --spp 2 --snapshots 1 --integrators 'path;nosuchintegrator' "
                   "--skip-unknown -q -o " + (dir / "rep").string());
    ASSERT_EQ(r.status, 0) << r.output;
    EXPECT_NE(r.output.find("skipping 'nosuchintegrator'"), std::string::npos) << r.output;
    EXPECT_TRUE(fs::is_regular_file(dir / "rep" / "s" / "path.exr"));
    EXPECT_TRUE(fs::is_regular_file(dir / "rep" / "other" / "path.exr"));
    EXPECT_NE(read_text(dir / "rep" / "index.html").find("href=\"#scene-other\""),
              std::string::npos);

    r = run("compare " + scene.string() + " " + other + " --ref " + ref + "," + ref +
            " -D spp=1 --spp 2 --snapshots 1 --integrators path -q -o " + (dir / "rep2").string());
    ASSERT_EQ(r.status, 0) << r.output;
    EXPECT_TRUE(fs::is_regular_file(dir / "rep2" / "other" / "path.exr"));

    // The same through a scene list (paths relative to it; parameters per scene).
    write_file(dir, "list.txt", "s.xml ref.exr\nother/scene.xml ref.exr maxDepth=2\n");
    r = run("compare --scenes " + (dir / "list.txt").string() +
            " -D spp=1 --spp 2 --snapshots 1 --integrators path -q -o " + (dir / "rep3").string());
    ASSERT_EQ(r.status, 0) << r.output;
    EXPECT_NE(r.output.find("path maxDepth=2"), std::string::npos) << r.output;
    EXPECT_NE(read_text(dir / "rep3" / "results.json").find("\"maxDepth\": \"2\""),
              std::string::npos);

    // Errors: a reference count that does not match, an unknown integrator without
    // --skip-unknown, scenes both ways.
    r = run("compare " + scene.string() + " " + other + " --ref " + ref +
            " --spp 2 --integrators path -q -o " + (dir / "bad").string());
    EXPECT_EQ(r.status, 1);
    EXPECT_NE(r.output.find("2 scene(s) but 1 reference(s)"), std::string::npos) << r.output;
    r = run("compare " + scene.string() + " --ref " + ref +
            " -D spp=1 --spp 2 --integrators 'path;nosuchintegrator' -q -o " + (dir / "bad").string());
    EXPECT_EQ(r.status, 1);
    EXPECT_NE(r.output.find("not implemented in this build"), std::string::npos) << r.output;
    r = run("compare " + scene.string() + " --ref " + ref + " --scenes " +
            (dir / "list.txt").string() + " --spp 2 --integrators path -q -o " + (dir / "bad").string());
    EXPECT_EQ(r.status, 1);
    EXPECT_FALSE(fs::exists(dir / "bad"));
}

TEST(CliCompare, CtrlCWritesTheIncompleteReport) {
    const fs::path dir = test::temp_dir("cli_cmp_sigint");
    const fs::path scene = scene_with_reference(dir);
    const fs::path log = dir / "compare.log", out = dir / "rep";
    // Budgets of 1, 2, ..., 100 s per configuration (about 3 hours in all): only an interruption
    // ends this in a test's time. Without -q every completed run logs a line with its relMSE.
    const pid_t pid = test::start_process(
        binary(),
        {"compare", scene.string(), "--ref", (dir / "ref.exr").string(), "-D", "spp=1", "--time",
         "100", "--snapshots", "100", "--threads", "1", "--integrators", "path;ptracer", "-o",
         out.string()},
        log);
    const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(60);
    int st = 0;
    bool ended = false;
    while (read_text(log).find("relMSE") == std::string::npos &&
           std::chrono::steady_clock::now() < deadline) {
        if (waitpid(pid, &st, WNOHANG) == pid) {
            ended = true;
            break;
        }
        std::this_thread::sleep_for(std::chrono::milliseconds(5));
    }
    ASSERT_FALSE(ended) << "compare ended by itself: " << read_text(log);
    kill(pid, SIGINT);
    // The render under way must stop at once; a process still running after 60 s is a failure
    // (killed, so that the test ends).
    const auto stop_deadline = std::chrono::steady_clock::now() + std::chrono::seconds(60);
    while (waitpid(pid, &st, WNOHANG) != pid) {
        if (std::chrono::steady_clock::now() > stop_deadline) {
            kill(pid, SIGKILL);
            waitpid(pid, &st, 0);
            FAIL() << "compare did not stop after SIGINT: " << read_text(log);
        }
        std::this_thread::sleep_for(std::chrono::milliseconds(5));
    }
    ASSERT_TRUE(WIFEXITED(st)) << read_text(log);
    EXPECT_EQ(WEXITSTATUS(st), 130) << read_text(log);
    const std::string text = read_text(log);
    EXPECT_NE(text.find("interrupted: the report holds the"), std::string::npos) << text;

    const std::string js = read_text(out / "results.json");
    EXPECT_NE(js.find("\"interrupted\": true"), std::string::npos) << js;
    const auto at = js.find("\"runs_done\": ");
    ASSERT_NE(at, std::string::npos);
    const int done = std::atoi(js.c_str() + at + 13);
    EXPECT_GE(done, 1);
    EXPECT_LT(done, 200);
    EXPECT_NE(js.find("\"runs_planned\": 200"), std::string::npos);
    const std::string html = read_text(out / "index.html");
    EXPECT_NE(html.find("id=\"report-incomplete\""), std::string::npos);
    EXPECT_TRUE(fs::is_regular_file(out / "path.exr")); // the completed run's image
    const Image img = read_image((out / "path.exr").string());
    EXPECT_GT(img.mean().average(), 0);
}

TEST(CliCompare, RenderPrintsIntegratorStatistics) {
    // Integrator statistics (RenderResult::stats) follow the summary line; path reports none.
    const fs::path dir = test::temp_dir("cli_stats");
    const fs::path scene = write_file(dir, "s.xml", scene_xml);
    CliRun r = run("render " + scene.string() + " -D spp=4 -q -o " + (dir / "p.exr").string());
    ASSERT_EQ(r.status, 0) << r.output;
    EXPECT_EQ(r.output.find("Integrator statistics"), std::string::npos) << r.output;
    r = run("render " + scene.string() + " -D spp=4 --integrator pssmlt -q -o " +
            (dir / "m.exr").string());
    ASSERT_EQ(r.status, 0) << r.output;
    const size_t summary = r.output.find("invalid samples dropped");
    const size_t stats = r.output.find("Integrator statistics:");
    ASSERT_NE(stats, std::string::npos) << r.output;
    EXPECT_LT(summary, stats);
    EXPECT_NE(r.output.find("\n  pssmlt.", stats), std::string::npos) << r.output;
}
