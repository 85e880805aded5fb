// Ray-intersection throughput of the Embree wrapping (geometry/accel.cpp, through Scene) against
// a raw Embree loop over the very same triangle arrays and the very same rays.
//
//   bench_intersect [SCENE.xml | --procedural] [RAYS] [ROUNDS]
//
// Defaults: ../shared/scenes/dining-room/scene.xml (relative to the current directory, then to
// the repository root), 2,000,000 rays (half primary camera rays, half cosine-distributed
// secondary rays leaving the primary hits), 5 rounds. Without the scene (or if it fails to
// load) a procedural mesh scene of about one million triangles is used instead.
//
// Everything is single threaded (Embree builds its BVH with its own threads; traversal runs
// on this thread only). The rounds interleave the measured loops so that frequency drift and
// cache state affect all of them alike; the report gives the median rays/s of each loop and
// the ratios ours / raw. This is a measurement, not a test: it never fails on a timing.
//
// The raw scene is built here, with the same device configuration, scene flags and build
// quality as Accel, so the ratio isolates the cost of the wrapping (double -> float ray
// conversion, the RayContext, the result conversion) rather than a difference of BVH.

#include "speculum/core/frame.h"
#include "speculum/core/log.h"
#include "speculum/core/rng.h"
#include "speculum/core/warp.h"
#include "speculum/geometry/mesh.h"
#include "speculum/scene/loader.h"
#include "speculum/scene/scene.h"
#include "speculum/sensor/film.h"
#include "speculum/sensor/rfilter.h"
#include "speculum/sensor/sensor.h"

#include <embree3/rtcore.h>

#include <fmt/format.h>

#include <algorithm>
#include <chrono>
#include <ctime>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <functional>
#include <limits>
#include <string>
#include <vector>

#ifndef SPECULUM_REPO_ROOT
#define SPECULUM_REPO_ROOT "."
#endif

using namespace speculum;
namespace fs = std::filesystem;

namespace {

using Clock = std::chrono::steady_clock;

double seconds_since(Clock::time_point t0) {
    return std::chrono::duration<double>(Clock::now() - t0).count();
}

/// CPU time of this thread: unlike wall time it does not advance while the thread is
/// descheduled, so other processes on a shared machine disturb it much less.
double thread_cpu_seconds() {
    timespec ts;
    clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
    return double(ts.tv_sec) + 1e-9 * double(ts.tv_nsec);
}

double median(std::vector<double> v) {
    std::sort(v.begin(), v.end());
    const size_t n = v.size();
    return n == 0 ? 0 : n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

// --- Procedural fallback scene ----------------------------------------------------------------

/// One wall of a box room: an n x n grid on the square [-h, h]^2 of the plane at distance h
/// from the origin along axis `axis` (sign `side`), displaced along the wall's normal by
/// bumps of amplitude `amp`. Well-shaped triangles (no poles, no slivers).
MeshData bumpy_wall(int axis, double side, double h, int n, double amp) {
    MeshData m;
    m.name = "wall";
    m.positions.reserve(size_t(n + 1) * (n + 1));
    for (int i = 0; i <= n; ++i) {
        for (int j = 0; j <= n; ++j) {
            const double a = -h + 2 * h * i / n, b = -h + 2 * h * j / n;
            const double w = side * (h - amp * (1 + std::sin(1.7 * a) * std::sin(2.3 * b)));
            double p[3];
            p[axis] = w;
            p[(axis + 1) % 3] = a;
            p[(axis + 2) % 3] = b;
            m.positions.emplace_back(float(p[0]), float(p[1]), float(p[2]));
        }
    }
    m.indices.reserve(size_t(n) * n * 6);
    for (int i = 0; i < n; ++i) {
        for (int j = 0; j < n; ++j) {
            const uint32_t v0 = uint32_t(i * (n + 1) + j), v1 = v0 + 1;
            const uint32_t v2 = uint32_t((i + 1) * (n + 1) + j), v3 = v2 + 1;
            m.indices.insert(m.indices.end(), {v0, v2, v1, v1, v2, v3});
        }
    }
    return m;
}

/// About 1M triangles: a closed room of six bumpy walls (290 x 290 quads each) with the camera
/// inside, so that every primary and secondary ray hits something.
std::unique_ptr<Scene> procedural_scene() {
    std::vector<ShapePtr> shapes;
    for (int axis = 0; axis < 3; ++axis)
        for (double side : {-1.0, 1.0})
            shapes.push_back(std::make_shared<TriangleMesh>(
                bumpy_wall(axis, side, 10, 290, 0.8), MeshOptions{}));
    PerspectiveParams pp;
    pp.to_world = Transform::look_at(Vec3(-3, 1, -5), Vec3(4, -2, 9), Vec3(0, 1, 0));
    pp.fov = 70;
    auto camera = std::make_shared<PerspectiveCamera>(pp);
    camera->set_film(std::make_shared<Film>(Film::Type::HDR, 640, 480, make_box_filter()));
    camera->update();
    return std::make_unique<Scene>(std::move(shapes), std::vector<EmitterPtr>{}, camera, nullptr);
}

// --- Raw Embree scene ---------------------------------------------------------------------------

struct RawEmbree {
    RTCDevice device = nullptr;
    RTCScene scene = nullptr;
    size_t meshes = 0, skipped_analytic = 0;

    explicit RawEmbree(const std::vector<ShapePtr> &shapes) {
        // Same configuration as Accel: device "threads=0", ROBUST, HIGH build quality.
        device = rtcNewDevice("threads=0");
        if (!device) throw std::runtime_error("rtcNewDevice failed");
        scene = rtcNewScene(device);
        rtcSetSceneFlags(scene, RTC_SCENE_FLAG_ROBUST);
        rtcSetSceneBuildQuality(scene, RTC_BUILD_QUALITY_HIGH);
        for (size_t i = 0; i < shapes.size(); ++i) {
            const MeshBuffers *mb = shapes[i]->mesh_buffers();
            if (!mb) {
                ++skipped_analytic;
                continue;
            }
            RTCGeometry g = rtcNewGeometry(device, RTC_GEOMETRY_TYPE_TRIANGLE);
            rtcSetSharedGeometryBuffer(g, RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT3,
                                       mb->positions, 0, 3 * sizeof(float), mb->vertex_count);
            rtcSetSharedGeometryBuffer(g, RTC_BUFFER_TYPE_INDEX, 0, RTC_FORMAT_UINT3,
                                       mb->indices, 0, 3 * sizeof(uint32_t), mb->triangle_count);
            rtcCommitGeometry(g);
            // Same geomID as our shape index, so hits compare directly.
            rtcAttachGeometryByID(scene, g, unsigned(i));
            rtcReleaseGeometry(g);
            ++meshes;
        }
        rtcCommitScene(scene);
        if (rtcGetDeviceError(device) != RTC_ERROR_NONE)
            throw std::runtime_error("Embree reported an error while building the raw scene");
    }
    ~RawEmbree() {
        if (scene) rtcReleaseScene(scene);
        if (device) rtcReleaseDevice(device);
    }
};

/// The single-precision ray Embree sees (the same conversion as Accel's).
RTCRay to_rtc(const Ray &ray) {
    RTCRay r;
    r.org_x = float(ray.o.x);
    r.org_y = float(ray.o.y);
    r.org_z = float(ray.o.z);
    r.dir_x = float(ray.d.x);
    r.dir_y = float(ray.d.y);
    r.dir_z = float(ray.d.z);
    r.tnear = float(ray.tmin);
    r.tfar = ray.tmax >= Float(std::numeric_limits<float>::max())
                 ? std::numeric_limits<float>::infinity()
                 : float(ray.tmax);
    r.time = 0;
    r.mask = ~0u;
    r.id = 0;
    r.flags = 0;
    return r;
}

// --- Rays ---------------------------------------------------------------------------------------

struct RaySet {
    std::vector<Ray> rays;      // primaries first, then secondaries
    std::vector<RTCRay> raw;    // the same rays, converted once (outside the timed loops)
    size_t primary = 0, secondary = 0, primary_hits = 0;
};

RaySet make_rays(const Scene &scene, size_t n) {
    RaySet rs;
    const Sensor &sensor = scene.sensor();
    const Vec2i film = sensor.film().size();
    PCG32 rng(7, 1234);
    const size_t want_p = n - n / 2, want_s = n / 2;
    std::vector<Ray> prim, sec;
    prim.reserve(want_p);
    sec.reserve(want_s);
    size_t attempts = 0;
    const size_t max_attempts = 4 * n + 1000;
    while ((prim.size() < want_p || sec.size() < want_s) && attempts++ < max_attempts) {
        const Vec2 pos(rng.next_double() * film.x, rng.next_double() * film.y);
        const Vec2 ul(rng.next_double(), rng.next_double());
        auto cs = sensor.sample_ray(pos, ul);
        if (!cs) continue;
        const Ray &r = cs->ray;
        const bool is_primary = prim.size() < want_p;
        if (is_primary) prim.push_back(r);
        SurfaceInteraction si;
        const bool hit = scene.intersect(r, si);
        if (hit && is_primary) ++rs.primary_hits;
        if (!hit || sec.size() >= want_s) continue;
        // Cosine-distributed around the geometric normal on the side the ray came from.
        const Vec3 n_side = dot(si.n_g, r.d) < 0 ? si.n_g : -si.n_g;
        const Vec3 d = Frame(n_side).to_world(
            warp::square_to_cosine_hemisphere(Vec2(rng.next_double(), rng.next_double())));
        sec.push_back(si.spawn_ray(normalize(d)));
    }
    rs.primary = prim.size();
    rs.secondary = sec.size();
    rs.rays = std::move(prim);
    rs.rays.insert(rs.rays.end(), sec.begin(), sec.end());
    rs.raw.reserve(rs.rays.size());
    for (const Ray &r : rs.rays) rs.raw.push_back(to_rtc(r));
    return rs;
}

// --- Timed loops --------------------------------------------------------------------------------

/// Results folded into a checksum so that no loop can be optimised away.
struct Sink {
    size_t hits = 0;
    double tsum = 0;
};

Sink ours_preliminary(const Scene &s, const RaySet &rs, size_t b, size_t e) {
    Sink k;
    for (size_t i = b; i < e; ++i) {
        PreliminaryHit h;
        if (s.intersect_preliminary(rs.rays[i], h)) {
            ++k.hits;
            k.tsum += h.t;
        }
    }
    return k;
}

Sink ours_full(const Scene &s, const RaySet &rs, size_t b, size_t e) {
    Sink k;
    for (size_t i = b; i < e; ++i) {
        SurfaceInteraction si;
        if (s.intersect(rs.rays[i], si)) {
            ++k.hits;
            k.tsum += si.t;
        }
    }
    return k;
}

Sink ours_occluded(const Scene &s, const RaySet &rs, size_t b, size_t e) {
    Sink k;
    for (size_t i = b; i < e; ++i) k.hits += s.occluded(rs.rays[i]);
    return k;
}

Sink raw_intersect(RTCScene scene, const RaySet &rs, size_t b, size_t e) {
    Sink k;
    RTCIntersectContext ctx;
    rtcInitIntersectContext(&ctx);
    for (size_t i = b; i < e; ++i) {
        RTCRayHit rh;
        rh.ray = rs.raw[i];
        rh.hit.geomID = RTC_INVALID_GEOMETRY_ID;
        rh.hit.instID[0] = RTC_INVALID_GEOMETRY_ID;
        rtcIntersect1(scene, &ctx, &rh);
        if (rh.hit.geomID != RTC_INVALID_GEOMETRY_ID) {
            ++k.hits;
            k.tsum += rh.ray.tfar;
        }
    }
    return k;
}

Sink raw_occluded(RTCScene scene, const RaySet &rs, size_t b, size_t e) {
    Sink k;
    RTCIntersectContext ctx;
    rtcInitIntersectContext(&ctx);
    for (size_t i = b; i < e; ++i) {
        RTCRay r = rs.raw[i];
        rtcOccluded1(scene, &ctx, &r);
        k.hits += r.tfar < 0;
    }
    return k;
}

/// Raw Embree fed from our double-precision rays, converted inside the loop as Accel does: the
/// difference to `raw_intersect` is the cost of the conversion alone.
Sink raw_intersect_cvt(RTCScene scene, const RaySet &rs, size_t b, size_t e) {
    Sink k;
    RTCIntersectContext ctx;
    rtcInitIntersectContext(&ctx);
    for (size_t i = b; i < e; ++i) {
        RTCRayHit rh;
        rh.ray = to_rtc(rs.rays[i]);
        rh.hit.geomID = RTC_INVALID_GEOMETRY_ID;
        rh.hit.instID[0] = RTC_INVALID_GEOMETRY_ID;
        rtcIntersect1(scene, &ctx, &rh);
        if (rh.hit.geomID != RTC_INVALID_GEOMETRY_ID) {
            ++k.hits;
            k.tsum += rh.ray.tfar;
        }
    }
    return k;
}

Sink raw_occluded_cvt(RTCScene scene, const RaySet &rs, size_t b, size_t e) {
    Sink k;
    RTCIntersectContext ctx;
    rtcInitIntersectContext(&ctx);
    for (size_t i = b; i < e; ++i) {
        RTCRay r = to_rtc(rs.rays[i]);
        rtcOccluded1(scene, &ctx, &r);
        k.hits += r.tfar < 0;
    }
    return k;
}

struct Method {
    std::string name;
    std::function<Sink(size_t, size_t)> run;
    std::vector<double> all, prim, sec; // rays per thread-CPU second, per round
    std::vector<double> wall;           // rays per wall-clock second, per round
    Sink last;
};

void time_method(Method &m, const RaySet &rs) {
    const size_t np = rs.primary, n = rs.rays.size();
    const auto w0 = Clock::now();
    const double c0 = thread_cpu_seconds();
    const Sink a = m.run(0, np);
    const double c1 = thread_cpu_seconds();
    const Sink b = m.run(np, n);
    const double c2 = thread_cpu_seconds();
    const double wall = seconds_since(w0);
    const double tp = c1 - c0, ts = c2 - c1;
    m.last = {a.hits + b.hits, a.tsum + b.tsum};
    m.all.push_back(double(n) / (tp + ts));
    m.wall.push_back(double(n) / wall);
    if (np) m.prim.push_back(double(np) / tp);
    if (n > np) m.sec.push_back(double(n - np) / ts);
}

fs::path default_scene() {
    const fs::path rel = "../shared/scenes/dining-room/scene.xml";
    if (fs::exists(rel)) return rel;
    const fs::path root = fs::path(SPECULUM_REPO_ROOT) / rel;
    if (fs::exists(root)) return root;
    return rel;
}

} // namespace

int main(int argc, char **argv) {
    const auto t_start = Clock::now();
    set_log_level(LogLevel::Error);
    fs::path path = argc > 1 ? fs::path(argv[1]) : default_scene();
    const size_t n_rays = argc > 2 ? std::max(2ul, std::strtoul(argv[2], nullptr, 10)) : 2000000;
    const int rounds = argc > 3 ? std::max(1, std::atoi(argv[3])) : 5;

    std::puts("== bench_intersect: Scene intersection vs raw Embree (single thread) ==");
    std::unique_ptr<Scene> scene;
    std::string label;
    if (path != "--procedural" && fs::exists(path)) {
        try {
            const auto t0 = Clock::now();
            scene = load_scene(path);
            label = path.string();
            fmt::print("scene:      {} (loaded in {:.2f} s)\n", label, seconds_since(t0));
        } catch (const std::exception &e) {
            fmt::print("note:       could not load {}: {}\n", path.string(), e.what());
        }
    } else if (path != "--procedural") {
        fmt::print("note:       {} not found\n", path.string());
    }
    if (!scene) {
        const auto t0 = Clock::now();
        scene = procedural_scene();
        label = "procedural (closed room of six bumpy walls)";
        fmt::print("scene:      {} (built in {:.2f} s)\n", label, seconds_since(t0));
    }

    size_t tris = 0, meshes = 0;
    for (const auto &s : scene->shapes()) {
        tris += s->mesh_buffers() ? s->primitive_count() : 0;
        meshes += s->mesh_buffers() != nullptr;
    }
    fmt::print("geometry:   {} shapes ({} meshes, {} analytic), {} triangles\n",
               scene->shapes().size(), meshes, scene->shapes().size() - meshes, tris);

    auto t0 = Clock::now();
    RawEmbree raw(scene->shapes());
    fmt::print("raw embree: {} triangle geometries, built in {:.2f} s (device \"threads=0\", "
               "ROBUST, build quality HIGH: the same as Accel), Embree {}\n",
               raw.meshes, seconds_since(t0), RTC_VERSION_STRING);
    if (raw.skipped_analytic)
        fmt::print("WARNING:    {} analytic shapes are missing from the raw scene; rays hitting "
                   "them do different work in the two loops (see the agreement counts)\n",
                   raw.skipped_analytic);

    t0 = Clock::now();
    RaySet rs = make_rays(*scene, n_rays);
    size_t n = rs.rays.size();
    fmt::print("rays:       {} = {} primary (camera, {:.1f}% hit) + {} secondary (cosine "
               "around the first hit's normal), generated in {:.2f} s\n",
               n, rs.primary, 100.0 * rs.primary_hits / std::max<size_t>(1, rs.primary),
               rs.secondary, seconds_since(t0));
    if (n == 0) {
        std::puts("no rays could be generated; nothing to measure");
        return 0;
    }

    // --- Agreement on a subset: the two loops must do the same work. -----------------------
    double agree_s = 0, agree_rays = 0;
    bool same_work = raw.skipped_analytic == 0;
    {
        const auto ta = Clock::now();
        const size_t m = std::min<size_t>(n, 200000), stride = std::max<size_t>(1, n / m);
        size_t checked = 0, isect_agree = 0, occl_agree = 0, both_hit = 0, both_miss = 0;
        size_t full_agree = 0, printed = 0;
        RTCIntersectContext ctx;
        rtcInitIntersectContext(&ctx);
        for (size_t i = 0; i < n && checked < m; i += stride, ++checked) {
            PreliminaryHit h;
            const bool ours = scene->intersect_preliminary(rs.rays[i], h);
            RTCRayHit rh;
            rh.ray = rs.raw[i];
            rh.hit.geomID = RTC_INVALID_GEOMETRY_ID;
            rh.hit.instID[0] = RTC_INVALID_GEOMETRY_ID;
            rtcIntersect1(raw.scene, &ctx, &rh);
            const bool theirs = rh.hit.geomID != RTC_INVALID_GEOMETRY_ID;
            bool agree = ours == theirs;
            if (ours && theirs) {
                const double tr = rh.ray.tfar;
                agree = h.shape_index == rh.hit.geomID && h.prim_index == rh.hit.primID &&
                        std::abs(h.t - tr) <= 1e-4 * std::max(std::abs(h.t), std::abs(tr));
                both_hit += agree;
            } else if (agree) {
                ++both_miss;
            }
            isect_agree += agree;
            if (!agree && printed++ < 5)
                fmt::print("  mismatch ray {}: ours {} (shape {}, prim {}, t {:.7g}) raw {} "
                           "(geom {}, prim {}, t {:.7g})\n",
                           i, ours, h.shape_index, h.prim_index, h.t, theirs, rh.hit.geomID,
                           rh.hit.primID, double(rh.ray.tfar));
            SurfaceInteraction si;
            const bool full = scene->intersect(rs.rays[i], si);
            full_agree += full == ours && (!full || (si.t == h.t && si.shape &&
                                                     si.shape->index() == h.shape_index));
            RTCRay r = rs.raw[i];
            rtcOccluded1(raw.scene, &ctx, &r);
            occl_agree += scene->occluded(rs.rays[i]) == (r.tfar < 0);
        }
        agree_s = seconds_since(ta);
        same_work = same_work && isect_agree == checked && occl_agree == checked;
        agree_rays = double(checked);
        fmt::print("agreement:  intersect_preliminary vs rtcIntersect1: {}/{} rays agree "
                   "({} both hit: same geomID/primID, t within 1e-4 rel; {} both miss)\n",
                   isect_agree, checked, both_hit, both_miss);
        fmt::print("agreement:  occluded vs rtcOccluded1:               {}/{} rays agree\n",
                   occl_agree, checked);
        fmt::print("agreement:  intersect (full) vs intersect_preliminary: {}/{} rays agree\n",
                   full_agree, checked);
    }

    // --- Time budget ----------------------------------------------------------------------------
    // The agreement pass ran 5 of the 7 loops on `agree_rays` rays; extrapolate the timed rounds
    // and, unless the ray count was given, shrink the set (keeping the primary/secondary mix) so
    // that the timing stays within about 30 s.
    if (argc <= 2 && agree_rays > 0) {
        const double budget = 30;
        const double est = agree_s / agree_rays * double(n) * 7.0 / 5.0 * rounds;
        if (est > budget) {
            const double f = budget / est;
            const size_t np = size_t(double(rs.primary) * f);
            const size_t ns = size_t(double(rs.secondary) * f);
            RaySet small;
            small.primary = np;
            small.secondary = ns;
            small.primary_hits = rs.primary_hits;
            small.rays.assign(rs.rays.begin(), rs.rays.begin() + np);
            small.rays.insert(small.rays.end(), rs.rays.begin() + rs.primary,
                              rs.rays.begin() + rs.primary + ns);
            small.raw.assign(rs.raw.begin(), rs.raw.begin() + np);
            small.raw.insert(small.raw.end(), rs.raw.begin() + rs.primary,
                             rs.raw.begin() + rs.primary + ns);
            fmt::print("budget:     timing all {} rays would take ~{:.0f} s; timing the first {} "
                       "primary + {} secondary rays instead (pass RAYS to override)\n",
                       n, est, np, ns);
            rs = std::move(small);
            n = rs.rays.size();
        }
    }

    // --- Timing --------------------------------------------------------------------------------
    const Scene &sc = *scene;
    std::vector<Method> ms;
    ms.push_back({"ours  Scene::intersect_preliminary",
                  [&](size_t b, size_t e) { return ours_preliminary(sc, rs, b, e); }});
    ms.push_back({"raw   rtcIntersect1",
                  [&](size_t b, size_t e) { return raw_intersect(raw.scene, rs, b, e); }});
    ms.push_back({"ours  Scene::intersect (full SI)",
                  [&](size_t b, size_t e) { return ours_full(sc, rs, b, e); }});
    ms.push_back({"ours  Scene::occluded",
                  [&](size_t b, size_t e) { return ours_occluded(sc, rs, b, e); }});
    ms.push_back({"raw   rtcOccluded1",
                  [&](size_t b, size_t e) { return raw_occluded(raw.scene, rs, b, e); }});
    ms.push_back({"raw   rtcIntersect1 + ray conversion",
                  [&](size_t b, size_t e) { return raw_intersect_cvt(raw.scene, rs, b, e); }});
    ms.push_back({"raw   rtcOccluded1 + ray conversion",
                  [&](size_t b, size_t e) { return raw_occluded_cvt(raw.scene, rs, b, e); }});
    enum { Prelim, RawIsect, Full, Occl, RawOccl, RawIsectCvt, RawOcclCvt };
    // Alternate the order each round: ours first on even rounds, raw first on odd ones.
    const int order_even[] = {Prelim, RawIsect, RawIsectCvt, Full, Occl, RawOccl, RawOcclCvt};
    const int order_odd[] = {RawIsectCvt, RawIsect, Prelim, RawOcclCvt, RawOccl, Occl, Full};
    t0 = Clock::now();
    for (int r = 0; r < rounds; ++r) {
        for (int k : (r % 2 == 0 ? order_even : order_odd)) time_method(ms[k], rs);
    }
    const double t_timing = seconds_since(t0);

    fmt::print("\ntiming:     {} rounds x {} loops x {} rays, interleaved, in {:.1f} s\n", rounds,
               ms.size(), n, t_timing);
    std::puts("rays/s = rays per second of this thread's CPU time (median of the rounds); "
              "'wall' uses wall-clock time");
    fmt::print("{:<40} {:>12} {:>8} {:>12} {:>12} {:>12} {:>9}\n", "median rays/s", "all",
               "spread", "primary", "secondary", "all (wall)", "hits");
    for (const Method &m : ms) {
        // Spread: (max - min) / median over the rounds, a rough noise indicator.
        const auto [lo, hi] = std::minmax_element(m.all.begin(), m.all.end());
        fmt::print("{:<40} {:>12.0f} {:>7.1f}% {:>12.0f} {:>12.0f} {:>12.0f} {:>9}\n", m.name,
                   median(m.all), 100 * (*hi - *lo) / median(m.all), median(m.prim),
                   median(m.sec), median(m.wall), m.last.hits);
    }
    if (ms[Prelim].last.hits != ms[RawIsect].last.hits ||
        ms[Occl].last.hits != ms[RawOccl].last.hits ||
        ms[RawIsectCvt].last.hits != ms[RawIsect].last.hits ||
        ms[RawOcclCvt].last.hits != ms[RawOccl].last.hits)
        std::puts("WARNING:    hit counts differ between ours and raw: the loops do not do the "
                  "same work");
    fmt::print("checksum:   sum of t ours {:.6e}, raw {:.6e}\n", ms[Prelim].last.tsum,
               ms[RawIsect].last.tsum);

    same_work = same_work && ms[Prelim].last.hits == ms[RawIsect].last.hits &&
                ms[Occl].last.hits == ms[RawOccl].last.hits;
    if (!same_work)
        std::puts("\nWARNING:    ours and raw did not do identical work on this scene (see above): "
                  "the ratios below are not like-for-like");
    auto ratio = [&](int a, int b) { return median(ms[a].all) / median(ms[b].all); };
    const double r_pre = ratio(Prelim, RawIsect), r_full = ratio(Full, RawIsect),
                 r_occ = ratio(Occl, RawOccl);
    std::puts("");
    fmt::print("ratio:      intersect_preliminary / raw rtcIntersect1 = {:.3f}   (goal >= 0.90: "
               "{})\n",
               r_pre, r_pre >= 0.9 ? "met" : "NOT met");
    fmt::print("ratio:      occluded / raw rtcOccluded1               = {:.3f}\n", r_occ);
    fmt::print("ratio:      (wall clock) intersect_preliminary / raw  = {:.3f}, occluded / raw "
               "= {:.3f}\n",
               median(ms[Prelim].wall) / median(ms[RawIsect].wall),
               median(ms[Occl].wall) / median(ms[RawOccl].wall));
    fmt::print("ratio:      intersect (full SI) / raw rtcIntersect1   = {:.3f}   (includes "
               "compute_interaction)\n",
               r_full);
    fmt::print("ratio:      raw with ray conversion / raw (intersect)  = {:.3f}   (the part of "
               "the gap due to converting double rays)\n",
               ratio(RawIsectCvt, RawIsect));
    fmt::print("ratio:      raw with ray conversion / raw (occluded)   = {:.3f}\n",
               ratio(RawOcclCvt, RawOccl));
    fmt::print("total:      {:.1f} s\n", seconds_since(t_start));
    return 0;
}
