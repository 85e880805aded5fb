// Helpers of the mutation tests (see mutation_support.h).

#include "mutation_support.h"

#include "speculum/emitter/emitter.h"
#include "speculum/scene/loader.h"
#include "speculum/sensor/sensor.h"
#include "support/agreement.h"

#include <cmath>

namespace speculum::test {

namespace {

std::string hdr(int w, int h, const std::string &origin = "0, 0, -3.4",
                const std::string &target = "0, 0, 0") {
    return header(R"(<integrator type="bdpt"/>)", w, h, "", "perspective", origin, target);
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
    const int max_v = max_depth >= 0 ? max_depth + 1 : 12;
    WalkSettings cfg;
    cfg.max_vertices = max_v;
    cfg.rr_depth = 1 << 30;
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
    if (from.delta) {
        const Vec3 wi = from.si.to_local(edge_direction(from, *prev));
        const Vec3 wo = from.si.to_local(edge_direction(from, x[i]));
        return from.si.bsdf()->pdf(BSDFContext{TransportMode::Radiance}, from.si, wi, wo,
                                   Measure::Discrete);
    }
    return vertex_pdf(scene, from, prev, x[i], TransportMode::Radiance);
}

double area_contribution(const Scene &scene, const Path &y) {
    return path_contribution(scene, y.x.data(), y.n).luminance();
}

double rel_diff(double a, double b) {
    const double m = std::max(std::abs(a), std::abs(b));
    return m > 0 ? std::abs(a - b) / m : 0;
}

} // namespace speculum::test
