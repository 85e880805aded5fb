#pragma once
// Surface interactions with full differential geometry. Manifold exploration builds its constraint
// Jacobians from dp/du, dp/dv, n, dn/du and dn/dv, so every shape fills all of them exactly
// (DESIGN.md, "Differential geometry"); tests compare them with finite differences.

#include "speculum/core/frame.h"
#include "speculum/geometry/ray.h"

#include <cstdint>

namespace speculum {

class Shape;
class BSDF;
class Emitter;
class Medium;

/// The cheap part of a ray hit, as the acceleration structure returns it. `uv` holds the shape's
/// own hit parameters (barycentrics b1, b2 for triangles).
struct PreliminaryHit {
    static constexpr uint32_t Invalid = ~0u;
    Float t = Infinity;
    Vec2 uv;
    uint32_t shape_index = Invalid;
    uint32_t prim_index = 0;
    bool valid() const { return shape_index != Invalid; }
};

struct SurfaceInteraction {
    /// Position, world space.
    Vec3 p;
    /// Ray distance to the hit.
    Float t = Infinity;
    /// Unit geometric normal (face normal for triangles; flipped by `flipNormals`).
    Vec3 n_g;
    /// Shading frame; `sh_frame.n` is the shading normal.
    Frame sh_frame;
    /// Surface parameterisation and its derivatives.
    Vec2 uv;
    Vec3 dpdu, dpdv;
    /// Derivatives of the unit shading normal with respect to u and v.
    Vec3 dndu, dndv;
    /// Unit direction towards the ray origin (world space).
    Vec3 wi;
    const Shape *shape = nullptr;
    uint32_t prim_index = 0;
    /// Distance along n_g by which rays leaving this point are offset, covering the rounding
    /// error of the position and of the single-precision traversal.
    Float offset_eps = 0;

    bool valid() const { return shape != nullptr; }
    Vec3 to_local(const Vec3 &v) const { return sh_frame.to_local(v); }
    Vec3 to_world(const Vec3 &v) const { return sh_frame.to_world(v); }
    const BSDF *bsdf() const;
    const Emitter *emitter() const;
    /// The medium a ray leaving this point in direction d travels through: the shape's exterior
    /// medium on the side n_g points to, its interior on the other (null: vacuum)
    /// [Mitsuba 0.6 Intersection::getTargetMedium].
    const Medium *target_medium(const Vec3 &d) const;
    /// Whether the shape separates media (declares an interior or exterior medium): only then
    /// does crossing it change the current medium [Mitsuba 0.6 Intersection::isMediumTransition].
    bool is_medium_transition() const;
    /// The medium after leaving this point in direction d, coming from `current`: the target
    /// medium at a medium transition, else `current` (a surface that declares no media lies
    /// inside whatever medium surrounds it).
    const Medium *next_medium(const Vec3 &d, const Medium *current) const {
        return is_medium_transition() ? target_medium(d) : current;
    }

    /// Origin offset from the surface towards the side that `d` points to.
    Vec3 offset_origin(const Vec3 &d) const {
        return p + n_g * (dot(n_g, d) >= 0 ? offset_eps : -offset_eps);
    }
    /// Ray leaving the surface in direction d (unit).
    Ray spawn_ray(const Vec3 &d) const { return Ray(offset_origin(d), d); }
    /// Shadow ray towards point `target` with its own offset `target_eps` along `target_n`
    /// (zero normal: a point that needs no offset, e.g. a point light). The direction is unit
    /// and tmax stops short of the target.
    Ray spawn_ray_to(const Vec3 &target, const Vec3 &target_n = {}, Float target_eps = 0) const;
};

/// A point sampled on a surface (emitter sampling), with its density.
struct PositionSample {
    Vec3 p;
    Vec3 n;
    Vec2 uv;
    /// Density in area measure (or 1 for a delta position).
    Float pdf_a = 0;
    Float offset_eps = 0;
    bool delta = false;
};

/// Offsets `p` along `n` towards the side `d` points to.
inline Vec3 offset_point(const Vec3 &p, const Vec3 &n, Float eps, const Vec3 &d) {
    return p + n * (dot(n, d) >= 0 ? eps : -eps);
}

inline Ray SurfaceInteraction::spawn_ray_to(const Vec3 &target, const Vec3 &target_n,
                                            Float target_eps) const {
    const Vec3 o = offset_origin(target - p);
    const Vec3 t = target_eps > 0 ? offset_point(target, target_n, target_eps, o - target) : target;
    Vec3 d = t - o;
    const Float dist = norm(d);
    d = d / dist;
    return Ray(o, d, 0, dist * (1 - 1e-6));
}

} // namespace speculum
