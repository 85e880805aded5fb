#pragma once
// Sensors: Mitsuba's `perspective` (pinhole) and `thinlens` cameras. Camera space looks along
// +Z with +Y up and +X to the left of the image, exactly as Mitsuba 0.6 (DESIGN.md).

#include "speculum/core/object.h"
#include "speculum/core/spectrum.h"
#include "speculum/core/transform.h"
#include "speculum/geometry/ray.h"
#include "speculum/sampler/sampler.h"
#include "speculum/sensor/film.h"

#include <memory>
#include <optional>

namespace speculum {

enum class FovAxis { X, Y, Diagonal, Smaller, Larger };

struct CameraSample {
    Ray ray;
    /// Importance weight of the ray (1 for the cameras here, which sample exactly W_e / pdf).
    Spectrum weight{1};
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

    Film &film() const { return *m_film; }
    Sampler &sampler() const { return *m_sampler; }
    const FilmPtr &film_ptr() const { return m_film; }
    const SamplerPtr &sampler_ptr() const { return m_sampler; }
    void set_film(FilmPtr f) { m_film = std::move(f); }
    void set_sampler(SamplerPtr s) { m_sampler = std::move(s); }
    const Transform &to_world() const { return m_to_world; }

protected:
    Transform m_to_world;
    FilmPtr m_film;
    SamplerPtr m_sampler;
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
    std::string to_string() const override;
    /// Horizontal field of view in degrees after the fovAxis conversion.
    Float fov_x() const { return m_fov_x; }

private:
    PerspectiveParams m_params;
    Float m_fov_x = 90, m_cot = 1, m_aspect = 1;
};

} // namespace speculum
