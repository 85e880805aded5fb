#include "speculum/manifold/walk.h"

#include "speculum/bsdf/bsdf.h"
#include "speculum/geometry/mesh.h"
#include "speculum/scene/scene.h"

#include <cmath>
#include <cstdio>

namespace speculum::manifold {

const char *to_string(WalkStatus s) {
    switch (s) {
    case WalkStatus::Success:
        return "success";
    case WalkStatus::NonManifold:
        return "non-manifold";
    case WalkStatus::MaxIterations:
        return "max-iterations";
    case WalkStatus::CoincidentEndpoints:
        return "coincident-endpoints";
    case WalkStatus::Unsupported:
        return "unsupported";
    }
    return "?";
}

void WalkStats::merge(const WalkStats &o) {
    walks += o.walks;
    successes += o.successes;
    non_manifold += o.non_manifold;
    max_iterations += o.max_iterations;
    stalled += o.stalled;
    coincident += o.coincident;
    unsupported += o.unsupported;
    iterations += o.iterations;
    iterations_success += o.iterations_success;
    steps_accepted += o.steps_accepted;
    steps_too_far += o.steps_too_far;
    proj_miss += o.proj_miss;
    proj_wrong_shape += o.proj_wrong_shape;
    proj_tir += o.proj_tir;
    proj_type_changed += o.proj_type_changed;
    proj_plane += o.proj_plane;
    proj_frame_branch += o.proj_frame_branch;
}

std::string WalkStats::summary() const {
    char buf[512];
    std::snprintf(buf, sizeof(buf),
                  "walks %llu, success %.2f%%, non-manifold %llu, max-iterations %llu, stalled %llu, "
                  "coincident "
                  "%llu, unsupported %llu; mean iterations %.2f (successful %.2f); steps accepted "
                  "%llu, too far %llu; projection failures: miss %llu, other shape %llu, TIR %llu, "
                  "type changed %llu, plane %llu, medium frame branch %llu",
                  (unsigned long long)walks, 100 * success_rate(), (unsigned long long)non_manifold,
                  (unsigned long long)max_iterations, (unsigned long long)stalled,
                  (unsigned long long)coincident,
                  (unsigned long long)unsupported, mean_iterations(),
                  successes ? Float(iterations_success) / Float(successes) : 0,
                  (unsigned long long)steps_accepted, (unsigned long long)steps_too_far,
                  (unsigned long long)proj_miss, (unsigned long long)proj_wrong_shape,
                  (unsigned long long)proj_tir, (unsigned long long)proj_type_changed,
                  (unsigned long long)proj_plane, (unsigned long long)proj_frame_branch);
    return buf;
}

namespace {

Float max_abs_coord(const Vec3 &p) {
    return std::max(std::abs(p.x), std::max(std::abs(p.y), std::abs(p.z)));
}

/// intersect_precise, crossing index-matched boundaries (a purely Null BSDF) in scenes with
/// media without a vertex, as the core's edges do (pathspace edge_transport); at most 64.
bool intersect_crossing_null(const Scene &scene, Ray ray, SurfaceInteraction &si) {
    for (int crossings = 0; crossings <= 64; ++crossings) {
        if (!intersect_precise(scene, ray, si)) return false;
        const BSDF *bsdf = si.bsdf();
        if (!scene.has_media() || !bsdf || bsdf->flags() != BSDFFlags::Null) return true;
        ray = Ray(si.p, ray.d,
                  2 * si.offset_eps / std::max(std::abs(dot(ray.d, si.n_g)), Float(1e-2)));
    }
    return false;
}

/// Whether nothing but index-matched boundaries (in scenes with media) lies on the ray within
/// `length` of its origin: the segment to a medium vertex, which the core's edges cross.
bool segment_clear(const Scene &scene, const Ray &ray, Float length) {
    if (!scene.has_media()) return !scene.occluded(Ray(ray.o, ray.d, ray.tmin, length));
    SurfaceInteraction si;
    if (!intersect_crossing_null(scene, ray, si)) return true;
    return dot(si.p - ray.o, ray.d) > length;
}

} // namespace

bool intersect_precise(const Scene &scene, const Ray &ray, SurfaceInteraction &si) {
    PreliminaryHit hit;
    if (!scene.intersect_preliminary(ray, hit)) return false;
    const Shape *shape = scene.shapes()[hit.shape_index].get();
    if (auto *mesh = dynamic_cast<const TriangleMesh *>(shape)) {
        // Moller-Trumbore in double on the same triangle
        const uint32_t *idx = &mesh->data().indices[3 * size_t(hit.prim_index)];
        const Vec3 p0 = mesh->vertex(idx[0]);
        const Vec3 e1 = mesh->vertex(idx[1]) - p0, e2 = mesh->vertex(idx[2]) - p0;
        const Vec3 pv = cross(ray.d, e2);
        const Float det = dot(e1, pv);
        if (std::abs(det) > 0) {
            const Float inv = 1 / det;
            const Vec3 tv = ray.o - p0;
            const Float b1 = dot(tv, pv) * inv;
            const Vec3 qv = cross(tv, e1);
            const Float b2 = dot(ray.d, qv) * inv, t = dot(e2, qv) * inv;
            if (std::isfinite(t) && t > 0 && std::abs(t - hit.t) <= 1e-3 * (1 + hit.t)) {
                hit.t = t;
                hit.uv = Vec2(b1, b2);
            }
        }
    }
    scene.compute_interaction(ray, hit, si);
    return true;
}

ManifoldWalk::ManifoldWalk(const Scene &scene, WalkOptions options)
    : m_scene(scene), m_options(options) {
    const Bounds3 &b = scene.bounds();
    m_scale = 1e-3;
    if (b.valid()) m_scale = std::max({m_scale, max_abs_coord(b.min), max_abs_coord(b.max)});
}

bool ManifoldWalk::project(const ManifoldChain &chain, const std::vector<Mat2> &Tp, const Vec3 &d,
                           ManifoldChain &out) {
    const size_t n = chain.size() - 1;
    const ManifoldVertex &last = chain[n];
    const Vec2 duv(dot(d, last.dpdu), dot(d, last.dpdv));
    out = chain;

    // First ray: from the (possibly displaced) fixed vertex towards the predicted x_1
    const ManifoldVertex &v0 = chain[0];
    const Vec3 p0 = v0.p + v0.map(Tp[0] * duv);
    Vec3 dir;
    if (v0.type == VertexType::PinnedDirection) {
        dir = v0.n; // the direction is enforced exactly
    } else {
        const Vec3 p1 = chain[1].p + chain[1].map(Tp[1] * duv);
        dir = p1 - p0;
        const Float len = norm(dir);
        if (!(len > 0)) return false;
        dir = dir / len;
    }
    out[0].p = p0;
    Ray ray(p0, dir, 2 * v0.offset_eps / std::max(std::abs(dot(dir, v0.n)), Float(1e-2)));

    for (size_t i = 1; i < n; ++i) {
        const ManifoldVertex &old = chain[i];
        if (old.type == VertexType::Medium) {
            // A medium vertex keeps its distance from its predecessor along the new ray and
            // must be visible from it (Mitsuba `project`, EMedium), index-matched boundaries
            // crossed as by the core's edges
            const Float length = norm(old.p - chain[i - 1].p);
            if (!segment_clear(m_scene, ray, length)) {
                ++m_stats.proj_miss;
                return false;
            }
            ManifoldVertex v = old;
            v.p = ray(length);
            const Vec3 wi = -ray.d;
            if (medium_frame(wi, v.dpdu, v.dpdv) != old.frame_branch) {
                ++m_stats.proj_frame_branch;
                return false;
            }
            v.dndu = v.dpdu / length;
            v.dndv = v.dpdv / length;
            Vec3 wo;
            offset_scatter(v, wi, wo);
            out[i] = v;
            ray = Ray(v.p, wo);
            continue;
        }
        // Trace to the next surface; it must be the same shape
        SurfaceInteraction si;
        if (!intersect_crossing_null(m_scene, ray, si)) {
            ++m_stats.proj_miss;
            return false;
        }
        if (si.shape != old.shape) {
            ++m_stats.proj_wrong_shape;
            return false;
        }
        ManifoldVertex v;
        if (!surface_vertex(si, v)) {
            ++m_stats.proj_miss;
            return false;
        }
        v.type = old.type;
        v.eta = old.eta;
        v.m = old.m;
        v.o = old.o;
        v.degenerate = old.degenerate;

        // Scatter about the stored microfacet normal in the new local frame
        const Vec3 wi = -ray.d;
        Vec3 wo;
        const ScatterResult sr = offset_scatter(v, wi, wo);
        if (sr == ScatterResult::TotalInternalReflection) {
            ++m_stats.proj_tir;
            return false;
        }
        if (sr == ScatterResult::TypeChanged) {
            ++m_stats.proj_type_changed;
            return false;
        }
        wo = normalize(wo);
        v.offset_eps = si.offset_eps;
        out[i] = v;
        // Leave from the exact hit point (an origin offset along n_g would shift the rest of the
        // chain off the constraint); tmin skips the self-intersection instead
        ray = Ray(si.p, wo, 2 * si.offset_eps / std::max(std::abs(dot(wo, si.n_g)), Float(1e-2)));
    }

    // Endpoint: intersect the ray with the endpoint's plane
    const Float dp = dot(ray.d, last.n);
    if (!(std::abs(dp) > 1e-9)) {
        ++m_stats.proj_plane;
        return false;
    }
    const Float t = dot(last.p - ray.o, last.n) / dp;
    if (!(t > 0) || !std::isfinite(t)) {
        ++m_stats.proj_plane;
        return false;
    }
    out[n].p = ray.o + ray.d * t;
    return true;
}

Float ManifoldWalk::tolerance(const Vec3 &target) const {
    return m_options.epsilon * std::max(m_scale, max_abs_coord(target));
}

WalkStatus ManifoldWalk::move(ManifoldChain &chain, const Vec3 &target, const Vec3 &target_n) {
    ++m_stats.walks;
    m_iterations = 0;

    // Supported chains: pinned start, surface interior, movable end
    const size_t n = chain.size() - 1;
    bool ok = chain.size() >= 2 && chain[n].type == VertexType::Movable &&
              (chain[0].type == VertexType::PinnedPosition ||
               chain[0].type == VertexType::PinnedDirection);
    for (size_t i = 1; ok && i < n; ++i)
        ok = chain[i].is_surface() || chain[i].type == VertexType::Medium;
    if (!ok) {
        ++m_stats.unsupported;
        return WalkStatus::Unsupported;
    }

    // The endpoint moves in the plane with the target's normal (Mitsuba `move`)
    ManifoldVertex &last = chain[n];
    last.n = target_n;
    coordinate_system(target_n, last.dpdu, last.dpdv);
    const Float tol = tolerance(target);

    Float beta = 1;
    bool stalled = false;
    std::vector<Mat2> Tp;
    ManifoldChain proposal;
    while (true) {
        // Converged?
        const Vec3 r = target - chain[n].p;
        const Float dist = norm(r);
        if (dist < tol) {
            if (norm(chain[n].p - chain[n - 1].p) < 1e-9 * m_scale) {
                ++m_stats.coincident;
                m_stats.iterations += m_iterations;
                return WalkStatus::CoincidentEndpoints;
            }
            ++m_stats.successes;
            m_stats.iterations += m_iterations;
            m_stats.iterations_success += m_iterations;
            return WalkStatus::Success;
        }
        if (m_iterations >= m_options.max_iterations) break;
        if (beta < m_options.min_beta) {
            stalled = true;
            break;
        }
        ++m_iterations;

        // First-order step with the tangent map, then projection onto the scene
        if (!compute_tangents(chain, Tp)) {
            ++m_stats.non_manifold;
            m_stats.iterations += m_iterations;
            return WalkStatus::NonManifold;
        }
        if (!project(chain, Tp, r * beta, proposal)) {
            beta *= 0.5;
            continue;
        }
        if (norm(target - proposal[n].p) > dist) {
            ++m_stats.steps_too_far;
            beta *= 0.5;
            continue;
        }
        ++m_stats.steps_accepted;
        chain.swap(proposal);
        beta = std::min(Float(1), beta * 2);
    }
    ++(stalled ? m_stats.stalled : m_stats.max_iterations);
    m_stats.iterations += m_iterations;
    return WalkStatus::MaxIterations;
}

Float max_constraint(const ManifoldChain &chain) {
    Float worst = 0;
    for (size_t i = 0; i + 1 < chain.size(); ++i) {
        if (chain[i].type == VertexType::PinnedPosition) continue;
        const Vec2 c = constraint(chain, i);
        worst = std::max(worst, std::max(std::abs(c.x), std::abs(c.y)));
    }
    return worst;
}

} // namespace speculum::manifold
