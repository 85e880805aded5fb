#pragma once
// Mitsuba 0.6's `volpath` and `volpath_simple`: unidirectional path tracing in the presence of
// participating media (the radiative transfer equation, [Veach97, Sec. 3.7.3], [Pharr et al.,
// "Physically Based Rendering" 3rd ed., Sec. 15.2]).
//
// A path starts in the sensor's medium. In a medium, a distance is sampled up to the next
// surface (Medium::sample_distance); at a medium interaction the phase function plays the role
// of the BSDF. Next-event estimation reaches emitters through index-matched (Null-lobe)
// boundaries, the shadow ray changing medium at each of them and collecting their
// transmittance [Mitsuba 0.6 Scene::sampleAttenuatedEmitterDirect / evalTransmittance].
//
// `volpath` combines emitter sampling with phase-function / BSDF sampling by the power
// heuristic [Veach97, Eq. 9.13]. The direction sampled at a vertex is followed through any
// chain of index-matched boundaries to the first other surface; if that is an emitter, its
// radiance times the transmittance of the chain is added, MIS-weighted with the solid-angle
// densities at the vertex (the BSDF/phase pdf against the emitter-sampling pdf of the point
// found, which is the same density next-event estimation uses for that point, so the two
// weights sum to one and the estimator is unbiased). The path itself then continues from the
// first surface of that chain, sampling distances in the media again.
//
// `volpath_simple` does no MIS: next-event estimation at every smooth surface and medium
// interaction, emission found by BSDF sampling only after delta (and Null) events that
// next-event estimation cannot see through.
//
// Depth (maxDepth, rrDepth) counts every vertex including index-matched crossings, as Mitsuba
// 0.6 does: a Null-lobe sample increments the depth and a shadow ray at depth k may cross at
// most maxDepth - k - 1 boundaries.

#include "speculum/integrator/integrator.h"
#include "speculum/integrator/path/path.h"

namespace speculum {

class Medium;
struct DirectSample;

class VolumetricPathTracer final : public SamplingIntegrator {
public:
    /// `mis` false: Mitsuba's `volpath_simple`.
    explicit VolumetricPathTracer(const PathTracerSettings &settings, bool mis = true)
        : m_settings(settings), m_mis(mis) {}
    Spectrum Li(const Scene &scene, Sampler &sampler, const Ray &ray) const override;
    std::string to_string() const override;
    const PathTracerSettings &settings() const { return m_settings; }
    bool uses_mis() const { return m_mis; }

private:
    Spectrum Li_mis(const Scene &scene, Sampler &sampler, const Ray &ray) const;
    Spectrum Li_simple(const Scene &scene, Sampler &sampler, const Ray &ray) const;
    /// Boundaries a shadow ray (or an emitter search) may cross at path depth `depth`
    /// (-1: unbounded).
    int crossings_left(int depth) const {
        return m_settings.max_depth < 0 ? -1 : m_settings.max_depth - depth - 1;
    }

    PathTracerSettings m_settings;
    bool m_mis;
};

/// Logs once per process that `integrator` (one without media support, e.g. `path`) ignores
/// the participating media of `scene`, suggesting volpath; cheap when the scene has none.
void warn_media_ignored(const Scene &scene, const char *integrator);

/// The shadow ray from a point in a medium (no surface offset) to an emitter sample.
Ray shadow_ray_from_point(const Vec3 &p, const DirectSample &ds);

} // namespace speculum
