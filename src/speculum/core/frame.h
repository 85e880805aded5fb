#pragma once
// Orthonormal frames. BSDFs work in a local frame whose z axis is the shading normal.

#include "speculum/core/vector.h"

namespace speculum {

/// Builds two unit vectors s, t such that (s, t, n) is a right-handed orthonormal basis.
/// Continuous except on the seam n.z = -1 [Duff et al. 2017, "Building an Orthonormal Basis,
/// Revisited"].
inline void coordinate_system(const Vec3 &n, Vec3 &s, Vec3 &t) {
    const Float sign = std::copysign(Float(1), n.z);
    const Float a = -1 / (sign + n.z);
    const Float b = n.x * n.y * a;
    s = Vec3(1 + sign * n.x * n.x * a, sign * b, -sign * n.x);
    t = Vec3(b, sign + n.y * n.y * a, -n.y);
}

struct Frame {
    Vec3 s{1, 0, 0}, t{0, 1, 0}, n{0, 0, 1};

    Frame() = default;
    Frame(const Vec3 &s_, const Vec3 &t_, const Vec3 &n_) : s(s_), t(t_), n(n_) {}
    /// Frame around a unit normal, tangents from `coordinate_system`.
    explicit Frame(const Vec3 &n_) : n(n_) { coordinate_system(n, s, t); }

    /// Frame around a unit normal with s aligned to the projection of `dpdu` (falls back to
    /// `coordinate_system` if dpdu is parallel to n).
    static Frame from_normal_and_tangent(const Vec3 &n, const Vec3 &dpdu) {
        Vec3 s = dpdu - n * dot(n, dpdu);
        const Float len2 = squared_norm(s);
        if (!(len2 > 1e-20)) return Frame(n);
        s = s / std::sqrt(len2);
        return Frame(s, cross(n, s), n);
    }

    Vec3 to_local(const Vec3 &v) const { return {dot(v, s), dot(v, t), dot(v, n)}; }
    Vec3 to_world(const Vec3 &v) const { return s * v.x + t * v.y + n * v.z; }

    static Float cos_theta(const Vec3 &v) { return v.z; }
    static Float abs_cos_theta(const Vec3 &v) { return std::abs(v.z); }
};

} // namespace speculum
