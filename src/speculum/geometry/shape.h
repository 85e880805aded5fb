#pragma once
// The shape interface. A shape is either a triangle mesh, whose flat arrays are handed to Embree
// without copies, or an analytic surface that Embree calls back into (intersection in double
// precision). Everything else sees shapes through `Scene::intersect`.

#include "speculum/core/object.h"
#include "speculum/core/vector.h"
#include "speculum/geometry/interaction.h"

#include <memory>
#include <string>

namespace speculum {

class BSDF;
class Emitter;
class Medium;

/// Flat single-precision arrays of a triangle mesh, shared with Embree. `positions` holds
/// 3 floats per vertex plus one float of padding (Embree reads 16 bytes per vertex).
struct MeshBuffers {
    const float *positions = nullptr;
    size_t vertex_count = 0;
    const uint32_t *indices = nullptr;
    size_t triangle_count = 0;
};

class Shape : public Object {
public:
    ObjectKind kind() const override { return ObjectKind::Shape; }

    /// World-space bounds.
    virtual Bounds3 bounds() const = 0;
    /// Total surface area (world space).
    virtual Float surface_area() const = 0;
    /// Number of primitives (triangles, or 1 for analytic shapes).
    virtual size_t primitive_count() const { return 1; }
    /// Mesh arrays for Embree, or null for analytic shapes.
    virtual const MeshBuffers *mesh_buffers() const { return nullptr; }

    /// Analytic shapes: nearest hit with t in (ray.tmin, ray.tmax), filling t, uv (shape
    /// parameters) and prim_index. Meshes never receive this call.
    virtual bool intersect(const Ray &ray, PreliminaryHit &hit) const { return false; }

    /// Completes a hit into a full surface interaction (all differential quantities, wi).
    virtual void compute_interaction(const Ray &ray, const PreliminaryHit &hit,
                                     SurfaceInteraction &si) const = 0;

    /// Samples a point on the surface, uniformly in area unless the shape says otherwise.
    virtual PositionSample sample_position(const Vec2 &u) const = 0;
    /// Area density of `sample_position` at a point of this shape.
    virtual Float pdf_position(const Vec3 &p) const { return 1 / surface_area(); }

    /// Samples a point to be seen from `ref` (next-event estimation). `pdf_w` receives the
    /// density in solid angle at `ref`; the default converts area sampling, shapes with a
    /// better strategy (the sphere's visible cone) override this and `pdf_direct`. Returns
    /// false if no point could be chosen.
    virtual bool sample_direct(const Vec3 &ref, const Vec2 &u, PositionSample &ps,
                               Float &pdf_w) const;
    /// Solid-angle density of `sample_direct` choosing point p (normal n) from `ref`.
    virtual Float pdf_direct(const Vec3 &ref, const Vec3 &p, const Vec3 &n) const;

    // --- Scene bookkeeping ------------------------------------------------------------------
    const BSDF *bsdf() const { return m_bsdf.get(); }
    const Emitter *emitter() const { return m_emitter.get(); }
    const std::shared_ptr<BSDF> &bsdf_ptr() const { return m_bsdf; }
    const std::shared_ptr<Emitter> &emitter_ptr() const { return m_emitter; }
    void set_bsdf(std::shared_ptr<BSDF> b) { m_bsdf = std::move(b); }
    void set_emitter(std::shared_ptr<Emitter> e) { m_emitter = std::move(e); }
    const Medium *interior() const { return m_interior.get(); }
    const Medium *exterior() const { return m_exterior.get(); }
    void set_media(std::shared_ptr<Medium> interior, std::shared_ptr<Medium> exterior) {
        m_interior = std::move(interior);
        m_exterior = std::move(exterior);
    }
    /// Index in the scene's shape list (set by the scene).
    uint32_t index() const { return m_index; }
    void set_index(uint32_t i) { m_index = i; }
    const std::string &id() const { return m_id; }
    void set_id(std::string id) { m_id = std::move(id); }

protected:
    std::shared_ptr<BSDF> m_bsdf;
    std::shared_ptr<Emitter> m_emitter;
    std::shared_ptr<Medium> m_interior, m_exterior;
    uint32_t m_index = 0;
    std::string m_id;
};

using ShapePtr = std::shared_ptr<Shape>;

/// Offset distance for a point whose coordinates have magnitude up to `scale`, traced in single
/// precision by Embree: about 30 ulps of float at that magnitude.
inline Float float_offset_eps(Float scale) { return 4e-6 * (scale + 1e-3); }

} // namespace speculum
