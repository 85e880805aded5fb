// Connections of a light and a camera subpath, and the MIS weights of the (s, t) strategies
// [Veach97, Sec. 10.2-10.3; pbrt-v4 ConnectBDPT / MISWeight; Mitsuba 0.6 libbidir].

#include "speculum/emitter/emitter.h"
#include "speculum/medium/medium.h"
#include "speculum/pathspace/bidir.h"
#include "speculum/pathspace/sms.h"
#include "speculum/sampler/sampler.h"
#include "speculum/scene/scene.h"

#include <array>
#include <cmath>

namespace speculum {

namespace {

constexpr int MaxPathVertices = 520;

bool has_normal(const PathVertex &v) {
    return v.kind == VertexKind::Surface || squared_norm(v.n) > 0;
}

} // namespace

Spectrum vertex_factor(const Scene &scene, const PathVertex &v, const PathVertex *prev,
                       const PathVertex &next, TransportMode mode, Measure measure) {
    const Vec3 d = edge_direction(v, next);
    switch (v.kind) {
    case VertexKind::Surface: {
        const BSDF *bsdf = v.si.bsdf();
        if (!bsdf || !prev) return {};
        const Vec3 wi = edge_direction(v, *prev);
        return bsdf->eval(BSDFContext{mode}, v.si, v.si.to_local(wi), v.si.to_local(d), measure);
    }
    case VertexKind::Emitter: {
        if (!v.emitter) return {};
        // At infinity: radiance (irradiance for directional lights) along the direction; the
        // |cos| belongs to the receiving vertex.
        if (v.infinite) return v.emitter->eval_ray(v.position_sample(), v.n);
        const Float c = has_normal(v) ? std::abs(dot(v.n, d)) : 1;
        return v.emitter->eval_ray(v.position_sample(), d) * c;
    }
    case VertexKind::Sensor:
        return Spectrum(scene.sensor().eval_importance(v.p, d) * std::abs(dot(v.n, d)));
    case VertexKind::Medium: {
        // sigma_s(p) times the phase function (no cosine) [Veach97, Eq. 3.22].
        if (!v.medium || !prev) return {};
        Spectrum sigma_s, sigma_a;
        v.medium->coefficients(v.p, sigma_s, sigma_a);
        return sigma_s * v.medium->phase().eval(edge_direction(v, *prev), d);
    }
    }
    return {};
}

bool vertices_visible(const Scene &scene, const PathVertex &a, const PathVertex &b) {
    if (a.infinite || b.infinite) {
        // An unbounded shadow ray from the finite vertex towards the one at infinity.
        const PathVertex &f = a.infinite ? b : a, &inf = a.infinite ? a : b;
        const Vec3 d = -inf.n;
        if (f.kind == VertexKind::Surface) return !scene.occluded(f.si.spawn_ray(d));
        return !scene.occluded(Ray(offset_point(f.p, f.n, f.eps(), d), d));
    }
    // Coincident (or non-finite) vertices have no edge between them: the shadow ray would have
    // no direction (a NaN ray, which Embree asserts on). The manifold walk can return such a
    // chain, a vertex collapsed onto its planar neighbour on the same mesh.
    if (!(squared_norm(b.p - a.p) > 0) || !std::isfinite(squared_norm(b.p - a.p))) return false;
    const PathVertex *src = &a, *dst = &b;
    if (src->kind != VertexKind::Surface && dst->kind == VertexKind::Surface) std::swap(src, dst);
    if (src->kind == VertexKind::Surface)
        return !scene.occluded(src->si.spawn_ray_to(dst->p, dst->n, dst->eps()));
    // Two endpoints (a light seen directly by the camera).
    const Vec3 dir = dst->p - src->p;
    const Vec3 o = offset_point(src->p, src->n, src->eps(), dir);
    const Vec3 t = offset_point(dst->p, dst->n, dst->eps(), -dir);
    const Vec3 d = t - o;
    const Float dist = norm(d);
    return !scene.occluded(Ray(o, d / dist, 0, dist * (1 - 1e-6)));
}

// --- MIS ------------------------------------------------------------------------------------

bool strategy_valid(const MisVertex *x, int n, int k, const StrategyOptions &opts) {
    if (k < 0 || k >= n) return false; // t = 0: light paths do not hit the lens
    const int t = n - k;
    // A delta-position light seen directly by the camera (s = 1, t = 1) has no pixel
    // footprint: no camera path can find it, so it is not a strategy either (Mitsuba).
    // Nor is an emitter at infinity connected to the lens (pbrt-v4 skips s = t = 1 too).
    // Light tracing alone may take the latter (StrategyOptions::infinite_light_image).
    if (n == 2 && k == 1 &&
        (x[0].degenerate ||
         (x[0].infinite && !(opts.light_tracing_only && opts.infinite_light_image))))
        return false;
    if (opts.light_tracing_only) return t == 1 && !x[k - 1].delta;
    if (t == 1 && !opts.light_image) return false;
    if (k == 0) return opts.hit_emitter && !x[0].degenerate && !x[0].unhittable;
    return !x[k - 1].delta && !x[k].delta;
}

Float mis_weight(const MisVertex *x, int n, int s, const StrategyOptions &opts) {
    if (!strategy_valid(x, n, s, opts)) return 0;
    // p_{k+1} / p_k = pdf_light(x_k) / pdf_camera(x_k): moving the connection towards the
    // camera; the Dirac factors of vertices next to delta vertices cancel in the products.
    auto ratio = [](Float num, Float den) { return den > 0 ? num / den : Float(0); };
    // Next-event estimation replaces the light-origin density of x_0 in strategy 1 (t >= 2).
    auto correction = [&](int k) -> double {
        if (k != 1 || n < 3 || !opts.sample_direct || !(x[0].pdf_direct > 0)) return 1;
        return x[0].pdf_light > 0 ? x[0].pdf_direct / x[0].pdf_light : 1;
    };
    const double cs = correction(s);
    double sum = 1, r = 1;
    for (int k = s + 1; k < n; ++k) {
        r *= ratio(x[k - 1].pdf_light, x[k - 1].pdf_camera);
        const double rk = r * correction(k) / cs;
        if (strategy_valid(x, n, k, opts)) sum += rk * rk;
    }
    r = 1;
    for (int k = s - 1; k >= 0; --k) {
        r *= ratio(x[k].pdf_camera, x[k].pdf_light);
        const double rk = r * correction(k) / cs;
        if (strategy_valid(x, n, k, opts)) sum += rk * rk;
    }
    return Float(1 / sum);
}

// --- Connections ----------------------------------------------------------------------------

Connection connect(const Scene &scene, Sampler &sampler, Subpath &light, int s, Subpath &camera,
                   int t, bool sample_direct, const StrategyOptions &opts, MisVertex *mis_path,
                   PathVertex *full_path) {
    Connection c;
    const int n = s + t;
    if (t < 1 || n < 2 || n > MaxPathVertices) return c;
    const Sensor &sensor = scene.sensor();
    PathVertex fresh; // an endpoint sampled by this strategy (s = 1 or t = 1)
    const PathVertex *a = s >= 1 ? &light[s - 1] : nullptr; // light-side end
    // Camera-side end (a fresh sensor point for t = 1 with sample_direct).
    const PathVertex *b = t == 1 && sample_direct ? nullptr : &camera[t - 1];
    const PathVertex *aprev = s >= 2 ? &light[s - 2] : nullptr;
    const PathVertex *bprev = t >= 2 ? &camera[t - 2] : nullptr;
    // The environment vertex of an escaped camera path only serves s = 0.
    if (b && b->infinite && s >= 1) return c;

    // --- The unweighted contribution of the strategy ------------------------------------
    if (s == 0) {
        // The camera path hit an emitter.
        const Emitter *e = b->light();
        if (!e || !bprev) return c;
        if (b->infinite)
            c.value = b->beta * e->eval_environment(-b->n);
        else if (b->kind == VertexKind::Surface)
            c.value = b->beta * e->eval(b->si, b->si.wi);
        else
            return c;
    } else if (t == 1) {
        // Connect a light vertex to the camera: the contribution splats. Nothing connects to a
        // sensor whose direction is a Dirac delta (orthographic): t = 1 is no strategy there.
        if (!a->connectible() || sensor.delta_direction()) return c;
        if (a->infinite) {
            // The environment seen directly (light tracing only): the ray from a lens point
            // along -n. W_pos / p(z_0) = 1 for a uniform lens point (and for a pinhole).
            if (s != 1 || a->degenerate || !opts.light_tracing_only || !opts.infinite_light_image)
                return c;
            if (sample_direct) {
                const Vec2i fs = sensor.film().size();
                auto cs =
                    sensor.sample_ray(Vec2(Float(fs.x) / 2, Float(fs.y) / 2), sampler.next_2d());
                if (!cs) return c;
                fresh.kind = VertexKind::Sensor;
                fresh.p = cs->ray.o;
                fresh.n = normalize(sensor.forward());
                fresh.degenerate = sensor.is_pinhole();
                fresh.beta = Spectrum(1);
                fresh.pdf_fwd = sensor.pdf_position(fresh.p);
                b = &fresh;
            }
            const Vec3 d = -a->n;
            const Float we = sensor.eval_importance(b->p, d, &c.film_pos);
            if (!(we > 0)) return c;
            c.value = a->beta * vertex_factor(scene, *a, nullptr, *b, TransportMode::Importance) *
                      (we * std::abs(dot(b->n, d))) * b->beta;
        } else if (sample_direct) {
            auto ds = sensor.sample_direct(a->p, sampler.next_2d());
            if (!ds) return c;
            fresh.kind = VertexKind::Sensor;
            fresh.p = ds->p;
            fresh.n = ds->n;
            fresh.film_pos = ds->film_pos;
            fresh.degenerate = ds->delta;
            fresh.beta = Spectrum(1);
            fresh.pdf_fwd = sensor.pdf_position(ds->p);
            b = &fresh;
            c.film_pos = ds->film_pos;
            c.value = a->beta * vertex_factor(scene, *a, aprev, *b, TransportMode::Importance) *
                      ds->value;
        } else {
            if (sensor.eval_importance(b->p, normalize(a->p - b->p), &c.film_pos) <= 0) return c;
            c.value = a->beta * vertex_factor(scene, *a, aprev, *b, TransportMode::Importance) *
                      vertex_factor(scene, *b, nullptr, *a, TransportMode::Radiance) * b->beta /
                      edge_dist2(*a, *b);
        }
    } else if (s == 1 && sample_direct) {
        // Next-event estimation: a fresh point on an emitter, seen from z_{t-1}.
        if (!b->connectible()) return c;
        Float u_sel = sampler.next_1d();
        const Vec2 u = sampler.next_2d();
        Float pmf = 0;
        const Emitter *e = scene.sample_emitter(u_sel, pmf);
        if (!e) return c;
        auto ds = e->sample_direct(b->p, u);
        if (!ds || !(ds->pdf_w > 0)) return c;
        fresh.kind = VertexKind::Emitter;
        fresh.emitter = e;
        fresh.p = ds->p;
        fresh.n = ds->n;
        fresh.offset_eps = ds->offset_eps;
        fresh.degenerate = (e->flags() & EmitterFlags::DeltaPosition) != 0;
        if (e->flags() & EmitterFlags::Infinite) {
            // A direction: its next-event density (solid angle, or discrete) is the one light
            // tracing gives it, so no pdf_direct correction is needed.
            fresh.infinite = true;
            fresh.n = -ds->d;
            fresh.degenerate = e->is_delta();
        }
        fresh.pdf_fwd = light_origin_pdf(scene, fresh);
        a = &fresh;
        c.value = b->beta * vertex_factor(scene, *b, bprev, *a, TransportMode::Radiance) *
                  ds->value / pmf;
    } else {
        // Two stored vertices joined by a deterministic edge: G without cosines (they are
        // inside the vertex factors).
        if (!a->connectible() || !b->connectible()) return c;
        c.value = a->beta * vertex_factor(scene, *a, aprev, *b, TransportMode::Importance) *
                  vertex_factor(scene, *b, bprev, *a, TransportMode::Radiance) * b->beta /
                  edge_dist2(*a, *b);
    }
    if (c.value.is_black()) return c;
    // Paths the specular-manifold-sampling strategy owns (weight 0 here; sms.h); L S E only
    // with the light image, where its splats go. Both strategies own only paths that s = 0
    // alone samples (sms_hit_only): with s >= 1 the connection edge joins two connectible
    // vertices, so only the hits need the test.
    if (opts.sms_partition && s == 0) {
        auto vertex = [&](int i) -> const PathVertex & {
            if (i < s) return i == s - 1 ? *a : light[i];
            const int j = n - 1 - i;
            return j == t - 1 ? *b : camera[j];
        };
        // The connection's vertices x_{s-1}, x_s are not in the discrete component.
        auto dirac = [&](int i) { return i != s - 1 && i != s && vertex(i).delta; };
        auto vertex_ptr = [&](int i) { return &vertex(i); };
        if (n >= (opts.light_image ? 3 : 4) &&
            sms_light_end_takes(scene, n, vertex_ptr, dirac, opts.sms_max_depth,
                                opts.sms_max_specular, opts.sms_hit_ratio))
            return c;
        if (opts.sms_interior && sms_interior_index(n, vertex_ptr, dirac, opts.sms_max_depth,
                                                    opts.sms_max_specular) >= 0)
            return c;
    }
    // The connection edge: visibility, and in media its transmittance and edge densities.
    const bool media = scene.has_media();
    Float conn_fwd = 1, conn_rev = 1;
    c.depth = a ? a->depth + b->depth + 1 : b->depth;
    if (a) {
        if (media) {
            const EdgeTransport et = edge_transport(scene, *a, *b, TransportMode::Importance);
            if (!et.open || et.transmittance.is_black()) return c;
            c.value *= et.transmittance;
            conn_fwd = et.pdf_fwd;
            conn_rev = et.pdf_rev;
            c.depth += et.crossings;
        } else if (!vertices_visible(scene, *a, *b)) {
            return c;
        }
    }

    // --- The full path's densities, with the connection's neighbours recomputed ---------
    // A per-thread buffer (a local array of MaxPathVertices would be value-initialised, 20 KB of
    // memset, on every connection); every entry used below is assigned first.
    thread_local std::vector<MisVertex> local;
    if (!mis_path && int(local.size()) < n) local.resize(std::max(n, 64));
    MisVertex *x = mis_path ? mis_path : local.data();
    for (int i = 0; i < s; ++i) {
        const PathVertex &y = i == s - 1 ? *a : light[i];
        x[i] = {y.pdf_fwd, y.pdf_rev, y.delta, y.degenerate, 0, y.infinite};
    }
    for (int j = 0; j < t; ++j) {
        const PathVertex &z = j == t - 1 ? *b : camera[j];
        x[n - 1 - j] = {z.pdf_rev, z.pdf_fwd, z.delta, z.degenerate, 0, z.infinite};
    }
    if (s == 0) {
        x[0].pdf_light = light_origin_pdf(scene, *b);
        x[0].delta = false;
        x[0].degenerate = false;
        PathVertex as_emitter;
        if (b->infinite) {
            as_emitter = *b;
        } else {
            as_emitter.kind = VertexKind::Emitter;
            as_emitter.emitter = b->light();
            as_emitter.p = b->p;
            as_emitter.n = b->n;
            as_emitter.uv = b->si.uv;
        }
        x[1].pdf_light = vertex_pdf(scene, as_emitter, nullptr, *bprev, TransportMode::Importance);
        if (media) x[1].pdf_light *= camera.e[t - 2].pdf_rev;
    } else {
        // Edge densities: the connection edge's from edge_transport, the neighbouring edges'
        // reverse densities as the walks cached them.
        x[s - 1].delta = x[s].delta = false;
        x[s - 1].pdf_camera = vertex_pdf(scene, *b, bprev, *a, TransportMode::Radiance) * conn_rev;
        if (s >= 2) {
            x[s - 2].pdf_camera = vertex_pdf(scene, *a, b, *aprev, TransportMode::Radiance);
            if (media) x[s - 2].pdf_camera *= light.e[s - 2].pdf_rev;
        }
        x[s].pdf_light = vertex_pdf(scene, *a, aprev, *b, TransportMode::Importance) * conn_fwd;
        if (t >= 2) {
            x[s + 1].pdf_light = vertex_pdf(scene, *b, a, *bprev, TransportMode::Importance);
            if (media) x[s + 1].pdf_light *= camera.e[t - 2].pdf_rev;
        }
    }
    if (media && s >= 1)
        x[0].unhittable = emitter_on_null_boundary(scene, (s == 1 ? a : &light[0])->light());
    // --- Next-event estimation's density of x_0 (area emitters; delta lights agree anyway) --
    if (opts.sample_direct && n >= 3) {
        const PathVertex &v0 = s == 0 ? *b : (s == 1 ? *a : light[0]);
        const PathVertex &v1 = s >= 2 ? light[1] : (s == 1 ? *b : *bprev);
        const Emitter *e = v0.light();
        if (e && (e->flags() & EmitterFlags::Surface)) {
            SurfaceInteraction si0;
            si0.p = v0.p;
            si0.n_g = v0.n;
            const Float pdf_w = e->pdf_direct(v1.p, si0) * scene.emitter_pmf(e);
            x[0].pdf_direct = convert_to_area(pdf_w, v1, v0);
        }
    }

    if (full_path) {
        for (int i = 0; i < s; ++i) full_path[i] = i == s - 1 ? *a : light[i];
        for (int j = 0; j < t; ++j) full_path[n - 1 - j] = j == t - 1 ? *b : camera[j];
        if (s >= 1) full_path[s - 1].delta = false;
        full_path[s].delta = false;
    }

    if (opts.light_tracing_only)
        c.weight = strategy_valid(x, n, s, opts) ? 1 : 0;
    else
        c.weight = mis_weight(x, n, s, opts);
    c.valid = c.weight > 0;
    return c;
}

// --- Full paths -----------------------------------------------------------------------------

namespace {

/// x_0 of a full path as an emitter endpoint (an emitting surface hit by a camera path).
PathVertex light_endpoint(const PathVertex &v) {
    if (v.kind == VertexKind::Emitter) return v;
    PathVertex e;
    e.kind = VertexKind::Emitter;
    e.emitter = v.light();
    e.p = v.p;
    e.n = v.n;
    e.uv = v.si.uv;
    return e;
}

/// Density of `from` (reached from `prev`) sampling `to`: discrete after a delta lobe.
Float neighbour_pdf(const Scene &scene, const PathVertex &from, const PathVertex *prev,
                    const PathVertex &to, TransportMode mode) {
    if (from.kind == VertexKind::Surface && from.delta && prev) {
        const Vec3 wi = from.si.to_local(edge_direction(from, *prev));
        const Vec3 wo = from.si.to_local(edge_direction(from, to));
        return from.si.bsdf()->pdf(BSDFContext{mode}, from.si, wi, wo, Measure::Discrete);
    }
    // A Dirac-direction sensor (orthographic) chooses its successor with a discrete probability.
    if (from.kind == VertexKind::Sensor && scene.sensor().delta_direction())
        return scene.sensor().pdf_direction(from.p, edge_direction(from, to));
    return vertex_pdf(scene, from, prev, to, mode);
}

} // namespace

Spectrum path_contribution(const Scene &scene, const PathVertex *x, int n) {
    if (n < 2) return {};
    for (int i = 0; i < n; ++i)
        if (x[i].delta) return {};
    const PathVertex e0 = light_endpoint(x[0]);
    if (!e0.emitter) return {};
    const Vec3 d01 = edge_direction(x[0], x[1]);
    // At infinity: Le in solid-angle measure (no cosine at x_0, no 1/d^2 on its edge).
    Spectrum f = e0.emitter->eval_ray(e0.position_sample(), d01) *
                 (has_normal(e0) && !e0.infinite ? std::abs(dot(e0.n, d01)) : 1);
    for (int i = 1; i + 1 < n; ++i) {
        f *= vertex_factor(scene, x[i], &x[i + 1], x[i - 1], TransportMode::Radiance);
        if (has_normal(x[i])) f *= std::abs(dot(x[i].n, edge_direction(x[i], x[i + 1])));
    }
    for (int i = 1; i < n; ++i) f = f / edge_dist2(x[i], x[i - 1]);
    if (scene.has_media())
        for (int i = 0; i + 1 < n; ++i) {
            if (f.is_black()) return f;
            f *= edge_transport(scene, x[i], x[i + 1]).transmittance;
        }
    const PathVertex &cam = x[n - 1];
    const Sensor &sensor = scene.sensor();
    const Vec3 dc = edge_direction(cam, x[n - 2]);
    const Float w_pos = sensor.is_pinhole() ? 1 : sensor.pdf_position(cam.p);
    return f * (w_pos * sensor.eval_importance(cam.p, dc) * std::abs(dot(cam.n, dc)));
}

void path_densities(const Scene &scene, const PathVertex *x, int n, const StrategyOptions &opts,
                    MisVertex *out, EdgeTransport *edges) {
    const PathVertex e0 = light_endpoint(x[0]);
    for (int i = 0; i < n; ++i) {
        MisVertex &m = out[i];
        m = MisVertex{};
        m.delta = x[i].delta;
        m.degenerate = x[i].degenerate;
        // --- From the light side --------------------------------------------------------
        if (i == 0)
            m.pdf_light = light_origin_pdf(scene, e0);
        else if (i == 1)
            m.pdf_light = neighbour_pdf(scene, e0, nullptr, x[1], TransportMode::Importance);
        else
            m.pdf_light =
                neighbour_pdf(scene, x[i - 1], &x[i - 2], x[i], TransportMode::Importance);
        // --- From the camera side -------------------------------------------------------
        if (i == n - 1)
            m.pdf_camera = scene.sensor().pdf_position(x[i].p);
        else if (i == n - 2)
            m.pdf_camera = neighbour_pdf(scene, x[n - 1], nullptr, x[i], TransportMode::Radiance);
        else
            m.pdf_camera = neighbour_pdf(scene, x[i + 1], &x[i + 2], x[i], TransportMode::Radiance);
    }
    // --- Edge densities (media) -------------------------------------------------------------
    if (scene.has_media()) {
        for (int i = 0; i + 1 < n; ++i) {
            const EdgeTransport et = edge_transport(scene, x[i], x[i + 1]);
            out[i + 1].pdf_light *= et.pdf_fwd;
            out[i].pdf_camera *= et.pdf_rev;
            if (edges) edges[i] = et;
        }
    } else if (edges) {
        EdgeTransport vacuum;
        vacuum.open = true;
        vacuum.transmittance = Spectrum(1);
        vacuum.pdf_fwd = vacuum.pdf_rev = 1;
        for (int i = 0; i + 1 < n; ++i) edges[i] = vacuum;
    }
    out[0].degenerate = (e0.emitter->flags() & EmitterFlags::DeltaPosition) != 0 ||
                        (e0.infinite && e0.emitter->is_delta());
    out[0].infinite = e0.infinite;
    out[0].unhittable = emitter_on_null_boundary(scene, e0.emitter);
    if (opts.sample_direct && n >= 3 && (e0.emitter->flags() & EmitterFlags::Surface)) {
        SurfaceInteraction si0;
        si0.p = e0.p;
        si0.n_g = e0.n;
        const Float pdf_w = e0.emitter->pdf_direct(x[1].p, si0) * scene.emitter_pmf(e0.emitter);
        out[0].pdf_direct = convert_to_area(pdf_w, x[1], e0);
    }
}

double strategy_density(const MisVertex *x, int n, int s, const StrategyOptions &opts) {
    double p = 1;
    for (int i = 0; i < n; ++i) p *= i < s ? x[i].pdf_light : x[i].pdf_camera;
    if (s == 1 && n >= 3 && opts.sample_direct && x[0].pdf_direct > 0 && x[0].pdf_light > 0)
        p *= x[0].pdf_direct / x[0].pdf_light;
    return p;
}

// --- Verification ---------------------------------------------------------------------------

namespace {

bool close(double a, double b, double tol) {
    return std::abs(a - b) <= tol * std::max(std::abs(a), std::abs(b)) + 1e-30;
}

} // namespace

std::string verify(const Scene &scene, const Subpath &path, TransportMode mode, double tol) {
    const TransportMode adjoint =
        mode == TransportMode::Radiance ? TransportMode::Importance : TransportMode::Radiance;
    const Sensor &sensor = scene.sensor();
    auto fail = [](const char *what, int i, double cached, double fresh) {
        return std::string(what) + " of vertex " + std::to_string(i) + ": cached " +
               std::to_string(cached) + ", recomputed " + std::to_string(fresh);
    };
    if (path.n == 0) return {};
    const PathVertex &v0 = path[0];
    // Re-traced edges start from offset points, the walks' from offset ray origins: distances
    // differ by the offsets (relative 1e-4 of the scene's scale), which moves the media's
    // densities by sigma_t times that.
    const bool media = scene.has_media();
    const double edge_tol = std::max(tol, 1e-3);

    // --- Endpoint ---------------------------------------------------------------------------
    if (v0.kind == VertexKind::Sensor) {
        if (!close(v0.pdf_fwd, sensor.pdf_position(v0.p), tol))
            return fail("pdf_fwd", 0, v0.pdf_fwd, sensor.pdf_position(v0.p));
    } else if (v0.kind == VertexKind::Emitter) {
        const Float pdf = light_origin_pdf(scene, v0);
        if (!close(v0.pdf_fwd, pdf, tol)) return fail("pdf_fwd", 0, v0.pdf_fwd, pdf);
    }
    for (int i = 1; i < path.n; ++i) {
        const PathVertex &v = path[i], &u = path[i - 1];
        // Directions are the traced edges' (positions carry the ray offsets' rounding); the
        // area conversions use the positions.
        const Vec3 d = path.e[i - 1].d;

        // --- Forward density of v, from u ----------------------------------------------------
        Float pdf_fwd = 0, pdf_w = 0;
        Spectrum f;
        if (u.kind == VertexKind::Surface) {
            const BSDF *bsdf = u.si.bsdf();
            const Measure m =
                v.measure == PathMeasure::Discrete ? Measure::Discrete : Measure::SolidAngle;
            const Vec3 wi = u.si.to_local(-path.e[i - 2].d), wo = u.si.to_local(d);
            pdf_w = bsdf->pdf(BSDFContext{mode}, u.si, wi, wo, m);
            f = bsdf->eval(BSDFContext{mode}, u.si, wi, wo, m);
            pdf_fwd = m == Measure::Discrete ? pdf_w : convert_to_area(pdf_w, u, v);
        } else if (u.kind == VertexKind::Medium) {
            const Vec3 wi = -path.e[i - 2].d;
            Spectrum sigma_s, sigma_a;
            u.medium->coefficients(u.p, sigma_s, sigma_a);
            pdf_w = u.medium->phase().pdf(wi, d);
            f = sigma_s * u.medium->phase().eval(wi, d);
            pdf_fwd = v.measure == PathMeasure::Discrete ? pdf_w : convert_to_area(pdf_w, u, v);
        } else if (u.kind == VertexKind::Sensor) {
            pdf_w = sensor.pdf_direction(u.p, d);
            // W_pos / pdf_position = 1 is already in beta_0.
            f = Spectrum(sensor.eval_importance(u.p, d) * std::abs(dot(u.n, d)));
            // A Dirac direction (orthographic): discrete, like a delta lobe's successor.
            pdf_fwd = v.measure == PathMeasure::Discrete ? pdf_w : convert_to_area(pdf_w, u, v);
        } else if (u.infinite) {
            // From infinity: the disk point's density, times |cos| at v.
            pdf_w = u.emitter->pdf_ray_position(u.position_sample());
            f = u.emitter->eval_ray(u.position_sample(), u.n);
            pdf_fwd = convert_to_area(pdf_w, u, v);
        } else {
            pdf_w = u.emitter->pdf_ray_direction(u.position_sample(), d);
            f = u.emitter->eval_ray(u.position_sample(), d) *
                (has_normal(u) ? std::abs(dot(u.n, d)) : 1);
            pdf_fwd = convert_to_area(pdf_w, u, v);
        }
        // --- The edge u-v in media: its densities and transmittance against a re-trace -----
        const PathEdge &e = path.e[i - 1];
        if (media) {
            const EdgeTransport et = edge_transport(scene, u, v, mode);
            if (!close(e.pdf_fwd, et.pdf_fwd, edge_tol))
                return fail("edge pdf_fwd", i - 1, e.pdf_fwd, et.pdf_fwd);
            if (!close(e.pdf_rev, et.pdf_rev, edge_tol))
                return fail("edge pdf_rev", i - 1, e.pdf_rev, et.pdf_rev);
            for (int ch = 0; ch < 3; ++ch)
                if (!close(e.transmittance[ch], et.transmittance[ch], edge_tol))
                    return fail("edge transmittance", i - 1, e.transmittance[ch],
                                et.transmittance[ch]);
            pdf_fwd *= e.pdf_fwd;
        }
        if (!close(v.pdf_fwd, pdf_fwd, tol)) return fail("pdf_fwd", i, v.pdf_fwd, pdf_fwd);

        // --- Throughput: beta_v = beta_u f T / (pdf_w q_u pdf_edge) --------------------------
        Spectrum beta = u.beta * f / (pdf_w * u.rr);
        if (media) beta = beta * e.transmittance / e.pdf_fwd;
        for (int ch = 0; ch < 3; ++ch)
            if (!close(v.beta[ch], beta[ch], tol)) return fail("beta", i, v.beta[ch], beta[ch]);

        // --- Reverse density of u, from v (when v scattered towards a successor) -------------
        if (i + 1 < path.n) {
            Float pdf_rev = 0;
            if (v.kind == VertexKind::Medium) {
                pdf_rev =
                    convert_to_area(v.medium->phase().pdf(path.e[i].d, -path.e[i - 1].d), v, u);
            } else {
                const Vec3 wi = v.si.to_local(path.e[i].d), wo = v.si.to_local(-path.e[i - 1].d);
                const Measure m = v.delta ? Measure::Discrete : Measure::SolidAngle;
                pdf_rev = v.si.bsdf()->pdf(BSDFContext{adjoint}, v.si, wi, wo, m);
                if (!v.delta) pdf_rev = convert_to_area(pdf_rev, v, u);
            }
            if (media) pdf_rev *= e.pdf_rev;
            if (!close(u.pdf_rev, pdf_rev, tol)) return fail("pdf_rev", i - 1, u.pdf_rev, pdf_rev);
        }
    }
    return {};
}

} // namespace speculum
