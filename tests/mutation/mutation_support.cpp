// Helpers of the mutation tests (see mutation_support.h).

#include "mutation_support.h"

#include "speculum/emitter/emitter.h"
#include "speculum/scene/loader.h"
#include "speculum/sensor/sensor.h"
#include "support/agreement.h"

#include <algorithm>
#include <cmath>

namespace speculum::test {

namespace {

std::string hdr(int w, int h, const std::string &origin = "0, 0, -3.4",
                const std::string &target = "0, 0, 0") {
    return header(R"(<integrator type="bdpt"/>)", w, h, "", "perspective", origin, target);
}

/// Vertex cap of the harness's unbounded walks: the bidirectional mutation's own cap for
/// unbounded chains (mutation/bidirectional.cpp), so the reference reaches every length the
/// chains can hold.
constexpr int UnboundedVertices = 64;

/// The walks of the harness's BDPT: at most max_depth + 1 vertices (index-matched crossings
/// counted, as the chains' Path::depth()) without Russian roulette; unbounded (-1): roulette from
/// 5 vertices (as the bdpt integrator) up to UnboundedVertices.
WalkSettings reference_walk(int max_depth) {
    WalkSettings cfg;
    cfg.max_vertices = max_depth >= 0 ? max_depth + 1 : UnboundedVertices;
    cfg.rr_depth = max_depth >= 0 ? 1 << 30 : 5;
    return cfg;
}

} // namespace

std::string empty_box_scene(int w, int h) {
    return hdr(w, h) + box_walls() + area_light(0.35, 12) + "</scene>";
}

std::string diffuse_box_scene(int w, int h) {
    return cornell_scene(R"(<integrator type="bdpt"/>)", w, h);
}

std::string glass_point_scene(int w, int h) {
    return hdr(w, h, "0, 1.2, -3.2", "0, -0.5, 0") + R"(
  <shape type="rectangle"><transform name="toWorld"><scale x="3" y="3"/><rotate x="1" angle="-90"/><translate y="-1"/></transform>
    <bsdf type="diffuse"><rgb name="reflectance" value="0.6, 0.6, 0.6"/></bsdf></shape>
  <shape type="sphere"><point name="center" x="0" y="-0.45" z="0"/><float name="radius" value="0.55"/>
    <bsdf type="dielectric"><float name="intIOR" value="1.5"/><float name="extIOR" value="1"/></bsdf></shape>
  <emitter type="point"><point name="position" x="0.2" y="1.6" z="0.1"/><rgb name="intensity" value="4, 4, 4"/></emitter>
</scene>)";
}

std::string glass_box_scene(int w, int h) {
    return hdr(w, h) + box_walls() + area_light(0.35, 12) + R"(
  <shape type="sphere"><point name="center" x="0.1" y="-0.45" z="0"/><float name="radius" value="0.45"/>
    <bsdf type="dielectric"><float name="intIOR" value="1.5"/><float name="extIOR" value="1"/></bsdf></shape>
</scene>)";
}

std::unique_ptr<Scene> load(const std::string &xml) {
    return load_scene_string(xml, "mutation.xml");
}

std::vector<PooledPath> path_pool(const Scene &scene, int samples, int max_depth, uint64_t seed) {
    std::vector<PooledPath> pool;
    IndependentSampler rng(1);
    rng.start(seed, Vec2i(0, 0), 0);
    const WalkSettings cfg = reference_walk(max_depth);
    const int max_v = cfg.max_vertices;
    Subpath light, camera;
    std::vector<PathVertex> full(max_v + 1);
    const StrategyOptions &opts = Path::strategy_options();
    const Vec2i size = scene.sensor().film().size();
    for (int k = 0; k < samples; ++k) {
        const Vec2 u = rng.next_2d();
        const int nc = camera_subpath(scene, rng, Vec2(u.x * size.x, u.y * size.y), cfg, camera);
        const int nl = light_subpath(scene, rng, cfg, light);
        for (int t = 1; t <= nc; ++t)
            for (int s = 0; s <= nl; ++s) {
                if (s + t < 2 || s + t > max_v) continue;
                const Connection c =
                    connect(scene, rng, light, s, camera, t, false, opts, nullptr, full.data());
                if (!c.valid || c.value.is_black()) continue;
                PooledPath p;
                if (!p.path.assign(scene, full.data(), s + t)) continue;
                p.weight = (c.value * c.weight).luminance();
                p.s = s;
                p.value = c.value;
                pool.push_back(std::move(p));
            }
    }
    return pool;
}

double light_density(const Scene &scene, const Path &y, int i) {
    const PathVertex *x = y.x.data();
    if (i == 0) return light_origin_pdf(scene, x[0]);
    const PathVertex &from = x[i - 1];
    const PathVertex *prev = i >= 2 ? &x[i - 2] : nullptr;
    if (from.delta) {
        const Vec3 wi = from.si.to_local(edge_direction(from, *prev));
        const Vec3 wo = from.si.to_local(edge_direction(from, x[i]));
        return from.si.bsdf()->pdf(BSDFContext{TransportMode::Importance}, from.si, wi, wo,
                                   Measure::Discrete);
    }
    return vertex_pdf(scene, from, prev, x[i], TransportMode::Importance);
}

double camera_density(const Scene &scene, const Path &y, int i) {
    const PathVertex *x = y.x.data();
    const int n = y.n;
    if (i == n - 1) return scene.sensor().pdf_position(x[i].p);
    const PathVertex &from = x[i + 1];
    const PathVertex *prev = i + 2 < n ? &x[i + 2] : nullptr;
    // An orthographic sensor's Dirac direction: z_1 with discrete probability 1.
    if (from.kind == VertexKind::Sensor && from.delta) return 1;
    if (from.delta) {
        const Vec3 wi = from.si.to_local(edge_direction(from, *prev));
        const Vec3 wo = from.si.to_local(edge_direction(from, x[i]));
        return from.si.bsdf()->pdf(BSDFContext{TransportMode::Radiance}, from.si, wi, wo,
                                   Measure::Discrete);
    }
    return vertex_pdf(scene, from, prev, x[i], TransportMode::Radiance);
}

double contribution_media(const Scene &scene, const Path &y, int k) {
    double p = 1;
    for (int i = 0; i < y.n; ++i)
        p *= i < k ? light_density(scene, y, i) : camera_density(scene, y, i);
    for (int i = 0; i + 1 < y.n; ++i) {
        const EdgeTransport et = edge_transport(scene, y.x[i], y.x[i + 1]);
        if (i + 1 < k) p *= et.pdf_fwd;
        if (i >= k) p *= et.pdf_rev;
    }
    return (y.strategy_contribution(scene, k) * p).luminance();
}

double area_contribution(const Scene &scene, const Path &y) {
    return path_contribution(scene, y.x.data(), y.n).luminance();
}

double rel_diff(double a, double b) {
    const double m = std::max(std::abs(a), std::abs(b));
    return m > 0 ? std::abs(a - b) / m : 0;
}

std::string path_class(const Path &p) {
    std::string s(p.n, 'D');
    s[0] = 'L';
    s[p.n - 1] = 'E';
    for (int i = 1; i + 1 < p.n; ++i)
        if (p.is_specular(i)) s[i] = 'S';
    return s;
}

std::string media_path_class(const Path &p) {
    std::string s = path_class(p);
    for (int i = 1; i + 1 < p.n; ++i)
        if (p.x[i].kind == VertexKind::Medium) s[i] = 'M';
    auto bin = [&](int i, int j) { return std::to_string(int(2 * norm(p.x[i].p - p.x[j].p))); };
    if (p.n >= 3 && s[p.n - 2] == 'M') return s + "@" + bin(p.n - 2, p.n - 1);
    if (p.n >= 3 && s[1] == 'M' && !p.x[0].infinite) return s + "@" + bin(1, 0);
    return s;
}

void ClassHistogram::splat(const Vec2 &p, double weight) {
    const int x = std::clamp(int(p.x / 4), 0, rw - 1), y = std::clamp(int(p.y / 4), 0, rh - 1);
    v[size_t(y * rw + x)] += weight;
}

void ClassHistogram::normalise() {
    double s = 0;
    for (double x : v) s += x;
    for (double &x : v) x /= s;
    for (auto &[k, x] : classes) x /= s;
}

ClassHistogram bdpt_class_histogram(const Scene &scene, int samples, int max_depth, uint64_t seed,
                                    bool skip_unassignable, int min_vertices,
                                    PathClassifier classify) {
    const Vec2i size = scene.sensor().film().size();
    ClassHistogram hist(size.x, size.y);
    IndependentSampler rng(1);
    rng.start(seed, Vec2i(0, 0), 0);
    const WalkSettings cfg = reference_walk(max_depth);
    const int max_v = cfg.max_vertices;
    Subpath light, camera;
    std::vector<PathVertex> full(size_t(max_v) + 1);
    Path p;
    for (int k = 0; k < samples; ++k) {
        const Vec2 u = rng.next_2d();
        const Vec2 film(u.x * size.x, u.y * size.y);
        const int nc = camera_subpath(scene, rng, film, cfg, camera);
        const int nl = light_subpath(scene, rng, cfg, light);
        for (int t = 1; t <= nc; ++t)
            for (int s = 0; s <= nl; ++s) {
                if (s + t < 2 || s + t > max_v) continue;
                const Connection c = connect(scene, rng, light, s, camera, t, false,
                                             Path::strategy_options(), nullptr, full.data());
                if (!c.valid) continue;
                // Depth as the chains count it (Path::depth(): edges plus index-matched
                // crossings, Connection::depth): a 4-edge path through a null-bounded fog cube
                // is deeper than 4 and the chains of maxDepth 4 never hold it.
                if (max_depth >= 0 && c.depth > max_depth) continue;
                if (c.depth + 1 < min_vertices) continue;
                const double lum = (c.value * c.weight).luminance();
                if (!(lum > 0)) continue;
                const bool assigned = p.assign(scene, full.data(), s + t);
                if (!assigned && skip_unassignable) continue;
                const Vec2 pos = t == 1 ? c.film_pos : film;
                if (assigned)
                    hist.splat(pos, classify(p), lum);
                else
                    hist.splat(pos, lum);
            }
    }
    hist.normalise();
    return hist;
}

} // namespace speculum::test
