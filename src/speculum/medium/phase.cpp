#include "speculum/medium/phase.h"
#include "speculum/core/frame.h"
#include "speculum/core/warp.h"

#include <fmt/format.h>

#include <cmath>
#include <stdexcept>

namespace speculum {

namespace {

/// The direction at deflection cosine `cos_theta` and azimuth 2 pi u from the propagation
/// direction -wi.
Vec3 deflect(const Vec3 &wi, Float cos_theta, Float u) {
    const Float sin_theta = safe_sqrt(1 - cos_theta * cos_theta);
    const Float phi = 2 * Pi * u;
    const Frame frame(-wi);
    return normalize(
        frame.to_world(Vec3(sin_theta * std::cos(phi), sin_theta * std::sin(phi), cos_theta)));
}

} // namespace

std::optional<PhaseSample> IsotropicPhase::sample(const Vec3 &, const Vec2 &u) const {
    return PhaseSample{warp::square_to_uniform_sphere(u), 1, Inv4Pi};
}

HGPhase::HGPhase(Float g) : m_g(g) {
    if (!(g > -1 && g < 1))
        throw std::invalid_argument(fmt::format("the asymmetry g must lie in (-1, 1), got {}", g));
}

Float HGPhase::eval(const Vec3 &wi, const Vec3 &wo) const {
    const Float cos_theta = -dot(wi, wo);
    const Float denom = 1 + m_g * m_g - 2 * m_g * cos_theta;
    return Inv4Pi * (1 - m_g * m_g) / (denom * std::sqrt(denom));
}

std::optional<PhaseSample> HGPhase::sample(const Vec3 &wi, const Vec2 &u) const {
    // Inverting the CDF of cos theta, F(mu) = (1 - g^2) / (2g) [1 / sqrt(1 + g^2 - 2 g mu)
    // - 1 / (1 + g)]; for |g| tiny the isotropic limit avoids the cancellation.
    Float cos_theta;
    if (std::abs(m_g) < 1e-4) {
        cos_theta = 1 - 2 * u.x;
    } else {
        const Float s = (1 - m_g * m_g) / (1 - m_g + 2 * m_g * u.x);
        cos_theta = (1 + m_g * m_g - s * s) / (2 * m_g);
    }
    cos_theta = std::clamp(cos_theta, Float(-1), Float(1));
    const Vec3 wo = deflect(wi, cos_theta, u.y);
    const Float p = eval(wi, wo);
    return PhaseSample{wo, 1, p};
}

std::string HGPhase::to_string() const {
    return fmt::format("hg[g={}]", m_g);
}

Float RayleighPhase::eval(const Vec3 &wi, const Vec3 &wo) const {
    const Float mu = dot(wi, wo);
    return 3 / (16 * Pi) * (1 + mu * mu);
}

std::optional<PhaseSample> RayleighPhase::sample(const Vec3 &wi, const Vec2 &u) const {
    // The density of mu = cos theta is 3/8 (1 + mu^2) on [-1, 1], CDF (mu^3 + 3 mu + 4) / 8.
    // F(mu) = u is the depressed cubic mu^3 + 3 mu - 2q = 0 with q = 4u - 2; its one real root
    // is cbrt(q + sqrt(q^2 + 1)) + cbrt(q - sqrt(q^2 + 1)).
    const Float q = 4 * u.x - 2;
    const Float r = std::sqrt(q * q + 1);
    const Float mu = std::clamp(std::cbrt(q + r) + std::cbrt(q - r), Float(-1), Float(1));
    const Vec3 wo = deflect(wi, mu, u.y);
    return PhaseSample{wo, 1, eval(wi, wo)};
}

} // namespace speculum
