#pragma once
// RGB spectrum (linear sRGB primaries, as Mitsuba 0.6's RGB mode).

#include <algorithm>
#include <cmath>

namespace speculum {

struct Spectrum {
    double r = 0, g = 0, b = 0;
    constexpr Spectrum() = default;
    constexpr explicit Spectrum(double v) : r(v), g(v), b(v) {}
    constexpr Spectrum(double r_, double g_, double b_) : r(r_), g(g_), b(b_) {}
    constexpr double operator[](int i) const { return i == 0 ? r : (i == 1 ? g : b); }
    constexpr double &operator[](int i) { return i == 0 ? r : (i == 1 ? g : b); }
    constexpr Spectrum operator+(const Spectrum &o) const { return {r + o.r, g + o.g, b + o.b}; }
    constexpr Spectrum operator-(const Spectrum &o) const { return {r - o.r, g - o.g, b - o.b}; }
    constexpr Spectrum operator*(const Spectrum &o) const { return {r * o.r, g * o.g, b * o.b}; }
    constexpr Spectrum operator/(const Spectrum &o) const { return {r / o.r, g / o.g, b / o.b}; }
    constexpr Spectrum operator*(double s) const { return {r * s, g * s, b * s}; }
    constexpr Spectrum operator/(double s) const { return {r / s, g / s, b / s}; }
    constexpr Spectrum &operator+=(const Spectrum &o) { r += o.r; g += o.g; b += o.b; return *this; }
    constexpr Spectrum &operator*=(const Spectrum &o) { r *= o.r; g *= o.g; b *= o.b; return *this; }
    constexpr Spectrum &operator*=(double s) { r *= s; g *= s; b *= s; return *this; }
    constexpr bool operator==(const Spectrum &o) const = default;

    constexpr bool is_black() const { return r == 0 && g == 0 && b == 0; }
    bool is_finite() const { return std::isfinite(r) && std::isfinite(g) && std::isfinite(b); }
    constexpr bool has_negative() const { return r < 0 || g < 0 || b < 0; }
    constexpr double max_component() const { return std::max(r, std::max(g, b)); }
    constexpr double average() const { return (r + g + b) / 3.0; }
    /// Luminance Y of linear sRGB (Rec. 709 weights, as Mitsuba's getLuminance).
    constexpr double luminance() const { return 0.212671 * r + 0.715160 * g + 0.072169 * b; }
};

constexpr Spectrum operator*(double s, const Spectrum &c) { return c * s; }

/// sRGB transfer curve (IEC 61966-2-1) and its inverse.
inline double srgb_to_linear(double v) {
    return v <= 0.04045 ? v / 12.92 : std::pow((v + 0.055) / 1.055, 2.4);
}
inline double linear_to_srgb(double v) {
    return v <= 0.0031308 ? 12.92 * v : 1.055 * std::pow(v, 1.0 / 2.4) - 0.055;
}

} // namespace speculum
