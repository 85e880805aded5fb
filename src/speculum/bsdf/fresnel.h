#pragma once
// Fresnel terms and the ideal reflection/refraction directions in the local frame.

#include "speculum/core/vector.h"

#include <optional>
#include <string>

namespace speculum {

/// Unpolarised Fresnel reflectance of a dielectric interface. `cos_i` is the cosine of the
/// incident direction with the normal (negative: arriving from inside), `eta` the interior
/// over exterior index ratio. Returns F and sets `cos_t` to the cosine of the transmitted
/// direction (opposite sign to cos_i; 0 on total internal reflection, where F = 1).
Float fresnel_dielectric(Float cos_i, Float eta, Float &cos_t);

/// Mirror direction about +z.
inline Vec3 reflect_local(const Vec3 &wi) { return {-wi.x, -wi.y, wi.z}; }

/// Refracted direction about +z given the transmitted cosine from `fresnel_dielectric`.
inline Vec3 refract_local(const Vec3 &wi, Float cos_t, Float eta) {
    const Float scale = -(cos_t < 0 ? 1 / eta : eta);
    return {scale * wi.x, scale * wi.y, cos_t};
}

/// Index of refraction of a material named as in Mitsuba's IOR table ("bk7", "water", ...).
std::optional<Float> lookup_ior(const std::string &name);

} // namespace speculum
