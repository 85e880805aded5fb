#include "speculum/geometry/analytic.h"
#include "speculum/core/error.h"
#include "speculum/core/warp.h"

#include <fmt/format.h>

namespace speculum {

namespace {

/// Roots of a t^2 + b t + c = 0 in ascending order (numerically stable form).
bool solve_quadratic(Float a, Float b, Float c, Float &t0, Float &t1) {
    if (a == 0) {
        if (b == 0) return false;
        t0 = t1 = -c / b;
        return true;
    }
    const Float disc = b * b - 4 * a * c;
    if (disc < 0) return false;
    const Float root = std::sqrt(disc);
    const Float q = b < 0 ? -0.5 * (b - root) : -0.5 * (b + root);
    t0 = q / a;
    t1 = q != 0 ? c / q : t0;
    if (t0 > t1) std::swap(t0, t1);
    return true;
}

/// World-space differential geometry from object-space quantities under an affine map:
/// n_w = M^{-T} n / |M^{-T} n|, dn_w = (I - n_w n_w^T) M^{-T} dn / |M^{-T} n|.
void transform_geometry(const Transform &M, const Vec3 &p, const Vec3 &dpdu, const Vec3 &dpdv,
                        const Vec3 &n, const Vec3 &dndu, const Vec3 &dndv, SurfaceInteraction &si) {
    si.p = M.point(p);
    si.dpdu = M.vector(dpdu);
    si.dpdv = M.vector(dpdv);
    const Vec3 N = M.normal(n);
    const Float len = norm(N);
    const Vec3 nw = N / len;
    const Vec3 a = M.normal(dndu), b = M.normal(dndv);
    si.dndu = (a - nw * dot(nw, a)) / len;
    si.dndv = (b - nw * dot(nw, b)) / len;
    si.n_g = nw;
    si.sh_frame = Frame::from_normal_and_tangent(nw, si.dpdu);
}

Bounds3 transformed_bounds(const Transform &M, const Vec3 &lo, const Vec3 &hi) {
    Bounds3 b;
    for (int i = 0; i < 8; ++i)
        b.expand(M.point({i & 1 ? hi.x : lo.x, i & 2 ? hi.y : lo.y, i & 4 ? hi.z : lo.z}));
    return b;
}

Float transform_scale(const Bounds3 &b) {
    return std::max(max_component(vabs(b.min)), max_component(vabs(b.max)));
}

/// Sphere offsets: analytic_offset_eps of the position, capped at 1e-5 r. The intersection is in
/// double precision, so the offset need not grow with the distance from the origin without
/// bound: uncapped, a sphere of radius 1e-3 at 1e5 was offset by 10 r and rays spawned into it
/// started beyond its far side (tests/geometry/test_shapes.cpp, SmallSphereFarFromOrigin).
Float sphere_offset_eps(const Vec3 &p, Float r) {
    return std::min(analytic_offset_eps(max_component(vabs(p)) + r), 1e-5 * r);
}

} // namespace

// --- Sphere ---------------------------------------------------------------------------------

Sphere::Sphere(const Vec3 &center, Float radius, const Transform &to_world, bool flip_normals)
    : m_flip(flip_normals) {
    m_center = to_world.point(center);
    const Vec3 ax = to_world.vector({1, 0, 0}), ay = to_world.vector({0, 1, 0});
    m_radius = radius * norm(ax);
    if (!(m_radius > 0) || !std::isfinite(m_radius) || !is_finite(m_center))
        throw SceneError(fmt::format("sphere: invalid radius {} or center", m_radius));
    // Orthonormal rotation of the parameterisation (Gram-Schmidt of the transformed axes).
    const Vec3 s = normalize(ax);
    Vec3 t = ay - s * dot(s, ay);
    t = norm(t) > 0 ? normalize(t) : Frame(s).t;
    Vec3 n = cross(s, t);
    if (to_world.flips_handedness()) n = -n;
    m_frame = Frame(s, cross(n, s), n);
}

Bounds3 Sphere::bounds() const {
    Bounds3 b;
    const Vec3 r(m_radius, m_radius, m_radius);
    b.expand(m_center - r * (1 + 1e-6));
    b.expand(m_center + r * (1 + 1e-6));
    return b;
}

bool Sphere::intersect(const Ray &ray, PreliminaryHit &hit) const {
    const Vec3 o = ray.o - m_center;
    Float t0, t1;
    if (!solve_quadratic(dot(ray.d, ray.d), 2 * dot(o, ray.d), dot(o, o) - m_radius * m_radius,
                         t0, t1))
        return false;
    Float t = t0;
    if (!(t > ray.tmin && t < ray.tmax)) {
        t = t1;
        if (!(t > ray.tmin && t < ray.tmax)) return false;
    }
    hit.t = t;
    hit.prim_index = 0;
    return true;
}

void Sphere::eval_uv(const Vec2 &uv, SurfaceInteraction &si) const {
    const Float phi = 2 * Pi * uv.x, theta = Pi * uv.y;
    const Float st = std::sin(theta), ct = std::cos(theta), sp = std::sin(phi), cp = std::cos(phi);
    const Vec3 local(st * cp, st * sp, ct);
    const Vec3 n = m_frame.to_world(local);
    si.p = m_center + n * m_radius;
    si.uv = uv;
    si.dpdu = m_frame.to_world(Vec3(-st * sp, st * cp, 0)) * (2 * Pi * m_radius);
    si.dpdv = m_frame.to_world(Vec3(ct * cp, ct * sp, -st)) * (Pi * m_radius);
    const Float sgn = m_flip ? -1 : 1;
    si.n_g = n * sgn;
    si.dndu = si.dpdu * (sgn / m_radius);
    si.dndv = si.dpdv * (sgn / m_radius);
    si.sh_frame = Frame::from_normal_and_tangent(si.n_g, si.dpdu);
    si.shape = this;
    si.offset_eps = sphere_offset_eps(si.p, m_radius);
}

void Sphere::compute_interaction(const Ray &ray, const PreliminaryHit &hit,
                                 SurfaceInteraction &si) const {
    // Re-project the hit onto the sphere, then read off its parameters.
    const Vec3 d = normalize(ray(hit.t) - m_center);
    const Vec3 local = m_frame.to_local(d);
    Float phi = std::atan2(local.y, local.x);
    if (phi < 0) phi += 2 * Pi;
    const Float theta = std::acos(std::clamp(local.z, -1.0, 1.0));
    eval_uv(Vec2(phi * Inv2Pi, theta * InvPi), si);
    si.p = m_center + d * m_radius;
    si.t = hit.t;
    si.wi = -ray.d;
    si.prim_index = 0;
}

PositionSample Sphere::sample_position(const Vec2 &u) const {
    const Vec3 d = warp::square_to_uniform_sphere(u);
    PositionSample ps;
    ps.p = m_center + d * m_radius;
    ps.n = m_flip ? -d : d;
    const Vec3 local = m_frame.to_local(d);
    Float phi = std::atan2(local.y, local.x);
    if (phi < 0) phi += 2 * Pi;
    ps.uv = Vec2(phi * Inv2Pi, std::acos(std::clamp(local.z, -1.0, 1.0)) * InvPi);
    ps.pdf_a = 1 / surface_area();
    ps.offset_eps = sphere_offset_eps(ps.p, m_radius);
    return ps;
}

bool Sphere::sample_direct(const Vec3 &ref, const Vec2 &u, PositionSample &ps, Float &pdf_w) const {
    const Vec3 to_c = m_center - ref;
    const Float dist2 = squared_norm(to_c);
    const Float r2 = m_radius * m_radius;
    if (dist2 <= r2 * (1 + 1e-9)) return Shape::sample_direct(ref, u, ps, pdf_w);
    // Uniform in the cone of half-angle asin(r / d) around the centre direction.
    const Float dist = std::sqrt(dist2);
    const Float sin2_max = r2 / dist2, cos_max = safe_sqrt(1 - sin2_max);
    const Frame frame(to_c / dist);
    const Vec3 dir = frame.to_world(warp::square_to_uniform_cone(u, cos_max));
    // Nearest intersection of ref + t dir with the sphere (t = d cos - sqrt(r^2 - d^2 sin^2)).
    const Float cos_t = dot(dir, to_c) / dist;
    const Float t = dist * cos_t - safe_sqrt(r2 - dist2 * (1 - cos_t * cos_t));
    const Vec3 n = normalize(ref + dir * t - m_center);
    ps.p = m_center + n * m_radius;
    ps.n = m_flip ? -n : n;
    const Vec3 local = m_frame.to_local(n);
    Float phi = std::atan2(local.y, local.x);
    if (phi < 0) phi += 2 * Pi;
    ps.uv = Vec2(phi * Inv2Pi, std::acos(std::clamp(local.z, -1.0, 1.0)) * InvPi);
    ps.offset_eps = sphere_offset_eps(ps.p, m_radius);
    ps.pdf_a = 1 / surface_area();
    pdf_w = warp::square_to_uniform_cone_pdf(Vec3(0, 0, 1), cos_max);
    return true;
}

Float Sphere::pdf_direct(const Vec3 &ref, const Vec3 &p, const Vec3 &n) const {
    const Float dist2 = squared_norm(m_center - ref), r2 = m_radius * m_radius;
    if (dist2 <= r2 * (1 + 1e-9)) return Shape::pdf_direct(ref, p, n);
    const Float cos_max = safe_sqrt(1 - r2 / dist2);
    return 1 / (2 * Pi * (1 - cos_max));
}

std::string Sphere::to_string() const {
    return fmt::format("sphere (center [{}, {}, {}], radius {})", m_center.x, m_center.y,
                       m_center.z, m_radius);
}

// --- Cylinder -------------------------------------------------------------------------------

Cylinder::Cylinder(const Vec3 &p0, const Vec3 &p1, Float radius, const Transform &to_world,
                   bool flip_normals)
    : m_flip(flip_normals) {
    const Vec3 axis = p1 - p0;
    const Float length = norm(axis);
    if (!(length > 0) || !(radius > 0))
        throw SceneError(fmt::format("cylinder: invalid length {} or radius {}", length, radius));
    const Frame f(axis / length);
    Matrix4 m = Matrix4::identity();
    for (int i = 0; i < 3; ++i) {
        m.m[i][0] = f.s[i] * radius;
        m.m[i][1] = f.t[i] * radius;
        m.m[i][2] = f.n[i] * length;
        m.m[i][3] = p0[i];
    }
    m_to_world = to_world * Transform(m);
    m_bounds = transformed_bounds(m_to_world, {-1, -1, 0}, {1, 1, 1});
    // Area: integrate |dp/du x dp/dv| over phi (constant in z); exact for similarity maps and
    // accurate to quadrature precision for general affine maps.
    const int n = 256;
    for (int i = 0; i < n; ++i) {
        const Float phi = 2 * Pi * (i + 0.5) / n;
        const Vec3 dpdu = m_to_world.vector(Vec3(-std::sin(phi), std::cos(phi), 0) * (2 * Pi));
        const Vec3 dpdv = m_to_world.vector({0, 0, 1});
        m_area += norm(cross(dpdu, dpdv)) / n;
    }
}

bool Cylinder::intersect(const Ray &ray, PreliminaryHit &hit) const {
    const Transform inv = m_to_world.inverse();
    const Vec3 o = inv.point(ray.o), d = inv.vector(ray.d);
    Float t0, t1;
    if (!solve_quadratic(d.x * d.x + d.y * d.y, 2 * (o.x * d.x + o.y * d.y),
                         o.x * o.x + o.y * o.y - 1, t0, t1))
        return false;
    for (Float t : {t0, t1}) {
        if (!(t > ray.tmin && t < ray.tmax)) continue;
        const Float z = o.z + t * d.z;
        if (z < 0 || z > 1) continue;
        hit.t = t;
        hit.prim_index = 0;
        return true;
    }
    return false;
}

void Cylinder::eval_uv(const Vec2 &uv, SurfaceInteraction &si) const {
    const Float phi = 2 * Pi * uv.x, sp = std::sin(phi), cp = std::cos(phi);
    const Float sgn = m_flip ? -1 : 1;
    const Vec3 dpdu = Vec3(-sp, cp, 0) * (2 * Pi);
    transform_geometry(m_to_world, Vec3(cp, sp, uv.y), dpdu, Vec3(0, 0, 1), Vec3(cp, sp, 0) * sgn,
                       dpdu * sgn, Vec3(0, 0, 0), si);
    si.uv = uv;
    si.shape = this;
    si.offset_eps = analytic_offset_eps(transform_scale(m_bounds));
}

void Cylinder::compute_interaction(const Ray &ray, const PreliminaryHit &hit,
                                   SurfaceInteraction &si) const {
    const Vec3 q = m_to_world.inverse().point(ray(hit.t));
    Float phi = std::atan2(q.y, q.x);
    if (phi < 0) phi += 2 * Pi;
    eval_uv(Vec2(phi * Inv2Pi, std::clamp(q.z, 0.0, 1.0)), si);
    si.t = hit.t;
    si.wi = -ray.d;
    si.prim_index = 0;
}

PositionSample Cylinder::sample_position(const Vec2 &u) const {
    SurfaceInteraction si;
    eval_uv(u, si);
    PositionSample ps;
    ps.p = si.p;
    ps.n = si.n_g;
    ps.uv = u;
    ps.pdf_a = 1 / norm(cross(si.dpdu, si.dpdv));
    ps.offset_eps = si.offset_eps;
    return ps;
}

Float Cylinder::pdf_position(const Vec3 &p) const {
    const Vec3 q = m_to_world.inverse().point(p);
    const Float phi = std::atan2(q.y, q.x);
    const Vec3 dpdu = m_to_world.vector(Vec3(-std::sin(phi), std::cos(phi), 0) * (2 * Pi));
    return 1 / norm(cross(dpdu, m_to_world.vector({0, 0, 1})));
}

// --- Disk -----------------------------------------------------------------------------------

Disk::Disk(const Transform &to_world, bool flip_normals) : m_to_world(to_world), m_flip(flip_normals) {
    m_bounds = transformed_bounds(m_to_world, {-1, -1, 0}, {1, 1, 0});
    const Vec3 c = cross(m_to_world.vector({1, 0, 0}), m_to_world.vector({0, 1, 0}));
    m_area = Pi * norm(c);
    if (!(m_area > 0)) throw SceneError("disk: toWorld collapses the disk to zero area");
    m_normal = normalize(m_to_world.normal({0, 0, 1})) * (flip_normals ? -1.0 : 1.0);
}

bool Disk::intersect(const Ray &ray, PreliminaryHit &hit) const {
    const Transform inv = m_to_world.inverse();
    const Vec3 o = inv.point(ray.o), d = inv.vector(ray.d);
    if (d.z == 0) return false;
    const Float t = -o.z / d.z;
    if (!(t > ray.tmin && t < ray.tmax)) return false;
    const Float x = o.x + t * d.x, y = o.y + t * d.y;
    if (x * x + y * y > 1) return false;
    hit.t = t;
    hit.prim_index = 0;
    return true;
}

void Disk::eval_uv(const Vec2 &uv, SurfaceInteraction &si) const {
    const Float r = uv.x, phi = 2 * Pi * uv.y, sp = std::sin(phi), cp = std::cos(phi);
    const Float sgn = m_flip ? -1 : 1;
    transform_geometry(m_to_world, Vec3(r * cp, r * sp, 0), Vec3(cp, sp, 0),
                       Vec3(-r * sp, r * cp, 0) * (2 * Pi), Vec3(0, 0, sgn), Vec3(0, 0, 0),
                       Vec3(0, 0, 0), si);
    si.uv = uv;
    si.shape = this;
    si.offset_eps = analytic_offset_eps(transform_scale(m_bounds));
}

void Disk::compute_interaction(const Ray &ray, const PreliminaryHit &hit,
                               SurfaceInteraction &si) const {
    const Vec3 q = m_to_world.inverse().point(ray(hit.t));
    Float phi = std::atan2(q.y, q.x);
    if (phi < 0) phi += 2 * Pi;
    eval_uv(Vec2(std::sqrt(q.x * q.x + q.y * q.y), phi * Inv2Pi), si);
    si.t = hit.t;
    si.wi = -ray.d;
    si.prim_index = 0;
}

PositionSample Disk::sample_position(const Vec2 &u) const {
    const Vec2 d = warp::square_to_uniform_disk_concentric(u);
    PositionSample ps;
    ps.p = m_to_world.point({d.x, d.y, 0});
    ps.n = m_normal;
    Float phi = std::atan2(d.y, d.x);
    if (phi < 0) phi += 2 * Pi;
    ps.uv = Vec2(std::sqrt(dot(d, d)), phi * Inv2Pi);
    ps.pdf_a = 1 / m_area;
    ps.offset_eps = analytic_offset_eps(transform_scale(m_bounds));
    return ps;
}

} // namespace speculum
