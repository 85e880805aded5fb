// Veach's lens perturbation and the specular-chain retracing the perturbations share
// [Veach97, Sec. 11.4.2.2].

#include "speculum/mutation/lens.h"

#include "speculum/sampler/sampler.h"
#include "speculum/scene/scene.h"
#include "speculum/sensor/sensor.h"

#include <cmath>

namespace speculum {

double camera_area_density(const Path &y) {
    const int n = y.n;
    const double edge = y.edge(n - 2).pdf_rev;
    return edge > 0 ? y.densities()[n - 2].pdf_camera / edge : 0;
}

int first_diffuse_from_camera(const Path &x) {
    for (int c = x.n - 2; c >= 1; --c)
        if (!x.x[c].delta) return c;
    return -1;
}

bool follow_delta_component(PathVertex &v, const BSDF &bsdf, TransportMode mode, Vec3 &d) {
    BSDFContext ctx{mode};
    ctx.type_mask = BSDFFlags::Delta;
    ctx.component = v.component;
    const Vec3 wi = -d;
    v.si.wi = wi;
    auto bs = bsdf.sample(ctx, v.si, v.si.to_local(wi), 0.5, Vec2(0.5, 0.5));
    if (!bs || bs->measure != Measure::Discrete || !(bs->pdf > 0)) return false;
    if (v.component >= 0 && bs->sampled_component != v.component) return false;
    v.delta = true;
    v.sampled_flags = bs->sampled_flags;
    d = normalize(v.si.to_world(bs->wo));
    return true;
}

bool retrace_vertex(const Scene &scene, Ray ray, const Medium *medium, const Vec3 &origin,
                    const PathVertex &like, Float dist, PathVertex &out) {
    if (!scene.has_media())
        return like.kind == VertexKind::Surface && trace_vertex(scene, ray, out);
    constexpr int MaxCrossings = 64; // as edge_transport
    const bool to_medium = like.kind == VertexKind::Medium;
    const Vec3 d = ray.d;
    for (int crossings = 0; crossings <= MaxCrossings; ++crossings) {
        SurfaceInteraction si;
        const bool hit = scene.intersect(ray, si);
        // --- The kept distance is reached first: a medium vertex -----------------------------
        if (to_medium && (!hit || dot(si.p - origin, d) > dist)) {
            if (!medium) return false;
            out = PathVertex{};
            out.kind = VertexKind::Medium;
            out.medium = medium;
            out.p = origin + d * dist;
            out.beta = Spectrum(1);
            return true;
        }
        if (!hit) return false;
        // --- An index-matched boundary: no vertex, the medium on its far side ----------------
        const BSDF *bsdf = si.bsdf();
        if (bsdf && bsdf->flags() == BSDFFlags::Null) {
            if (is_medium_transition(si)) medium = si.target_medium(d);
            ray = si.spawn_ray(d);
            continue;
        }
        if (to_medium) return false; // a surface before the medium vertex
        out = PathVertex{};
        out.kind = VertexKind::Surface;
        out.si = si;
        out.p = si.p;
        out.n = si.n_g;
        out.medium = medium;
        out.beta = Spectrum(1);
        return true;
    }
    return false;
}

bool retrace_vertex(const Scene &scene, const PathVertex &from, const Vec3 &d,
                    const PathVertex &like, Float dist, PathVertex &out) {
    const Ray ray = from.kind == VertexKind::Surface
                        ? from.si.spawn_ray(d)
                        : Ray(offset_point(from.p, from.n, from.eps(), d), d);
    const Medium *medium = scene.has_media() ? vertex_medium(scene, from, d) : nullptr;
    return retrace_vertex(scene, ray, medium, from.p, like, dist, out);
}

bool retraceable_edges(const Path &p, int lo, int hi) {
    for (int i = lo; i < hi; ++i)
        if (p.edge(i).partial_crossings > 0) return false;
    return true;
}

bool depth_allowed(const Path &y, int max_depth, bool exclude_direct, bool exclude_chains) {
    if (max_depth >= 0 && y.depth() > max_depth) return false;
    if (exclude_chains && specular_chain_path(y)) return false;
    return !(exclude_direct && y.depth() <= 2);
}

bool trace_specular_chain(const Scene &scene, const Path &x, PathVertex *out, int start, int step,
                          int stop, Vec3 d, TransportMode mode) {
    const int first = start + step;
    const Float dist = norm(x.x[first].p - x.x[start].p);
    if (!retrace_vertex(scene, out[start], d, x.x[first], dist, out[first])) return false;
    return trace_specular_chain_from(scene, x, out, first, step, stop, d, mode);
}

bool trace_specular_chain_from(const Scene &scene, const Path &x, PathVertex *out, int first,
                               int step, int stop, Vec3 d, TransportMode mode) {
    for (int i = first - step;;) {
        const int next = i + step;
        PathVertex &v = out[next];
        if (next != first &&
            !retrace_vertex(scene, out[i], d, x.x[next], norm(x.x[next].p - x.x[i].p), v))
            return false;
        if (v.kind == VertexKind::Medium) {
            // A medium vertex (smooth phase function) can only end the chain.
            v.component = -1;
            v.delta = false;
            return next == stop;
        }
        const BSDF *bsdf = v.si.bsdf();
        if (!bsdf) return false;
        v.component = x.x[next].component;
        if (next == stop) {
            // The chain ends on a vertex with a smooth part (a connection or a perturbation).
            if (!bsdf->has_smooth()) return false;
            v.delta = false;
            return true;
        }
        if (!x.x[next].delta) return false;
        // --- The same delta component as in x: a deterministic direction --------------------
        if (!follow_delta_component(v, *bsdf, mode, d)) return false;
        i = next;
    }
}

bool trace_camera_chain(const Scene &scene, const Path &x, const Vec2 &film, int c,
                        PathVertex *out) {
    const int n = x.n;
    const Sensor &sensor = scene.sensor();
    const Vec2i size = sensor.film().size();
    if (!(film.x >= 0 && film.y >= 0 && film.x < size.x && film.y < size.y)) return false;
    auto cs = sensor.sample_ray(film, Vec2(0.5, 0.5));
    if (!cs) return false;
    out[n - 1] = x.x[n - 1];
    out[n - 1].film_pos = film;
    Ray ray = cs->ray;
    if (sensor.delta_direction()) {
        // Orthographic: the film point itself moves (a translation of the film position, so the
        // film offset's density maps to a constant area density on the film), the direction is
        // the camera axis; z_{n-2} follows with discrete probability 1.
        out[n - 1].p = cs->ray.o;
    } else if (!sensor.is_pinhole()) {
        // Thin lens: keep x's lens point and aim at the in-focus point of the film position,
        // where the rays through every lens point meet (found from the rays through the lens
        // centre and through its rim) [as Mitsuba 0.6's perturbations].
        auto rim = sensor.sample_ray(film, Vec2(1, 0.5));
        if (!rim) return false;
        const Vec3 w = cs->ray.o - rim->ray.o, d1 = cs->ray.d, d2 = rim->ray.d;
        const Float b = dot(d1, d2), den = 1 - b * b;
        if (!(den > 0)) return false;
        const Float t1 = (b * dot(d2, w) - dot(d1, w)) / den;
        const Vec3 focus = cs->ray.o + d1 * t1;
        ray = Ray(x.x[n - 1].p, normalize(focus - x.x[n - 1].p), cs->ray.tmin, cs->ray.tmax);
    }
    const Medium *medium = scene.has_media() ? sensor.medium() : nullptr;
    if (!retrace_vertex(scene, ray, medium, out[n - 1].p, x.x[n - 2],
                        norm(x.x[n - 2].p - x.x[n - 1].p), out[n - 2]))
        return false;
    return trace_specular_chain_from(scene, x, out, n - 2, -1, c, ray.d, TransportMode::Radiance);
}

Float LensPerturbation::suitability(const Path &x) const {
    if (x.n < 3) return 0;
    const int c = first_diffuse_from_camera(x);
    return c >= 1 && x.is_connectible(c) && x.is_connectible(c - 1) ? 1 : 0;
}

bool LensPerturbation::sample(const Scene &scene, Sampler &rng, const Path &x, Path &y,
                              MutationRecord &rec) {
    if (suitability(x) == 0) return false;
    const int n = x.n, c = first_diffuse_from_camera(x);

    // --- A film offset with density proportional to 1/r, uniform angle ---------------------
    const Float r = m_sizes.film.sample(rng.next_1d());
    const Float phi = 2 * Pi * rng.next_1d();
    const Vec2 film = x.film_pos() + Vec2(r * std::cos(phi), r * std::sin(phi));

    // --- Retrace E S* D, keep x_0 .. x_{c-1}, reconnect --------------------------------------
    if (int(m_scratch.size()) < n) m_scratch.resize(n);
    for (int i = 0; i < c; ++i) m_scratch[i] = x.x[i];
    if (!trace_camera_chain(scene, x, film, c, m_scratch.data())) return false;
    if (!y.assign(scene, m_scratch.data(), n) || !y.strategy_valid(c)) return false;
    if (!depth_allowed(y, m_sizes.max_depth, m_sizes.exclude_direct, m_sizes.exclude_chains)) return false;
    if (!path_visible(scene, y.x[c - 1], y.x[c])) return false;
    rec.l = c - 1;
    rec.m = scene.sensor().delta_direction() ? n : n - 1; // an orthographic film point moves
    // Directions recomputed from the offset ray hits can leave the jump range: no move.
    return Q(scene, x, y, rec) > 0;
}

Float LensPerturbation::Q(const Scene &scene, const Path &source, const Path &proposal,
                          const MutationRecord &rec) const {
    const int n = proposal.n, c = rec.l + 1;
    if (source.n != n || !proposal.strategy_valid(c)) return 0;
    // Both paths' retraced edges must be retraceable (the move and its reverse exist).
    if (!retraceable_edges(source, c, n - 1) || !retraceable_edges(proposal, c, n - 1)) return 0;
    const double lum = proposal.contribution_in(scene, c).luminance();
    if (!(lum > 0)) return 0;
    const Vec2 d = proposal.film_pos() - source.film_pos();
    const Float g = m_sizes.film.pdf_plane(std::sqrt(d.x * d.x + d.y * d.y));
    const double t = g * m_sizes.film_area * camera_area_density(proposal);
    return std::isfinite(t) ? Float(t / lum) : 0;
}

} // namespace speculum
