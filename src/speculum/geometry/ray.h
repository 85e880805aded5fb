#pragma once

#include "speculum/core/vector.h"

namespace speculum {

/// A ray o + t d for t in [tmin, tmax]. `d` need not be normalised for occlusion queries, but
/// every ray the integrators trace has a unit direction.
struct Ray {
    Vec3 o;
    Vec3 d;
    Float tmin = 0;
    Float tmax = Infinity;

    Ray() = default;
    Ray(const Vec3 &o_, const Vec3 &d_, Float tmin_ = 0, Float tmax_ = Infinity)
        : o(o_), d(d_), tmin(tmin_), tmax(tmax_) {}
    Vec3 operator()(Float t) const { return o + d * t; }
};

} // namespace speculum
