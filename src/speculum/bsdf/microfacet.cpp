#include "speculum/bsdf/microfacet.h"
#include "speculum/core/log.h"

#include <fmt/format.h>

#include <algorithm>
#include <cctype>
#include <cmath>

namespace speculum {

namespace {

constexpr Float InvSqrtPi = 0.56418958354775628695;

/// Below this many solid-angle units a density is treated as zero (as Mitsuba 0.6, which
/// avoids denormal trouble further down the model).
constexpr Float DensityFloor = 1e-20;

/// Slopes (x, y) of the visible normals of a Beckmann surface with alpha = 1, for an incident
/// direction at polar angle theta in the xz-plane [Heitz14b, Sec. 4 and supplemental]. The
/// x-marginal has density proportional to exp(-x^2) (1 - x tan theta) on (-inf, cot theta];
/// with b = erf(x), its CDF is proportional to 1 + b + tan(theta) / sqrt(pi) exp(-x^2), which
/// is inverted by Newton steps safeguarded by bisection in b. y is an independent Gaussian
/// with variance 1/2.
Vec2 beckmann_visible_slopes11(Float cos_theta, Float sin_theta, const Vec2 &u) {
    const Float u1 = std::clamp(u.x, Float(1e-9), Float(1 - 1e-9));
    const Float u2 = std::clamp(u.y, Float(1e-9), Float(1 - 1e-9));
    if (sin_theta < 1e-4) {
        // Normal incidence: the slope distribution itself, a radially symmetric Gaussian.
        const Float r = std::sqrt(-std::log(1 - u1)), phi = 2 * Pi * u2;
        return {r * std::cos(phi), r * std::sin(phi)};
    }
    const Float tan_theta = sin_theta / cos_theta, cot_theta = cos_theta / sin_theta;

    // --- Invert the x-marginal's CDF in the erf domain -------------------------------------
    Float lo = -1, hi = std::erf(cot_theta);
    const Float norm = 1 / (1 + hi + InvSqrtPi * tan_theta * std::exp(-cot_theta * cot_theta));
    Float b = lo + u1 * (hi - lo);
    for (int it = 0; it < 60; ++it) {
        if (!(b >= lo && b <= hi)) b = 0.5 * (lo + hi); // also catches NaN
        const Float x = erf_inv(b);
        const Float value = norm * (1 + b + InvSqrtPi * tan_theta * std::exp(-x * x)) - u1;
        if (std::abs(value) < 1e-13) break;
        if (value > 0)
            hi = b;
        else
            lo = b;
        // d(CDF)/db = norm (1 - x tan theta).
        const Float derivative = norm * (1 - x * tan_theta);
        b -= value / derivative;
        if (hi - lo < 1e-15) break;
    }
    return {erf_inv(b), erf_inv(2 * u2 - 1)};
}

} // namespace

const char *microfacet_type_name(MicrofacetType type) {
    switch (type) {
    case MicrofacetType::Beckmann:
        return "beckmann";
    case MicrofacetType::GGX:
        return "ggx";
    case MicrofacetType::Phong:
        return "phong";
    }
    return "?";
}

Float erf_inv(Float x) {
    if (x <= -1) return -Infinity;
    if (x >= 1) return Infinity;
    // Initial value from Giles' single-precision approximation ("Approximating the erfinv
    // function", GPU Computing Gems, 2011), then Newton steps on erf(y) = x for full precision.
    Float w = -std::log((1 - x) * (1 + x)), p;
    if (w < 5) {
        w -= 2.5;
        p = 2.81022636e-08;
        p = 3.43273939e-07 + p * w;
        p = -3.5233877e-06 + p * w;
        p = -4.39150654e-06 + p * w;
        p = 0.00021858087 + p * w;
        p = -0.00125372503 + p * w;
        p = -0.00417768164 + p * w;
        p = 0.246640727 + p * w;
        p = 1.50140941 + p * w;
    } else {
        w = std::sqrt(w) - 3;
        p = -0.000200214257;
        p = 0.000100950558 + p * w;
        p = 0.00134934322 + p * w;
        p = -0.00367342844 + p * w;
        p = 0.00573950773 + p * w;
        p = -0.0076224613 + p * w;
        p = 0.00943887047 + p * w;
        p = 1.00167406 + p * w;
        p = 2.83297682 + p * w;
    }
    Float y = p * x;
    for (int i = 0; i < 2; ++i) {
        const Float d = 2 * InvSqrtPi * std::exp(-y * y);
        if (!(d > 0)) break;
        y -= (std::erf(y) - x) / d;
    }
    return y;
}

// --- MicrofacetDistribution ------------------------------------------------------------------

MicrofacetDistribution::MicrofacetDistribution(MicrofacetType type, Float alpha_u, Float alpha_v,
                                               bool sample_visible)
    : m_type(type), m_alpha_u(std::max(alpha_u, MinAlpha)), m_alpha_v(std::max(alpha_v, MinAlpha)),
      m_sample_visible(sample_visible && type != MicrofacetType::Phong) {
    compute_exponents();
}

void MicrofacetDistribution::compute_exponents() {
    if (m_type != MicrofacetType::Phong) return;
    // Beckmann-equivalent Phong exponent [Walter07, Sec. 5.2].
    m_exponent_u = std::max(2 / (m_alpha_u * m_alpha_u) - 2, Float(0));
    m_exponent_v = std::max(2 / (m_alpha_v * m_alpha_v) - 2, Float(0));
}

void MicrofacetDistribution::scale_alpha(Float s) {
    m_alpha_u *= s;
    m_alpha_v *= s;
    compute_exponents();
}

Float MicrofacetDistribution::project_roughness(const Vec3 &v) const {
    const Float sin2 = 1 - v.z * v.z;
    if (is_isotropic() || sin2 <= 0) return m_alpha_u;
    const Float cos_phi2 = v.x * v.x / sin2, sin_phi2 = v.y * v.y / sin2;
    return std::sqrt(cos_phi2 * m_alpha_u * m_alpha_u + sin_phi2 * m_alpha_v * m_alpha_v);
}

Float MicrofacetDistribution::interpolate_exponent(const Vec3 &v) const {
    const Float sin2 = 1 - v.z * v.z;
    if (is_isotropic() || sin2 <= 1e-300) return m_exponent_u;
    const Float cos_phi2 = v.x * v.x / sin2, sin_phi2 = v.y * v.y / sin2;
    return m_exponent_u * cos_phi2 + m_exponent_v * sin_phi2;
}

Float MicrofacetDistribution::D(const Vec3 &m) const {
    if (m.z <= 0) return 0;
    const Float cos2 = m.z * m.z;
    Float result;
    if (m_type == MicrofacetType::Phong) {
        // [Ashikhmin00, Eq. 4], normalised over projected solid angle: the exponent
        // interpolates with the azimuth, and the normalisation sqrt((eu + 2)(ev + 2)) / 2pi.
        const Float e = interpolate_exponent(m);
        result = std::sqrt((m_exponent_u + 2) * (m_exponent_v + 2)) * Inv2Pi * std::pow(m.z, e);
    } else {
        // Anisotropic tan^2(theta) scaled by the roughness along the azimuth of m.
        const Float t =
            (m.x * m.x / (m_alpha_u * m_alpha_u) + m.y * m.y / (m_alpha_v * m_alpha_v)) / cos2;
        if (m_type == MicrofacetType::Beckmann) {
            // [Walter07, Eq. 25]
            result = std::exp(-t) / (Pi * m_alpha_u * m_alpha_v * cos2 * cos2);
        } else {
            // [Walter07, Eq. 33]
            const Float root = (1 + t) * cos2;
            result = 1 / (Pi * m_alpha_u * m_alpha_v * root * root);
        }
    }
    if (result * m.z < DensityFloor) return 0;
    return result;
}

Float MicrofacetDistribution::G1(const Vec3 &v, const Vec3 &m) const {
    // A direction cannot see the back of a microfacet.
    if (dot(v, m) * v.z <= 0) return 0;
    const Float tan_theta = std::abs(safe_sqrt(1 - v.z * v.z) / v.z);
    if (tan_theta == 0) return 1;
    const Float alpha = project_roughness(v);
    if (m_type == MicrofacetType::GGX) {
        // Exact Smith G1 of GGX [Walter07, Eq. 34].
        const Float r = alpha * tan_theta;
        return 2 / (1 + std::sqrt(1 + r * r));
    }
    // Beckmann (and Phong through its Beckmann-equivalent alpha): Walter's rational
    // approximation of Smith's G1, < 0.35% relative error [Walter07, Eq. 27].
    const Float a = 1 / (alpha * tan_theta);
    if (a >= 1.6) return 1;
    return (3.535 * a + 2.181 * a * a) / (1 + 2.276 * a + 2.577 * a * a);
}

Float MicrofacetDistribution::G1_exact(const Vec3 &v, const Vec3 &m) const {
    if (m_type != MicrofacetType::Beckmann) return G1(v, m);
    if (dot(v, m) * v.z <= 0) return 0;
    const Float tan_theta = std::abs(safe_sqrt(1 - v.z * v.z) / v.z);
    if (tan_theta == 0) return 1;
    const Float a = 1 / (project_roughness(v) * tan_theta);
    if (a > 25) return 1; // Lambda < 1e-270
    const Float lambda = 0.5 * (std::erf(a) - 1) + std::exp(-a * a) * InvSqrtPi / (2 * a);
    return 1 / (1 + lambda);
}

MicrofacetSample MicrofacetDistribution::sample(const Vec3 &wi, const Vec2 &u) const {
    if (!m_sample_visible) return sample_all(u);
    MicrofacetSample s;
    if (wi.z <= 0) return s;
    s.m = sample_visible_normal(wi, u);
    s.pdf = pdf_visible(wi, s.m);
    return s;
}

MicrofacetSample MicrofacetDistribution::sample_all(const Vec2 &u) const {
    MicrofacetSample s;
    Float phi, cos_theta;
    const Float t = 2 * Pi * u.y;
    if (m_type == MicrofacetType::Phong) {
        // Azimuth with density proportional to 1 / (e(phi) + 2), then cos(theta) =
        // u^(1 / (e(phi) + 2)) [Ashikhmin00, Eq. 9-10], written with atan2 to keep the quadrant.
        phi = is_isotropic() ? t
                             : std::atan2(std::sqrt(m_exponent_u + 2) * std::sin(t),
                                          std::sqrt(m_exponent_v + 2) * std::cos(t));
        const Vec3 dir(std::cos(phi), std::sin(phi), 0);
        cos_theta = std::pow(u.x, 1 / (interpolate_exponent(dir) + 2));
    } else {
        // Azimuth: tan(phi) = (alpha_v / alpha_u) tan(2 pi u); the roughness along phi then
        // gives tan^2(theta) by inverting the radial CDF [Walter07, Eq. 28 and 35].
        Float alpha2;
        if (is_isotropic()) {
            phi = t;
            alpha2 = m_alpha_u * m_alpha_u;
        } else {
            phi = std::atan2(m_alpha_v * std::sin(t), m_alpha_u * std::cos(t));
            const Float c = std::cos(phi) / m_alpha_u, sn = std::sin(phi) / m_alpha_v;
            alpha2 = 1 / (c * c + sn * sn);
        }
        const Float tan2 = m_type == MicrofacetType::Beckmann ? -alpha2 * std::log(1 - u.x)
                                                              : alpha2 * u.x / (1 - u.x);
        cos_theta = 1 / std::sqrt(1 + tan2);
    }
    const Float sin_theta = safe_sqrt(1 - cos_theta * cos_theta);
    s.m = Vec3(sin_theta * std::cos(phi), sin_theta * std::sin(phi), cos_theta);
    s.pdf = pdf_all(s.m);
    if (!std::isfinite(s.pdf) || s.pdf < DensityFloor) s.pdf = 0;
    return s;
}

Vec3 MicrofacetDistribution::sample_visible_normal(const Vec3 &wi, const Vec2 &u) const {
    // --- Stretch wi into the configuration of a unit-roughness surface [Heitz14b, Sec. 4] ----
    const Vec3 wh = normalize(Vec3(m_alpha_u * wi.x, m_alpha_v * wi.y, wi.z));

    if (m_type == MicrofacetType::GGX) {
        // [Heitz18, Listing 1]: the visible part of the unit hemisphere projects onto a disk
        // whose lower half is warped by cos(theta_h).
        const Float len2 = wh.x * wh.x + wh.y * wh.y;
        const Vec3 t1 = len2 > 0 ? Vec3(-wh.y, wh.x, 0) / std::sqrt(len2) : Vec3(1, 0, 0);
        const Vec3 t2 = cross(wh, t1);
        const Float r = std::sqrt(u.x), phi = 2 * Pi * u.y;
        const Float p1 = r * std::cos(phi);
        const Float s = 0.5 * (1 + wh.z);
        const Float p2 = (1 - s) * safe_sqrt(1 - p1 * p1) + s * r * std::sin(phi);
        const Vec3 nh = t1 * p1 + t2 * p2 + wh * safe_sqrt(1 - p1 * p1 - p2 * p2);
        return normalize(Vec3(m_alpha_u * nh.x, m_alpha_v * nh.y, std::max(Float(0), nh.z)));
    }

    // --- Beckmann: sample the slopes for alpha = 1 in the incidence plane, rotate, unstretch --
    const Float sin_theta = safe_sqrt(1 - wh.z * wh.z);
    Float cos_phi = 1, sin_phi = 0;
    if (sin_theta > 1e-12) {
        cos_phi = wh.x / sin_theta;
        sin_phi = wh.y / sin_theta;
    }
    Vec2 slope = beckmann_visible_slopes11(wh.z, sin_theta, u);
    slope = Vec2(cos_phi * slope.x - sin_phi * slope.y, sin_phi * slope.x + cos_phi * slope.y);
    slope.x *= m_alpha_u;
    slope.y *= m_alpha_v;
    return normalize(Vec3(-slope.x, -slope.y, 1));
}

Float MicrofacetDistribution::pdf_visible(const Vec3 &wi, const Vec3 &m) const {
    if (wi.z == 0) return 0;
    return G1_exact(wi, m) * std::abs(dot(wi, m)) * D(m) / std::abs(wi.z);
}

std::string MicrofacetDistribution::to_string() const {
    return fmt::format("{} (alpha {}, {}{})", microfacet_type_name(m_type), m_alpha_u, m_alpha_v,
                       m_sample_visible ? ", visible normals" : "");
}

// --- MicrofacetParams ------------------------------------------------------------------------

MicrofacetDistribution MicrofacetParams::at(const SurfaceInteraction &si) const {
    const Float au = alpha_u->eval(si).average();
    const Float av = alpha_v == alpha_u ? au : alpha_v->eval(si).average();
    return MicrofacetDistribution(type, au, av, sample_visible);
}

Float MicrofacetParams::nominal_alpha() const {
    return 0.5 * (alpha_u->mean().average() + alpha_v->mean().average());
}

bool MicrofacetParams::is_anisotropic() const {
    if (alpha_u == alpha_v) return false;
    if (alpha_u->is_constant() && alpha_v->is_constant())
        return alpha_u->mean().average() != alpha_v->mean().average();
    return true;
}

std::string MicrofacetParams::to_string() const {
    if (alpha_u == alpha_v)
        return fmt::format("{}, alpha {}", microfacet_type_name(type), alpha_u->to_string());
    return fmt::format("{}, alphaU {}, alphaV {}", microfacet_type_name(type), alpha_u->to_string(),
                       alpha_v->to_string());
}

MicrofacetParams read_microfacet(const Properties &props, Float default_alpha) {
    MicrofacetParams mp;

    // --- distribution -------------------------------------------------------------------------
    if (props.has("distribution")) {
        std::string d = props.get_string("distribution");
        std::transform(d.begin(), d.end(), d.begin(),
                       [](unsigned char c) { return std::tolower(c); });
        if (d == "beckmann")
            mp.type = MicrofacetType::Beckmann;
        else if (d == "ggx")
            mp.type = MicrofacetType::GGX;
        else if (d == "phong" || d == "as")
            mp.type = MicrofacetType::Phong;
        else
            props.raise("distribution", fmt::format("has unknown value '{}' (expected beckmann, "
                                                    "ggx, or phong/as)",
                                                    props.get_string("distribution")));
    }

    // --- alpha or alphaU/alphaV ---------------------------------------------------------------
    auto read_alpha = [&](const std::string &name) {
        TexturePtr tex = texture_or_constant(props, name, Spectrum(default_alpha));
        if (tex->is_constant()) {
            const Spectrum v = tex->mean();
            for (int ch = 0; ch < 3; ++ch)
                if (!(v[ch] >= 0) || !std::isfinite(v[ch]))
                    props.raise(name, fmt::format("must be a finite non-negative roughness, got {}",
                                                  v[ch]));
            if (v.average() == 0)
                log_warn("{}: {}: {} = 0 is clamped to {}; use the smooth variant of this "
                         "material for zero roughness",
                         props.location_of(name).str(), props.plugin_type(), name,
                         MicrofacetDistribution::MinAlpha);
        }
        return tex;
    };
    const bool has_alpha = props.has("alpha"), has_u = props.has("alphaU"),
               has_v = props.has("alphaV");
    if (has_alpha && (has_u || has_v))
        props.raise(has_u ? "alphaU" : "alphaV", "cannot be given together with 'alpha' (specify "
                                                 "either 'alpha' or 'alphaU'/'alphaV')");
    if (has_u != has_v)
        props.raise(has_u ? "alphaU" : "alphaV",
                    fmt::format("needs '{}' too (both 'alphaU' and 'alphaV' must be specified)",
                                has_u ? "alphaV" : "alphaU"));
    if (has_u) {
        mp.alpha_u = read_alpha("alphaU");
        mp.alpha_v = read_alpha("alphaV");
    } else {
        mp.alpha_u = mp.alpha_v = read_alpha("alpha");
    }

    // --- sampleVisible ------------------------------------------------------------------------
    mp.sample_visible = props.get_bool("sampleVisible", true);
    if (mp.type == MicrofacetType::Phong) mp.sample_visible = false; // as Mitsuba 0.6
    return mp;
}

} // namespace speculum
