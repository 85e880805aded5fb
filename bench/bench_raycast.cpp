// The fraction of render time spent casting rays, for path and bdpt on shared scenes
// (issue 4, "the fraction of time in ray casting"), measured in one run:
//
//   bench_raycast [SCENE.xml ...] [--spp N] [--scale S]
//
// Defaults: ../shared/scenes/cornell-box and veach-bidir, 4 spp, the film scaled by 1/2 (about a
// minute in all).
//
// How: this executable is linked with `--wrap` on Accel::intersect and Accel::occluded (the two
// functions every ray of the renderer goes through, the Embree calls in geometry/accel.cpp), so
// the counting costs nothing in the renderer itself, which is built without it. Per
// integrator and scene:
//   1. render (one thread) with the counters on: render time T and the numbers of closest-hit
//      and shadow rays;
//   2. render again with the same seed, recording every 16th ray of each kind (the same rays,
//      since the render is deterministic);
//   3. replay the recorded rays through Accel (Scene::intersect_preliminary / occluded) and
//      through Scene::intersect (hit + surface interaction), timing each, and scale the time
//      per ray by the counts.
// The fraction is (rays x time per replayed ray) / T. Replayed rays are a 1-in-16 subsample in
// render order, so they are somewhat less coherent than in the render: the fraction is, if
// anything, an overestimate. This is a measurement, not a test: it never fails on a timing.

#include "speculum/geometry/accel.h"
#include "speculum/integrator/integrator.h"
#include "speculum/scene/loader.h"
#include "speculum/scene/scene.h"
#include "speculum/sensor/film.h"
#include "speculum/sensor/sensor.h"

#include <fmt/format.h>

#include <atomic>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <string>
#include <vector>

#ifndef SPECULUM_REPO_ROOT
#define SPECULUM_REPO_ROOT "."
#endif

using namespace speculum;
namespace fs = std::filesystem;

// --- The wrapped Accel entry points (linker --wrap, bench/CMakeLists.txt) ---------------------
// A member function is called with `this` first (Itanium C++ ABI), so a free function with the
// object pointer as first parameter has the same signature.

namespace {
std::atomic<uint64_t> g_intersect_count{0}, g_occluded_count{0};
bool g_record = false;
constexpr uint64_t RecordEvery = 16;
std::vector<Ray> g_intersect_rays, g_occluded_rays;
} // namespace

extern "C" {
bool __real__ZNK8speculum5Accel9intersectERKNS_3RayERNS_14PreliminaryHitE(const Accel *,
                                                                          const Ray &,
                                                                          PreliminaryHit &);
bool __real__ZNK8speculum5Accel8occludedERKNS_3RayE(const Accel *, const Ray &);

bool __wrap__ZNK8speculum5Accel9intersectERKNS_3RayERNS_14PreliminaryHitE(const Accel *a,
                                                                          const Ray &r,
                                                                          PreliminaryHit &h) {
    const uint64_t n = g_intersect_count.fetch_add(1, std::memory_order_relaxed);
    if (g_record && n % RecordEvery == 0) g_intersect_rays.push_back(r);
    return __real__ZNK8speculum5Accel9intersectERKNS_3RayERNS_14PreliminaryHitE(a, r, h);
}
bool __wrap__ZNK8speculum5Accel8occludedERKNS_3RayE(const Accel *a, const Ray &r) {
    const uint64_t n = g_occluded_count.fetch_add(1, std::memory_order_relaxed);
    if (g_record && n % RecordEvery == 0) g_occluded_rays.push_back(r);
    return __real__ZNK8speculum5Accel8occludedERKNS_3RayE(a, r);
}
}

namespace {

using Clock = std::chrono::steady_clock;
double seconds_since(Clock::time_point t0) {
    return std::chrono::duration<double>(Clock::now() - t0).count();
}

fs::path find_scene(const std::string &name) {
    for (const fs::path root : {fs::path(".."), fs::path(SPECULUM_REPO_ROOT) / ".."}) {
        const fs::path p = root / "shared" / "scenes" / name / "scene.xml";
        if (fs::exists(p)) return p;
    }
    return {};
}

struct Measure {
    double render_s = 0;
    uint64_t samples = 0, n_int = 0, n_occ = 0;
    double int_s = 0, occ_s = 0, full_int_s = 0; // per-ray replay times
};

Measure measure(const fs::path &scene_path, const std::string &integrator, uint64_t spp,
                double scale) {
    // --- The scene at the scaled resolution, with the integrator replaced -------------------
    Vec2i size;
    {
        auto probe = load_scene(scene_path);
        size = probe->sensor().film().size();
    }
    LoadOptions lo;
    lo.film_size = Vec2i(std::max(1, int(size.x * scale)), std::max(1, int(size.y * scale)));
    lo.integrator_type = integrator;
    auto scene = load_scene(scene_path, lo);
    RenderOptions ro;
    ro.spp = spp;
    ro.threads = 1;
    ro.seed = 1;
    ro.progress = false;

    // --- 1. Timed render with counters --------------------------------------------------------
    Measure m;
    g_intersect_count = g_occluded_count = 0;
    g_record = false;
    auto t0 = Clock::now();
    const RenderResult r = scene->integrator()->render(*scene, ro);
    m.render_s = seconds_since(t0);
    m.samples = r.samples;
    m.n_int = g_intersect_count;
    m.n_occ = g_occluded_count;

    // --- 2. The same render, recording a subsample of its rays -------------------------------
    g_intersect_rays.clear();
    g_occluded_rays.clear();
    g_intersect_rays.reserve(m.n_int / RecordEvery + 1);
    g_occluded_rays.reserve(m.n_occ / RecordEvery + 1);
    g_intersect_count = g_occluded_count = 0;
    g_record = true;
    scene->integrator()->render(*scene, ro);
    g_record = false;

    // --- 3. Replay (best of 3 rounds) --------------------------------------------------------
    auto best_of = [](auto &&fn) {
        double best = 1e30;
        for (int i = 0; i < 3; ++i) {
            const auto t = Clock::now();
            fn();
            best = std::min(best, seconds_since(t));
        }
        return best;
    };
    uint64_t sink = 0;
    const double ti = best_of([&] {
        PreliminaryHit h;
        for (const Ray &ray : g_intersect_rays) sink += scene->intersect_preliminary(ray, h);
    });
    const double to = best_of([&] {
        for (const Ray &ray : g_occluded_rays) sink += scene->occluded(ray);
    });
    const double tf = best_of([&] {
        SurfaceInteraction si;
        for (const Ray &ray : g_intersect_rays) sink += scene->intersect(ray, si);
    });
    if (sink == 42) std::printf(" ");
    m.int_s = g_intersect_rays.empty() ? 0 : ti / g_intersect_rays.size();
    m.occ_s = g_occluded_rays.empty() ? 0 : to / g_occluded_rays.size();
    m.full_int_s = g_intersect_rays.empty() ? 0 : tf / g_intersect_rays.size();
    return m;
}

} // namespace

int main(int argc, char **argv) {
    std::vector<fs::path> scenes;
    uint64_t spp = 4;
    double scale = 0.5;
    for (int i = 1; i < argc; ++i) {
        const std::string a = argv[i];
        if (a == "--spp" && i + 1 < argc)
            spp = std::strtoull(argv[++i], nullptr, 10);
        else if (a == "--scale" && i + 1 < argc)
            scale = std::atof(argv[++i]);
        else
            scenes.emplace_back(a);
    }
    if (scenes.empty())
        for (const char *name : {"cornell-box", "veach-bidir"})
            if (fs::path p = find_scene(name); !p.empty())
                scenes.push_back(p);
            else
                std::printf("WARNING: ../shared/scenes/%s not found, skipped\n", name);

    std::printf("Fraction of render time in ray casting (one thread, %llu spp, film x%.2g)\n",
                (unsigned long long)spp, scale);
    std::printf("%-14s %-6s %8s %10s %12s %12s %9s %9s %8s %8s\n", "scene", "integ", "render_s",
                "samples/s", "closest-hit", "shadow", "ns/hit", "ns/shadow", "accel", "+interact");
    for (const fs::path &s : scenes) {
        const std::string name = s.parent_path().filename().string();
        for (const char *integ : {"path", "bdpt"}) {
            try {
                const Measure m = measure(s, integ, spp, scale);
                const double accel = (m.n_int * m.int_s + m.n_occ * m.occ_s) / m.render_s;
                const double full = (m.n_int * m.full_int_s + m.n_occ * m.occ_s) / m.render_s;
                std::printf("%-14s %-6s %8.2f %10.0f %12llu %12llu %9.1f %9.1f %7.1f%% %7.1f%%\n",
                            name.c_str(), integ, m.render_s, m.samples / m.render_s,
                            (unsigned long long)m.n_int, (unsigned long long)m.n_occ, m.int_s * 1e9,
                            m.occ_s * 1e9, 100 * accel, 100 * full);
            } catch (const std::exception &e) {
                std::printf("%-14s %-6s failed: %s\n", name.c_str(), integ, e.what());
            }
        }
    }
    std::printf("accel: Embree traversal (Accel::intersect / occluded) only; +interact: closest "
                "hits through Scene::intersect (surface interaction, shading frame) instead.\n");
    return 0;
}
