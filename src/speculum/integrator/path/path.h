#pragma once
// Mitsuba's `path`: unidirectional path tracing with next-event estimation, multiple importance
// sampling (power heuristic) [Veach97, Ch. 9], and Russian roulette.

#include "speculum/integrator/integrator.h"

namespace speculum {

class Properties;

struct PathTracerSettings {
    /// Longest path (edges from the camera); -1 = unbounded. 1 = emitters seen directly.
    int max_depth = -1;
    /// Depth at which Russian roulette starts.
    int rr_depth = 5;
    /// Reject paths where shading and geometric normals disagree about a direction's side.
    bool strict_normals = false;
    /// Hide directly visible emitters.
    bool hide_emitters = false;

    static PathTracerSettings from_properties(const Properties &props);
};

class PathTracer final : public SamplingIntegrator {
public:
    explicit PathTracer(const PathTracerSettings &settings) : m_settings(settings) {}
    Spectrum Li(const Scene &scene, Sampler &sampler, const Ray &ray) const override;
    std::string to_string() const override;
    const PathTracerSettings &settings() const { return m_settings; }

private:
    PathTracerSettings m_settings;
};

} // namespace speculum
