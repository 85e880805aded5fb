#include "speculum/integrator/path/path.h"
#include "speculum/integrator/volpath/volpath.h"
#include "speculum/bsdf/bsdf.h"
#include "speculum/core/properties.h"
#include "speculum/sampler/sampler.h"
#include "speculum/scene/scene.h"

#include <fmt/format.h>

namespace speculum {

PathTracerSettings PathTracerSettings::from_properties(const Properties &props) {
    PathTracerSettings s;
    s.max_depth = int(props.get_int("maxDepth", -1));
    s.rr_depth = int(props.get_int("rrDepth", 5));
    s.strict_normals = props.get_bool("strictNormals", false);
    s.hide_emitters = props.get_bool("hideEmitters", false);
    if (s.max_depth < -1 || s.max_depth == 0) props.raise("maxDepth", "must be -1 or positive");
    if (s.rr_depth <= 0) props.raise("rrDepth", "must be positive");
    return s;
}

std::string PathTracer::to_string() const {
    return fmt::format("path (maxDepth {}, rrDepth {})", m_settings.max_depth, m_settings.rr_depth);
}

namespace {
/// Power heuristic with beta = 2 [Veach97, Eq. 9.13].
Float mis_weight(Float a, Float b) {
    a *= a;
    b *= b;
    return a > 0 ? a / (a + b) : 0;
}
} // namespace

Spectrum PathTracer::Li(const Scene &scene, Sampler &sampler, const Ray &camera_ray) const {
    warn_media_ignored(scene, "path"); // Mitsuba's path ignores media, as this one does
    const PathTracerSettings &cfg = m_settings;
    const BSDFContext ctx{TransportMode::Radiance};
    Spectrum L, throughput(1);
    Ray ray = camera_ray;
    SurfaceInteraction si;
    bool hit = scene.intersect(ray, si);
    Float eta = 1;
    bool scattered = false;

    // --- Emission seen directly from the camera (a surface, or the environment) -------------
    const Emitter *env = scene.environment();
    if (hit && si.emitter() && !cfg.hide_emitters) L += si.emitter()->eval(si, si.wi);
    if (!hit && env && !cfg.hide_emitters) L += env->eval_environment(ray.d);

    for (int depth = 1; hit; ++depth) {
        if (cfg.max_depth > 0 && depth >= cfg.max_depth) break;
        const BSDF *bsdf = si.bsdf();
        if (!bsdf) break;
        const Vec3 wi = si.to_local(si.wi);
        if (cfg.strict_normals && dot(si.wi, si.n_g) * wi.z <= 0) break;

        // --- Next-event estimation ------------------------------------------------------
        const Float u_sel = sampler.next_1d();
        const Vec2 u_light = sampler.next_2d();
        if (bsdf->has_smooth()) {
            if (auto ds = scene.sample_emitter_direct(si.p, u_sel, u_light)) {
                const Vec3 wo = si.to_local(ds->d);
                const Spectrum f = bsdf->eval(ctx, si, wi, wo);
                if (!f.is_black() && (!cfg.strict_normals || dot(si.n_g, ds->d) * wo.z > 0)) {
                    // Emitters at infinity (dist = Infinity): an unbounded shadow ray.
                    const Ray shadow = std::isinf(ds->dist)
                                           ? si.spawn_ray(ds->d)
                                           : si.spawn_ray_to(ds->p, ds->n, ds->offset_eps);
                    if (!scene.occluded(shadow)) {
                        const Float bsdf_pdf = ds->delta ? 0 : bsdf->pdf(ctx, si, wi, wo);
                        L += throughput * f * ds->value * mis_weight(ds->pdf_w, bsdf_pdf);
                    }
                }
            }
        }

        // --- BSDF sampling --------------------------------------------------------------
        const Float u_lobe = sampler.next_1d();
        const Vec2 u_bsdf = sampler.next_2d();
        auto bs = bsdf->sample(ctx, si, wi, u_lobe, u_bsdf);
        if (!bs) break;
        scattered |= bs->sampled_flags != BSDFFlags::Null;
        const Vec3 wo_world = si.to_world(bs->wo);
        if (cfg.strict_normals && dot(si.n_g, wo_world) * bs->wo.z <= 0) break;
        throughput *= bs->weight;
        eta *= bs->eta;

        ray = si.spawn_ray(wo_world);
        const Vec3 prev_p = si.p;
        hit = scene.intersect(ray, si);
        const bool is_delta = (bs->sampled_flags & BSDFFlags::Delta) != 0;
        if (!hit) {
            // --- The ray escaped: environment emission, weighted against NEE -------------
            if (env && (!cfg.hide_emitters || scattered)) {
                const Spectrum Le = env->eval_environment(ray.d);
                const Float light_pdf =
                    is_delta ? 0 : env->pdf_environment(prev_p, ray.d) * scene.emitter_pmf(env);
                L += throughput * Le * mis_weight(bs->pdf, light_pdf);
            }
            break;
        }

        // --- Emission found by BSDF sampling, weighted against NEE -----------------------
        if (const Emitter *e = si.emitter()) {
            const Spectrum Le = e->eval(si, si.wi);
            if (!Le.is_black() && (!cfg.hide_emitters || scattered)) {
                const Float light_pdf = is_delta ? 0 : scene.pdf_emitter_direct(prev_p, si);
                L += throughput * Le * mis_weight(bs->pdf, light_pdf);
            }
        }

        // --- Russian roulette [Mitsuba: q = min(max(throughput) eta^2, 0.95)] -------------
        if (depth >= cfg.rr_depth) {
            const Float q = std::min(throughput.max_component() * eta * eta, 0.95);
            if (sampler.next_1d() >= q) break;
            throughput = throughput / q;
        }
    }
    return L;
}

} // namespace speculum
