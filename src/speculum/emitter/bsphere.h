#pragma once
// The bounding sphere of the scene, as infinite emitters use it (Mitsuba 0.6's BSphere of the
// scene's AABB): proxy points for next-event samples and the origins of light-tracing rays.

#include "speculum/core/vector.h"

#include <algorithm>
#include <cmath>
#include <optional>

namespace speculum {

struct BoundingSphere {
    Vec3 center{0, 0, 0};
    Float radius = 0;

    /// The sphere through the corners of `b` (radius at least 1e-4); radius 0 if `b` is empty.
    static BoundingSphere of(const Bounds3 &b) {
        BoundingSphere s;
        if (!b.valid()) return s;
        s.center = b.center();
        s.radius = std::max(Float(1e-4), norm(b.extent()) * 0.5);
        return s;
    }
    bool valid() const { return radius > 0 && std::isfinite(radius); }
    /// Largest t with |o + t d - center| = radius for a unit d (o inside the sphere), or nullopt.
    std::optional<Float> exit_distance(const Vec3 &o, const Vec3 &d) const {
        const Vec3 oc = o - center;
        const Float b = dot(oc, d), c = dot(oc, oc) - radius * radius;
        const Float disc = b * b - c;
        if (!(disc >= 0)) return std::nullopt;
        const Float t = -b + std::sqrt(disc);
        if (!(t > 0)) return std::nullopt;
        return t;
    }
};

} // namespace speculum
