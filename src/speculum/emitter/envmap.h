#pragma once
// Mitsuba 0.6's `envmap`: an environment at infinite distance whose radiance is a
// latitude-longitude image, with Mitsuba's orientation (src/emitters/envmap.cpp). In the
// emitter's local frame (world = toWorld * local), a unit direction v has texture coordinates
//     u = atan2(v.x, -v.z) / (2 pi)  (wrapped to [0, 1)),   v = acos(v.y) / pi,
// so the top row of the image is +Y (up), the bottom row -Y, and along the horizon the image's
// left edge (u = 0) looks along -Z, u = 1/4 along +X, the centre (u = 1/2) along +Z and u = 3/4
// along -X. Lookups are bilinear between pixel centres ((x + 0.5) / width, (y + 0.5) / height),
// repeating in u and clamped in v (Mitsuba's ERepeat/EClamp MIP map), times `scale`.
//
// Importance sampling: a piecewise-constant Distribution2D over the pixels in (u, v) whose
// weights are each pixel's integral of the bilinearly reconstructed luminance (the separable
// 1/8, 3/4, 1/8 filter of the pixel luminances, so every direction with non-zero radiance can be
// sampled) times sin(theta) at the row's centre; the solid-angle density is
// pdf_uv / (2 pi^2 sin theta). Mitsuba instead samples pixels of the raw luminance and adds a
// tent-distributed offset; both are unbiased with the same radiance.

#include "speculum/core/distribution2d.h"
#include "speculum/core/transform.h"
#include "speculum/emitter/bsphere.h"
#include "speculum/emitter/emitter.h"
#include "speculum/image/image.h"

#include <string>

namespace speculum {

class EnvironmentMap final : public Emitter {
public:
    /// `image`: linear radiance (1, 3 or 4 channels; alpha ignored); `to_world` must be a
    /// rotation (checked by the plugin).
    EnvironmentMap(Image image, const Transform &to_world, Float scale, std::string name = {});

    Spectrum eval_environment(const Vec3 &d) const override;
    std::optional<DirectSample> sample_direct(const Vec3 &ref, const Vec2 &u) const override;
    Float pdf_environment(const Vec3 &ref, const Vec3 &d) const override;
    /// Direction importance-sampled (the ray travels along -d), origin uniform on the disk of
    /// the scene's bounding sphere perpendicular to it, one radius behind the centre (Mitsuba's
    /// sampleRay): pdf_a = 1 / (pi r^2), pdf_dir = pdf_w of the direction, n = ray direction.
    std::optional<EmitterRaySample> sample_ray(const Vec2 &u_pos, const Vec2 &u_dir) const override;
    // Light tracing (bidirectional core): a ray is a direction d (travelling into the scene) and
    // a point of the disk of the scene's bounding sphere perpendicular to d; pdf_ray_position is
    // that disk's area density (1 / (pi r^2)), pdf_ray_direction the solid-angle density of d.
    Spectrum eval_ray(const PositionSample &, const Vec3 &d) const override {
        return eval_environment(-d);
    }
    Float pdf_ray_position(const PositionSample &) const override {
        return m_geo_sphere.valid() ? 1 / (Pi * m_geo_sphere.radius * m_geo_sphere.radius) : 0;
    }
    Float pdf_ray_direction(const PositionSample &ps, const Vec3 &d) const override {
        return pdf_environment(ps.p, -d);
    }
    void set_scene_bounds(const Bounds3 &bounds) override;
    std::string to_string() const override;

    /// Texture coordinates of a unit world direction (u in [0, 1), v in [0, 1]).
    Vec2 uv_of(const Vec3 &d) const;
    /// Unit world direction of texture coordinates uv.
    Vec3 direction_of(const Vec2 &uv) const;
    /// Scaled bilinear radiance at texture coordinates uv.
    Spectrum lookup(const Vec2 &uv) const;
    const Distribution2D &distribution() const { return m_distr; }
    const Image &image() const { return m_image; }

private:
    Spectrum texel(int x, int y) const;

    Image m_image;
    Transform m_to_world, m_to_local;
    Float m_scale;
    std::string m_name;
    Distribution2D m_distr;
    BoundingSphere m_geo_sphere, m_scene_sphere;
};

} // namespace speculum
