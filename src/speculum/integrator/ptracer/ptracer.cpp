#include "speculum/integrator/ptracer/ptracer.h"
#include "speculum/core/error.h"
#include "speculum/core/properties.h"
#include "speculum/pathspace/bidir.h"
#include "speculum/scene/scene.h"
#include "speculum/sensor/sensor.h"

#include <fmt/format.h>

namespace speculum {

namespace {
/// Vertex cap for unbounded depth (Russian roulette ends paths long before).
constexpr int UnboundedVertices = 256;

struct PTracerState final : TracerState {
    Subpath light, camera;
};
} // namespace

ParticleTracerSettings ParticleTracerSettings::from_properties(const Properties &props) {
    ParticleTracerSettings s;
    s.max_depth = int(props.get_int("maxDepth", -1));
    s.rr_depth = int(props.get_int("rrDepth", 5));
    s.granularity = int(props.get_int("granularity", 200000));
    if (s.max_depth < -1 || s.max_depth == 0) props.raise("maxDepth", "must be -1 or positive");
    if (s.rr_depth <= 0) props.raise("rrDepth", "must be positive");
    if (s.granularity < 0) props.raise("granularity", "must not be negative");
    return s;
}

std::string ParticleTracer::to_string() const {
    return fmt::format("ptracer (maxDepth {}, rrDepth {})", m_settings.max_depth,
                       m_settings.rr_depth);
}

RenderResult ParticleTracer::render(const Scene &scene, const RenderOptions &opts) {
    if (scene.sensor().delta_direction())
        throw SceneError(fmt::format(
            "ptracer: cannot render the sensor '{}': its direction is a Dirac delta per film "
            "point, so light paths can never be connected to it (use path, volpath, bdpt or the "
            "Markov chain integrators)",
            scene.sensor().to_string()));
    return SplattingIntegrator::render(scene, opts);
}

std::unique_ptr<TracerState> ParticleTracer::make_state(const Scene &) const {
    auto st = std::make_unique<PTracerState>();
    const int cap = m_settings.max_depth > 0 ? m_settings.max_depth : UnboundedVertices;
    st->light.reserve(cap);
    st->camera.reserve(1);
    return st;
}

void ParticleTracer::sample(const Scene &scene, Sampler &sampler, const Vec2 &, TracerState &state,
                            SampleSink &sink) const {
    auto &st = static_cast<PTracerState &>(state);
    // A light path of at most maxDepth vertices: with the camera, at most maxDepth edges.
    WalkSettings cfg;
    cfg.max_vertices = m_settings.max_depth > 0 ? m_settings.max_depth : UnboundedVertices;
    cfg.rr_depth = m_settings.rr_depth;
    const int nl = light_subpath(scene, sampler, cfg, st.light);
    StrategyOptions opts;
    opts.light_tracing_only = true;
    opts.infinite_light_image = true; // the environment seen directly (as Mitsuba's ptracer)
    for (int s = 1; s <= nl; ++s) {
        const Connection c = connect(scene, sampler, st.light, s, st.camera, 1, true, opts);
        // maxDepth counts index-matched crossings in media (Connection::depth, as Mitsuba).
        if (c.valid && (m_settings.max_depth < 0 || c.depth <= m_settings.max_depth))
            sink.splat(c.film_pos, c.value);
    }
}

} // namespace speculum
