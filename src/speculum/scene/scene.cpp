#include "speculum/scene/scene.h"
#include "speculum/bsdf/bsdf.h"
#include "speculum/core/error.h"
#include "speculum/integrator/integrator.h"

namespace speculum {

const BSDF *SurfaceInteraction::bsdf() const { return shape ? shape->bsdf() : nullptr; }
const Emitter *SurfaceInteraction::emitter() const { return shape ? shape->emitter() : nullptr; }
bool SurfaceInteraction::is_medium_transition() const {
    return shape && (shape->interior() || shape->exterior());
}
const Medium *SurfaceInteraction::target_medium(const Vec3 &d) const {
    if (!shape) return nullptr;
    return dot(n_g, d) > 0 ? shape->exterior() : shape->interior();
}

Scene::Scene(std::vector<ShapePtr> shapes, std::vector<EmitterPtr> emitters, SensorPtr sensor,
             std::shared_ptr<Integrator> integrator, SceneStats stats)
    : m_shapes(std::move(shapes)), m_emitters(std::move(emitters)), m_sensor(std::move(sensor)),
      m_integrator(std::move(integrator)), m_stats(std::move(stats)) {
    for (size_t i = 0; i < m_shapes.size(); ++i) {
        m_shapes[i]->set_index(uint32_t(i));
        m_bounds.expand(m_shapes[i]->bounds());
        m_has_media |= m_shapes[i]->interior() || m_shapes[i]->exterior();
    }
    m_has_media |= m_sensor && m_sensor->medium();
    m_accel = std::make_unique<Accel>(m_shapes);
    std::vector<Float> weights;
    for (size_t i = 0; i < m_emitters.size(); ++i) {
        weights.push_back(m_emitters[i]->sampling_weight());
        m_emitter_index[m_emitters[i].get()] = i;
        m_has_media |= m_emitters[i]->medium() != nullptr;
        // Infinite emitters size themselves from the scene's bounds.
        m_emitters[i]->set_scene_bounds(m_bounds);
        if ((m_emitters[i]->flags() & EmitterFlags::Infinite) && !m_emitters[i]->is_delta()) {
            if (m_environment)
                throw SceneError("only one environment emitter (constant, envmap) may be "
                                 "given per scene");
            m_environment = m_emitters[i].get();
        }
    }
    m_emitter_distr = DiscreteDistribution(weights);
}

Scene::~Scene() = default;

bool Scene::intersect(const Ray &ray, SurfaceInteraction &si) const {
    PreliminaryHit hit;
    if (!m_accel->intersect(ray, hit)) return false;
    compute_interaction(ray, hit, si);
    return true;
}

void Scene::compute_interaction(const Ray &ray, const PreliminaryHit &hit,
                                SurfaceInteraction &si) const {
    m_shapes[hit.shape_index]->compute_interaction(ray, hit, si);
}

const Emitter *Scene::sample_emitter(Float &u, Float &pmf) const {
    if (m_emitters.empty() || m_emitter_distr.sum() <= 0) return nullptr;
    const size_t i = m_emitter_distr.sample_reuse(u);
    pmf = m_emitter_distr.pmf(i);
    return m_emitters[i].get();
}

Float Scene::emitter_pmf(const Emitter *e) const {
    auto it = m_emitter_index.find(e);
    return it == m_emitter_index.end() ? 0 : m_emitter_distr.pmf(it->second);
}

std::optional<DirectSample> Scene::sample_emitter_direct(const Vec3 &ref, Float u_sel,
                                                         const Vec2 &u) const {
    Float pmf = 0;
    const Emitter *e = sample_emitter(u_sel, pmf);
    if (!e) return std::nullopt;
    auto ds = e->sample_direct(ref, u);
    if (!ds) return ds;
    ds->pdf_w *= pmf;
    ds->value = ds->value / pmf;
    return ds;
}

Float Scene::pdf_emitter_direct(const Vec3 &ref, const SurfaceInteraction &si) const {
    const Emitter *e = si.emitter();
    if (!e) return 0;
    return e->pdf_direct(ref, si) * emitter_pmf(e);
}

} // namespace speculum
