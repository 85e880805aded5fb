#pragma once
// Sensors: Mitsuba's `perspective` (pinhole) and `thinlens` cameras (`orthographic` is in
// sensor/orthographic.h). Camera space looks along +Z with +Y up and +X to the left of the image,
// exactly as Mitsuba 0.6 (DESIGN.md).

#include "speculum/core/object.h"
#include "speculum/core/spectrum.h"
#include "speculum/core/transform.h"
#include "speculum/geometry/ray.h"
#include "speculum/sampler/sampler.h"
#include "speculum/sensor/film.h"

#include <memory>
#include <optional>

namespace speculum {

class Medium;

enum class FovAxis { X, Y, Diagonal, Smaller, Larger };

struct CameraSample {
    Ray ray;
    /// Importance weight of the ray (1 for the cameras here, which sample exactly W_e / pdf).
    Spectrum weight{1};
};

/// A point on the sensor chosen to be connected with a scene point `ref` (light tracing, BDPT's
/// t = 1 strategies).
struct SensorDirectSample {
    /// Film position (full-film pixel coordinates) that the connection lands on.
    Vec2 film_pos;
    /// Importance arriving at `ref` divided by `pdf`, the counterpart of an emitter's
    /// DirectSample::value: W(p, -d) / pdf for a lens (pdf in solid angle at ref), and
    /// W_e |cos theta| / dist^2 for a pinhole (pdf 1, as a point light's intensity / dist^2).
    Spectrum value;
    /// Density of p in solid angle at `ref`; 1 for a pinhole (a discrete choice).
    Float pdf = 0;
    /// The point on the lens (world space), the camera axis there, and the unit direction from
    /// `ref` to p.
    Vec3 p, n, d;
    Float dist = 0;
    /// True for a pinhole: p is a delta position.
    bool delta = false;
};

class Sensor : public Object {
public:
    ObjectKind kind() const override { return ObjectKind::Sensor; }

    /// Ray through continuous film position `pos` (full-film pixel coordinates) with lens
    /// sample `u_lens`.
    virtual std::optional<CameraSample> sample_ray(const Vec2 &pos, const Vec2 &u_lens) const = 0;
    /// Recomputes internal projections after a film resolution change.
    virtual void update() = 0;
    /// True if the camera's position is a single point (pinhole).
    virtual bool is_pinhole() const = 0;
    /// True if every film point looks along one direction only (orthographic): the directional
    /// importance is a Dirac delta, so pdf_direction / eval_importance are discrete (1 along
    /// forward(), 0 otherwise), the vertex after the sensor is found with a discrete density,
    /// and no strategy connects to the sensor (sample_direct fails, t = 1 is no strategy).
    virtual bool delta_direction() const { return false; }

    // --- Importance (light tracing, bidirectional methods) ---------------------------------
    // The sensor's importance factors into a positional part (pdf_position: 1/(pi r^2) on a
    // thin lens, a Dirac delta for a pinhole) and the directional part W_e = 1 / (A cos^4 theta)
    // [Veach97, Sec. 10.2], A being the area of the image rectangle at distance 1 and theta the
    // angle to the camera axis, normalised (as Mitsuba 0.6) so that sample_ray's weight is 1.

    /// Chooses a lens point to connect with world point `ref`; nullopt if `ref` cannot be seen
    /// (outside the frustum or the clip range, or behind the camera).
    virtual std::optional<SensorDirectSample> sample_direct(const Vec3 &ref, const Vec2 &u) const {
        return std::nullopt;
    }
    /// Directional importance W_e of the ray leaving lens point `p` in unit world direction `d`
    /// (0 outside the image); `film_pos` receives the film position it lands on.
    virtual Float eval_importance(const Vec3 &p, const Vec3 &d, Vec2 *film_pos = nullptr) const {
        return 0;
    }
    /// Whether world point `p` lies within the clip range (camera rays start at the near plane
    /// and end at the far one).
    virtual bool in_clip_range(const Vec3 &p) const { return true; }
    /// Solid-angle density of sample_ray producing direction `d` from lens point `p`.
    virtual Float pdf_direction(const Vec3 &p, const Vec3 &d) const { return 0; }
    /// Area density of sample_ray's origin on the lens (1 for a pinhole: a delta position).
    virtual Float pdf_position(const Vec3 &p) const { return 1; }
    /// Unit camera axis (world space), the normal of the lens.
    virtual Vec3 forward() const { return m_to_world.vector(Vec3(0, 0, 1)); }

    Film &film() const { return *m_film; }
    Sampler &sampler() const { return *m_sampler; }
    const FilmPtr &film_ptr() const { return m_film; }
    const SamplerPtr &sampler_ptr() const { return m_sampler; }
    void set_film(FilmPtr f) { m_film = std::move(f); }
    void set_sampler(SamplerPtr s) { m_sampler = std::move(s); }
    const Transform &to_world() const { return m_to_world; }
    /// The medium the sensor sits in (a nested `<medium>` in the scene file), null for vacuum.
    /// Camera rays start in it [Mitsuba 0.6 Sensor::getMedium].
    const Medium *medium() const { return m_medium.get(); }
    void set_medium(std::shared_ptr<Medium> m) { m_medium = std::move(m); }

protected:
    Transform m_to_world;
    FilmPtr m_film;
    SamplerPtr m_sampler;
    std::shared_ptr<Medium> m_medium;
};

using SensorPtr = std::shared_ptr<Sensor>;

struct PerspectiveParams {
    Transform to_world;
    Float fov = 90;
    FovAxis fov_axis = FovAxis::X;
    Float near_clip = 1e-2, far_clip = 1e4;
    /// Thin lens only (aperture radius 0 = pinhole).
    Float aperture_radius = 0;
    Float focus_distance = 0;
};

/// Horizontal field of view (degrees) for a fov given along `axis` at aspect width/height.
Float horizontal_fov(Float fov, FovAxis axis, Float aspect);

class PerspectiveCamera final : public Sensor {
public:
    explicit PerspectiveCamera(const PerspectiveParams &params);
    std::optional<CameraSample> sample_ray(const Vec2 &pos, const Vec2 &u_lens) const override;
    void update() override;
    bool is_pinhole() const override { return m_params.aperture_radius == 0; }
    std::optional<SensorDirectSample> sample_direct(const Vec3 &ref, const Vec2 &u) const override;
    Float eval_importance(const Vec3 &p, const Vec3 &d, Vec2 *film_pos = nullptr) const override;
    Float pdf_direction(const Vec3 &p, const Vec3 &d) const override;
    Float pdf_position(const Vec3 &p) const override;
    bool in_clip_range(const Vec3 &p) const override;
    Vec3 forward() const override { return m_forward; }
    std::string to_string() const override;
    /// Horizontal field of view in degrees after the fovAxis conversion.
    Float fov_x() const { return m_fov_x; }

private:
    /// Film position of the camera-space ray from lens point `o` (z = 0) along `d` (d.z > 0);
    /// false outside the image.
    bool film_position(const Vec3 &o, const Vec3 &d, Vec2 &pos) const;

    PerspectiveParams m_params;
    Transform m_to_local;
    Vec3 m_forward{0, 0, 1};
    Float m_fov_x = 90, m_cot = 1, m_aspect = 1;
    /// Area of the image rectangle at distance 1 (camera space).
    Float m_image_area = 4;
};

} // namespace speculum
