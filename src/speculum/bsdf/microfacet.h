#pragma once
// Microfacet normal distributions as Mitsuba 0.6 defines them (src/bsdfs/microfacet.h):
// Beckmann, GGX (Trowbridge-Reitz) and Phong (anisotropic: Ashikhmin-Shirley), isotropic or
// anisotropic, with Smith shadowing-masking and sampling of either all normals (D(m) cos(m)) or
// the visible normals of a direction [Heitz14b].
//
// All vectors are in the local shading frame (z = macro-surface normal). Densities are per unit
// solid angle of the microfacet normal m.
//
// References:
// [Walter07]  Walter, Marschner, Li, Torrance, "Microfacet Models for Refraction through Rough
//             Surfaces", EGSR 2007.
// [Heitz14a]  Heitz, "Understanding the Masking-Shadowing Function in Microfacet-Based BRDFs",
//             JCGT 3(2), 2014.
// [Heitz14b]  Heitz, d'Eon, "Importance Sampling Microfacet-Based BSDFs using the Distribution
//             of Visible Normals", EGSR 2014.
// [Heitz18]   Heitz, "Sampling the GGX Distribution of Visible Normals", JCGT 7(4), 2018.
// [Ashikhmin00] Ashikhmin, Shirley, "An Anisotropic Phong BRDF Model", JGT 5(2), 2000.

#include "speculum/core/properties.h"
#include "speculum/core/vector.h"
#include "speculum/geometry/interaction.h"
#include "speculum/texture/texture.h"

#include <string>

namespace speculum {

enum class MicrofacetType { Beckmann, GGX, Phong };

/// Mitsuba's name of a distribution ("beckmann", "ggx", "phong").
const char *microfacet_type_name(MicrofacetType type);

/// A sampled microfacet normal and the density of having sampled it (solid angle of m; 0 when
/// sampling failed).
struct MicrofacetSample {
    Vec3 m;
    Float pdf = 0;
};

class MicrofacetDistribution {
public:
    /// Roughness below this is clamped (as Mitsuba 0.6 does).
    static constexpr Float MinAlpha = 1e-4;

    /// `alpha_u`, `alpha_v`: roughness along the tangent (x) and bitangent (y); for Phong they
    /// are converted to exponents e = 2 / alpha^2 - 2 [Walter07, Sec. 5.2]. Visible-normal
    /// sampling is not available for Phong (Mitsuba 0.6 turns it off too).
    MicrofacetDistribution(MicrofacetType type, Float alpha_u, Float alpha_v,
                           bool sample_visible = true);

    MicrofacetType type() const { return m_type; }
    Float alpha_u() const { return m_alpha_u; }
    Float alpha_v() const { return m_alpha_v; }
    bool sample_visible() const { return m_sample_visible; }
    bool is_isotropic() const { return m_alpha_u == m_alpha_v; }
    /// Phong exponents (zero for the other types).
    Float exponent_u() const { return m_exponent_u; }
    Float exponent_v() const { return m_exponent_v; }

    /// Scales both roughness values (Walter's sampling widening, [Walter07, Sec. 5.3]).
    void scale_alpha(Float s);

    /// D(m), per unit solid angle and projected area: integral of D(m) cos(m) dm = 1.
    /// Zero for m in the lower hemisphere.
    Float D(const Vec3 &m) const;

    /// Smith's monodirectional shadowing-masking G1(v, m) in [0, 1]: exact for GGX, Walter's
    /// rational approximation for Beckmann and Phong [Walter07, Eq. 27]. Zero when v sees the
    /// back of the microfacet.
    Float G1(const Vec3 &v, const Vec3 &m) const;

    /// Smith's exact G1 = 1 / (1 + Lambda) [Heitz14a, Eq. 43]: the normalisation of the
    /// visible normals that `sample_visible_normal` draws. Equal to G1 for GGX; for Beckmann
    /// Lambda = (erf(a) - 1) / 2 + exp(-a^2) / (2 a sqrt(pi)), a = 1 / (alpha tan theta)
    /// [Walter07, Eq. 27 before approximation]; for Phong the Beckmann-equivalent value.
    Float G1_exact(const Vec3 &v, const Vec3 &m) const;

    /// Separable shadowing-masking G1(wi, m) G1(wo, m).
    Float G(const Vec3 &wi, const Vec3 &wo, const Vec3 &m) const { return G1(wi, m) * G1(wo, m); }

    /// Samples a microfacet normal: visible normals of `wi` (wi must be in the upper hemisphere;
    /// callers flip it) or all normals by D(m) cos(m). The density matches `pdf`.
    MicrofacetSample sample(const Vec3 &wi, const Vec2 &u) const;
    /// Density of `sample` producing m, per unit solid angle of m.
    Float pdf(const Vec3 &wi, const Vec3 &m) const {
        return m_sample_visible ? pdf_visible(wi, m) : pdf_all(m);
    }

    /// All normals: D(m) cos(m).
    MicrofacetSample sample_all(const Vec2 &u) const;
    Float pdf_all(const Vec3 &m) const { return D(m) * m.z; }
    /// Visible normals of wi: G1(wi, m) |wi.m| D(m) / |cos wi| [Heitz14b, Eq. 2], with the
    /// exact G1 (Mitsuba 0.6 uses the rational approximation here, which makes its density
    /// differ from its sampling by up to 0.35% for Beckmann).
    Vec3 sample_visible_normal(const Vec3 &wi, const Vec2 &u) const;
    Float pdf_visible(const Vec3 &wi, const Vec3 &m) const;

    std::string to_string() const;

private:
    /// Roughness seen along v (the anisotropic projection [Heitz14a, Eq. 80]).
    Float project_roughness(const Vec3 &v) const;
    /// Phong exponent interpolated by the azimuth of v [Ashikhmin00].
    Float interpolate_exponent(const Vec3 &v) const;
    void compute_exponents();

    MicrofacetType m_type;
    Float m_alpha_u, m_alpha_v;
    bool m_sample_visible;
    Float m_exponent_u = 0, m_exponent_v = 0;
};

/// The microfacet parameters of a Mitsuba rough plugin: `distribution`, `alpha` or
/// `alphaU`/`alphaV` (floats or textures; a texture's RGB average is used, as Mitsuba does),
/// and `sampleVisible`.
struct MicrofacetParams {
    MicrofacetType type = MicrofacetType::Beckmann;
    TexturePtr alpha_u, alpha_v;
    bool sample_visible = true;

    /// The distribution at a surface point (textures evaluated there).
    MicrofacetDistribution at(const SurfaceInteraction &si) const;
    /// A representative roughness (mean of alpha_u and alpha_v over the texture domain), for
    /// lobe roughness queries.
    Float nominal_alpha() const;
    bool is_anisotropic() const;
    std::string to_string() const;
};

/// Reads the microfacet parameters from a plugin's properties. Defaults as Mitsuba 0.6:
/// distribution "beckmann", alpha 0.1, sampleVisible true. Throws SceneError (at the parameter)
/// for an unknown distribution, a negative/NaN roughness, or 'alpha' together with
/// 'alphaU'/'alphaV', or only one of 'alphaU'/'alphaV'.
MicrofacetParams read_microfacet(const Properties &props, Float default_alpha = 0.1);

/// The error function's inverse on (-1, 1) (+-infinity at +-1).
Float erf_inv(Float x);

} // namespace speculum
