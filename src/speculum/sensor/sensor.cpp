#include "speculum/sensor/sensor.h"
#include "speculum/core/warp.h"

#include <fmt/format.h>

namespace speculum {

Float horizontal_fov(Float fov, FovAxis axis, Float aspect) {
    if (axis == FovAxis::Smaller) axis = aspect > 1 ? FovAxis::Y : FovAxis::X;
    if (axis == FovAxis::Larger) axis = aspect > 1 ? FovAxis::X : FovAxis::Y;
    switch (axis) {
    case FovAxis::Y:
        return rad_to_deg(2 * std::atan(std::tan(deg_to_rad(fov) / 2) * aspect));
    case FovAxis::Diagonal: {
        const Float diagonal = 2 * std::tan(deg_to_rad(fov) / 2);
        const Float width = diagonal / std::sqrt(1 + 1 / (aspect * aspect));
        return rad_to_deg(2 * std::atan(width / 2));
    }
    default: return fov;
    }
}

PerspectiveCamera::PerspectiveCamera(const PerspectiveParams &params) : m_params(params) {
    m_to_world = params.to_world;
}

void PerspectiveCamera::update() {
    const Vec2i size = m_film->size();
    m_aspect = Float(size.x) / size.y;
    m_fov_x = horizontal_fov(m_params.fov, m_params.fov_axis, m_aspect);
    m_cot = 1 / std::tan(deg_to_rad(m_fov_x) / 2);
}

std::optional<CameraSample> PerspectiveCamera::sample_ray(const Vec2 &pos, const Vec2 &u_lens) const {
    // Inverse of Mitsuba's cameraToSample: sample (sx, sy) in [0,1]^2 maps to the camera-space
    // direction (x/z, y/z) = ((1 - 2 sx) / cot, (1 - 2 sy) / (aspect cot)).
    const Vec2i size = m_film->size();
    const Float sx = pos.x / size.x, sy = pos.y / size.y;
    const Vec3 near_dir((1 - 2 * sx) / m_cot, (1 - 2 * sy) / (m_aspect * m_cot), 1);
    Vec3 o(0, 0, 0), d;
    if (m_params.aperture_radius > 0) {
        // Thin lens: aim from a point on the aperture at the in-focus point.
        const Vec2 a = warp::square_to_uniform_disk_concentric(u_lens) * m_params.aperture_radius;
        o = Vec3(a.x, a.y, 0);
        d = normalize(near_dir * m_params.focus_distance - o);
    } else {
        d = normalize(near_dir);
    }
    CameraSample cs;
    cs.ray.o = m_to_world.point(o);
    const Vec3 dw = m_to_world.vector(d);
    const Float len = norm(dw);
    cs.ray.d = dw / len;
    // Clip distances are along camera z; convert to distances along the world ray.
    cs.ray.tmin = m_params.near_clip / d.z * len;
    cs.ray.tmax = m_params.far_clip / d.z * len;
    return cs;
}

std::string PerspectiveCamera::to_string() const {
    return fmt::format("{} (fov_x {:.4g} deg)", is_pinhole() ? "perspective" : "thinlens",
                       m_fov_x);
}

} // namespace speculum
