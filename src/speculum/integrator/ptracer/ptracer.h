#pragma once
// Mitsuba's `ptracer`: light tracing [Veach97, Sec. 10.2 (t = 1 strategies)]. Light paths are
// connected to the camera at every vertex (including the emitter itself, so directly visible
// lights appear) and splatted; the image is the splats divided by the samples per pixel. One
// light path per pixel sample, so work is split and seeded like the camera integrators.
// Environment emitters seen directly: a light path starting at infinity (direction n) is also
// connected to a lens point along -n (s = 1, t = 1; StrategyOptions::infinite_light_image), the
// counterpart of Mitsuba 0.6's ptracer emitting from the scene's bounding sphere and connecting
// that point to the camera. Delta surfaces seen directly (glass, smooth plastic coatings, and
// their mirror images of lights) stay out of light tracing's reach, as in Mitsuba.
// An orthographic sensor (a Dirac direction per film point) is refused with a SceneError: light
// tracing only has t = 1 connections, which cannot reach such a sensor here (sensor/orthographic.h).

#include "speculum/integrator/splat_driver.h"

namespace speculum {

class Properties;

struct ParticleTracerSettings {
    /// Longest path in edges (-1 = unbounded).
    int max_depth = -1;
    /// Path depth at which Russian roulette starts.
    int rr_depth = 5;
    /// Mitsuba's work-unit size; accepted for compatibility (work is split by pixel blocks).
    int granularity = 200000;

    static ParticleTracerSettings from_properties(const Properties &props);
};

class ParticleTracer final : public SplattingIntegrator {
public:
    explicit ParticleTracer(const ParticleTracerSettings &s) : m_settings(s) {}
    std::string to_string() const override;
    /// Throws SceneError for a sensor light tracing cannot connect to (orthographic).
    RenderResult render(const Scene &scene, const RenderOptions &opts) override;

protected:
    std::unique_ptr<TracerState> make_state(const Scene &scene) const override;
    void sample(const Scene &scene, Sampler &sampler, const Vec2 &film_pos, TracerState &state,
                SampleSink &sink) const override;
    bool uses_camera_samples() const override { return false; }

private:
    ParticleTracerSettings m_settings;
};

} // namespace speculum
