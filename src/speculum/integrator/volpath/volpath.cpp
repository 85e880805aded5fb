#include "speculum/integrator/volpath/volpath.h"
#include "speculum/bsdf/bsdf.h"
#include "speculum/core/log.h"
#include "speculum/medium/medium.h"
#include "speculum/medium/transport.h"
#include "speculum/sampler/sampler.h"
#include "speculum/scene/scene.h"

#include <fmt/format.h>

#include <atomic>
#include <cmath>
#include <optional>

namespace speculum {

namespace {

/// Mitsuba's cap on boundary crossings along one segment ("round-off error issues?").
constexpr int CrossingCap = 100;

/// Power heuristic with beta = 2 [Veach97, Eq. 9.13].
Float mis_weight(Float a, Float b) {
    a *= a;
    b *= b;
    return a > 0 ? a / (a + b) : 0;
}

bool is_index_matched(const SurfaceInteraction &si) {
    const BSDF *bsdf = si.bsdf();
    return bsdf && (bsdf->flags() & BSDFFlags::Null);
}

/// Discrete weight of the Null lobe for straight-through transport along unit world direction d.
Spectrum null_weight(const SurfaceInteraction &si, const Vec3 &d) {
    BSDFContext ctx;
    ctx.type_mask = BSDFFlags::Null;
    return si.bsdf()->eval(ctx, si, si.to_local(-d), si.to_local(d), Measure::Discrete);
}

/// The ray continuing beyond the boundary `si` along r.d, keeping the far end fixed.
Ray continue_past(const SurfaceInteraction &si, const Ray &r) {
    const Vec3 o = si.offset_origin(r.d);
    return Ray(o, r.d, 0, r.tmax - dot(o - r.o, r.d));
}

/// An emitter found by following a sampled direction [Mitsuba 0.6 volpath's
/// rayIntersectAndLookForEmitter].
struct EmitterHit {
    /// Emitted radiance times the transmittance of the media and boundaries on the way.
    Spectrum value{0};
    /// Solid-angle density with which next-event estimation from `ref` picks that emitter point.
    Float pdf = 0;
};

/// Intersects `ray` (which starts in `medium`) and stores its FIRST hit in `first` (the return
/// value tells whether there is one). Independently, follows the ray through up to
/// `max_crossings` index-matched boundaries (negative: unbounded) to the first other surface or
/// emitter, or out of the scene; if that is an emitter (or the environment), returns its
/// attenuated radiance and its emitter-sampling density as seen from `ref`.
bool intersect_and_find_emitter(const Scene &scene, Sampler &sampler, const Medium *medium,
                                int max_crossings, const Ray &ray, const Vec3 &ref,
                                SurfaceInteraction &first, EmitterHit &found) {
    found = {};
    Spectrum tr(1);
    Ray r = ray;
    SurfaceInteraction later;
    SurfaceInteraction *si = &first;
    bool first_hit = false;
    for (int n = 0;; ++n) {
        const bool hit = scene.intersect(r, *si);
        if (n == 0) first_hit = hit;
        if (medium) tr *= medium->eval_transmittance(r, hit ? si->t : Infinity, sampler);
        if (!hit) {
            if (const Emitter *env = scene.environment()) {
                found.value = tr * env->eval_environment(r.d);
                found.pdf = env->pdf_environment(ref, r.d) * scene.emitter_pmf(env);
            }
            return first_hit;
        }
        if (n == max_crossings || !is_index_matched(*si) || si->emitter()) break;
        if (tr.is_black()) return first_hit;
        medium = si->next_medium(r.d, medium);
        tr *= null_weight(*si, r.d);
        r = continue_past(*si, r);
        si = &later;
        if (n + 1 > CrossingCap) {
            log_warn("volpath: more than {} boundary crossings along one ray (round-off?)",
                     CrossingCap);
            return first_hit;
        }
    }
    if (const Emitter *e = si->emitter()) {
        found.value = tr * e->eval(*si, si->wi);
        found.pdf = scene.pdf_emitter_direct(ref, *si);
    }
    return first_hit;
}

} // namespace

void warn_media_ignored(const Scene &scene, const char *integrator) {
    static std::atomic<bool> warned{false};
    if (!scene.has_media() || warned.load(std::memory_order_relaxed)) return;
    if (!warned.exchange(true))
        log_warn("{}: the scene has participating media, which this integrator ignores (as in "
                 "Mitsuba 0.6); use volpath to render them",
                 integrator);
}

Ray shadow_ray_from_point(const Vec3 &p, const DirectSample &ds) {
    if (std::isinf(ds.dist)) return Ray(p, ds.d);
    const Vec3 target =
        ds.offset_eps > 0 ? offset_point(ds.p, ds.n, ds.offset_eps, p - ds.p) : ds.p;
    Vec3 d = target - p;
    const Float dist = norm(d);
    return Ray(p, d / dist, 0, dist * (1 - 1e-6));
}

namespace {

/// Next-event estimation at a medium vertex p (wi towards the previous vertex): an emitter
/// sample (solid-angle measure), the phase function value towards it and the transmittance of
/// the shadow ray; nullopt when there is no sample or the phase function vanishes (no
/// transmittance is evaluated then).
struct PhaseDirect {
    DirectSample ds;
    Float ph;
    Spectrum tr;
};

std::optional<PhaseDirect> sample_phase_direct(const Scene &scene, Sampler &sampler,
                                               const Medium *medium, const Vec3 &p, const Vec3 &wi,
                                               int crossings) {
    const Float u_sel = sampler.next_1d();
    const Vec2 u_light = sampler.next_2d();
    auto ds = scene.sample_emitter_direct(p, u_sel, u_light);
    if (!ds) return std::nullopt;
    const Float ph = medium->phase().eval(wi, ds->d);
    if (ph == 0) return std::nullopt;
    const Spectrum tr =
        eval_transmittance(scene, shadow_ray_from_point(p, *ds), medium, sampler, crossings);
    return PhaseDirect{*ds, ph, tr};
}

/// The end of a segment that reached a surface or escaped: adds the environment's radiance
/// (escape) or the hit emitter's radiance along `ray` times `throughput` when `counts`. Returns
/// false when the ray escaped (the path ends).
bool add_segment_end_emission(const Scene &scene, const Ray &ray, bool hit,
                              const SurfaceInteraction &si, const Spectrum &throughput, bool counts,
                              Spectrum &L) {
    if (!hit) {
        // Mitsuba multiplies once more by the medium's transmittance of the infinite ray; that
        // is 0 or 1 for homogeneous media (no change) and double-counts the transmittance of
        // bounded heterogeneous grids, so it is left out here.
        if (const Emitter *env = scene.environment(); env && counts)
            L += throughput * env->eval_environment(ray.d);
        return false;
    }
    if (const Emitter *e = si.emitter())
        if (counts) L += throughput * e->eval(si, si.wi);
    return true;
}

} // namespace

std::string VolumetricPathTracer::to_string() const {
    return fmt::format("{} (maxDepth {}, rrDepth {}, strictNormals {}, hideEmitters {})",
                       m_mis ? "volpath" : "volpath_simple", m_settings.max_depth,
                       m_settings.rr_depth, m_settings.strict_normals, m_settings.hide_emitters);
}

Spectrum VolumetricPathTracer::Li(const Scene &scene, Sampler &sampler, const Ray &ray) const {
    return m_mis ? Li_mis(scene, sampler, ray) : Li_simple(scene, sampler, ray);
}

// The structure follows Mitsuba 0.6's VolumetricPathTracer::Li: `depth` starts at 1 (the camera
// segment), `emitted` is RadianceQueryRecord::EEmittedRadiance (emission seen along the current
// segment still counts: only before the first non-null scattering event, since afterwards every
// emitter hit is found by the emitter search with its MIS weight).
Spectrum VolumetricPathTracer::Li_mis(const Scene &scene, Sampler &sampler,
                                      const Ray &camera_ray) const {
    const PathTracerSettings &cfg = m_settings;
    const BSDFContext ctx{TransportMode::Radiance};
    const Medium *medium = scene.sensor().medium();
    Spectrum L(0), throughput(1);
    Float eta = 1;
    Ray ray = camera_ray;
    SurfaceInteraction si;
    bool hit = scene.intersect(ray, si);
    bool emitted = true, scattered = false;

    for (int depth = 1; depth <= cfg.max_depth || cfg.max_depth < 0;) {
        MediumSample ms;
        if (medium) ms = medium->sample_distance(ray, hit ? si.t : Infinity, sampler);

        if (medium && ms.scattered) {
            // --- Medium interaction: sigma_s T / pdf, then the in-scattering integral -----
            if (cfg.max_depth > 0 && depth >= cfg.max_depth) break;
            throughput *= ms.weight;
            const PhaseFunction &phase = medium->phase();
            const Vec3 p = ray(ms.t), wi = -ray.d;

            // Next-event estimation, weighted against phase-function sampling.
            if (auto nee =
                    sample_phase_direct(scene, sampler, medium, p, wi, crossings_left(depth));
                nee && !nee->tr.is_black()) {
                const DirectSample &ds = nee->ds;
                const Float phase_pdf = ds.delta ? 0 : phase.pdf(wi, ds.d);
                L += throughput * ds.value * nee->tr * nee->ph * mis_weight(ds.pdf_w, phase_pdf);
            }

            // Phase-function sampling; its emitter hit weighted against NEE.
            auto ps = phase.sample(wi, sampler.next_2d());
            if (!ps || ps->weight == 0) break;
            throughput *= ps->weight;
            ray = Ray(p, ps->wo);
            EmitterHit eh;
            hit = intersect_and_find_emitter(scene, sampler, medium, crossings_left(depth), ray, p,
                                             si, eh);
            if (!eh.value.is_black()) L += throughput * eh.value * mis_weight(ps->pdf, eh.pdf);
            emitted = false;
        } else {
            // --- The segment reached the surface (or escaped): T / Pr[passing] ------------
            if (medium) throughput *= ms.weight;
            if (!add_segment_end_emission(scene, ray, hit, si, throughput,
                                          emitted && (!cfg.hide_emitters || scattered), L))
                break;
            if (cfg.max_depth > 0 && depth >= cfg.max_depth) break;

            const BSDF *bsdf = si.bsdf();
            if (!bsdf) break;
            const Vec3 wi = si.to_local(si.wi);
            if (cfg.strict_normals && dot(si.wi, si.n_g) * wi.z < 0) break;

            // Next-event estimation with attenuation, weighted against BSDF sampling.
            if (bsdf->has_smooth()) {
                const Float u_sel = sampler.next_1d();
                const Vec2 u_light = sampler.next_2d();
                if (auto ds = scene.sample_emitter_direct(si.p, u_sel, u_light)) {
                    const Vec3 wo = si.to_local(ds->d);
                    const Spectrum f = bsdf->eval(ctx, si, wi, wo);
                    if (!f.is_black() && (!cfg.strict_normals || dot(si.n_g, ds->d) * wo.z > 0)) {
                        const Medium *m = si.next_medium(ds->d, medium);
                        const Ray shadow = std::isinf(ds->dist)
                                               ? si.spawn_ray(ds->d)
                                               : si.spawn_ray_to(ds->p, ds->n, ds->offset_eps);
                        const Spectrum tr =
                            eval_transmittance(scene, shadow, m, sampler, crossings_left(depth));
                        if (!tr.is_black()) {
                            const Float bsdf_pdf = ds->delta ? 0 : bsdf->pdf(ctx, si, wi, wo);
                            L += throughput * ds->value * tr * f * mis_weight(ds->pdf_w, bsdf_pdf);
                        }
                    }
                }
            }

            // BSDF sampling.
            const Float u_lobe = sampler.next_1d();
            auto bs = bsdf->sample(ctx, si, wi, u_lobe, sampler.next_2d());
            if (!bs || bs->weight.is_black()) break;
            const Vec3 wo = si.to_world(bs->wo);
            if (cfg.strict_normals && dot(si.n_g, wo) * bs->wo.z <= 0) break;
            throughput *= bs->weight;
            eta *= bs->eta;
            medium = si.next_medium(wo, medium);
            ray = si.spawn_ray(wo);

            if (bs->sampled_flags == BSDFFlags::Null) {
                // An index-matched crossing: no scattering event (emission behind it still
                // counts if nothing has scattered yet), no Russian roulette, but a depth step.
                emitted = !scattered;
                hit = scene.intersect(ray, si);
                ++depth;
                continue;
            }

            const Vec3 ref = si.p;
            EmitterHit eh;
            hit = intersect_and_find_emitter(scene, sampler, medium, crossings_left(depth), ray,
                                             ref, si, eh);
            if (!eh.value.is_black()) {
                const Float light_pdf = (bs->sampled_flags & BSDFFlags::Delta) ? 0 : eh.pdf;
                L += throughput * eh.value * mis_weight(bs->pdf, light_pdf);
            }
            emitted = false;
        }

        // Russian roulette [Mitsuba: q = min(max(throughput) eta^2, 0.95)].
        if (depth++ >= cfg.rr_depth) {
            const Float q = std::min(throughput.max_component() * eta * eta, Float(0.95));
            if (sampler.next_1d() >= q) break;
            throughput = throughput / q;
        }
        scattered = true;
    }
    return L;
}

// Mitsuba 0.6's SimpleVolumetricPathTracer::Li. The query flags: `emitted` (emission seen along
// the current segment counts), `direct` (next-event estimation at the next vertex), `indirect`
// (the path may continue).
Spectrum VolumetricPathTracer::Li_simple(const Scene &scene, Sampler &sampler,
                                         const Ray &camera_ray) const {
    const PathTracerSettings &cfg = m_settings;
    const BSDFContext ctx{TransportMode::Radiance};
    const Medium *medium = scene.sensor().medium();
    Spectrum L(0), throughput(1);
    Float eta = 1;
    Ray ray = camera_ray;
    SurfaceInteraction si;
    bool hit = scene.intersect(ray, si);
    bool emitted = true, direct = cfg.max_depth != 1, indirect = cfg.max_depth != 1;
    // Whether the vertices since the last smooth event were all Null crossings (emission
    // behind them is then not covered by next-event estimation).
    bool null_chain = true, scattered = false;
    const bool unbounded = cfg.max_depth < 0;

    for (int depth = 1; depth <= cfg.max_depth || unbounded;) {
        MediumSample ms;
        if (medium) ms = medium->sample_distance(ray, hit ? si.t : Infinity, sampler);

        if (medium && ms.scattered) {
            throughput *= ms.weight;
            const PhaseFunction &phase = medium->phase();
            const Vec3 p = ray(ms.t), wi = -ray.d;
            if (direct)
                if (auto nee =
                        sample_phase_direct(scene, sampler, medium, p, wi, crossings_left(depth)))
                    L += throughput * nee->ds.value * nee->ph * nee->tr;
            if ((!unbounded && depth + 1 >= cfg.max_depth) || !indirect) break;
            auto ps = phase.sample(wi, sampler.next_2d());
            if (!ps || ps->weight == 0) break;
            throughput *= ps->weight;
            ray = Ray(p, ps->wo);
            hit = scene.intersect(ray, si);
            // Mitsuba leaves the emission flag set here, which counts an emitter hit right
            // after a first medium interaction twice (NEE already found it); cleared here.
            emitted = false;
            null_chain = false;
            scattered = true;
        } else {
            if (medium) throughput *= ms.weight;
            if (!add_segment_end_emission(scene, ray, hit, si, throughput,
                                          emitted && (!cfg.hide_emitters || scattered), L))
                break;

            const BSDF *bsdf = si.bsdf();
            if (!bsdf) break;
            const Vec3 wi = si.to_local(si.wi);
            if (cfg.strict_normals && dot(si.wi, si.n_g) * wi.z < 0) break;

            if (direct && bsdf->has_smooth()) {
                const Float u_sel = sampler.next_1d();
                const Vec2 u_light = sampler.next_2d();
                if (auto ds = scene.sample_emitter_direct(si.p, u_sel, u_light)) {
                    const Vec3 wo = si.to_local(ds->d);
                    if (!cfg.strict_normals || dot(si.n_g, ds->d) * wo.z > 0) {
                        const Spectrum f = bsdf->eval(ctx, si, wi, wo);
                        if (!f.is_black()) {
                            const Medium *m = si.next_medium(ds->d, medium);
                            const Ray shadow = std::isinf(ds->dist)
                                                   ? si.spawn_ray(ds->d)
                                                   : si.spawn_ray_to(ds->p, ds->n, ds->offset_eps);
                            L += throughput * ds->value * f *
                                 eval_transmittance(scene, shadow, m, sampler,
                                                    crossings_left(depth));
                        }
                    }
                }
            }

            const Float u_lobe = sampler.next_1d();
            auto bs = bsdf->sample(ctx, si, wi, u_lobe, sampler.next_2d());
            if (!bs || bs->weight.is_black()) break;

            // What the continued path gathers.
            const bool was_direct = direct, was_indirect = indirect;
            const bool next_indirect = (unbounded || depth + 1 < cfg.max_depth) && was_indirect;
            bool next_emitted = false;
            const bool delta = (bs->sampled_flags & BSDFFlags::Delta) != 0;
            const bool null_event = (bs->sampled_flags & BSDFFlags::Null) != 0;
            if ((unbounded || depth < cfg.max_depth) && was_direct && delta &&
                (!null_event || null_chain)) {
                next_emitted = true;
                null_chain = true;
            } else {
                null_chain = null_chain && bs->sampled_flags == BSDFFlags::Null;
            }
            if (!next_indirect && !next_emitted) break;
            emitted = next_emitted;
            direct = indirect = next_indirect;

            const Vec3 wo = si.to_world(bs->wo);
            if (cfg.strict_normals && dot(si.n_g, wo) * bs->wo.z <= 0) break;
            throughput *= bs->weight;
            eta *= bs->eta;
            medium = si.next_medium(wo, medium);
            ray = si.spawn_ray(wo);
            hit = scene.intersect(ray, si);
            scattered |= bs->sampled_flags != BSDFFlags::Null;
        }

        if (depth++ >= cfg.rr_depth) {
            const Float q = std::min(throughput.max_component() * eta * eta, Float(0.95));
            if (sampler.next_1d() >= q) break;
            throughput = throughput / q;
        }
    }
    return L;
}

} // namespace speculum
