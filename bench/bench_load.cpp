// Scene load time and peak memory, one child process per scene.
//
//   bench_load [SCENE.xml | SCENE_DIR]...
//
// Without arguments: every folder of ../shared/scenes (relative to the current directory, then
// to the repository root) that holds a scene.xml. Each scene is measured in a fork()ed child so
// that its peak memory does not include the previous scenes': the child resets its peak RSS
// (writing 5 to /proc/self/clear_refs), loads the scene once and reads VmHWM and VmRSS from
// /proc/self/status, then loads it twice more for the timing (median of 3 loads; each load
// includes parsing, mesh reading and the Embree BVH build). A measurement, not a test: it
// exits 0 whatever the numbers, and reports a scene that fails to load instead of stopping.

#include "speculum/core/log.h"
#include "speculum/scene/loader.h"
#include "speculum/scene/scene.h"

#include <fmt/format.h>

#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#ifndef SPECULUM_REPO_ROOT
#define SPECULUM_REPO_ROOT "."
#endif

using namespace speculum;
namespace fs = std::filesystem;

namespace {

/// A field of /proc/self/status in kB ("VmHWM", "VmRSS"), or -1.
long status_kb(const char *field) {
    std::ifstream in("/proc/self/status");
    std::string line;
    const size_t len = std::strlen(field);
    while (std::getline(in, line)) {
        if (line.compare(0, len, field) == 0 && line.size() > len && line[len] == ':')
            return std::atol(line.c_str() + len + 1);
    }
    return -1;
}

/// Resets VmHWM to the current VmRSS (Linux >= 4.0); false if not permitted.
bool reset_peak_rss() {
    std::ofstream out("/proc/self/clear_refs");
    if (!out) return false;
    out << "5";
    out.flush();
    return bool(out);
}

struct Result {
    bool ok = false;
    std::string error;
    size_t shapes = 0, meshes = 0, triangles = 0;
    double t_median = 0, t_min = 0, t_max = 0;
    long base_kb = 0, hwm_kb = 0, held_kb = 0;
    bool peak_reset = false;
};

/// Runs in the child: loads the scene three times and writes one line to `fd`.
[[noreturn]] void child_main(const fs::path &file, int fd) {
    set_log_level(LogLevel::Error);
    alarm(300); // a hung load must not hang the benchmark
    std::string line;
    try {
        const bool reset = reset_peak_rss();
        const long base = status_kb("VmRSS");
        std::vector<double> times;
        size_t shapes = 0, meshes = 0, tris = 0;
        long hwm = 0, held = 0;
        for (int i = 0; i < 3; ++i) {
            const auto t0 = std::chrono::steady_clock::now();
            auto scene = load_scene(file);
            times.push_back(
                std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
            if (i == 0) {
                hwm = status_kb("VmHWM");
                held = status_kb("VmRSS");
                const SceneStats &st = scene->stats();
                shapes = scene->shapes().size();
                meshes = st.meshes;
                tris = st.triangles;
            }
        }
        std::sort(times.begin(), times.end());
        line = fmt::format("ok {} {} {} {:.6f} {:.6f} {:.6f} {} {} {} {}\n", shapes, meshes, tris,
                           times[1], times[0], times[2], base, hwm, held, int(reset));
    } catch (const std::exception &e) {
        std::string msg = e.what();
        std::replace(msg.begin(), msg.end(), '\n', ' ');
        line = "err " + msg + "\n";
    }
    const char *p = line.data();
    size_t left = line.size();
    while (left > 0) {
        const ssize_t w = write(fd, p, left);
        if (w <= 0) break;
        p += w;
        left -= size_t(w);
    }
    close(fd);
    _exit(0);
}

Result measure(const fs::path &file) {
    Result r;
    int fds[2];
    if (pipe(fds) != 0) {
        r.error = "pipe() failed";
        return r;
    }
    std::fflush(stdout);
    std::fflush(stderr);
    const pid_t pid = fork();
    if (pid < 0) {
        r.error = "fork() failed";
        close(fds[0]);
        close(fds[1]);
        return r;
    }
    if (pid == 0) {
        close(fds[0]);
        child_main(file, fds[1]);
    }
    close(fds[1]);
    std::string out;
    char buf[4096];
    ssize_t n;
    while ((n = read(fds[0], buf, sizeof buf)) > 0) out.append(buf, size_t(n));
    close(fds[0]);
    int status = 0;
    waitpid(pid, &status, 0);
    if (WIFSIGNALED(status)) {
        r.error = fmt::format("child killed by signal {}", WTERMSIG(status));
        return r;
    }
    std::istringstream in(out);
    std::string tag;
    in >> tag;
    if (tag == "ok") {
        int reset = 0;
        in >> r.shapes >> r.meshes >> r.triangles >> r.t_median >> r.t_min >> r.t_max >>
            r.base_kb >> r.hwm_kb >> r.held_kb >> reset;
        r.peak_reset = reset != 0;
        r.ok = bool(in);
        if (!r.ok) r.error = "could not parse the child's report: " + out;
    } else if (tag == "err") {
        std::getline(in, r.error);
        if (!r.error.empty() && r.error[0] == ' ') r.error.erase(0, 1);
    } else {
        r.error = fmt::format("child exited with status {} and no report", WEXITSTATUS(status));
    }
    return r;
}

fs::path scene_file(const fs::path &p) {
    return fs::is_directory(p) ? p / "scene.xml" : p;
}

std::vector<fs::path> default_scenes() {
    fs::path dir = "../shared/scenes";
    if (!fs::is_directory(dir)) dir = fs::path(SPECULUM_REPO_ROOT) / "../shared/scenes";
    std::vector<fs::path> out;
    if (!fs::is_directory(dir)) return out;
    for (const auto &e : fs::directory_iterator(dir))
        if (e.is_directory() && fs::exists(e.path() / "scene.xml")) out.push_back(e.path());
    std::sort(out.begin(), out.end());
    return out;
}

std::string scene_name(const fs::path &p) {
    const fs::path f = scene_file(p);
    return f.filename() == "scene.xml" && f.has_parent_path() ? f.parent_path().filename().string()
                                                              : f.filename().string();
}

} // namespace

int main(int argc, char **argv) {
    std::vector<fs::path> scenes;
    for (int i = 1; i < argc; ++i) scenes.emplace_back(argv[i]);
    if (scenes.empty()) scenes = default_scenes();

    std::puts("== bench_load: scene load time (median of 3 loads) and peak memory, one child "
              "process per scene ==");
    if (scenes.empty()) {
        std::puts("no scenes found (looked for ../shared/scenes/*/scene.xml); nothing to measure");
        return 0;
    }

    std::vector<Result> results;
    for (const fs::path &p : scenes) {
        const fs::path f = scene_file(p);
        Result r;
        if (!fs::exists(f))
            r.error = "not found: " + f.string();
        else
            r = measure(f);
        results.push_back(r);
    }

    // The largest scene: most triangles (then most shapes).
    int largest = -1;
    for (size_t i = 0; i < results.size(); ++i) {
        if (!results[i].ok) continue;
        if (largest < 0 || results[i].triangles > results[size_t(largest)].triangles ||
            (results[i].triangles == results[size_t(largest)].triangles &&
             results[i].shapes > results[size_t(largest)].shapes))
            largest = int(i);
    }

    std::puts("load s: median (min-max) of 3 loads, each parse + meshes + BVH; peak MB: VmHWM "
              "during the first load;\n"
              "+peak MB / +held MB: peak / resident with the scene loaded, minus the child's "
              "RSS before loading");
    fmt::print("{:<22} {:>7} {:>10} {:>9} {:>19} {:>9} {:>9} {:>9}\n", "scene", "shapes",
               "triangles", "load s", "(min-max)", "peak MB", "+peak MB", "+held MB");
    bool all_reset = true;
    for (size_t i = 0; i < results.size(); ++i) {
        const Result &r = results[i];
        const std::string name = scene_name(scenes[i]);
        if (!r.ok) {
            fmt::print("{:<22} failed: {}\n", name, r.error);
            continue;
        }
        all_reset = all_reset && r.peak_reset;
        fmt::print("{:<22} {:>7} {:>10} {:>9.4f} {:>19} {:>9.1f} {:>9.1f} {:>9.1f}{}\n", name,
                   r.shapes, r.triangles, r.t_median,
                   fmt::format("({:.4f}-{:.4f})", r.t_min, r.t_max), r.hwm_kb / 1024.0,
                   (r.hwm_kb - r.base_kb) / 1024.0, (r.held_kb - r.base_kb) / 1024.0,
                   int(i) == largest ? "   <== largest" : "");
    }
    if (!all_reset)
        std::puts("note: /proc/self/clear_refs could not reset the peak RSS; peak MB then also "
                  "counts the memory the child inherited (small: the parent loads nothing)");
    if (largest >= 0) {
        const Result &r = results[size_t(largest)];
        fmt::print("largest scene: {} ({} shapes, {} triangles): load {:.4f} s, peak {:.1f} MB "
                   "(+{:.1f} MB over the {:.1f} MB baseline)\n",
                   scene_name(scenes[size_t(largest)]), r.shapes, r.triangles, r.t_median,
                   r.hwm_kb / 1024.0, (r.hwm_kb - r.base_kb) / 1024.0, r.base_kb / 1024.0);
    }
    return 0;
}
