#pragma once
// The scene: immutable after construction; owns the shapes, emitters, sensor and integrator, the
// Embree BVH and the emitter-sampling table.

#include "speculum/core/distribution.h"
#include "speculum/emitter/emitter.h"
#include "speculum/geometry/accel.h"
#include "speculum/geometry/shape.h"
#include "speculum/sensor/sensor.h"

#include <map>
#include <memory>
#include <string>
#include <unordered_map>
#include <vector>

namespace speculum {

class Integrator;

/// What the loader saw, for `speculum info` and tests.
struct SceneStats {
    size_t shapes = 0, triangles = 0, meshes = 0, emitters = 0;
    std::map<std::string, size_t> plugin_counts; // "bsdf:diffuse" -> count
    /// Plugins this build does not implement and replaced by a fallback ("bsdf:roughplastic").
    std::map<std::string, size_t> fallbacks;
};

class Scene {
public:
    Scene(std::vector<ShapePtr> shapes, std::vector<EmitterPtr> emitters, SensorPtr sensor,
          std::shared_ptr<Integrator> integrator, SceneStats stats = {});
    ~Scene();

    /// Nearest hit with its full differential geometry; false if the ray escapes.
    bool intersect(const Ray &ray, SurfaceInteraction &si) const;
    /// Nearest hit without the differential geometry.
    bool intersect_preliminary(const Ray &ray, PreliminaryHit &hit) const {
        return m_accel->intersect(ray, hit);
    }
    /// Completes a preliminary hit.
    void compute_interaction(const Ray &ray, const PreliminaryHit &hit,
                             SurfaceInteraction &si) const;
    bool occluded(const Ray &ray) const { return m_accel->occluded(ray); }

    const std::vector<ShapePtr> &shapes() const { return m_shapes; }
    const std::vector<EmitterPtr> &emitters() const { return m_emitters; }
    Sensor &sensor() const { return *m_sensor; }
    const SensorPtr &sensor_ptr() const { return m_sensor; }
    const std::shared_ptr<Integrator> &integrator() const { return m_integrator; }
    void set_integrator(std::shared_ptr<Integrator> i) { m_integrator = std::move(i); }
    const Bounds3 &bounds() const { return m_bounds; }
    const SceneStats &stats() const { return m_stats; }

    /// Chooses an emitter in proportion to its sampling weight; `u` is reused.
    const Emitter *sample_emitter(Float &u, Float &pmf) const;
    /// Probability that `sample_emitter` picks `e`.
    Float emitter_pmf(const Emitter *e) const;
    /// Next-event estimation: an emitter and a point on it; `value` and `pdf_w` include the
    /// emitter selection probability. Visibility is not tested.
    std::optional<DirectSample> sample_emitter_direct(const Vec3 &ref, Float u_sel,
                                                      const Vec2 &u) const;
    /// Solid-angle density of `sample_emitter_direct` reaching emitter point `si` from `ref`.
    Float pdf_emitter_direct(const Vec3 &ref, const SurfaceInteraction &si) const;
    /// The environment emitter (Infinite and not delta: constant, envmap) that escaped rays
    /// see, or null. A scene has at most one (as Mitsuba).
    const Emitter *environment() const { return m_environment; }
    /// Whether any shape, the sensor or an emitter refers to a participating medium.
    /// Integrators without medium support refuse such scenes.
    bool has_media() const { return m_has_media; }

private:
    std::vector<ShapePtr> m_shapes;
    std::vector<EmitterPtr> m_emitters;
    SensorPtr m_sensor;
    std::shared_ptr<Integrator> m_integrator;
    std::unique_ptr<Accel> m_accel;
    DiscreteDistribution m_emitter_distr;
    std::unordered_map<const Emitter *, size_t> m_emitter_index;
    const Emitter *m_environment = nullptr;
    Bounds3 m_bounds;
    SceneStats m_stats;
    bool m_has_media = false;
};

} // namespace speculum
