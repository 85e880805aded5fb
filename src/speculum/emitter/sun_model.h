#pragma once
// The solar position and solar radiance that Mitsuba 0.6's `sun`, `sky` and `sunsky` use
// (src/emitters/sunsky/sunmodel.h), with Mitsuba's coordinate conventions: in the emitter's local
// frame +Y is the zenith, and a direction with polar angle theta (from +Y) and azimuth phi is
//     (sin phi sin theta, cos theta, -cos phi sin theta),
// the same parametrisation as the envmap's lat-long image (u = phi / 2 pi, v = theta / pi). The
// solar azimuth of the PSA algorithm is measured from north towards east, so north is -Z and
// east is +X in the local frame.

#include "speculum/core/spectrum.h"
#include "speculum/core/vector.h"

namespace speculum {

/// Polar angle `theta` from the local +Y axis (Mitsuba calls it "elevation") and azimuth `phi`,
/// both in radians.
struct SphericalCoordinates {
    Float theta = 0, phi = 0;
};

/// Unit local direction of spherical coordinates (see the file comment).
Vec3 spherical_to_direction(const SphericalCoordinates &c);
/// Spherical coordinates of a unit local direction (phi in [0, 2 pi)).
SphericalCoordinates direction_to_spherical(const Vec3 &d);

/// A civil date and local time (hours, minutes and seconds may be fractional).
struct DateTime {
    int year = 2010, month = 7, day = 10;
    Float hour = 15, minute = 0, second = 0;
};

/// An observer on the earth: degrees north and east, time zone in hours east of UTC.
struct Location {
    Float latitude = 35.6894, longitude = 139.6917, timezone = 9; // Tokyo, as Mitsuba
};

/// Zenith angle and azimuth (from north towards east) of the sun centre, by the PSA algorithm
/// [Blanco-Muriel et al. 2001, "Computing the solar vector", Solar Energy 70(5)], including its
/// parallax correction and without refraction or daylight saving time, as Mitsuba computes it.
SphericalCoordinates sun_coordinates(const DateTime &date, const Location &where);

/// Half of the sun's apparent diameter as Mitsuba takes it (0.5358 / 2 degrees), in radians.
Float sun_angular_radius();

/// Mitsuba's solar radiance for a sun at zenith angle `theta` (radians) through an atmosphere of
/// the given turbidity: the extraterrestrial solar spectrum attenuated by Rayleigh scattering,
/// aerosols, ozone, mixed gases and water vapour along the relative optical mass
/// [Preetham99, Appendix A.2; data from Iqbal, "An Introduction to Solar Radiation"], on
/// 350..800 nm in 5 nm steps, reduced to linear sRGB with the CIE 1931 observer normalised by the
/// integral of y-bar (Mitsuba's RGB-build Spectrum::fromContinuousSpectrum), clamped to >= 0.
/// Units: W m^-2 sr^-1 nm^-1 (per nanometre, averaged against y-bar).
Spectrum sun_radiance(Float theta, Float turbidity);

/// The (0, 2)-sequence point i of Mitsuba's sample02: (van der Corput, Sobol' dimension 2).
Vec2 sample02(uint32_t i);

} // namespace speculum
