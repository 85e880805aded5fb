#include "speculum/emitter/spot.h"
#include "speculum/core/warp.h"

#include <fmt/format.h>

namespace speculum {

SpotEmitter::SpotEmitter(const Transform &to_world, const Spectrum &intensity,
                         Float cutoff_angle_deg, Float beam_width_deg, TexturePtr texture)
    : m_to_world(to_world), m_to_local(to_world.inverse()), m_intensity(intensity),
      m_texture(std::move(texture)) {
    m_flags = EmitterFlags::DeltaPosition;
    m_position = to_world.point(Vec3(0, 0, 0));
    m_cutoff = deg_to_rad(cutoff_angle_deg);
    m_beam_width = deg_to_rad(beam_width_deg);
    m_cos_cutoff = std::cos(m_cutoff);
    m_cos_beam = std::cos(m_beam_width);
    m_uv_factor = std::tan(m_cutoff);
}

Spectrum SpotEmitter::falloff(const Vec3 &local) const {
    const Float cos_theta = local.z;
    if (cos_theta <= m_cos_cutoff) return {};
    Spectrum result(1);
    if (m_texture) {
        // Projection over the cone: the cutoff circle maps to the unit square's inscribed disk.
        SurfaceInteraction si;
        si.uv = Vec2(0.5 + 0.5 * local.x / (local.z * m_uv_factor),
                     0.5 + 0.5 * local.y / (local.z * m_uv_factor));
        result = m_texture->eval(si);
    }
    if (cos_theta >= m_cos_beam) return result;
    // Linear in angle between beamWidth and cutoffAngle.
    const Float angle = std::acos(std::clamp(cos_theta, Float(-1), Float(1)));
    return result * std::clamp((m_cutoff - angle) / (m_cutoff - m_beam_width), Float(0), Float(1));
}

Spectrum SpotEmitter::intensity(const Vec3 &w) const {
    return m_intensity * falloff(normalize(m_to_local.vector(w)));
}

std::optional<DirectSample> SpotEmitter::sample_direct(const Vec3 &ref, const Vec2 &) const {
    DirectSample ds;
    ds.p = m_position;
    const Vec3 d = m_position - ref;
    ds.dist = norm(d);
    if (!(ds.dist > 0)) return std::nullopt;
    ds.d = d / ds.dist;
    const Spectrum I = intensity(-ds.d);
    if (I.is_black()) return std::nullopt;
    ds.pdf_w = 1;
    ds.delta = true;
    ds.value = I / (ds.dist * ds.dist);
    return ds;
}

std::optional<EmitterRaySample> SpotEmitter::sample_ray(const Vec2 &, const Vec2 &u_dir) const {
    const Vec3 local = warp::square_to_uniform_cone(u_dir, m_cos_cutoff);
    EmitterRaySample rs;
    rs.p = m_position;
    rs.d = normalize(m_to_world.vector(local));
    rs.pdf_a = 1;
    rs.pdf_dir = warp::square_to_uniform_cone_pdf(local, m_cos_cutoff);
    if (!(rs.pdf_dir > 0)) return std::nullopt;
    rs.weight = m_intensity * falloff(local) / rs.pdf_dir;
    return rs;
}

Float SpotEmitter::pdf_ray_direction(const PositionSample &, const Vec3 &d) const {
    return warp::square_to_uniform_cone_pdf(normalize(m_to_local.vector(d)), m_cos_cutoff);
}

std::string SpotEmitter::to_string() const {
    return fmt::format("spot ([{}, {}, {}], cutoff {} deg, beam {} deg)", m_position.x,
                       m_position.y, m_position.z, rad_to_deg(m_cutoff), rad_to_deg(m_beam_width));
}

} // namespace speculum
