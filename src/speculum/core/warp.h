#pragma once
// Warps from the unit square to common domains, with their densities. Each `square_to_X` has a
// matching `square_to_X_pdf` in the measure of the target domain (solid angle for directions,
// area for positions). [Shirley & Chiu 1997] for the concentric disk.

#include "speculum/core/vector.h"

namespace speculum::warp {

inline Vec2 square_to_uniform_disk_concentric(const Vec2 &u) {
    const Float x = 2 * u.x - 1, y = 2 * u.y - 1;
    if (x == 0 && y == 0) return {0, 0};
    Float r, phi;
    if (std::abs(x) > std::abs(y)) {
        r = x;
        phi = (Pi / 4) * (y / x);
    } else {
        r = y;
        phi = Pi / 2 - (Pi / 4) * (x / y);
    }
    return {r * std::cos(phi), r * std::sin(phi)};
}
inline Float square_to_uniform_disk_concentric_pdf(const Vec2 &p) {
    return dot(p, p) <= 1 ? InvPi : 0;
}

/// Cosine-weighted hemisphere around +z.
inline Vec3 square_to_cosine_hemisphere(const Vec2 &u) {
    const Vec2 d = square_to_uniform_disk_concentric(u);
    const Float z = safe_sqrt(1 - d.x * d.x - d.y * d.y);
    return {d.x, d.y, z};
}
inline Float square_to_cosine_hemisphere_pdf(const Vec3 &v) { return v.z > 0 ? v.z * InvPi : 0; }

inline Vec3 square_to_uniform_sphere(const Vec2 &u) {
    const Float z = 1 - 2 * u.x;
    const Float r = safe_sqrt(1 - z * z);
    const Float phi = 2 * Pi * u.y;
    return {r * std::cos(phi), r * std::sin(phi), z};
}
inline Float square_to_uniform_sphere_pdf() { return Inv4Pi; }

inline Vec3 square_to_uniform_hemisphere(const Vec2 &u) {
    const Float z = u.x;
    const Float r = safe_sqrt(1 - z * z);
    const Float phi = 2 * Pi * u.y;
    return {r * std::cos(phi), r * std::sin(phi), z};
}
inline Float square_to_uniform_hemisphere_pdf(const Vec3 &v) { return v.z >= 0 ? Inv2Pi : 0; }

/// Uniform on the spherical cap of directions within acos(cos_max) of +z.
inline Vec3 square_to_uniform_cone(const Vec2 &u, Float cos_max) {
    const Float z = 1 - u.x * (1 - cos_max);
    const Float r = safe_sqrt(1 - z * z);
    const Float phi = 2 * Pi * u.y;
    return {r * std::cos(phi), r * std::sin(phi), z};
}
inline Float square_to_uniform_cone_pdf(const Vec3 &v, Float cos_max) {
    return v.z >= cos_max ? 1 / (2 * Pi * (1 - cos_max)) : 0;
}

/// Uniform barycentrics (b1, b2) on a triangle; the third is 1 - b1 - b2.
inline Vec2 square_to_uniform_triangle(const Vec2 &u) {
    const Float t = safe_sqrt(1 - u.x);
    return {1 - t, u.y * t};
}

} // namespace speculum::warp
