// Vertex densities and the random walks of the bidirectional core.

#include "speculum/emitter/emitter.h"
#include "speculum/medium/medium.h"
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
    case VertexKind::Medium:
        // Every phase function here is smooth.
        return medium != nullptr;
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

PathVertex emitter_endpoint(const Emitter *e, const EmitterRaySample &rs, Float pmf) {
    PathVertex y;
    y.kind = VertexKind::Emitter;
    y.emitter = e;
    y.p = rs.p;
    y.n = rs.n;
    y.uv = rs.uv;
    y.offset_eps = rs.offset_eps;
    y.degenerate = (e->flags() & EmitterFlags::DeltaPosition) != 0;
    y.pdf_fwd = rs.pdf_a * pmf;
    y.beta = Spectrum(1 / y.pdf_fwd);
    return y;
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
    case VertexKind::Medium:
        // Phase functions are reciprocal and sampled the same way in both transport modes.
        if (!v.medium || !prev) return 0;
        pdf_w = v.medium->phase().pdf(edge_direction(v, *prev), d);
        break;
    default:
        return 0;
    }
    return convert_to_area(pdf_w, v, next);
}

// --- Random walks ---------------------------------------------------------------------------

namespace {

/// Extends `path` (which holds its endpoint) along `ray` [pbrt-v4 RandomWalk; Mitsuba 0.6
/// Path::randomWalk]: each hit becomes a vertex with its forward density; sampling the BSDF (or
/// the phase function) there sets the predecessor's reverse density. `medium` is the medium the
/// ray starts in. In scenes with media each segment samples a distance in its medium
/// (Medium::sample_distance): an interaction becomes a Medium vertex, otherwise the segment
/// reaches the surface; index-matched boundaries on the way are passed through their Null lobe
/// (no vertex, see "Media" in bidir.h). The edge densities (PathEdge::pdf_fwd/pdf_rev) are the
/// media's exact densities (Medium::eval_density) of the pieces, so the throughput uses
/// T / pdf_success (or T / pdf_failure) of the same densities the MIS weights read.
int random_walk(const Scene &scene, Sampler &sampler, Ray ray, Spectrum beta, Float pdf_w,
                PathMeasure measure, TransportMode mode, const WalkSettings &cfg, Subpath &path,
                const Medium *medium) {
    const TransportMode adjoint =
        mode == TransportMode::Radiance ? TransportMode::Importance : TransportMode::Radiance;
    const bool media = scene.has_media();
    constexpr int MaxCrossings = 64;
    Spectrum rr_throughput(1);
    Float eta = 1;
    while (path.n < cfg.max_vertices) {
        SurfaceInteraction si;
        bool hit = false;
        // --- The next edge: through media and index-matched boundaries (media scenes) -------
        PathEdge edge;
        edge.d = ray.d;
        edge.medium = medium;
        const bool prev_in_medium = path.v[path.n - 1].kind == VertexKind::Medium;
        bool medium_vertex = false, first_piece = true, alive = true;
        Float t_medium = 0;
        Spectrum sigma_s;
        std::optional<BSDFSample> presampled; // a Null-flagged BSDF that chose another lobe
        int crossings = 0;
        for (;;) {
            hit = scene.intersect(ray, si);
            if (!media) {
                if (hit) edge.length = si.t;
                break;
            }
            if (medium) {
                // From the ray's origin: a camera ray's near clip (tmin) clips surfaces only.
                const Ray mray(ray.o, ray.d);
                const Float tmax = hit ? si.t : Infinity;
                const MediumSample ms = medium->sample_distance(mray, tmax, sampler);
                const MediumDensity md = medium->eval_density(mray, ms.scattered ? ms.t : tmax);
                const Float start_pdf =
                    first_piece && prev_in_medium ? md.pdf_success_rev : md.pdf_failure;
                const Float stop_pdf = ms.scattered ? md.pdf_success : md.pdf_failure;
                edge.pdf_fwd *= stop_pdf;
                edge.pdf_rev *= start_pdf;
                edge.transmittance *= md.transmittance;
                const Spectrum w = stop_pdf > 0 ? md.transmittance / stop_pdf : Spectrum(0);
                beta *= w;
                rr_throughput *= w;
                if (ms.scattered) {
                    medium_vertex = true;
                    t_medium = ms.t;
                    sigma_s = ms.sigma_s;
                    edge.length += ms.t;
                    break;
                }
            }
            first_piece = false;
            if (!hit) break;
            edge.length += si.t;
            const BSDF *bsdf = si.bsdf();
            if (!bsdf || !(bsdf->flags() & BSDFFlags::Null)) break;
            if (++crossings > MaxCrossings) {
                alive = false;
                break;
            }
            // An index-matched boundary: a sampled Null lobe passes it (no vertex); any other
            // lobe makes it an ordinary surface vertex that scatters with this sample.
            const Vec3 wi = si.to_local(si.wi);
            const Float u_lobe = sampler.next_1d();
            const Vec2 u = sampler.next_2d();
            auto bs = bsdf->sample(BSDFContext{mode}, si, wi, u_lobe, u);
            if (!bs) {
                alive = false;
                break;
            }
            if (!(bs->sampled_flags & BSDFFlags::Null)) {
                presampled = bs;
                break;
            }
            beta *= bs->weight;
            rr_throughput *= bs->weight;
            edge.pdf_fwd *= bs->pdf;
            edge.pdf_rev *= bsdf->pdf(BSDFContext{adjoint}, si, bs->wo, wi, Measure::Discrete);
            edge.transmittance *= bsdf->eval(BSDFContext{mode}, si, wi, bs->wo, Measure::Discrete);
            if (is_medium_transition(si)) medium = si.target_medium(ray.d);
            ray = si.spawn_ray(ray.d);
        }
        if (!alive || (media && beta.is_black())) break;

        PathVertex &prev = path.v[path.n - 1];
        PathVertex &v = path.v[path.n];
        // Mitsuba's depth: crossed boundaries count as vertices.
        edge.crossings = crossings;
        const int depth = prev.depth + 1 + crossings;
        if (cfg.count_crossings && depth >= cfg.max_vertices) break;
        if (medium_vertex) {
            // --- A medium vertex: volume density = solid angle / d^2 times pdf_success ------
            v = PathVertex{};
            v.kind = VertexKind::Medium;
            v.depth = depth;
            v.medium = medium;
            v.p = ray(t_medium);
            v.beta = beta;
            v.measure = measure;
            v.pdf_fwd =
                (measure == PathMeasure::Discrete ? pdf_w : convert_to_area(pdf_w, prev, v)) *
                edge.pdf_fwd;
            path.e[path.n - 1] = edge;
            ++path.n;
            if (path.n >= cfg.max_vertices) break;

            // --- Scatter by the phase function (wi points back along the ray) -------------------
            const Vec3 wi = -ray.d;
            auto ps = medium->phase().sample(wi, sampler.next_2d());
            if (!ps) break;
            const Spectrum w = sigma_s * ps->weight;
            beta *= w;
            rr_throughput *= w;
            pdf_w = ps->pdf;
            measure = PathMeasure::SolidAngle;
            prev.pdf_rev = convert_to_area(medium->phase().pdf(ps->wo, wi), v, prev) * edge.pdf_rev;
            prev.measure_rev = PathMeasure::Area;
            ray = Ray(v.p, ps->wo);
        } else {
            if (!hit) {
                // A camera path escaping the scene ends on the environment: a vertex at
                // infinity whose density stays in solid angle (discrete after a delta lobe).
                const Emitter *env = scene.environment();
                if (mode == TransportMode::Radiance && env) {
                    v = PathVertex{};
                    v.kind = VertexKind::Emitter;
                    v.depth = depth;
                    v.infinite = true;
                    v.emitter = env;
                    v.n = -ray.d;
                    v.p = ray.o + ray.d;
                    v.beta = beta;
                    v.measure = measure;
                    v.pdf_fwd = pdf_w * edge.pdf_fwd;
                    path.e[path.n - 1] = edge;
                    path.e[path.n - 1].length = Infinity;
                    ++path.n;
                }
                break;
            }

            // --- A surface vertex with its forward density ------------------------------------
            v = PathVertex{};
            v.kind = VertexKind::Surface;
            v.depth = depth;
            v.si = si;
            v.p = si.p;
            v.n = si.n_g;
            v.medium = medium;
            v.beta = beta;
            v.measure = measure;
            v.pdf_fwd = measure == PathMeasure::Discrete ? pdf_w : convert_to_area(pdf_w, prev, v);
            if (media) v.pdf_fwd *= edge.pdf_fwd;
            path.e[path.n - 1] = edge;
            ++path.n;
            if (path.n >= cfg.max_vertices) break;

            // --- Scatter
            // --------------------------------------------------------------------------
            const BSDF *bsdf = si.bsdf();
            if (!bsdf) break;
            const Vec3 wi = si.to_local(si.wi);
            std::optional<BSDFSample> bs;
            if (presampled) {
                bs = presampled;
            } else {
                const Float u_lobe = sampler.next_1d();
                const Vec2 u = sampler.next_2d();
                bs = bsdf->sample(BSDFContext{mode}, si, wi, u_lobe, u);
            }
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

            // --- Reverse density of the predecessor: the adjoint walk sampling wi from wo ----
            const Float pdf_rev_w = bsdf->pdf(BSDFContext{adjoint}, si, bs->wo, wi,
                                              delta ? Measure::Discrete : Measure::SolidAngle);
            prev.pdf_rev = delta ? pdf_rev_w : convert_to_area(pdf_rev_w, v, prev);
            if (media) prev.pdf_rev *= edge.pdf_rev;
            prev.measure_rev = delta ? PathMeasure::Discrete : PathMeasure::Area;
            const Vec3 wo = si.to_world(bs->wo);
            ray = si.spawn_ray(wo);
            if (media && is_medium_transition(si)) medium = si.target_medium(wo);
        }

        // --- Russian roulette on the relative throughput [Mitsuba 0.6: q <= 0.95] -------------
        if (v.depth >= cfg.rr_depth) {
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

int continue_subpath(const Scene &scene, Sampler &sampler, TransportMode mode,
                     const WalkSettings &cfg, Subpath &path) {
    if (path.n < 2 || path.n >= cfg.max_vertices) return path.n;
    if (int(path.v.size()) < cfg.max_vertices) {
        path.v.resize(cfg.max_vertices);
        path.e.resize(cfg.max_vertices);
    }
    PathVertex &v = path.v[path.n - 1];
    const Vec3 wi = edge_direction(v, path.v[path.n - 2]);
    Ray ray;
    Float pdf_w = 0;
    PathMeasure measure = PathMeasure::SolidAngle;
    const Medium *medium = nullptr;
    if (v.kind == VertexKind::Surface) {
        const BSDF *bsdf = v.si.bsdf();
        if (!bsdf) return path.n;
        v.si.wi = wi;
        const Float u_lobe = sampler.next_1d();
        const Vec2 u = sampler.next_2d();
        auto bs = bsdf->sample(BSDFContext{mode}, v.si, v.si.to_local(wi), u_lobe, u);
        if (!bs || !(bs->pdf > 0)) return path.n;
        v.delta = bs->measure == Measure::Discrete;
        v.component = bs->sampled_component;
        v.sampled_flags = bs->sampled_flags;
        const Vec3 wo = normalize(v.si.to_world(bs->wo));
        ray = v.si.spawn_ray(wo);
        medium = scene.has_media() ? vertex_medium(scene, v, wo) : nullptr;
        pdf_w = bs->pdf;
        measure = v.delta ? PathMeasure::Discrete : PathMeasure::SolidAngle;
    } else if (v.kind == VertexKind::Medium && v.medium) {
        auto ps = v.medium->phase().sample(wi, sampler.next_2d());
        if (!ps) return path.n;
        v.delta = false;
        ray = Ray(v.p, ps->wo);
        medium = v.medium;
        pdf_w = ps->pdf;
    } else {
        return path.n;
    }
    return random_walk(scene, sampler, ray, v.beta, pdf_w, measure, mode, cfg, path, medium);
}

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
    // An orthographic sensor's direction is a Dirac delta: z_0 is a delta vertex (nothing
    // connects to it) and z_1 has its discrete probability, as after a specular lobe.
    const bool delta_dir = sensor.delta_direction();
    z0.delta = delta_dir;
    z0.degenerate = z0.degenerate || delta_dir;
    return random_walk(scene, sampler, cs->ray, cs->weight, pdf_dir,
                       delta_dir ? PathMeasure::Discrete : PathMeasure::SolidAngle,
                       TransportMode::Radiance, cfg, path, sensor.medium());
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
                           PathMeasure::Area, TransportMode::Importance, cfg, path, e->medium());
    }
    y0 = emitter_endpoint(e, *rs, pmf);
    path.n = 1;
    const Ray ray(offset_point(rs->p, rs->n, rs->offset_eps, rs->d), rs->d);
    return random_walk(scene, sampler, ray, rs->weight / pmf, rs->pdf_dir, PathMeasure::SolidAngle,
                       TransportMode::Importance, cfg, path, e->medium());
}

} // namespace speculum
