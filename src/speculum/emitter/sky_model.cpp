#include "speculum/emitter/sky_model.h"
#include "speculum/emitter/hosek_wilkie_data.h"

#include <cmath>

namespace speculum {

namespace {

/// Quintic Bernstein weights at t (the six control points of one turbidity/albedo entry).
std::array<double, 6> bernstein5(double t) {
    const double s = 1 - t;
    return {s * s * s * s * s,      5 * s * s * s * s * t, 10 * s * s * s * t * t,
            10 * s * s * t * t * t, 5 * s * t * t * t * t, t * t * t * t * t};
}

/// The (albedo, turbidity) entries and weights of the bilinear blend [Hosek12, Sec. 5]:
/// albedo 0 and 1 weighted (1 - a, a), integer turbidity T and T + 1 weighted (1 - f, f) with
/// T = floor(turbidity) (the upper one dropped at T = 10).
struct Blend {
    int entry[4];
    double weight[4];
    int count;
};

Blend blend_of(double turbidity, double albedo) {
    const int t = std::clamp(int(turbidity), 1, 10);
    const double f = turbidity - t;
    Blend b{};
    b.count = 0;
    for (int step = 0; step < (t == 10 ? 1 : 2); ++step)
        for (int alb = 0; alb < 2; ++alb) {
            b.entry[b.count] = alb * 10 + (t - 1 + step);
            b.weight[b.count] = (alb ? albedo : 1 - albedo) * (step ? f : 1 - f);
            ++b.count;
        }
    return b;
}

} // namespace

HosekWilkieSky::HosekWilkieSky(Float turbidity, const Spectrum &albedo, Float solar_elevation) {
    // Bezier parameter: the cube root of the normalised solar elevation [Hosek12, Sec. 5].
    const double t = std::cbrt(std::max(0.0, solar_elevation) / (Pi / 2));
    const std::array<double, 6> w = bernstein5(t);
    for (int c = 0; c < 3; ++c) {
        const Blend b = blend_of(turbidity, albedo[c]);
        m_config[c].fill(0);
        m_radiance[c] = 0;
        for (int k = 0; k < b.count; ++k) {
            const double *params = hosek_wilkie::rgb_params[c] + b.entry[k] * 54;
            const double *rad = hosek_wilkie::rgb_radiance[c] + b.entry[k] * 6;
            for (int j = 0; j < 6; ++j) {
                const double wj = b.weight[k] * w[j];
                for (int i = 0; i < 9; ++i) m_config[c][i] += wj * params[j * 9 + i];
                m_radiance[c] += wj * rad[j];
            }
        }
    }
}

double HosekWilkieSky::eval(int c, double theta, double gamma) const {
    // [Hosek12, Eq. 9]: F(theta, gamma) = (1 + A e^(B / (cos theta + 0.01)))
    //     (C + D e^(E gamma) + F cos^2 gamma + G chi(H, gamma) + I sqrt(cos theta)),
    // chi the anisotropic (Henyey-Greenstein-like) term (1 + cos^2 gamma) / (1 + H^2 - 2 H cos
    // gamma)^(3/2). The tables order the parameters A B C D E F G I H (index 7 multiplies the
    // zenith term, index 8 is the chi parameter), as the authors' reference code reads them.
    const std::array<double, 9> &p = m_config[c];
    const double cos_gamma = std::cos(gamma), cos_theta = std::cos(theta);
    const double exp_m = std::exp(p[4] * gamma);
    const double ray_m = cos_gamma * cos_gamma;
    const double mie_m =
        (1 + cos_gamma * cos_gamma) / std::pow(1 + p[8] * p[8] - 2 * p[8] * cos_gamma, 1.5);
    const double zenith = std::sqrt(std::max(0.0, cos_theta));
    return (1 + p[0] * std::exp(p[1] / (cos_theta + 0.01))) *
           (p[2] + p[3] * exp_m + p[5] * ray_m + p[6] * mie_m + p[7] * zenith) * m_radiance[c];
}

Spectrum HosekWilkieSky::radiance(double theta, double gamma) const {
    constexpr double cie_y_sum = 106.856980; // Mitsuba's RGB normalisation (sky.cpp)
    Spectrum s;
    for (int c = 0; c < 3; ++c) s[c] = std::max(0.0, eval(c, theta, gamma) / cie_y_sum);
    return s;
}

} // namespace speculum
