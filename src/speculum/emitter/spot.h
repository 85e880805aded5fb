#pragma once
// Mitsuba 0.6's `spot`: a point light at the origin of its `toWorld` frame shining along +Z, of
// maximum intensity `intensity` (W/sr) inside `beamWidth`, falling off linearly in angle to zero
// at `cutoffAngle` (Mitsuba's falloffCurve); an optional texture is projected over the cone.
// Beyond Mitsuba 0.6, the plugin also accepts `position` (as `point` does): the light then sits
// at toWorld(position).

#include "speculum/core/transform.h"
#include "speculum/emitter/emitter.h"

namespace speculum {

class SpotEmitter final : public Emitter {
public:
    /// Angles in degrees, 0 <= beam_width <= cutoff_angle < 180. `texture` may be null.
    SpotEmitter(const Transform &to_world, const Spectrum &intensity, Float cutoff_angle_deg,
                Float beam_width_deg, TexturePtr texture = nullptr);
    std::optional<DirectSample> sample_direct(const Vec3 &ref, const Vec2 &u) const override;
    /// Origin at the light, direction uniform in the cutoff cone; pdf_a = 1.
    std::optional<EmitterRaySample> sample_ray(const Vec2 &u_pos, const Vec2 &u_dir) const override;
    Spectrum eval_ray(const PositionSample &, const Vec3 &d) const override { return intensity(d); }
    Float pdf_ray_position(const PositionSample &) const override { return 1; }
    Float pdf_ray_direction(const PositionSample &ps, const Vec3 &d) const override;
    /// Intensity (W/sr) emitted in unit world direction `w`.
    Spectrum intensity(const Vec3 &w) const;
    const Vec3 &position() const { return m_position; }
    std::string to_string() const override;

private:
    /// Falloff (and projected texture) for a unit direction in the light's local frame.
    Spectrum falloff(const Vec3 &local) const;

    Transform m_to_world, m_to_local;
    Vec3 m_position;
    Spectrum m_intensity;
    TexturePtr m_texture;
    Float m_cutoff, m_beam_width; // radians
    Float m_cos_cutoff, m_cos_beam, m_uv_factor;
};

} // namespace speculum
