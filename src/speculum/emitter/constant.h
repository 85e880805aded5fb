#pragma once
// Mitsuba 0.6's `constant`: an environment of uniform radiance `radiance` surrounding the scene
// at infinite distance.

#include "speculum/emitter/bsphere.h"
#include "speculum/emitter/emitter.h"

namespace speculum {

class ConstantEmitter final : public Emitter {
public:
    explicit ConstantEmitter(const Spectrum &radiance);
    Spectrum eval_environment(const Vec3 &d) const override { return m_radiance; }
    /// Directions uniform on the sphere (pdf_w = 1 / 4 pi), dist = Infinity; p is where the
    /// ray leaves the scene's bounding sphere (enlarged 1.5 times, as Mitsuba).
    std::optional<DirectSample> sample_direct(const Vec3 &ref, const Vec2 &u) const override;
    Float pdf_environment(const Vec3 &ref, const Vec3 &d) const override { return Inv4Pi; }
    /// Origin uniform on the bounding sphere, direction cosine-distributed inwards (Mitsuba's
    /// sampleRay): pdf_a = 1 / (4 pi r^2), pdf_dir = cos / pi. The ray directions are uniform
    /// on the sphere of directions.
    std::optional<EmitterRaySample> sample_ray(const Vec2 &u_pos, const Vec2 &u_dir) const override;
    // Light tracing (bidirectional core): a ray is a direction d (travelling into the scene) and
    // a point of the disk of the scene's bounding sphere perpendicular to d; pdf_ray_position is
    // that disk's area density (1 / (pi r^2)), pdf_ray_direction the solid-angle density of d.
    Spectrum eval_ray(const PositionSample &, const Vec3 &) const override { return m_radiance; }
    Float pdf_ray_position(const PositionSample &) const override;
    Float pdf_ray_direction(const PositionSample &, const Vec3 &) const override { return Inv4Pi; }
    void set_scene_bounds(const Bounds3 &bounds) override;
    std::string to_string() const override;

private:
    Spectrum m_radiance;
    BoundingSphere m_geo_sphere, m_scene_sphere;
};

} // namespace speculum
