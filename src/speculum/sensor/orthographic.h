#pragma once
// Mitsuba 0.6's `orthographic` sensor [Mitsuba 0.6 src/sensors/orthographic.cpp]: a planar
// film that measures the radiance arriving along its normal. In camera space the film is the
// rectangle [-1, 1] x [-1/aspect, 1/aspect] of the plane z = 0 (aspect = width / height of the
// full film), facing +Z; toWorld's scale sets the viewed extent. Film position (sx, sy) in
// [0, 1]^2 maps to the camera-space point (1 - 2 sx, (1 - 2 sy) / aspect, 0), so +X is to the
// left of the image and +Y up, as for the perspective camera.
//
// Importance. W_e(p, w) = W_pos(p) W_dir(p, w) with W_pos = 1 / A (A the film's world-space
// area) and W_dir = delta(w - n), n the camera axis: degenerate in direction. sample_ray picks
// p uniformly on the film (area density 1 / A, pdf_position) and the direction n with discrete
// probability 1 (pdf_direction), so its weight W_e / (pdf_pos pdf_dir) is 1 (Mitsuba:
// samplePosition pdf m_invSurfaceArea in EArea, sampleDirection pdf 1 in EDiscrete).
// Connections to the sensor are not strategies here (sample_direct fails): a fixed scene point
// is seen along the Dirac direction from exactly one film point, which a connection could only
// reach by projection (Mitsuba's sampleDirect); Sensor::delta_direction() tells the
// bidirectional code to skip t = 1, and ptracer refuses the sensor.

#include "speculum/sensor/sensor.h"

namespace speculum {

struct OrthographicParams {
    /// Camera to world; must keep the camera axis perpendicular to the film axes (rotations,
    /// translations, scales along the camera axes).
    Transform to_world;
    /// Clip distances along the (unit) viewing ray, in world units (Mitsuba's ray mint / maxt).
    Float near_clip = 1e-2, far_clip = 1e4;
};

class OrthographicCamera final : public Sensor {
public:
    explicit OrthographicCamera(const OrthographicParams &params);
    /// The ray from the film point of `pos` along the camera axis; `u_lens` is unused.
    std::optional<CameraSample> sample_ray(const Vec2 &pos, const Vec2 &u_lens) const override;
    void update() override;
    bool is_pinhole() const override { return false; }
    bool delta_direction() const override { return true; }
    /// Always nullopt: no connection reaches a Dirac direction (see the header comment).
    std::optional<SensorDirectSample> sample_direct(const Vec3 &ref, const Vec2 &u) const override;
    /// The discrete weight of the Dirac direction: 1 if `d` is the camera axis (to 1e-9 in
    /// 1 - cos) and `p` projects into the film, else 0; `film_pos` is p's film position.
    Float eval_importance(const Vec3 &p, const Vec3 &d, Vec2 *film_pos = nullptr) const override;
    /// Discrete probability of sample_ray's direction: 1 along the camera axis, else 0.
    Float pdf_direction(const Vec3 &p, const Vec3 &d) const override;
    /// 1 / A: film points are uniform on the film rectangle (world area A).
    Float pdf_position(const Vec3 &p) const override;
    Vec3 forward() const override { return m_forward; }
    std::string to_string() const override;

    /// World-space area A of the film rectangle.
    Float film_area() const { return m_area; }
    /// Film position (full-film pixel coordinates) of world point `p` projected along the
    /// camera axis; false outside the film.
    bool film_position(const Vec3 &p, Vec2 &pos) const;

private:
    OrthographicParams m_params;
    Transform m_to_local;
    Vec3 m_forward{0, 0, 1};
    Float m_aspect = 1, m_area = 4;
};

} // namespace speculum
