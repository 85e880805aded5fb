#include "speculum/medium/transport.h"
#include "speculum/bsdf/bsdf.h"
#include "speculum/medium/medium.h"
#include "speculum/scene/scene.h"

namespace speculum {

namespace {

/// Crossings beyond which a segment counts as blocked even when the caller sets no limit.
constexpr int CrossingCap = 1024;

/// Walks the segment boundary by boundary. `on_segment(medium, ray, tmax)` is called for every
/// piece, `on_boundary(si)` for every index-matched surface (it returns the surface's weight);
/// returns false if a blocking surface was hit or too many crossings were needed.
template <typename Segment, typename Boundary>
bool walk_segment(const Scene &scene, const Ray &ray, const Medium *&medium, int max_crossings,
                  int *crossings, Segment &&on_segment, Boundary &&on_boundary) {
    Ray r(ray.o, ray.d, 0, ray.tmax);
    int n = 0;
    for (;;) {
        SurfaceInteraction si;
        if (!scene.intersect(r, si)) {
            on_segment(medium, r, r.tmax);
            if (crossings) *crossings = n;
            return true;
        }
        on_segment(medium, r, si.t);
        const BSDF *bsdf = si.bsdf();
        ++n;
        if (!bsdf || !(bsdf->flags() & BSDFFlags::Null) ||
            n > (max_crossings < 0 ? CrossingCap : max_crossings))
            return false;
        if (!on_boundary(si)) return false;
        if (si.is_medium_transition()) {
            if (si.target_medium(-r.d) != medium) return false;
            medium = si.target_medium(r.d);
        }
        // Continue from just beyond the boundary; the remaining length shrinks by the distance
        // travelled to the offset origin.
        const Vec3 o = si.offset_origin(r.d);
        const Float travelled = dot(o - r.o, r.d);
        r = Ray(o, r.d, 0, r.tmax - travelled);
        if (!(r.tmax > 0)) {
            if (crossings) *crossings = n;
            return true;
        }
    }
}

} // namespace

Spectrum eval_transmittance(const Scene &scene, const Ray &ray, const Medium *medium,
                            Sampler &sampler, int max_crossings, int *crossings) {
    Spectrum tr(1);
    const bool open = walk_segment(
        scene, ray, medium, max_crossings, crossings,
        [&](const Medium *m, const Ray &r, Float tmax) {
            if (m && tr.max_component() > 0) tr *= m->eval_transmittance(r, tmax, sampler);
        },
        [&](const SurfaceInteraction &si) {
            // The discrete weight of the Null lobe for straight-through transport.
            BSDFContext ctx;
            ctx.type_mask = BSDFFlags::Null;
            const Vec3 wi = si.to_local(-ray.d), wo = si.to_local(ray.d);
            tr *= si.bsdf()->eval(ctx, si, wi, wo, Measure::Discrete);
            return tr.max_component() > 0;
        });
    return open ? tr : Spectrum(0);
}

const Medium *medium_after(const Scene &scene, const Ray &ray, const Medium *medium,
                           int max_crossings) {
    const bool open = walk_segment(
        scene, ray, medium, max_crossings, nullptr, [](const Medium *, const Ray &, Float) {},
        [](const SurfaceInteraction &) { return true; });
    return open ? medium : nullptr;
}

} // namespace speculum
