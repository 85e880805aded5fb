#pragma once
// The manifold walk [Jakob12, Sec. 4.3]: moves the movable endpoint of a specular chain to a
// target while the first vertex stays fixed and every specular constraint holds. Each iteration
// takes a first-order step with the tangent map (block Thomas solve) and projects the chain back
// onto the scene by tracing it from the fixed end: the same shapes in the same order, reflection
// and refraction about the stored (offset) microfacet normals in the new local frames, and an
// intersection with the endpoint's plane. Accepted iterates therefore satisfy the constraints up
// to ray-tracing precision; only the endpoint distance is iterated to convergence. Mitsuba 0.6:
// `SpecularManifold::move` / `project`.
//
// Decisions:
// - Step size beta starts at 1, halves when the projection fails or lands farther from the
//   target than before, and doubles (capped at 1) after an accepted step (Mitsuba).
// - Convergence: |x_n' - x_n| < epsilon * scale, with scale the largest absolute coordinate of
//   the scene's bounding box and of the target (Mitsuba uses the target's coordinates only,
//   which degenerates near the origin). Default epsilon 1e-5 (Mitsuba's float build: 1e-4;
//   positions here are double but Embree meshes are traversed in single precision).
// - Iteration cap 20 (MTS_MANIFOLD_MAX_ITERATIONS); optionally an earlier stop once beta falls
//   below WalkOptions::min_beta (not in Mitsuba; off by default).
// - A converged chain whose last two vertices coincide is a failure (Mitsuba's corner case).
// - Projection crosses index-matched boundaries (a purely Null BSDF) without a vertex in scenes
//   with media, as the core's edges do; it requires the same shape at every vertex (Mitsuba compares the BSDF pointer),
//   rejects total internal reflection, and rejects any vertex whose reflection/refraction type
//   (geometric-normal test) differs from the original: a refraction chain never accepts a
//   reflection solution (SMS post-check). The plane intersection must lie ahead of the ray.
// - Visibility of the last segment (last specular vertex -> endpoint) is not tested here: the
//   caller re-traces the real path and checks it (Mitsuba `update`).
// - Medium vertices (MANIFOLD.md Sec. 1.2, 1.8; Mitsuba `project`, EMedium): the vertex stays
//   at its old distance from its predecessor along the new ray (the distance is perturbed
//   separately, not by the walk), the segment from the predecessor must be unoccluded (a miss
//   otherwise), its frame is rebuilt from the new incident direction and the ray continues
//   along s m_0 + t m_1 + wi m_2. A step that moves wi across the frame's branch switch is
//   rejected (see constraint.h). The medium itself is not re-checked: without a surface
//   crossing it cannot change. The predictor's tangent map includes the resulting distance
//   coupling (`compute_tangents`), so it is the exact derivative of this projection (Mitsuba's
//   is not when the predecessor moves; its walks then converge only linearly).
// - No MLT state: the walker holds a scene pointer, options and statistics only.

#include "speculum/manifold/constraint.h"

#include <cstdint>
#include <string>

namespace speculum {
class Scene;
}

namespace speculum::manifold {

/// Why a walk or a projection step ended.
enum class WalkStatus {
    Success,
    /// A singular block in the tangent solve (implicit function theorem fails).
    NonManifold,
    /// The iteration cap was reached.
    MaxIterations,
    /// Converged, but the endpoint coincides with the last specular vertex.
    CoincidentEndpoints,
    /// Chain or arguments unsupported (bad endpoint or interior vertex types).
    Unsupported,
};

const char *to_string(WalkStatus s);

/// Counters of walks, steps and failure causes (summable across threads with `merge`).
struct WalkStats {
    uint64_t walks = 0, successes = 0;
    /// Gave up: the iteration cap, or (`stalled`) the step size fell below WalkOptions::min_beta
    /// first; both return WalkStatus::MaxIterations.
    uint64_t non_manifold = 0, max_iterations = 0, stalled = 0, coincident = 0, unsupported = 0;
    /// Iterations of all walks and of the successful ones.
    uint64_t iterations = 0, iterations_success = 0;
    /// Accepted steps; rejected steps that increased the distance.
    uint64_t steps_accepted = 0, steps_too_far = 0;
    /// Projection failures by cause.
    uint64_t proj_miss = 0, proj_wrong_shape = 0, proj_tir = 0, proj_type_changed = 0,
             proj_plane = 0;
    /// A medium vertex's frame changed branch (`medium_frame`; a deviation from Mitsuba).
    uint64_t proj_frame_branch = 0;

    uint64_t projection_failures() const {
        return proj_miss + proj_wrong_shape + proj_tir + proj_type_changed + proj_plane +
               proj_frame_branch;
    }
    Float success_rate() const { return walks ? Float(successes) / Float(walks) : 0; }
    Float mean_iterations() const { return walks ? Float(iterations) / Float(walks) : 0; }
    void merge(const WalkStats &o);
    /// One-line human-readable summary (success %, causes, iterations) for logs.
    std::string summary() const;
};

struct WalkOptions {
    /// Iteration cap (MTS_MANIFOLD_MAX_ITERATIONS).
    int max_iterations = 20;
    /// Convergence threshold relative to the scene scale (dimensionless).
    Float epsilon = 1e-5;
    /// Give up (MaxIterations) once the step size beta falls below this (0: never, Mitsuba).
    /// Walks that need beta << 1 are stalled near a fold of the manifold (a caustic): the
    /// endpoint map is so curved that only tiny steps reduce the distance, and they spend the
    /// whole iteration cap without converging. Any deterministic rule is valid for the
    /// manifold perturbation (its reversibility check uses the same walk).
    Float min_beta = 0;
};

/// The walker: a scene, options and statistics. Not thread-safe (its statistics are plain
/// counters): use one per thread and `WalkStats::merge` the counters.
class ManifoldWalk {
public:
    explicit ManifoldWalk(const Scene &scene, WalkOptions options = {});

    /// Walks `chain` (vertex 0 pinned position or direction, interior surface or medium
    /// vertices with types from `classify` and offsets from `store_offsets`, last vertex
    /// Movable) so that its endpoint reaches `target`, moving in the plane through the endpoint
    /// with unit normal `target_n`. On success `chain` holds the converged chain (its endpoint
    /// within epsilon * scale of the target); on failure it is left at the last accepted iterate.
    WalkStatus move(ManifoldChain &chain, const Vec3 &target, const Vec3 &target_n);

    /// One projection: displaces vertices 0 and 1 by their tangent maps applied to the world
    /// displacement `d` of the endpoint (projected on its plane frame), traces the chain from
    /// the fixed end and writes the result into `out`. False on a miss, a different shape,
    /// total internal reflection, a changed vertex type or a ray parallel to/behind the plane.
    bool project(const ManifoldChain &chain, const std::vector<Mat2> &Tp, const Vec3 &d,
                 ManifoldChain &out);

    /// Length scale of the convergence test (largest absolute scene coordinate, >= 1e-3).
    Float scale() const { return m_scale; }
    /// Convergence distance for a target: epsilon * max(scale, largest |coordinate| of target).
    Float tolerance(const Vec3 &target) const;
    int last_iterations() const { return m_iterations; }
    const WalkStats &stats() const { return m_stats; }
    WalkStats &stats() { return m_stats; }
    const WalkOptions &options() const { return m_options; }

private:
    const Scene &m_scene;
    WalkOptions m_options;
    Float m_scale = 1;
    int m_iterations = 0;
    WalkStats m_stats;
};

/// Scene::intersect with triangle hits re-intersected in double precision against the hit
/// triangle (Moller-Trumbore on the mesh's vertices); Embree's single-precision t and
/// barycentrics would otherwise limit walks on meshes to ~1e-6 relative accuracy.
bool intersect_precise(const Scene &scene, const Ray &ray, SurfaceInteraction &si);

/// Largest |c_i| over the interior constraints and a pinned-direction row (offsets included).
Float max_constraint(const ManifoldChain &chain);

} // namespace speculum::manifold
