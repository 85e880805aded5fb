#pragma once
// Phase functions (Mitsuba 0.6's `isotropic`, `hg`, `rayleigh`).
//
// Conventions (as Mitsuba 0.6's PhaseFunctionSamplingRecord):
// - `wi` is a unit vector pointing AWAY from the scattering point, towards where the path came
//   from (for a ray travelling along d, wi = -d). `wo` is a unit vector pointing away from the
//   scattering point along the continued path.
// - The deflection angle theta is the angle between the propagation directions -wi and wo:
//   cos(theta) = -dot(wi, wo). Forward scattering (theta = 0) means wo = -wi.
// - `eval(wi, wo)` is the phase function value p(wi, wo) per steradian of wo; every model here
//   is normalised (its integral over the sphere of wo is 1) and reciprocal
//   (p(wi, wo) = p(wo, wi)).
// - `pdf(wi, wo)` is the solid-angle density (1/sr) with which `sample` produces wo. All models
//   here sample exactly, so pdf == eval.
// - `sample(wi, u)` returns wo with weight eval / pdf (1 for these models).

#include "speculum/core/object.h"
#include "speculum/core/vector.h"

#include <memory>
#include <optional>
#include <string>

namespace speculum {

struct PhaseSample {
    Vec3 wo;
    /// eval / pdf.
    Float weight = 1;
    /// Solid-angle density of wo (1/sr).
    Float pdf = 0;
};

class PhaseFunction : public Object {
public:
    ObjectKind kind() const override { return ObjectKind::Phase; }

    /// p(wi, wo) per steradian of wo.
    virtual Float eval(const Vec3 &wi, const Vec3 &wo) const = 0;
    /// Solid-angle density of `sample` producing wo given wi.
    virtual Float pdf(const Vec3 &wi, const Vec3 &wo) const { return eval(wi, wo); }
    /// Samples wo given wi from two uniform numbers in [0, 1).
    virtual std::optional<PhaseSample> sample(const Vec3 &wi, const Vec2 &u) const = 0;
    /// The mean cosine of the deflection angle, E[cos theta] = E[-dot(wi, wo)] (g of HG).
    virtual Float mean_cosine() const = 0;
};

using PhaseFunctionPtr = std::shared_ptr<const PhaseFunction>;

/// Uniform scattering over the sphere: p = 1 / (4 pi).
class IsotropicPhase final : public PhaseFunction {
public:
    Float eval(const Vec3 &, const Vec3 &) const override { return Inv4Pi; }
    std::optional<PhaseSample> sample(const Vec3 &wi, const Vec2 &u) const override;
    Float mean_cosine() const override { return 0; }
    std::string to_string() const override { return "isotropic"; }
};

/// Henyey-Greenstein [Henyey & Greenstein 1941]:
///   p = (1 - g^2) / (4 pi (1 + g^2 - 2 g cos theta)^{3/2}),  cos theta = -dot(wi, wo),
/// i.e. Mitsuba's 1 + g^2 + 2 g dot(wi, wo) in the denominator. g in (-1, 1): g > 0 scatters
/// forward (wo near -wi), g < 0 backward, g = 0 is isotropic. Mitsuba's default g = 0.8.
class HGPhase final : public PhaseFunction {
public:
    /// Throws std::invalid_argument unless -1 < g < 1.
    explicit HGPhase(Float g);
    Float g() const { return m_g; }
    Float eval(const Vec3 &wi, const Vec3 &wo) const override;
    std::optional<PhaseSample> sample(const Vec3 &wi, const Vec2 &u) const override;
    Float mean_cosine() const override { return m_g; }
    std::string to_string() const override;

private:
    Float m_g;
};

/// Unpolarised Rayleigh scattering: p = 3 / (16 pi) (1 + cos^2 theta). Sampled exactly by
/// solving the cubic CDF in cos theta (Cardano's formula).
class RayleighPhase final : public PhaseFunction {
public:
    Float eval(const Vec3 &wi, const Vec3 &wo) const override;
    std::optional<PhaseSample> sample(const Vec3 &wi, const Vec2 &u) const override;
    Float mean_cosine() const override { return 0; }
    std::string to_string() const override { return "rayleigh"; }
};

} // namespace speculum
