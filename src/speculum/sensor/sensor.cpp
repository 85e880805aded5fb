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
    m_image_area = 4 / (m_aspect * m_cot * m_cot);
    m_to_local = m_to_world.inverse();
    m_forward = normalize(m_to_world.vector(Vec3(0, 0, 1)));
}

bool PerspectiveCamera::film_position(const Vec3 &o, const Vec3 &d, Vec2 &pos) const {
    // Invert sample_ray: the point (x/z, y/z) on the plane at distance 1 that the ray aims at.
    // A thin lens aims every ray through one film position at the same in-focus point.
    Vec3 near_dir = d / d.z;
    if (m_params.aperture_radius > 0) {
        const Float fd = m_params.focus_distance;
        near_dir = (o + d * (fd / d.z)) / fd;
    }
    const Float sx = (1 - near_dir.x * m_cot) / 2, sy = (1 - near_dir.y * m_aspect * m_cot) / 2;
    if (!(sx >= 0 && sx < 1 && sy >= 0 && sy < 1)) return false;
    const Vec2i size = m_film->size();
    pos = Vec2(sx * size.x, sy * size.y);
    return true;
}

Float PerspectiveCamera::eval_importance(const Vec3 &p, const Vec3 &d, Vec2 *film_pos) const {
    const Vec3 o = is_pinhole() ? Vec3(0, 0, 0) : m_to_local.point(p);
    const Vec3 dl = normalize(m_to_local.vector(d));
    Vec2 pos;
    if (!(dl.z > 0) || !film_position(o, dl, pos)) return 0;
    if (film_pos) *film_pos = pos;
    const Float c2 = dl.z * dl.z;
    return 1 / (m_image_area * c2 * c2); // [Veach97, Eq. 10.8] with Mitsuba's normalisation
}

Float PerspectiveCamera::pdf_direction(const Vec3 &p, const Vec3 &d) const {
    // Film positions are uniform over the image rectangle at distance 1; dA = dw / cos^3.
    const Vec3 o = is_pinhole() ? Vec3(0, 0, 0) : m_to_local.point(p);
    const Vec3 dl = normalize(m_to_local.vector(d));
    Vec2 pos;
    if (!(dl.z > 0) || !film_position(o, dl, pos)) return 0;
    return 1 / (m_image_area * dl.z * dl.z * dl.z);
}

Float PerspectiveCamera::pdf_position(const Vec3 &) const {
    const Float r = m_params.aperture_radius;
    return r > 0 ? 1 / (Pi * r * r) : 1;
}

bool PerspectiveCamera::in_clip_range(const Vec3 &p) const {
    const Float z = m_to_local.point(p).z;
    return z >= m_params.near_clip && z <= m_params.far_clip;
}

std::optional<SensorDirectSample> PerspectiveCamera::sample_direct(const Vec3 &ref,
                                                                   const Vec2 &u) const {
    // --- A lens point (the pinhole itself, or uniform on the aperture disk) ---------------
    Vec3 o(0, 0, 0);
    if (m_params.aperture_radius > 0) {
        const Vec2 a = warp::square_to_uniform_disk_concentric(u) * m_params.aperture_radius;
        o = Vec3(a.x, a.y, 0);
    }
    // --- Is ref inside the frustum and the clip range? ------------------------------------
    const Vec3 r = m_to_local.point(ref);
    if (!(r.z >= m_params.near_clip && r.z <= m_params.far_clip)) return std::nullopt;
    const Vec3 dl = normalize(r - o);
    SensorDirectSample ds;
    if (!(dl.z > 0) || !film_position(o, dl, ds.film_pos)) return std::nullopt;

    // --- Importance arriving at ref, divided by the density -------------------------------
    ds.p = m_to_world.point(o);
    ds.n = m_forward;
    const Vec3 v = ds.p - ref;
    ds.dist = norm(v);
    if (!(ds.dist > 0)) return std::nullopt;
    ds.d = v / ds.dist;
    const Float cos_lens = dl.z;
    const Float we = 1 / (m_image_area * cos_lens * cos_lens * cos_lens * cos_lens);
    const Float g = cos_lens / (ds.dist * ds.dist);
    if (is_pinhole()) {
        ds.pdf = 1;
        ds.delta = true;
        ds.value = Spectrum(we * g);
    } else {
        const Float pdf_a = pdf_position(ds.p);
        ds.pdf = pdf_a / g; // area density on the lens converted to solid angle at ref
        ds.value = Spectrum(pdf_a * we / ds.pdf); // W / pdf_w, as an area light's Le / pdf_w
    }
    return ds;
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
