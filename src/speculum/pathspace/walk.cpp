// Vertex densities and the random walks of the bidirectional core.

#include "speculum/emitter/emitter.h"
#include "speculum/pathspace/bidir.h"
#include "speculum/sampler/sampler.h"
#include "speculum/scene/scene.h"

namespace speculum {

// --- Vertex queries -------------------------------------------------------------------------

bool PathVertex::connectible() const {
    switch (kind) {
    case VertexKind::Sensor:
        return true;
    case VertexKind::Emitter:
        return true;
    case VertexKind::Surface:
        // Whether the BSDF has a smooth part, not which lobe the walk sampled here: a plastic
        // vertex that continued through its specular coating still connects through its
        // diffuse base, and the MIS weights count that strategy [pbrt-v4 IsConnectible].
        return si.bsdf() && si.bsdf()->has_smooth();
    default:
        return false;
    }
}

const Emitter *PathVertex::light() const {
    if (kind == VertexKind::Emitter) return emitter;
    if (kind == VertexKind::Surface) return si.emitter();
    return nullptr;
}

PositionSample PathVertex::position_sample() const {
    PositionSample ps;
    ps.p = p;
    ps.n = n;
    ps.uv = kind == VertexKind::Surface ? si.uv : uv;
    ps.offset_eps = eps();
    ps.delta = degenerate;
    return ps;
}

Vec3 edge_direction(const PathVertex &from, const PathVertex &to) {
    if (to.infinite) return -to.n;
    if (from.infinite) return from.n;
    return normalize(to.p - from.p);
}

Float edge_dist2(const PathVertex &a, const PathVertex &b) {
    if (a.infinite || b.infinite) return 1;
    return squared_norm(b.p - a.p);
}

Float convert_to_area(Float pdf_w, const PathVertex &from, const PathVertex &to) {
    if (to.infinite) return pdf_w;
    if (from.infinite) {
        const bool to_normal = to.kind == VertexKind::Surface || squared_norm(to.n) > 0;
        return to_normal && to.kind != VertexKind::Medium ? pdf_w * std::abs(dot(to.n, from.n))
                                                          : pdf_w;
    }
    const Vec3 d = to.p - from.p;
    const Float dist2 = squared_norm(d);
    if (!(dist2 > 0)) return 0;
    const bool has_normal = to.kind == VertexKind::Surface || squared_norm(to.n) > 0;
    if (!has_normal || to.kind == VertexKind::Medium) return pdf_w / dist2;
    return pdf_w * std::abs(dot(to.n, d)) / (dist2 * std::sqrt(dist2));
}

Float light_origin_pdf(const Scene &scene, const PathVertex &v) {
    const Emitter *e = v.light();
    if (!e) return 0;
    // At infinity: the density of the direction (the disk point belongs to the next vertex).
    if (v.infinite) return e->pdf_ray_direction(v.position_sample(), v.n) * scene.emitter_pmf(e);
    return e->pdf_ray_position(v.position_sample()) * scene.emitter_pmf(e);
}

Float vertex_pdf(const Scene &scene, const PathVertex &v, const PathVertex *prev,
                 const PathVertex &next, TransportMode mode) {
    if (v.infinite) {
        // The next vertex's density: the disk point, times |cos| at next.
        if (v.kind != VertexKind::Emitter || !v.emitter) return 0;
        return convert_to_area(v.emitter->pdf_ray_position(v.position_sample()), v, next);
    }
    if (!next.infinite && !(squared_norm(next.p - v.p) > 0)) return 0;
    const Vec3 d = edge_direction(v, next);
    Float pdf_w = 0;
    switch (v.kind) {
    case VertexKind::Sensor:
        pdf_w = scene.sensor().pdf_direction(v.p, d);
        break;
    case VertexKind::Emitter:
        pdf_w = v.emitter->pdf_ray_direction(v.position_sample(), d);
        break;
    case VertexKind::Surface: {
        const BSDF *bsdf = v.si.bsdf();
        if (!bsdf || !prev) return 0;
        const Vec3 wi = edge_direction(v, *prev);
        const BSDFContext ctx{mode};
        pdf_w = bsdf->pdf(ctx, v.si, v.si.to_local(wi), v.si.to_local(d));
        break;
    }
    default:
        return 0;
    }
    return convert_to_area(pdf_w, v, next);
}

// --- Random walks ---------------------------------------------------------------------------

namespace {

/// Extends `path` (which holds its endpoint) along `ray` [pbrt-v4 RandomWalk; Mitsuba 0.6
/// Path::randomWalk]: each hit becomes a vertex with its forward density; sampling the BSDF there
/// sets the predecessor's reverse density.
int random_walk(const Scene &scene, Sampler &sampler, Ray ray, Spectrum beta, Float pdf_w,
                PathMeasure measure, TransportMode mode, const WalkSettings &cfg, Subpath &path) {
    const TransportMode adjoint =
        mode == TransportMode::Radiance ? TransportMode::Importance : TransportMode::Radiance;
    Spectrum rr_throughput(1);
    Float eta = 1;
    while (path.n < cfg.max_vertices) {
        SurfaceInteraction si;
        if (!scene.intersect(ray, si)) {
            // A camera path escaping the scene ends on the environment: a vertex at infinity
            // whose density stays in solid angle (discrete after a delta lobe).
            const Emitter *env = scene.environment();
            if (mode == TransportMode::Radiance && env) {
                PathVertex &v = path.v[path.n];
                v = PathVertex{};
                v.kind = VertexKind::Emitter;
                v.infinite = true;
                v.emitter = env;
                v.n = -ray.d;
                v.p = ray.o + ray.d;
                v.beta = beta;
                v.measure = measure;
                v.pdf_fwd = pdf_w;
                path.e[path.n - 1] = PathEdge{};
                path.e[path.n - 1].length = Infinity;
                path.e[path.n - 1].d = ray.d;
                ++path.n;
            }
            break;
        }

        // --- A surface vertex with its forward density ------------------------------------
        PathVertex &prev = path.v[path.n - 1];
        PathVertex &v = path.v[path.n];
        v = PathVertex{};
        v.kind = VertexKind::Surface;
        v.si = si;
        v.p = si.p;
        v.n = si.n_g;
        v.beta = beta;
        v.measure = measure;
        v.pdf_fwd = measure == PathMeasure::Discrete ? pdf_w : convert_to_area(pdf_w, prev, v);
        path.e[path.n - 1] = PathEdge{};
        path.e[path.n - 1].length = si.t;
        path.e[path.n - 1].d = ray.d;
        ++path.n;
        if (path.n >= cfg.max_vertices) break;

        // --- Scatter --------------------------------------------------------------------------
        const BSDF *bsdf = si.bsdf();
        if (!bsdf) break;
        const Vec3 wi = si.to_local(si.wi);
        const Float u_lobe = sampler.next_1d();
        const Vec2 u = sampler.next_2d();
        auto bs = bsdf->sample(BSDFContext{mode}, si, wi, u_lobe, u);
        if (!bs) break;
        const bool delta = bs->measure == Measure::Discrete;
        v.delta = delta;
        v.component = bs->sampled_component;
        v.sampled_flags = bs->sampled_flags;
        beta *= bs->weight;
        rr_throughput *= bs->weight;
        eta *= bs->eta;
        pdf_w = bs->pdf;
        measure = delta ? PathMeasure::Discrete : PathMeasure::SolidAngle;

        // --- Reverse density of the predecessor: the adjoint walk sampling wi from wo --------
        const Float pdf_rev_w = bsdf->pdf(BSDFContext{adjoint}, si, bs->wo, wi,
                                          delta ? Measure::Discrete : Measure::SolidAngle);
        prev.pdf_rev = delta ? pdf_rev_w : convert_to_area(pdf_rev_w, v, prev);
        prev.measure_rev = delta ? PathMeasure::Discrete : PathMeasure::Area;
        ray = si.spawn_ray(si.to_world(bs->wo));

        // --- Russian roulette on the relative throughput [Mitsuba 0.6: q <= 0.95] -------------
        if (path.n - 1 >= cfg.rr_depth) {
            Float q = rr_throughput.max_component();
            if (mode == TransportMode::Radiance) q *= eta * eta;
            q = std::min<Float>(q, 0.95);
            if (!(sampler.next_1d() < q)) break;
            beta = beta / q;
            rr_throughput = rr_throughput / q;
            v.rr = q;
        }
    }
    return path.n;
}

} // namespace

int camera_subpath(const Scene &scene, Sampler &sampler, const Vec2 &film_pos,
                   const WalkSettings &cfg, Subpath &path) {
    path.reserve(cfg.max_vertices);
    const Sensor &sensor = scene.sensor();
    const Vec2 u_lens = sampler.next_2d();
    auto cs = sensor.sample_ray(film_pos, u_lens);
    if (!cs || cfg.max_vertices < 1) return 0;
    PathVertex &z0 = path.v[0];
    z0 = PathVertex{};
    z0.kind = VertexKind::Sensor;
    z0.p = cs->ray.o;
    z0.n = sensor.forward();
    z0.film_pos = film_pos;
    z0.degenerate = sensor.is_pinhole();
    z0.beta = cs->weight;
    z0.pdf_fwd = sensor.pdf_position(z0.p);
    path.n = 1;
    const Float pdf_dir = sensor.pdf_direction(z0.p, cs->ray.d);
    return random_walk(scene, sampler, cs->ray, cs->weight, pdf_dir, PathMeasure::SolidAngle,
                       TransportMode::Radiance, cfg, path);
}

int light_subpath(const Scene &scene, Sampler &sampler, const WalkSettings &cfg, Subpath &path) {
    path.reserve(cfg.max_vertices);
    Float u_sel = sampler.next_1d();
    const Vec2 u_pos = sampler.next_2d(), u_dir = sampler.next_2d();
    Float pmf = 0;
    const Emitter *e = scene.sample_emitter(u_sel, pmf);
    if (!e || cfg.max_vertices < 1) return 0;
    auto rs = e->sample_ray(u_pos, u_dir);
    if (!rs || !(rs->pdf_a > 0) || !(rs->pdf_dir > 0)) return 0;
    PathVertex &y0 = path.v[0];
    if (e->flags() & EmitterFlags::Infinite) {
        // A direction (y_0 at infinity) and a point on the disk perpendicular to it; the disk
        // density goes to y_1 [pbrt-v4 GenerateLightSubpath].
        y0 = PathVertex{};
        y0.kind = VertexKind::Emitter;
        y0.emitter = e;
        y0.infinite = true;
        y0.p = rs->p;
        y0.n = rs->d;
        y0.offset_eps = rs->offset_eps;
        y0.degenerate = e->is_delta();
        y0.measure = e->is_delta() ? PathMeasure::Discrete : PathMeasure::SolidAngle;
        y0.pdf_fwd = light_origin_pdf(scene, y0);
        if (!(y0.pdf_fwd > 0)) return 0;
        y0.beta = Spectrum(1 / y0.pdf_fwd);
        path.n = 1;
        const Float pdf_pos = e->pdf_ray_position(y0.position_sample());
        if (!(pdf_pos > 0)) return 0;
        return random_walk(scene, sampler, Ray(rs->p, rs->d), rs->weight / pmf, pdf_pos,
                           PathMeasure::Area, TransportMode::Importance, cfg, path);
    }
    y0 = PathVertex{};
    y0.kind = VertexKind::Emitter;
    y0.emitter = e;
    y0.p = rs->p;
    y0.n = rs->n;
    y0.uv = rs->uv;
    y0.offset_eps = rs->offset_eps;
    y0.degenerate = (e->flags() & EmitterFlags::DeltaPosition) != 0;
    y0.pdf_fwd = rs->pdf_a * pmf;
    y0.beta = Spectrum(1 / y0.pdf_fwd);
    path.n = 1;
    const Ray ray(offset_point(rs->p, rs->n, rs->offset_eps, rs->d), rs->d);
    return random_walk(scene, sampler, ray, rs->weight / pmf, rs->pdf_dir, PathMeasure::SolidAngle,
                       TransportMode::Importance, cfg, path);
}

} // namespace speculum
