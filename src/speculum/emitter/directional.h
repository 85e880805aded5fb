#pragma once
// Mitsuba 0.6's `directional`: a distant light of irradiance `irradiance` (W/m^2 on a surface
// perpendicular to it) travelling along one world direction (local +Z of `toWorld`, or
// `direction`).

#include "speculum/emitter/bsphere.h"
#include "speculum/emitter/emitter.h"

namespace speculum {

class DirectionalEmitter final : public Emitter {
public:
    /// `direction`: unit direction the light travels in.
    DirectionalEmitter(const Vec3 &direction, const Spectrum &irradiance);
    /// The shadow ray leaves `ref` against the light's direction, unbounded (dist = Infinity);
    /// p is the point where it leaves the scene's bounding sphere (ref itself if no bounds).
    std::optional<DirectSample> sample_direct(const Vec3 &ref, const Vec2 &u) const override;
    /// Origin uniform on the disk of the bounding sphere's radius perpendicular to the
    /// direction, one radius behind the centre (Mitsuba: radius 1.1 r); n = d, pdf_dir = 1.
    std::optional<EmitterRaySample> sample_ray(const Vec2 &u_pos, const Vec2 &u_dir) const override;
    // Light tracing (bidirectional core): rays travel along the light's direction from a point
    // of the disk of the (enlarged) bounding sphere; eval_ray is the irradiance, the direction's
    // density is discrete (1).
    Spectrum eval_ray(const PositionSample &, const Vec3 &) const override { return m_irradiance; }
    Float pdf_ray_position(const PositionSample &) const override {
        return m_bsphere.valid() ? 1 / (Pi * m_bsphere.radius * m_bsphere.radius) : 0;
    }
    Float pdf_ray_direction(const PositionSample &, const Vec3 &) const override { return 1; }
    void set_scene_bounds(const Bounds3 &bounds) override;
    const Vec3 &direction() const { return m_direction; }
    std::string to_string() const override;

private:
    Vec3 m_direction;
    Spectrum m_irradiance;
    BoundingSphere m_bsphere;
};

} // namespace speculum
