#pragma once
// The BSDF interface (Mitsuba 0.6's contract, include/mitsuba/render/bsdf.h).
//
// Conventions, stated once:
// - Directions are in the local shading frame (z = shading normal) and point away from the
//   surface. `wi` is fixed: the direction the path arrived from (towards the camera in radiance
//   mode, towards the light in importance mode). `wo` is the sampled/evaluated direction.
// - `eval` includes the foreshortening |cos(wo)| with respect to the shading normal.
// - `pdf` is in solid angle for smooth lobes (Measure::SolidAngle) and a probability for delta
//   lobes (Measure::Discrete); a delta lobe evaluated in Measure::Discrete returns its discrete
//   weight when wo is its specular direction, so path-space methods can evaluate it on purpose.
// - `sample` returns std::nullopt when no direction could be sampled; its weight is
//   eval / pdf in the measure of the sampled lobe.
// - The two transport corrections live here and nowhere else: radiance-mode refraction scales
//   by 1 / eta^2, and importance mode applies Veach's adjoint correction for shading normals
//   [Veach97, Sec. 5.3.2], |wi.ns| |wo.ng| / (|wi.ng| |wo.ns|).

#include "speculum/core/object.h"
#include "speculum/core/spectrum.h"
#include "speculum/geometry/interaction.h"

#include <cstdint>
#include <memory>
#include <optional>
#include <vector>

namespace speculum {

enum class TransportMode { Radiance, Importance };
enum class Measure { SolidAngle, Discrete };

/// Lobe flags (Mitsuba's EBSDFType).
namespace BSDFFlags {
inline constexpr uint32_t Null = 1u << 0;
inline constexpr uint32_t DiffuseReflection = 1u << 1;
inline constexpr uint32_t DiffuseTransmission = 1u << 2;
inline constexpr uint32_t GlossyReflection = 1u << 3;
inline constexpr uint32_t GlossyTransmission = 1u << 4;
inline constexpr uint32_t DeltaReflection = 1u << 5;
inline constexpr uint32_t DeltaTransmission = 1u << 6;

inline constexpr uint32_t Reflection = DiffuseReflection | GlossyReflection | DeltaReflection;
inline constexpr uint32_t Transmission =
    DiffuseTransmission | GlossyTransmission | DeltaTransmission | Null;
inline constexpr uint32_t Diffuse = DiffuseReflection | DiffuseTransmission;
inline constexpr uint32_t Glossy = GlossyReflection | GlossyTransmission;
inline constexpr uint32_t Smooth = Diffuse | Glossy;
inline constexpr uint32_t Delta = Null | DeltaReflection | DeltaTransmission;
inline constexpr uint32_t All = Smooth | Delta;
} // namespace BSDFFlags

/// One lobe of a BSDF: its flags and, for glossy lobes, a roughness (microfacet alpha), which
/// manifold exploration uses to decide which vertices are constrained.
struct BSDFLobe {
    uint32_t flags = 0;
    Float roughness = 0;
};

/// What a query asks: transport mode, which lobes (mask), and optionally one component.
struct BSDFContext {
    TransportMode mode = TransportMode::Radiance;
    uint32_t type_mask = BSDFFlags::All;
    /// Component index, or -1 for all.
    int component = -1;

    bool is_enabled(uint32_t flags, int comp) const {
        return (type_mask & flags) != 0 && (component < 0 || component == comp);
    }
};

struct BSDFSample {
    /// Sampled direction, local frame.
    Vec3 wo;
    /// eval / pdf, including the transport corrections.
    Spectrum weight;
    /// Density in the measure of the sampled lobe.
    Float pdf = 0;
    /// Relative index of refraction of the event (eta on the wo side over the wi side; 1 for
    /// reflection).
    Float eta = 1;
    uint32_t sampled_flags = 0;
    int sampled_component = -1;
    Measure measure = Measure::SolidAngle;
};

class BSDF : public Object {
public:
    ObjectKind kind() const override { return ObjectKind::BSDF; }

    /// f(wi, wo) |cos(wo)| with the transport corrections; zero if wo is impossible.
    Spectrum eval(const BSDFContext &ctx, const SurfaceInteraction &si, const Vec3 &wi,
                  const Vec3 &wo, Measure measure = Measure::SolidAngle) const;
    /// Density of `sample` producing wo, in `measure`.
    Float pdf(const BSDFContext &ctx, const SurfaceInteraction &si, const Vec3 &wi,
              const Vec3 &wo, Measure measure = Measure::SolidAngle) const;
    /// Samples wo given wi; `u_lobe` selects a lobe, `u` the direction.
    std::optional<BSDFSample> sample(const BSDFContext &ctx, const SurfaceInteraction &si,
                                     const Vec3 &wi, Float u_lobe, const Vec2 &u) const;

    /// The lobes, in component order.
    const std::vector<BSDFLobe> &lobes() const { return m_lobes; }
    size_t component_count() const { return m_lobes.size(); }
    /// Union of all lobe flags.
    uint32_t flags() const { return m_flags; }
    bool has_smooth() const { return (m_flags & BSDFFlags::Smooth) != 0; }
    /// Interior over exterior index of refraction (1 for opaque materials).
    virtual Float eta() const { return 1; }
    /// Mean albedo-like colour for previews and fallbacks.
    virtual Spectrum diffuse_reflectance(const SurfaceInteraction &si) const { return {}; }

protected:
    // Models implement these in the symmetric (importance-transport, no eta^2) form, in the
    // local frame, including |cos(wo)|. The public wrappers add the corrections.
    virtual Spectrum eval_model(const BSDFContext &ctx, const SurfaceInteraction &si,
                                const Vec3 &wi, const Vec3 &wo, Measure measure) const = 0;
    virtual Float pdf_model(const BSDFContext &ctx, const SurfaceInteraction &si, const Vec3 &wi,
                            const Vec3 &wo, Measure measure) const = 0;
    virtual std::optional<BSDFSample> sample_model(const BSDFContext &ctx,
                                                   const SurfaceInteraction &si, const Vec3 &wi,
                                                   Float u_lobe, const Vec2 &u) const = 0;

    void add_lobe(uint32_t flags, Float roughness = 0) {
        m_lobes.push_back({flags, roughness});
        m_flags |= flags;
    }

private:
    friend class CompositeBSDF;
    /// Product of the radiance-mode eta^2 scaling and the importance-mode adjoint correction.
    Float transport_factor(const BSDFContext &ctx, const SurfaceInteraction &si, const Vec3 &wi,
                           const Vec3 &wo) const;

    std::vector<BSDFLobe> m_lobes;
    uint32_t m_flags = 0;
};

using BSDFPtr = std::shared_ptr<BSDF>;

/// Base of BSDFs built from other BSDFs (twosided, mask, blend, mixture, bump): calls nested
/// models at model level so the transport corrections are applied once, by the outer BSDF.
class CompositeBSDF : public BSDF {
protected:
    static Spectrum nested_eval(const BSDF &b, const BSDFContext &c, const SurfaceInteraction &si,
                                const Vec3 &wi, const Vec3 &wo, Measure m) {
        return b.eval_model(c, si, wi, wo, m);
    }
    static Float nested_pdf(const BSDF &b, const BSDFContext &c, const SurfaceInteraction &si,
                            const Vec3 &wi, const Vec3 &wo, Measure m) {
        return b.pdf_model(c, si, wi, wo, m);
    }
    static std::optional<BSDFSample> nested_sample(const BSDF &b, const BSDFContext &c,
                                                   const SurfaceInteraction &si, const Vec3 &wi,
                                                   Float u_lobe, const Vec2 &u) {
        return b.sample_model(c, si, wi, u_lobe, u);
    }
};

} // namespace speculum
