#include "speculum/emitter/constant.h"
#include "speculum/core/frame.h"
#include "speculum/core/warp.h"

#include <fmt/format.h>

namespace speculum {

ConstantEmitter::ConstantEmitter(const Spectrum &radiance) : m_radiance(radiance) {
    m_flags = EmitterFlags::Infinite;
}

void ConstantEmitter::set_scene_bounds(const Bounds3 &bounds) {
    m_geo_sphere = BoundingSphere::of(bounds);
    m_scene_sphere = m_geo_sphere;
    m_scene_sphere.radius *= 1.5;
}

std::optional<DirectSample> ConstantEmitter::sample_direct(const Vec3 &ref, const Vec2 &u) const {
    DirectSample ds;
    ds.d = warp::square_to_uniform_sphere(u);
    ds.dist = Infinity;
    ds.p = ref + ds.d;
    if (m_scene_sphere.valid())
        if (auto t = m_scene_sphere.exit_distance(ref, ds.d)) ds.p = ref + ds.d * *t;
    ds.n = -ds.d;
    ds.pdf_w = Inv4Pi;
    ds.value = m_radiance / ds.pdf_w;
    return ds;
}

std::optional<EmitterRaySample> ConstantEmitter::sample_ray(const Vec2 &u_pos,
                                                            const Vec2 &u_dir) const {
    if (!m_geo_sphere.valid()) return std::nullopt;
    const Float r = m_geo_sphere.radius;
    const Vec3 v0 = warp::square_to_uniform_sphere(u_pos);
    const Vec3 local = warp::square_to_cosine_hemisphere(u_dir);
    EmitterRaySample rs;
    rs.p = m_geo_sphere.center + v0 * r;
    rs.n = -v0;
    rs.d = Frame(rs.n).to_world(local);
    rs.pdf_a = 1 / (4 * Pi * r * r);
    rs.pdf_dir = warp::square_to_cosine_hemisphere_pdf(local);
    if (!(rs.pdf_dir > 0)) return std::nullopt;
    rs.weight = m_radiance * (4 * Pi * Pi * r * r); // L cos / (pdf_a cos / pi)
    return rs;
}

Float ConstantEmitter::pdf_ray_position(const PositionSample &) const {
    // sample_ray's uniform sphere point with a cosine-weighted inward direction is a uniform
    // direction with a uniform point on the perpendicular disk.
    return m_geo_sphere.valid() ? 1 / (Pi * m_geo_sphere.radius * m_geo_sphere.radius) : 0;
}

std::string ConstantEmitter::to_string() const {
    return fmt::format("constant (radiance [{}, {}, {}])", m_radiance.r, m_radiance.g,
                       m_radiance.b);
}

} // namespace speculum
