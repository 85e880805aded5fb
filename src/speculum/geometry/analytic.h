#pragma once
// Analytic shapes of the Mitsuba format: sphere, cylinder, disk. They are intersected in double
// precision (Embree calls back into `intersect`), and their differential geometry is exact.

#include "speculum/core/transform.h"
#include "speculum/geometry/shape.h"

namespace speculum {

/// Offset for analytic shapes, whose hits are computed in double precision.
inline Float analytic_offset_eps(Float scale) { return 1e-7 * (scale + 1e-3); }

/// Mitsuba's `sphere`: world-space center and radius (a scale in toWorld scales the radius; as
/// in Mitsuba 0.6, non-uniform scales are not supported and use the x axis' length). The
/// rotation part of toWorld orients the (u, v) = (phi / 2pi, theta / pi) parameterisation.
class Sphere : public Shape {
public:
    Sphere(const Vec3 &center, Float radius, const Transform &to_world, bool flip_normals);

    Bounds3 bounds() const override;
    Float surface_area() const override { return 4 * Pi * m_radius * m_radius; }
    bool intersect(const Ray &ray, PreliminaryHit &hit) const override;
    void compute_interaction(const Ray &ray, const PreliminaryHit &hit,
                             SurfaceInteraction &si) const override;
    PositionSample sample_position(const Vec2 &u) const override;
    /// From outside: uniform in the cone of directions subtended by the sphere, as Mitsuba
    /// 0.6's sphere; from inside: area sampling.
    bool sample_direct(const Vec3 &ref, const Vec2 &u, PositionSample &ps,
                       Float &pdf_w) const override;
    Float pdf_direct(const Vec3 &ref, const Vec3 &p, const Vec3 &n) const override;
    std::string to_string() const override;

    const Vec3 &center() const { return m_center; }
    Float radius() const { return m_radius; }
    /// Fills the differential geometry at the point with parameters (u, v) (tests use this).
    void eval_uv(const Vec2 &uv, SurfaceInteraction &si) const;

private:
    Vec3 m_center;
    Float m_radius;
    Frame m_frame; // rotation of the parameterisation
    bool m_flip;
};

/// Mitsuba's `cylinder`: open tube from p0 to p1 with a radius, then toWorld (any affine map).
/// (u, v) = (phi / 2pi, fraction along the axis).
class Cylinder : public Shape {
public:
    Cylinder(const Vec3 &p0, const Vec3 &p1, Float radius, const Transform &to_world,
             bool flip_normals);

    Bounds3 bounds() const override { return m_bounds; }
    Float surface_area() const override { return m_area; }
    bool intersect(const Ray &ray, PreliminaryHit &hit) const override;
    void compute_interaction(const Ray &ray, const PreliminaryHit &hit,
                             SurfaceInteraction &si) const override;
    PositionSample sample_position(const Vec2 &u) const override;
    Float pdf_position(const Vec3 &p) const override;
    std::string to_string() const override { return "cylinder"; }
    void eval_uv(const Vec2 &uv, SurfaceInteraction &si) const;

private:
    Transform m_to_world; // unit cylinder x^2 + y^2 = 1, z in [0, 1] -> world
    Bounds3 m_bounds;
    Float m_area = 0;
    bool m_flip;
};

/// Mitsuba's `disk`: unit disk in the xy plane, normal +z, then toWorld (any affine map).
/// (u, v) = (radius, phi / 2pi).
class Disk : public Shape {
public:
    Disk(const Transform &to_world, bool flip_normals);

    Bounds3 bounds() const override { return m_bounds; }
    Float surface_area() const override { return m_area; }
    bool intersect(const Ray &ray, PreliminaryHit &hit) const override;
    void compute_interaction(const Ray &ray, const PreliminaryHit &hit,
                             SurfaceInteraction &si) const override;
    PositionSample sample_position(const Vec2 &u) const override;
    std::string to_string() const override { return "disk"; }
    void eval_uv(const Vec2 &uv, SurfaceInteraction &si) const;

private:
    Transform m_to_world;
    Bounds3 m_bounds;
    Float m_area = 0;
    Vec3 m_normal;
    bool m_flip;
};

} // namespace speculum
