// Full paths as Markov-chain states: caches of densities and of the generalised contribution
// [Veach97, Ch. 11; see path.h for the measure].

#include "speculum/pathspace/path.h"

#include "speculum/emitter/emitter.h"
#include "speculum/scene/scene.h"
#include "speculum/sensor/sensor.h"

#include <cmath>

namespace speculum {

namespace {

/// Rewrites an emitting surface at the light end as an Emitter endpoint.
void make_light_endpoint(PathVertex &v) {
    if (v.kind != VertexKind::Surface) return;
    const Emitter *e = v.si.emitter();
    v.kind = VertexKind::Emitter;
    v.emitter = e;
    v.uv = v.si.uv;
    v.offset_eps = v.si.offset_eps;
    v.delta = false;
    v.degenerate = false;
    v.infinite = false;
}

/// One step of a walk from x[i] (reached from `prev`) to x[j] in sampling order: the vertex
/// factor times the area conversion of the new vertex (or, after a delta lobe, the discrete
/// weight: the Dirac factor belongs to the measure).
Spectrum step_factor(const Scene &scene, const PathVertex *x, int i, int prev, int j,
                     TransportMode mode) {
    const PathVertex *p = prev >= 0 ? &x[prev] : nullptr;
    const Spectrum f = path_vertex_factor(scene, x[i], p, x[j], mode);
    if (x[i].delta && (x[i].kind == VertexKind::Surface || x[i].kind == VertexKind::Sensor))
        return f;
    return f * convert_to_area(1, x[i], x[j]);
}

} // namespace

// --- Shared helpers ---------------------------------------------------------------------------

Spectrum path_vertex_factor(const Scene &scene, const PathVertex &v, const PathVertex *prev,
                            const PathVertex &next, TransportMode mode) {
    return vertex_factor(scene, v, prev, next, mode,
                         v.delta ? Measure::Discrete : Measure::SolidAngle);
}

bool specular_chain_path(const Path &y) {
    for (int i = 1; i + 1 < y.n; ++i)
        if (!y.is_specular(i)) return false;
    return true;
}

bool path_visible(const Scene &scene, const PathVertex &a, const PathVertex &b) {
    if (scene.has_media()) {
        const EdgeTransport et = edge_transport(scene, a, b);
        return et.open && !et.transmittance.is_black();
    }
    return vertices_visible(scene, a, b);
}

bool trace_vertex(const Scene &scene, const PathVertex &from, const Vec3 &d, PathVertex &out,
                  bool allow_environment) {
    const Ray ray = from.kind == VertexKind::Surface
                        ? from.si.spawn_ray(d)
                        : Ray(offset_point(from.p, from.n, from.eps(), d), d);
    SurfaceInteraction si;
    if (!scene.intersect(ray, si)) {
        const Emitter *env = scene.environment();
        if (!allow_environment || !env) return false;
        out = PathVertex{};
        out.kind = VertexKind::Emitter;
        out.infinite = true;
        out.emitter = env;
        out.n = -d;
        out.p = ray.o + d;
        return true;
    }
    out = PathVertex{};
    out.kind = VertexKind::Surface;
    out.si = si;
    out.p = si.p;
    out.n = si.n_g;
    return true;
}

bool trace_vertex(const Scene &scene, const Ray &ray, PathVertex &out) {
    SurfaceInteraction si;
    if (!scene.intersect(ray, si)) return false;
    out = PathVertex{};
    out.kind = VertexKind::Surface;
    out.si = si;
    out.p = si.p;
    out.n = si.n_g;
    return true;
}

// --- Path -------------------------------------------------------------------------------------

const StrategyOptions &Path::strategy_options() {
    static const StrategyOptions opts = [] {
        StrategyOptions o;
        o.light_image = true;
        o.hit_emitter = true;
        o.light_tracing_only = false;
        o.sample_direct = false;
        return o;
    }();
    return opts;
}

bool Path::assign(const Scene &scene, const PathVertex *v, int count) {
    if (int(x.size()) < count) x.resize(count);
    for (int i = 0; i < count; ++i) x[i] = v[i];
    n = count;
    return update(scene);
}

bool Path::strategy_valid(int k) const {
    return ::speculum::strategy_valid(m_mis.data(), n, k, strategy_options());
}

double Path::strategy_density(int k) const {
    return ::speculum::strategy_density(m_mis.data(), n, k, strategy_options());
}

bool Path::update(const Scene &scene) {
    m_f = Spectrum();
    m_k0 = -1;
    if (n < 2) return false;
    PathVertex &x0 = x[0];
    make_light_endpoint(x0);
    if (x0.kind != VertexKind::Emitter || !x0.emitter) return false;
    if (x[n - 1].kind != VertexKind::Sensor) return false;
    // A Dirac-direction sensor (orthographic) is a delta vertex whatever strategy produced the
    // copy (a connection clears the flags of its ends): nothing connects to it.
    if (scene.sensor().delta_direction()) x[n - 1].delta = x[n - 1].degenerate = true;
    for (int i = 1; i + 1 < n; ++i)
        if (x[i].kind != VertexKind::Surface && x[i].kind != VertexKind::Medium) return false;
    if (scene.has_media()) {
        // --- Media from the sensor towards the light --------------------------------------
        for (int i = n - 1; i >= 2; --i) {
            const EdgeTransport et = edge_transport(scene, x[i], x[i - 1], TransportMode::Radiance);
            if (!et.open) return false;
            PathVertex &u = x[i - 1];
            if (u.kind == VertexKind::Surface)
                u.medium = et.end_medium;
            else if (u.medium != et.end_medium)
                return false;
        }
    } else {
        for (int i = 1; i + 1 < n; ++i)
            if (x[i].kind != VertexKind::Surface) return false;
    }
    if (int(m_mis.size()) < n) m_mis.resize(n);
    if (int(m_edges.size()) < n) m_edges.resize(n);
    path_densities(scene, x.data(), n, strategy_options(), m_mis.data(), m_edges.data());
    m_touches_media = false;
    m_depth = n - 1;
    for (int i = 0; i + 1 < n; ++i) m_depth += m_edges[i].crossings;
    for (int i = 0; i < n; ++i)
        m_touches_media |=
            x[i].kind == VertexKind::Medium || (i + 1 < n && m_edges[i].through_medium);

    // --- Film position of the sensor edge --------------------------------------------------
    const PathVertex &cam = x[n - 1];
    if (scene.sensor().eval_importance(cam.p, edge_direction(cam, x[n - 2]), &m_film_pos) <= 0)
        return false;

    // --- The reference strategy: the valid one with most light vertices --------------------
    for (int k = n - 1; k >= 0 && m_k0 < 0; --k)
        if (strategy_valid(k)) m_k0 = k;
    if (m_k0 < 0) return false;
    const double best = strategy_density(m_k0);
    if (!std::isfinite(best) || !(best > 0)) return false;
    m_f = strategy_contribution(scene, m_k0) * best;
    if (!m_f.is_finite() || !(m_f.luminance() > 0)) {
        m_f = Spectrum();
        return false;
    }
    return true;
}

Spectrum Path::strategy_contribution(const Scene &scene, int k) const {
    const PathVertex *v = x.data();
    const MisVertex *m = m_mis.data();
    if (k < 0 || k >= n) return {};
    const Sensor &sensor = scene.sensor();

    // --- Light subpath x_0 .. x_{k-1}: beta = product of factor / density ----------------------
    Spectrum bl(1);
    if (k >= 1) {
        if (!(m[0].pdf_light > 0)) return {};
        bl = bl / m[0].pdf_light;
    }
    for (int i = 0; i + 1 < k; ++i) {
        if (!(m[i + 1].pdf_light > 0)) return {};
        bl *=
            step_factor(scene, v, i, i - 1, i + 1, TransportMode::Importance) / m[i + 1].pdf_light;
    }

    // --- Camera subpath x_{n-1} .. x_k --------------------------------------------------------
    const PathVertex &cam = v[n - 1];
    const Float w_pos = sensor.is_pinhole() ? 1 : sensor.pdf_position(cam.p);
    if (!(m[n - 1].pdf_camera > 0)) return {};
    Spectrum bc(w_pos / m[n - 1].pdf_camera);
    for (int i = n - 1; i > k; --i) {
        if (!(m[i - 1].pdf_camera > 0)) return {};
        bc *= step_factor(scene, v, i, i + 1 < n ? i + 1 : -1, i - 1, TransportMode::Radiance) /
              m[i - 1].pdf_camera;
    }

    // --- Every edge's transmittance (media; the densities hold the edge densities) -----------
    Spectrum transmittance(1);
    if (scene.has_media())
        for (int i = 0; i + 1 < n; ++i) transmittance *= m_edges[i].transmittance;

    // --- Connection (or the emission a camera path found) -------------------------------------
    if (k == 0) {
        const PathVertex &e = v[0];
        const Vec3 d = e.infinite ? e.n : edge_direction(e, v[1]);
        return bc * e.emitter->eval_ray(e.position_sample(), d) * transmittance;
    }
    const PathVertex &a = v[k - 1], &b = v[k];
    const Spectrum fa =
        path_vertex_factor(scene, a, k >= 2 ? &v[k - 2] : nullptr, b, TransportMode::Importance);
    const Spectrum fb =
        path_vertex_factor(scene, b, k + 1 < n ? &v[k + 1] : nullptr, a, TransportMode::Radiance);
    return bl * fa * fb * bc * transmittance / edge_dist2(a, b);
}

} // namespace speculum
