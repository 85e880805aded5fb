#pragma once
// The Hosek-Wilkie analytic sky model, RGB version [Hosek12: L. Hosek, A. Wilkie, "An Analytic
// Model for Full Spectral Sky-Dome Radiance", SIGGRAPH 2012], evaluated as Mitsuba 0.6's `sky`
// does (src/emitters/sky.cpp, sunsky/skymodel.cpp) with the authors' coefficient tables
// (hosek_wilkie_data.cpp).

#include "speculum/core/spectrum.h"
#include "speculum/core/vector.h"

#include <array>

namespace speculum {

class HosekWilkieSky {
public:
    /// The model for a turbidity in [1, 10], a per-channel ground albedo in [0, 1] and the
    /// solar elevation above the horizon in [0, pi/2] radians (checked by the caller).
    HosekWilkieSky(Float turbidity, const Spectrum &albedo, Float solar_elevation);

    /// Distribution parameters A..I of channel c [Hosek12, Eq. 9], interpolated in turbidity and
    /// albedo and evaluated on the quintic Bezier curve over (elevation / (pi/2))^(1/3).
    const std::array<double, 9> &config(int c) const { return m_config[c]; }
    /// Radiance scale L_M of channel c, interpolated the same way.
    double radiance_scale(int c) const { return m_radiance[c]; }

    /// Model radiance of channel c for a view direction at zenith angle `theta` and angle
    /// `gamma` to the sun [Hosek12, Eq. 9] times L_M, in the tables' units (not clamped).
    double eval(int c, double theta, double gamma) const;

    /// Mitsuba's sky radiance: eval / 106.856980 (the sum of the 1 nm CIE y-bar table), per
    /// channel, clamped to >= 0.
    Spectrum radiance(double theta, double gamma) const;

private:
    std::array<std::array<double, 9>, 3> m_config{};
    std::array<double, 3> m_radiance{};
};

} // namespace speculum
