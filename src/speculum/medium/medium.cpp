#include "speculum/medium/medium.h"
#include "speculum/sampler/sampler.h"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <vector>

namespace speculum {

namespace {

/// exp(-sigma d) with exp(-0 * inf) = 1.
Float attenuation(Float sigma, Float d) {
    return sigma == 0 ? 1 : std::exp(-sigma * d);
}

} // namespace

// --- Homogeneous -----------------------------------------------------------------------------

HomogeneousMedium::HomogeneousMedium(const Params &p, PhaseFunctionPtr phase)
    : Medium(std::move(phase)), m_sigma_a(p.sigma_a), m_sigma_s(p.sigma_s),
      m_sigma_t(p.sigma_a + p.sigma_s), m_strategy(p.strategy),
      m_sampling_density(p.sampling_density), m_weight(p.medium_sampling_weight) {
    if (m_weight < 0) {
        // Mitsuba: the highest albedo over the channels, at least 1/2 when the medium scatters
        // at all (so neighbouring pixels do not alternate between medium and surface hits).
        m_weight = 0;
        for (int i = 0; i < 3; ++i)
            if (m_sigma_t[i] != 0) m_weight = std::max(m_weight, m_sigma_s[i] / m_sigma_t[i]);
        if (m_weight > 0) m_weight = std::max(m_weight, Float(0.5));
    }
    m_weight = std::min(m_weight, Float(1));
}

Spectrum HomogeneousMedium::transmittance(Float d) const {
    return {attenuation(m_sigma_t.r, d), attenuation(m_sigma_t.g, d), attenuation(m_sigma_t.b, d)};
}

void HomogeneousMedium::densities(Float d, Float &success, Float &failure) const {
    if (m_strategy == DistanceStrategy::Balance) {
        success = failure = 0;
        for (int i = 0; i < 3; ++i) {
            const Float a = attenuation(m_sigma_t[i], d);
            success += m_sigma_t[i] * a;
            failure += a;
        }
        success /= 3;
        failure /= 3;
    } else {
        failure = attenuation(m_sampling_density, d);
        success = m_sampling_density * failure;
    }
    if (!std::isfinite(d)) success = 0;
}

MediumSample HomogeneousMedium::sample_distance(const Ray &ray, Float tmax,
                                                Sampler &sampler) const {
    const Float d_surf = tmax - ray.tmin;
    Float u = sampler.next_1d();
    Float dist = Infinity;
    if (u < m_weight) {
        u /= m_weight;
        Float rate = m_sampling_density;
        if (m_strategy == DistanceStrategy::Balance)
            rate = m_sigma_t[std::min(int(sampler.next_1d() * 3), 2)];
        if (rate > 0) dist = -std::log1p(-u) / rate;
    }
    MediumSample s;
    s.scattered = dist < d_surf;
    if (!s.scattered) dist = d_surf;
    Float success, failure;
    densities(dist, success, failure);
    success *= m_weight;
    failure = m_weight * failure + (1 - m_weight);
    const Spectrum T = transmittance(dist);
    if (s.scattered) {
        s.t = ray.tmin + dist;
        s.sigma_s = m_sigma_s;
        s.sigma_a = m_sigma_a;
        s.weight = success > 0 ? m_sigma_s * T / success : Spectrum(0);
    } else {
        s.t = tmax;
        s.weight = failure > 0 ? T / failure : Spectrum(0);
    }
    return s;
}

Spectrum HomogeneousMedium::eval_transmittance(const Ray &ray, Float tmax, Sampler &) const {
    return transmittance(tmax - ray.tmin);
}

MediumDensity HomogeneousMedium::eval_density(const Ray &ray, Float tmax) const {
    const Float d = tmax - ray.tmin;
    Float success, failure;
    densities(d, success, failure);
    MediumDensity m;
    m.pdf_success = m.pdf_success_rev = m_weight * success;
    m.pdf_failure = m_weight * failure + (1 - m_weight);
    m.transmittance = transmittance(d);
    m.sigma_s_end = m.sigma_s_start = m_sigma_s;
    return m;
}

std::string HomogeneousMedium::to_string() const {
    return fmt::format("homogeneous[sigmaA=({}, {}, {}), sigmaS=({}, {}, {}), {}]", m_sigma_a.r,
                       m_sigma_a.g, m_sigma_a.b, m_sigma_s.r, m_sigma_s.g, m_sigma_s.b,
                       phase().to_string());
}

// --- Heterogeneous ---------------------------------------------------------------------------

HeterogeneousMedium::HeterogeneousMedium(VolumeDataPtr density, VolumeDataPtr albedo, Float scale,
                                         PhaseFunctionPtr phase, TrackingMethod method)
    : Medium(std::move(phase)), m_density(std::move(density)), m_albedo(std::move(albedo)),
      m_scale(scale), m_method(method) {
    if (!m_density || !m_albedo) throw std::invalid_argument("density and albedo are required");
    m_majorant = m_scale * m_density->max_float();
}

bool HeterogeneousMedium::clip(const Ray &ray, Float &t0, Float &t1) const {
    const Bounds3 b = m_density->bounds();
    for (int a = 0; a < 3; ++a) {
        if (std::isinf(b.min[a]) && std::isinf(b.max[a])) continue;
        if (ray.d[a] == 0) {
            if (ray.o[a] < b.min[a] || ray.o[a] > b.max[a]) return false;
            continue;
        }
        Float n = (b.min[a] - ray.o[a]) / ray.d[a], f = (b.max[a] - ray.o[a]) / ray.d[a];
        if (n > f) std::swap(n, f);
        t0 = std::max(t0, n);
        t1 = std::min(t1, f);
    }
    return t0 < t1;
}

std::vector<Float> HeterogeneousMedium::pieces(const Ray &ray, Float t0, Float t1) const {
    const auto *grid = dynamic_cast<const GridVolume *>(m_density.get());
    if (!grid) return {t0, t1};
    // Split the segment where it crosses grid planes; inside a cell the trilinear density is
    // a cubic in t.
    const Vec3 g0 = grid->to_grid(ray(t0)), g1 = grid->to_grid(ray(t1));
    std::vector<Float> s{0, 1};
    for (int a = 0; a < 3; ++a) {
        const Float lo = std::min(g0[a], g1[a]), hi = std::max(g0[a], g1[a]);
        if (!(hi > lo)) continue;
        const Float first = std::max(std::ceil(lo), Float(0));
        const Float last = std::min(std::floor(hi), Float(grid->grid().res[a] - 1));
        for (Float k = first; k <= last; k += 1) s.push_back((k - g0[a]) / (g1[a] - g0[a]));
    }
    std::sort(s.begin(), s.end());
    std::vector<Float> t;
    t.reserve(s.size());
    for (const Float x : s) {
        const Float v = std::clamp(t0 + x * (t1 - t0), t0, t1);
        if (t.empty() || v > t.back()) t.push_back(v);
    }
    if (t.size() < 2) t = {t0, t1};
    t.back() = t1;
    return t;
}

Float HeterogeneousMedium::piece_depth(const Ray &ray, Float a, Float b) const {
    // Simpson's rule, exact for the cubic restriction of a trilinear density to a line.
    return (b - a) / 6 * (sigma_t(ray(a)) + 4 * sigma_t(ray(0.5 * (a + b))) + sigma_t(ray(b)));
}

Float HeterogeneousMedium::optical_depth(const Ray &ray, Float t0, Float t1) const {
    if (!clip(ray, t0, t1)) return 0;
    if (!std::isfinite(t1 - t0)) {
        // An unbounded (constant) density.
        const Float s = sigma_t(ray(t0));
        return s == 0 ? 0 : s * (t1 - t0);
    }
    const std::vector<Float> b = pieces(ray, t0, t1);
    Float tau = 0;
    for (size_t i = 0; i + 1 < b.size(); ++i) tau += piece_depth(ray, b[i], b[i + 1]);
    return tau;
}

std::optional<Float> HeterogeneousMedium::invert_optical_depth(const Ray &ray, Float t0, Float t1,
                                                               Float tau) const {
    if (!clip(ray, t0, t1)) return std::nullopt;
    if (!std::isfinite(t1 - t0)) {
        const Float s = sigma_t(ray(t0));
        if (!(s > 0)) return std::nullopt;
        return t0 + tau / s;
    }
    const std::vector<Float> b = pieces(ray, t0, t1);
    Float acc = 0;
    for (size_t i = 0; i + 1 < b.size(); ++i) {
        const Float d = piece_depth(ray, b[i], b[i + 1]);
        if (acc + d < tau) {
            acc += d;
            continue;
        }
        // Solve acc + depth(b_i, t) = tau in this piece: Newton's method (the derivative is
        // sigma_t) safeguarded by bisection, as the depth is monotone.
        const Float target = tau - acc;
        Float lo = b[i], hi = b[i + 1];
        Float t = lo + (hi - lo) * (d > 0 ? target / d : 0.5);
        for (int it = 0; it < 100; ++it) {
            const Float f = piece_depth(ray, b[i], t) - target;
            if (std::abs(f) <= 1e-13 * (1 + tau)) break;
            (f > 0 ? hi : lo) = t;
            const Float s = sigma_t(ray(t));
            Float next = s > 0 ? t - f / s : 0.5 * (lo + hi);
            if (!(next > lo && next < hi)) next = 0.5 * (lo + hi);
            if (next == t) break;
            t = next;
        }
        return t;
    }
    return std::nullopt;
}

MediumSample HeterogeneousMedium::sample_distance(const Ray &ray, Float tmax,
                                                  Sampler &sampler) const {
    MediumSample s;
    s.t = tmax;
    s.weight = Spectrum(1);
    Float t0 = ray.tmin, t1 = tmax;
    if (m_method == TrackingMethod::Simpson) {
        // One exponential optical depth, inverted exactly: t has density sigma_t(t) T(t).
        const Float tau = -std::log1p(-sampler.next_1d());
        if (auto t = invert_optical_depth(ray, t0, t1, tau); t && *t < tmax) {
            const Vec3 p = ray(*t);
            const Float sigma = sigma_t(p);
            const Spectrum albedo = m_albedo->lookup_spectrum(p);
            s.scattered = true;
            s.t = *t;
            s.sigma_s = albedo * sigma;
            s.sigma_a = Spectrum(sigma) - s.sigma_s;
            s.weight = albedo;
        }
        return s;
    }
    if (!(m_majorant > 0) || !clip(ray, t0, t1)) return s;
    // Delta tracking [Woodcock et al. 1965]: tentative collisions at rate mu, accepted with
    // probability sigma_t / mu. The accepted t has density sigma_t(t) T(t), passing has
    // probability T(tmax); the weight is then sigma_s / sigma_t = albedo, or 1.
    const Float inv_mu = 1 / m_majorant;
    Float t = t0;
    for (int i = 0; i < (1 << 24); ++i) {
        t -= std::log1p(-sampler.next_1d()) * inv_mu;
        if (t >= t1) return s;
        const Vec3 p = ray(t);
        const Float sigma = sigma_t(p);
        if (sampler.next_1d() * m_majorant < sigma) {
            const Spectrum albedo = m_albedo->lookup_spectrum(p);
            s.scattered = true;
            s.t = t;
            s.sigma_s = albedo * sigma;
            s.sigma_a = Spectrum(sigma) - s.sigma_s;
            s.weight = albedo;
            return s;
        }
    }
    return s;
}

Spectrum HeterogeneousMedium::eval_transmittance(const Ray &ray, Float tmax,
                                                 Sampler &sampler) const {
    if (m_method == TrackingMethod::Simpson)
        return Spectrum(std::exp(-optical_depth(ray, ray.tmin, tmax)));
    Float t0 = ray.tmin, t1 = tmax;
    if (!(m_majorant > 0) || !clip(ray, t0, t1)) return Spectrum(1);
    if (!std::isfinite(t1)) {
        // Unbounded constant density: no finite tracking.
        return Spectrum(optical_depth(ray, t0, t1) > 0 ? 0 : 1);
    }
    // Ratio tracking [Novak et al. 2014, Sec. 4]: the product of the null-collision
    // probabilities 1 - sigma_t / mu at the tentative collisions is an unbiased estimate of T.
    const Float inv_mu = 1 / m_majorant;
    Float T = 1, t = t0;
    for (int i = 0; i < (1 << 24) && T > 0; ++i) {
        t -= std::log1p(-sampler.next_1d()) * inv_mu;
        if (t >= t1) break;
        T *= 1 - sigma_t(ray(t)) * inv_mu;
    }
    return Spectrum(std::max(T, Float(0)));
}

MediumDensity HeterogeneousMedium::eval_density(const Ray &ray, Float tmax) const {
    MediumDensity m;
    const Float T = std::exp(-optical_depth(ray, ray.tmin, tmax));
    m.transmittance = Spectrum(T);
    m.pdf_failure = T;
    const Vec3 p0 = ray(ray.tmin);
    Spectrum sa;
    coefficients(p0, m.sigma_s_start, sa);
    m.pdf_success_rev = sigma_t(p0) * T;
    if (std::isfinite(tmax)) {
        const Vec3 p1 = ray(tmax);
        coefficients(p1, m.sigma_s_end, sa);
        m.pdf_success = sigma_t(p1) * T;
    }
    return m;
}

void HeterogeneousMedium::coefficients(const Vec3 &p, Spectrum &sigma_s, Spectrum &sigma_a) const {
    const Float sigma = sigma_t(p);
    sigma_s = m_albedo->lookup_spectrum(p) * sigma;
    sigma_a = Spectrum(sigma) - sigma_s;
}

std::string HeterogeneousMedium::to_string() const {
    return fmt::format("heterogeneous[density={}, albedo={}, scale={}, method={}, {}]",
                       m_density->to_string(), m_albedo->to_string(), m_scale,
                       m_method == TrackingMethod::Simpson ? "simpson" : "woodcock",
                       phase().to_string());
}

} // namespace speculum
