#include "speculum/emitter/directional.h"
#include "speculum/core/frame.h"
#include "speculum/core/warp.h"

#include <fmt/format.h>

namespace speculum {

DirectionalEmitter::DirectionalEmitter(const Vec3 &direction, const Spectrum &irradiance)
    : m_direction(normalize(direction)), m_irradiance(irradiance) {
    m_flags = EmitterFlags::DeltaDirection | EmitterFlags::Infinite;
}

void DirectionalEmitter::set_scene_bounds(const Bounds3 &bounds) {
    m_bsphere = BoundingSphere::of(bounds);
    m_bsphere.radius *= 1.1; // as Mitsuba's createShape
}

std::optional<DirectSample> DirectionalEmitter::sample_direct(const Vec3 &ref, const Vec2 &) const {
    DirectSample ds;
    ds.d = -m_direction;
    ds.n = m_direction;
    ds.dist = Infinity;
    ds.p = ref;
    if (m_bsphere.valid())
        if (auto t = m_bsphere.exit_distance(ref, ds.d)) ds.p = ref + ds.d * *t;
    ds.pdf_w = 1;
    ds.delta = true;
    ds.value = m_irradiance;
    return ds;
}

std::optional<EmitterRaySample> DirectionalEmitter::sample_ray(const Vec2 &u_pos,
                                                               const Vec2 &) const {
    if (!m_bsphere.valid()) return std::nullopt;
    const Vec2 disk = warp::square_to_uniform_disk_concentric(u_pos);
    const Frame frame(m_direction);
    const Float r = m_bsphere.radius;
    EmitterRaySample rs;
    rs.p = m_bsphere.center + (frame.to_world(Vec3(disk.x, disk.y, 0)) - m_direction) * r;
    rs.n = m_direction;
    rs.d = m_direction;
    rs.pdf_a = 1 / (Pi * r * r);
    rs.pdf_dir = 1;
    rs.weight = m_irradiance * (Pi * r * r); // E cos / (pdf_a pdf_dir), cos = 1
    return rs;
}

std::string DirectionalEmitter::to_string() const {
    return fmt::format("directional ([{}, {}, {}], irradiance [{}, {}, {}])", m_direction.x,
                       m_direction.y, m_direction.z, m_irradiance.r, m_irradiance.g,
                       m_irradiance.b);
}

} // namespace speculum
