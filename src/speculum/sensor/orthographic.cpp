// Mitsuba 0.6's orthographic sensor (see orthographic.h) [after the conventions of Mitsuba 0.6
// src/sensors/orthographic.cpp: cameraToSample, samplePosition / sampleDirection densities].

#include "speculum/sensor/orthographic.h"

#include <fmt/format.h>

#include <cmath>

namespace speculum {

namespace {
/// 1 - cos of the largest angle between a direction and the camera axis that still counts as
/// the axis (about 4.5e-5 rad): directions recomputed from vertex positions carry rounding.
constexpr Float AxisTolerance = 1e-9;
} // namespace

OrthographicCamera::OrthographicCamera(const OrthographicParams &params) : m_params(params) {
    m_to_world = params.to_world;
}

void OrthographicCamera::update() {
    const Vec2i size = m_film->size();
    m_aspect = Float(size.x) / size.y;
    m_to_local = m_to_world.inverse();
    m_forward = normalize(m_to_world.vector(Vec3(0, 0, 1)));
    // The film spans 2 camera units along x and 2 / aspect along y; its world area is the
    // parallelogram of the transformed edges (Mitsuba's m_invSurfaceArea is the product of the
    // edge lengths, the same for the transforms the loader accepts without x-y shear).
    const Vec3 ex = m_to_world.vector(Vec3(2, 0, 0));
    const Vec3 ey = m_to_world.vector(Vec3(0, 2 / m_aspect, 0));
    m_area = norm(cross(ex, ey));
}

bool OrthographicCamera::film_position(const Vec3 &p, Vec2 &pos) const {
    // Mitsuba's cameraToSample without the crop: sx = (1 - x) / 2, sy = (1 - aspect y) / 2.
    const Vec3 l = m_to_local.point(p);
    const Float sx = (1 - l.x) / 2, sy = (1 - l.y * m_aspect) / 2;
    if (!(sx >= 0 && sx < 1 && sy >= 0 && sy < 1)) return false;
    const Vec2i size = m_film->size();
    pos = Vec2(sx * size.x, sy * size.y);
    return true;
}

std::optional<CameraSample> OrthographicCamera::sample_ray(const Vec2 &pos, const Vec2 &) const {
    // --- The film point of pos (camera space z = 0), the camera axis as direction ----------
    const Vec2i size = m_film->size();
    const Float sx = pos.x / size.x, sy = pos.y / size.y;
    CameraSample cs;
    cs.ray.o = m_to_world.point(Vec3(1 - 2 * sx, (1 - 2 * sy) / m_aspect, 0));
    cs.ray.d = m_forward;
    // Clip distances along the unit world ray, as Mitsuba's sampleRay (mint, maxt).
    cs.ray.tmin = m_params.near_clip;
    cs.ray.tmax = m_params.far_clip;
    cs.weight = Spectrum(1); // W_e / (pdf_pos pdf_dir) = (1/A) 1 / ((1/A) 1)
    return cs;
}

std::optional<SensorDirectSample> OrthographicCamera::sample_direct(const Vec3 &,
                                                                    const Vec2 &) const {
    return std::nullopt;
}

Float OrthographicCamera::eval_importance(const Vec3 &p, const Vec3 &d, Vec2 *film_pos) const {
    if (!(dot(d, m_forward) >= (1 - AxisTolerance) * norm(d))) return 0;
    Vec2 pos;
    if (!film_position(p, pos)) return 0;
    if (film_pos) *film_pos = pos;
    return 1; // the Dirac direction's discrete weight; W_pos = 1 / A is pdf_position
}

Float OrthographicCamera::pdf_direction(const Vec3 &p, const Vec3 &d) const {
    return eval_importance(p, d) > 0 ? 1 : 0;
}

Float OrthographicCamera::pdf_position(const Vec3 &) const {
    return m_area > 0 ? 1 / m_area : 0;
}

std::string OrthographicCamera::to_string() const {
    return fmt::format("orthographic (film area {:.4g})", m_area);
}

} // namespace speculum
