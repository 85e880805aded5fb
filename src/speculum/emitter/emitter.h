#pragma once
// The emitter interface. Densities are stated in the measure named by the field: `pdf_w` solid
// angle at the reference point, `pdf_a` area on the emitter, `pdf_dir` solid angle at the emitter.

#include "speculum/core/object.h"
#include "speculum/core/spectrum.h"
#include "speculum/geometry/interaction.h"
#include "speculum/texture/texture.h"

#include <memory>
#include <optional>

namespace speculum {

class Medium;
class Shape;

namespace EmitterFlags {
inline constexpr uint32_t DeltaPosition = 1u << 0;
inline constexpr uint32_t DeltaDirection = 1u << 1;
inline constexpr uint32_t Surface = 1u << 2;
/// At infinite distance: `DirectSample::dist` is Infinity (shadow rays are unbounded) and `p`
/// is a proxy point on the scene's bounding sphere. Without DeltaDirection it is an environment
/// that rays escaping the scene see (`eval_environment`).
inline constexpr uint32_t Infinite = 1u << 3;
} // namespace EmitterFlags

/// An emitter point chosen for next-event estimation from a reference point.
struct DirectSample {
    Vec3 p;            ///< Point on the emitter.
    Vec3 n;            ///< Emitter normal at p (zero for points).
    Vec3 d;            ///< Unit direction from the reference point to p.
    Float dist = 0;    ///< Distance from the reference point to p (Infinity: an infinite emitter).
    Float pdf_w = 0;   ///< Density in solid angle at the reference point (1 for delta lights).
    Spectrum value;    ///< Emitted radiance towards the reference point divided by pdf_w.
    Float offset_eps = 0;
    bool delta = false;
};

/// A ray leaving an emitter (light tracing).
struct EmitterRaySample {
    Vec3 p, n, d;
    Float pdf_a = 0;   ///< Area density of the origin (1 for delta positions).
    Float pdf_dir = 0; ///< Solid-angle density of the direction.
    Spectrum weight;   ///< Le cos / (pdf_a pdf_dir).
    Float offset_eps = 0;
    Vec2 uv;           ///< Surface parameters of the origin (area emitters).
};

class Emitter : public Object {
public:
    ObjectKind kind() const override { return ObjectKind::Emitter; }
    uint32_t flags() const { return m_flags; }
    bool is_delta() const {
        return (m_flags & (EmitterFlags::DeltaPosition | EmitterFlags::DeltaDirection)) != 0;
    }
    /// Relative probability of choosing this emitter for sampling (Mitsuba's samplingWeight).
    Float sampling_weight() const { return m_sampling_weight; }
    void set_sampling_weight(Float w) { m_sampling_weight = w; }

    /// Radiance leaving a point of this emitter's surface in world direction w.
    virtual Spectrum eval(const SurfaceInteraction &si, const Vec3 &w) const { return {}; }
    /// Samples a point on the emitter as seen from `ref`; nullopt if nothing can be seen.
    virtual std::optional<DirectSample> sample_direct(const Vec3 &ref, const Vec2 &u) const = 0;
    /// Solid-angle density of `sample_direct` choosing the emitter point `si` from `ref`.
    virtual Float pdf_direct(const Vec3 &ref, const SurfaceInteraction &si) const { return 0; }
    /// Samples a ray leaving the emitter.
    virtual std::optional<EmitterRaySample> sample_ray(const Vec2 &u_pos,
                                                       const Vec2 &u_dir) const = 0;
    // --- Light tracing at a given emitter point -------------------------------------------
    // `ps` describes a point of the emitter (p, n, uv), as sample_ray or a ray hit found it.

    /// Emitted radiance (intensity, W/sr, for point lights) leaving `ps` in unit world
    /// direction `d`.
    virtual Spectrum eval_ray(const PositionSample &ps, const Vec3 &d) const { return {}; }
    /// Area density of sample_ray's origin choosing `ps` (1 for delta positions).
    virtual Float pdf_ray_position(const PositionSample &ps) const { return 0; }
    /// Solid-angle density of sample_ray's direction `d` from `ps`.
    virtual Float pdf_ray_direction(const PositionSample &ps, const Vec3 &d) const { return 0; }

    /// Radiance arriving along a ray that escapes the scene in unit world direction `d` (pointing
    /// away from the scene); zero unless this is an environment (Infinite, not delta).
    virtual Spectrum eval_environment(const Vec3 &d) const { return {}; }
    /// Solid-angle density of `sample_direct` choosing the unit world direction `d` from `ref`
    /// (environment emitters; 0 otherwise).
    virtual Float pdf_environment(const Vec3 &ref, const Vec3 &d) const { return 0; }
    /// The scene's bounds, told by the Scene's constructor; infinite emitters place their proxy
    /// points and light-tracing rays on its bounding sphere.
    virtual void set_scene_bounds(const Bounds3 &bounds) {}
    /// Shape this emitter is attached to (area lights), set by the loader.
    virtual void set_shape(const Shape *shape) {}
    const Shape *shape() const { return m_shape; }
    /// The medium light leaves the emitter into: a nested `<medium>` of a point, spot or
    /// directional light, or the exterior medium of an area light's shape; null for vacuum
    /// [Mitsuba 0.6 AbstractEmitter::getMedium]. Environment emitters have none.
    const Medium *medium() const { return m_medium.get(); }
    void set_medium(std::shared_ptr<Medium> m) { m_medium = std::move(m); }

protected:
    uint32_t m_flags = 0;
    Float m_sampling_weight = 1;
    const Shape *m_shape = nullptr;
    std::shared_ptr<Medium> m_medium;
};

using EmitterPtr = std::shared_ptr<Emitter>;

/// Mitsuba's `area`: radiance (a constant or a texture evaluated at the surface uv) from the
/// front side of a shape.
class AreaEmitter final : public Emitter {
public:
    explicit AreaEmitter(const Spectrum &radiance);
    explicit AreaEmitter(TexturePtr radiance);
    void set_shape(const Shape *shape) override { m_shape = shape; }
    Spectrum eval(const SurfaceInteraction &si, const Vec3 &w) const override;
    std::optional<DirectSample> sample_direct(const Vec3 &ref, const Vec2 &u) const override;
    Float pdf_direct(const Vec3 &ref, const SurfaceInteraction &si) const override;
    std::optional<EmitterRaySample> sample_ray(const Vec2 &u_pos, const Vec2 &u_dir) const override;
    Spectrum eval_ray(const PositionSample &ps, const Vec3 &d) const override;
    Float pdf_ray_position(const PositionSample &ps) const override;
    Float pdf_ray_direction(const PositionSample &ps, const Vec3 &d) const override;
    std::string to_string() const override;
    const TexturePtr &radiance() const { return m_radiance; }

private:
    /// Radiance at a sampled position (texture lookup at its uv).
    Spectrum radiance_at(const PositionSample &ps) const;
    TexturePtr m_radiance;
};

/// Mitsuba's `point`: an isotropic point light of a given intensity.
class PointEmitter final : public Emitter {
public:
    PointEmitter(const Vec3 &position, const Spectrum &intensity);
    std::optional<DirectSample> sample_direct(const Vec3 &ref, const Vec2 &u) const override;
    std::optional<EmitterRaySample> sample_ray(const Vec2 &u_pos, const Vec2 &u_dir) const override;
    Spectrum eval_ray(const PositionSample &, const Vec3 &) const override { return m_intensity; }
    Float pdf_ray_position(const PositionSample &) const override { return 1; }
    Float pdf_ray_direction(const PositionSample &, const Vec3 &) const override { return Inv4Pi; }
    std::string to_string() const override;

private:
    Vec3 m_position;
    Spectrum m_intensity;
};

} // namespace speculum
