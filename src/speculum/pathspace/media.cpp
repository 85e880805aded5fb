// Segments of the bidirectional core through participating media and index-matched boundaries
// (see "Media" in bidir.h) [Veach97, Sec. 3.6; Mitsuba 0.6 libbidir PathEdge::pathConnect and
// evalTransmittance, pdfSuccess / pdfSuccessRev / pdfFailure].

#include "speculum/bsdf/bsdf.h"
#include "speculum/emitter/emitter.h"
#include "speculum/geometry/shape.h"
#include "speculum/medium/medium.h"
#include "speculum/pathspace/bidir.h"
#include "speculum/scene/scene.h"
#include "speculum/sensor/sensor.h"

namespace speculum {

bool is_medium_transition(const SurfaceInteraction &si) {
    return si.shape && (si.shape->interior() || si.shape->exterior());
}

const Medium *vertex_medium(const Scene &scene, const PathVertex &v, const Vec3 &d) {
    switch (v.kind) {
    case VertexKind::Medium:
        return v.medium;
    case VertexKind::Surface:
        return is_medium_transition(v.si) ? v.si.target_medium(d) : v.medium;
    case VertexKind::Sensor:
        return scene.sensor().medium();
    case VertexKind::Emitter:
        return v.emitter ? v.emitter->medium() : nullptr;
    }
    return nullptr;
}

bool emitter_on_null_boundary(const Scene &scene, const Emitter *e) {
    if (!e || !scene.has_media() || !e->shape()) return false;
    const BSDF *bsdf = e->shape()->bsdf();
    return bsdf && bsdf->flags() == BSDFFlags::Null;
}

namespace {

constexpr int MaxCrossings = 64;

/// Walks the segment from `a` to the point (or, `to_infinity`, along the direction) of `b`:
/// transmittance and the edge densities of both directions.
EdgeTransport walk_segment(const Scene &scene, const PathVertex &a, const PathVertex &b,
                           bool to_infinity, TransportMode mode) {
    const TransportMode adjoint =
        mode == TransportMode::Radiance ? TransportMode::Importance : TransportMode::Radiance;
    EdgeTransport et;
    Ray ray;
    if (to_infinity) {
        const Vec3 d = -b.n;
        ray = Ray(offset_point(a.p, a.n, a.eps(), d), d);
    } else {
        Vec3 d = b.p - a.p;
        const Vec3 o = offset_point(a.p, a.n, a.eps(), d);
        const Vec3 t = offset_point(b.p, b.n, b.eps(), -d);
        d = t - o;
        const Float dist = norm(d);
        if (!(dist > 0)) return et;
        ray = Ray(o, d / dist, 0, dist * (1 - 1e-6));
    }
    const Medium *medium = vertex_medium(scene, a, ray.d);
    const bool a_medium = a.kind == VertexKind::Medium, b_medium = b.kind == VertexKind::Medium;
    Spectrum tr(1);
    Float fwd = 1, rev = 1;
    bool first = true;
    for (int crossings = 0;; ++crossings) {
        SurfaceInteraction si;
        bool hit = scene.intersect(ray, si);
        // The target surface itself, found a little early (single-precision intersection
        // after a re-originated piece): the segment has arrived.
        if (hit && b.kind == VertexKind::Surface && si.shape == b.si.shape &&
            norm(si.p - b.p) <= 1e-4 * (1 + norm(b.p)))
            hit = false;
        const Float tmax = hit ? si.t : ray.tmax;
        if (medium) {
            et.through_medium = true;
            const MediumDensity md = medium->eval_density(Ray(ray.o, ray.d), tmax);
            tr *= md.transmittance;
            fwd *= !hit && b_medium ? md.pdf_success : md.pdf_failure;
            rev *= first && a_medium ? md.pdf_success_rev : md.pdf_failure;
        }
        first = false;
        if (!hit) break;
        const BSDF *bsdf = si.bsdf();
        if (!bsdf || !(bsdf->flags() & BSDFFlags::Null) || crossings >= MaxCrossings) return et;
        // The Null lobe: its discrete weight, and the walks' probabilities of choosing it.
        const Vec3 wi = si.to_local(-ray.d), wo = si.to_local(ray.d);
        tr *= bsdf->eval(BSDFContext{mode}, si, wi, wo, Measure::Discrete);
        fwd *= bsdf->pdf(BSDFContext{mode}, si, wi, wo, Measure::Discrete);
        rev *= bsdf->pdf(BSDFContext{adjoint}, si, wo, wi, Measure::Discrete);
        if (tr.is_black()) return et;
        ++et.crossings;
        if (bsdf->flags() != BSDFFlags::Null) ++et.partial_crossings;
        if (is_medium_transition(si)) medium = si.target_medium(ray.d);
        const Vec3 o = si.offset_origin(ray.d);
        const Float remaining = ray.tmax - dot(o - ray.o, ray.d);
        if (!(remaining > 0)) break;
        ray = Ray(o, ray.d, 0, remaining);
    }
    et.open = true;
    et.end_medium = medium;
    et.transmittance = tr;
    et.pdf_fwd = fwd;
    et.pdf_rev = rev;
    return et;
}

} // namespace

EdgeTransport edge_transport(const Scene &scene, const PathVertex &a, const PathVertex &b,
                             TransportMode mode) {
    EdgeTransport et;
    if (!scene.has_media()) {
        et.open = vertices_visible(scene, a, b);
        et.transmittance = Spectrum(et.open ? 1 : 0);
        et.pdf_fwd = et.pdf_rev = 1;
        return et;
    }
    if (a.infinite && b.infinite) return et;
    if (a.infinite) {
        // Walk from the finite end towards the direction a arrives from; swap the roles.
        const TransportMode adjoint =
            mode == TransportMode::Radiance ? TransportMode::Importance : TransportMode::Radiance;
        et = walk_segment(scene, b, a, true, adjoint);
        std::swap(et.pdf_fwd, et.pdf_rev);
        return et;
    }
    return walk_segment(scene, a, b, b.infinite, mode);
}

} // namespace speculum
