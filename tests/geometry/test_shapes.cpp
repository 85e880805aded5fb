// Shapes (sphere, cylinder, disk, triangle mesh) and the acceleration structure:
//  1. differential geometry (dp/du, dp/dv, dn/du, dn/dv of the unit shading normal) against
//     central differences, and the frame invariants;
//  2. intersection against independent double-precision references, nearest-of-several through
//     Accel, occluded() against intersect(), tmin/tmax;
//  3. robust ray offsetting at scene scales 1e-3 .. 1e5 (no self-intersection, far-side hits of
//     entering rays, unoccluded shadow rays between facing surfaces);
//  4. area sampling: points on the surface, normals as compute_interaction gives them, pdfs,
//     surface areas against closed forms, and sample moments against exact area moments.
// Everything is deterministic (fixed PCG32 streams) and the whole file runs in well under 5 s.

#include "speculum/core/rng.h"
#include "speculum/core/transform.h"
#include "speculum/core/warp.h"
#include "speculum/geometry/accel.h"
#include "speculum/geometry/analytic.h"
#include "speculum/geometry/mesh.h"

#include <fmt/format.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <vector>

using namespace speculum;

namespace {

// --- Helpers ----------------------------------------------------------------------------------

std::string vs(const Vec3 &v) { return fmt::format("({:.17g}, {:.17g}, {:.17g})", v.x, v.y, v.z); }

Vec2 next_vec2(PCG32 &rng) { return {rng.next_double(), rng.next_double()}; }

/// Collects failures inside long loops and reports the first few, so that a broken shape gives
/// one readable failure instead of thousands.
struct Failures {
    size_t count = 0;
    std::string log;
    void add(const std::string &msg) {
        if (count++ < 8) log += msg + "\n";
    }
    template <typename Msg> void check(bool ok, Msg &&msg) {
        if (!ok) add(msg());
    }
    void close(const char *what, const Vec3 &a, const Vec3 &ref, Float tol) {
        const Float err = norm(a - ref);
        if (!(err <= tol))
            add(fmt::format("{}: got {}, expected {} (error {:.3g} > tol {:.3g})", what, vs(a),
                            vs(ref), err, tol));
    }
    void close(const char *what, Float a, Float ref, Float tol) {
        if (!(std::abs(a - ref) <= tol))
            add(fmt::format("{}: got {:.17g}, expected {:.17g} (error {:.3g} > tol {:.3g})", what,
                            a, ref, std::abs(a - ref), tol));
    }
};

#define EXPECT_NO_FAILURES(f) EXPECT_EQ((f).count, 0u) << (f).log

/// Shapes with their indices set and an Embree BVH over them. Not movable: Accel keeps a
/// pointer to `shapes`.
struct TestScene {
    std::vector<ShapePtr> shapes;
    std::unique_ptr<Accel> accel;

    explicit TestScene(std::vector<ShapePtr> s) : shapes(std::move(s)) {
        for (size_t i = 0; i < shapes.size(); ++i) shapes[i]->set_index(uint32_t(i));
        accel = std::make_unique<Accel>(shapes);
    }
    TestScene(const TestScene &) = delete;
    TestScene &operator=(const TestScene &) = delete;

    bool intersect(const Ray &ray, PreliminaryHit &hit, SurfaceInteraction &si) const {
        if (!accel->intersect(ray, hit)) return false;
        shapes[hit.shape_index]->compute_interaction(ray, hit, si);
        return true;
    }
};

/// Translation * rotation * scale, the toWorld form the tests use.
Transform trs(const Vec3 &t, const Vec3 &axis, Float deg, const Vec3 &s) {
    return Transform::translate(t) * Transform::rotate(axis, deg) * Transform::scale(s);
}

/// Affine map whose columns are the frame's axes times `half_size`, then a translation.
Transform frame_transform(const Vec3 &origin, const Frame &f, Float half_size) {
    Matrix4 m = Matrix4::identity();
    for (int i = 0; i < 3; ++i) {
        m.m[i][0] = f.s[i] * half_size;
        m.m[i][1] = f.t[i] * half_size;
        m.m[i][2] = f.n[i] * half_size;
        m.m[i][3] = origin[i];
    }
    return Transform(m);
}

// --- Test geometry ----------------------------------------------------------------------------

// The height field z = 0.3 sin(2x) cos(3y) and its unit normal.
Float bumpy_height(Float x, Float y) { return 0.3 * std::sin(2 * x) * std::cos(3 * y); }
Vec3 bumpy_normal(Float x, Float y) {
    const Float fx = 0.6 * std::cos(2 * x) * std::cos(3 * y);
    const Float fy = -0.9 * std::sin(2 * x) * std::sin(3 * y);
    return normalize(Vec3(-fx, -fy, 1));
}

/// A 20 x 20 vertex grid of the height field over [-1, 1]^2 with analytic vertex normals and
/// uv = grid coordinates in [0, 1]^2. The x spacing is quadratic (x = 2 s^2 - 1), so triangle
/// areas vary by a factor ~40 and uv -> p differs from triangle to triangle; sampling that
/// ignored the areas would shift the sample mean far beyond its statistical tolerance.
MeshData make_bumpy_mesh(int n = 20) {
    MeshData m;
    m.name = "bumpy";
    for (int j = 0; j < n; ++j)
        for (int i = 0; i < n; ++i) {
            const Float s = Float(i) / (n - 1), t = Float(j) / (n - 1);
            const Float x = 2 * s * s - 1, y = 2 * t - 1;
            m.positions.push_back(Vec3f(Vec3(x, y, bumpy_height(x, y))));
            m.normals.push_back(Vec3f(bumpy_normal(x, y)));
            m.uvs.push_back(Vec2f(Vec2(s, t)));
        }
    for (int j = 0; j + 1 < n; ++j)
        for (int i = 0; i + 1 < n; ++i) {
            const uint32_t v00 = j * n + i, v10 = v00 + 1, v01 = v00 + n, v11 = v01 + 1;
            for (uint32_t k : {v00, v10, v11, v00, v11, v01}) m.indices.push_back(k);
        }
    return m;
}

const Transform MeshToWorld = trs({3, -2, 1}, {-1, 2, 0.5}, 70, {1.7, 0.8, 1.2});

// Sphere for the differential tests: rotated, uniformly scaled and translated.
const Transform SphereToWorld = trs({1, 2, -3}, {1, 2, 3}, 37, {1.5, 1.5, 1.5});
const Vec3 SphereCenter(0.3, -0.2, 0.5);
const Float SphereRadius = 0.7;

// Cylinder: tilted axis, then rotation, non-uniform scale and a second rotation, so that the
// map from the tube's own frame is a general affine map (the normal needs M^-T).
const Vec3 CylP0(0.1, 0.2, -0.3), CylP1(0.4, -0.5, 1.2);
const Float CylRadius = 0.6;
const Transform CylToWorld = Transform::translate({-1, 0.5, 2}) *
                             Transform::rotate({0.3, 1, -0.2}, 50) *
                             Transform::scale({1.0, 2.5, 0.6}) * Transform::rotate({1, 0, 1}, 30);

// Disk: rotation, non-uniform scale and a shear that tilts the disk's plane relative to the
// image of its z axis (so M^-T z and M z differ in direction).
Transform disk_to_world() {
    Matrix4 shear = Matrix4::identity();
    shear.m[0][1] = 0.4;
    shear.m[2][0] = 0.3;
    return Transform::translate({0.5, -1, 2}) * Transform::rotate({2, -1, 1}, -65) *
           Transform(shear) * Transform::scale({2, 0.5, 1.3});
}

// --- Differential geometry --------------------------------------------------------------------

using UvFn = std::function<SurfaceInteraction(const Vec2 &)>;

/// Compares the derivatives reported at `uv` with central differences (h = 1e-5, relative
/// tolerance 1e-4) of p and of the unit shading normal sh_frame.n, and checks the frame
/// invariants: orthonormal right-handed sh_frame, unit n_g perpendicular to dp/du and dp/dv,
/// dn/du and dn/dv perpendicular to n (derivatives of a unit vector), s along dp/du.
/// Derivatives smaller than 1e-2 (in units of 1/length for dn) are compared in absolute terms.
void check_differentials(const UvFn &eval, const Vec2 &uv, bool analytic, Failures &f) {
    const Float h = 1e-5, rel = 1e-4;
    const SurfaceInteraction si = eval(uv);
    const Vec2 du(h, 0), dv(0, h);
    const SurfaceInteraction up = eval(uv + du), um = eval(uv - du), vp = eval(uv + dv),
                             vm = eval(uv - dv);
    const Vec3 fd_dpdu = (up.p - um.p) / (2 * h), fd_dpdv = (vp.p - vm.p) / (2 * h);
    const Vec3 fd_dndu = (up.sh_frame.n - um.sh_frame.n) / (2 * h);
    const Vec3 fd_dndv = (vp.sh_frame.n - vm.sh_frame.n) / (2 * h);
    const Float dp_scale = std::max(norm(fd_dpdu), norm(fd_dpdv));
    const Float dn_scale = std::max({norm(fd_dndu), norm(fd_dndv), Float(1)});
    const auto tol_p = [&](const Vec3 &fd) { return rel * std::max(norm(fd), 1e-2 * dp_scale); };
    const auto tol_n = [&](const Vec3 &fd) { return rel * std::max(norm(fd), 1e-2 * dn_scale); };

    const std::string at = fmt::format(" at uv ({:.6f}, {:.6f})", uv.x, uv.y);
    f.close(("uv" + at).c_str(), Vec3(si.uv.x, si.uv.y, 0), Vec3(uv.x, uv.y, 0), 1e-12);
    f.close(("dpdu" + at).c_str(), si.dpdu, fd_dpdu, tol_p(fd_dpdu));
    f.close(("dpdv" + at).c_str(), si.dpdv, fd_dpdv, tol_p(fd_dpdv));
    f.close(("dndu" + at).c_str(), si.dndu, fd_dndu, tol_n(fd_dndu));
    f.close(("dndv" + at).c_str(), si.dndv, fd_dndv, tol_n(fd_dndv));

    const Frame &fr = si.sh_frame;
    const Float e = 1e-12;
    f.close(("|sh_frame.n|" + at).c_str(), norm(fr.n), 1, e);
    f.close(("|sh_frame.s|" + at).c_str(), norm(fr.s), 1, e);
    f.close(("|sh_frame.t|" + at).c_str(), norm(fr.t), 1, e);
    f.close(("s.t" + at).c_str(), dot(fr.s, fr.t), 0, e);
    f.close(("s.n" + at).c_str(), dot(fr.s, fr.n), 0, e);
    f.close(("t.n" + at).c_str(), dot(fr.t, fr.n), 0, e);
    f.close(("s x t = n" + at).c_str(), cross(fr.s, fr.t), fr.n, e);
    f.check(dot(fr.s, si.dpdu) > 0 &&
                norm(cross(fr.s, si.dpdu - fr.n * dot(fr.n, si.dpdu))) <= 1e-10 * norm(si.dpdu),
            [&] { return "sh_frame.s is not along the tangential part of dpdu" + at; });
    f.close(("|n_g|" + at).c_str(), norm(si.n_g), 1, e);
    f.close(("n_g.dpdu" + at).c_str(), dot(si.n_g, si.dpdu), 0, 1e-10 * norm(si.dpdu));
    f.close(("n_g.dpdv" + at).c_str(), dot(si.n_g, si.dpdv), 0, 1e-10 * norm(si.dpdv));
    f.close(("n.dndu" + at).c_str(), dot(fr.n, si.dndu), 0, 1e-10 * (norm(si.dndu) + 1));
    f.close(("n.dndv" + at).c_str(), dot(fr.n, si.dndv), 0, 1e-10 * (norm(si.dndv) + 1));
    if (analytic)
        f.close(("analytic shading normal = n_g" + at).c_str(), fr.n, si.n_g, e);
    else
        f.check(dot(fr.n, si.n_g) > 0.5, [&] { return "shading normal far from n_g" + at; });
}

/// Random parameters in [0.1, 0.9]^2, away from poles and seams.
Vec2 interior_uv(PCG32 &rng) { return Vec2(0.1, 0.1) + next_vec2(rng) * 0.8; }

// Proves: the sphere's dp/du, dp/dv and dn/du, dn/dv (= dp/r) are the exact derivatives of its
// (phi/2pi, theta/pi) parameterisation under a rotating, scaling and translating toWorld, the
// points lie at distance r from the transformed center and n_g points outwards.
TEST(ShapeDifferentials, SphereRotatedTranslated) {
    const Sphere sphere(SphereCenter, SphereRadius, SphereToWorld, false);
    const Vec3 c = SphereToWorld.point(SphereCenter);
    const Float r = SphereRadius * 1.5;
    EXPECT_NEAR(norm(sphere.center() - c), 0, 1e-12);
    EXPECT_NEAR(sphere.radius(), r, 1e-12);
    const UvFn eval = [&](const Vec2 &uv) {
        SurfaceInteraction si;
        sphere.eval_uv(uv, si);
        return si;
    };
    PCG32 rng(1, 101);
    Failures f;
    for (int k = 0; k < 300; ++k) {
        const Vec2 uv = interior_uv(rng);
        check_differentials(eval, uv, true, f);
        const SurfaceInteraction si = eval(uv);
        f.close("|p - c|", norm(si.p - c), r, 1e-12 * r);
        f.close("n_g = (p - c) / r", si.n_g, (si.p - c) / r, 1e-12);
    }
    EXPECT_NO_FAILURES(f);
}

// Proves: with flipNormals the sphere keeps its points and dp/du, dp/dv, negates n_g, the
// shading normal and both normal derivatives, and the derivatives still match finite
// differences of the (now inward) normal.
TEST(ShapeDifferentials, SphereFlipNormals) {
    const Sphere plain(SphereCenter, SphereRadius, SphereToWorld, false);
    const Sphere flipped(SphereCenter, SphereRadius, SphereToWorld, true);
    const UvFn eval = [&](const Vec2 &uv) {
        SurfaceInteraction si;
        flipped.eval_uv(uv, si);
        return si;
    };
    PCG32 rng(2, 102);
    Failures f;
    for (int k = 0; k < 300; ++k) {
        const Vec2 uv = interior_uv(rng);
        check_differentials(eval, uv, true, f);
        SurfaceInteraction a, b;
        plain.eval_uv(uv, a);
        flipped.eval_uv(uv, b);
        f.close("p", b.p, a.p, 1e-14);
        f.close("dpdu", b.dpdu, a.dpdu, 1e-14);
        f.close("dpdv", b.dpdv, a.dpdv, 1e-14);
        f.close("n_g", b.n_g, -a.n_g, 1e-14);
        f.close("sh_frame.n", b.sh_frame.n, -a.sh_frame.n, 1e-14);
        f.close("dndu", b.dndu, -a.dndu, 1e-14);
        f.close("dndv", b.dndv, -a.dndv, 1e-14);
        f.check(dot(b.n_g, b.p - flipped.center()) < 0, [] { return "flipped n_g points out"; });
    }
    EXPECT_NO_FAILURES(f);
}

/// Distance of q from the line through a and b, and the fraction of its projection along a->b.
void axis_coords(const Vec3 &q, const Vec3 &a, const Vec3 &b, Float &dist, Float &frac) {
    const Vec3 ax = b - a;
    frac = dot(q - a, ax) / squared_norm(ax);
    dist = norm(q - (a + ax * frac));
}

// Proves: under a general affine toWorld (non-uniform scale between two rotations) the
// cylinder's normal is M^-T n normalised and its derivative follows
// dn_w = (I - n_w n_w^T) M^-T dn / |M^-T n|: finite differences of the unit normal agree with
// dn/du, and dn/dv vanishes. Points map back onto the radius-r tube at axis fraction v.
TEST(ShapeDifferentials, CylinderAffine) {
    const Cylinder cyl(CylP0, CylP1, CylRadius, CylToWorld, false);
    const Cylinder flipped(CylP0, CylP1, CylRadius, CylToWorld, true);
    const Transform inv = CylToWorld.inverse();
    PCG32 rng(3, 103);
    Failures f;
    for (const Cylinder *shape : {&cyl, &flipped}) {
        const UvFn eval = [&](const Vec2 &uv) {
            SurfaceInteraction si;
            shape->eval_uv(uv, si);
            return si;
        };
        for (int k = 0; k < 300; ++k) {
            const Vec2 uv = interior_uv(rng);
            check_differentials(eval, uv, true, f);
            const SurfaceInteraction si = eval(uv);
            Float dist, frac;
            const Vec3 q = inv.point(si.p);
            axis_coords(q, CylP0, CylP1, dist, frac);
            f.close("distance from axis", dist, CylRadius, 1e-12);
            f.close("axis fraction", frac, uv.y, 1e-12);
            // n_g = M^-T radial (outward; inward when flipped), radial in the pre-toWorld space.
            const Vec3 radial = q - (CylP0 + (CylP1 - CylP0) * frac);
            const Vec3 expect_n = normalize(CylToWorld.normal(radial)) * (shape == &flipped ? -1.0 : 1.0);
            f.close("n_g = M^-T radial", si.n_g, expect_n, 1e-12);
        }
    }
    EXPECT_NO_FAILURES(f);
}

// Proves: the disk under a sheared, non-uniformly scaled toWorld has dp/du, dp/dv of its
// (radius, phi/2pi) parameterisation, a constant normal (dn = 0) perpendicular to the tilted
// plane, and points at object-space radius u in the z = 0 plane.
TEST(ShapeDifferentials, DiskAffine) {
    const Transform to_world = disk_to_world();
    const Disk disk(to_world, false);
    const Transform inv = to_world.inverse();
    const UvFn eval = [&](const Vec2 &uv) {
        SurfaceInteraction si;
        disk.eval_uv(uv, si);
        return si;
    };
    PCG32 rng(4, 104);
    Failures f;
    for (int k = 0; k < 300; ++k) {
        const Vec2 uv = interior_uv(rng);
        check_differentials(eval, uv, true, f);
        const SurfaceInteraction si = eval(uv);
        const Vec3 q = inv.point(si.p);
        f.close("object z", q.z, 0, 1e-12);
        f.close("object radius", std::hypot(q.x, q.y), uv.x, 1e-12);
        f.close("dndu = 0", si.dndu, Vec3(), 0);
        f.close("dndv = 0", si.dndv, Vec3(), 0);
    }
    EXPECT_NO_FAILURES(f);
}

/// Surface interaction of a mesh triangle at parameters uv, through compute_interaction with
/// the barycentrics that the triangle's affine uv map sends to uv.
struct TriangleEval {
    const TriangleMesh *mesh;
    uint32_t prim;
    Vec2 uv0, duv1, duv2;

    TriangleEval(const TriangleMesh &m, uint32_t f) : mesh(&m), prim(f) {
        const uint32_t *idx = &m.data().indices[3 * size_t(f)];
        uv0 = Vec2(m.data().uvs[idx[0]]);
        duv1 = Vec2(m.data().uvs[idx[1]]) - uv0;
        duv2 = Vec2(m.data().uvs[idx[2]]) - uv0;
    }
    Vec2 uv_of(const Vec2 &b) const { return uv0 + duv1 * b.x + duv2 * b.y; }
    Vec2 bary_of(const Vec2 &uv) const {
        const Vec2 r = uv - uv0;
        const Float det = duv1.x * duv2.y - duv1.y * duv2.x;
        return {(r.x * duv2.y - r.y * duv2.x) / det, (duv1.x * r.y - duv1.y * r.x) / det};
    }
    SurfaceInteraction at_bary(const Vec2 &b) const {
        PreliminaryHit hit;
        hit.t = 1;
        hit.uv = b;
        hit.shape_index = 0;
        hit.prim_index = prim;
        SurfaceInteraction si;
        mesh->compute_interaction(Ray(Vec3(0, 0, 0), Vec3(0, 0, 1)), hit, si);
        return si;
    }
    SurfaceInteraction operator()(const Vec2 &uv) const { return at_bary(bary_of(uv)); }
};

/// Random barycentrics (b1, b2) with all three weights >= 0.15.
Vec2 interior_bary(PCG32 &rng) {
    for (;;) {
        const Vec2 b = Vec2(0.15, 0.15) + next_vec2(rng) * 0.7;
        if (1 - b.x - b.y >= 0.15) return b;
    }
}

// Proves, for the curved smooth mesh in object space, as a transformed instance (rotation,
// non-uniform scale, translation) and with flipNormals:
//  - Embree's hit barycentrics (u, v) are the weights of vertices 1 and 2 as compute_interaction
//    reads them (the ray aimed at a chosen point hits that triangle at those barycentrics);
//  - p is the barycentric interpolation of the (transformed) vertices;
//  - dp/du, dp/dv invert the triangle's affine uv map, and dn/du, dn/dv are the derivatives of
//    the *normalised* interpolated normal (central differences within the triangle);
//  - at a vertex the shading normal is M^-T of the height field's analytic normal, normalised;
//  - flipNormals negates n_g, the shading normal and its derivatives.
TEST(ShapeDifferentials, CurvedMeshAndTransformedInstance) {
    struct Case {
        const char *name;
        Transform to_world;
        bool flip;
    };
    const Case cases[] = {{"object space", Transform(), false},
                          {"transformed instance", MeshToWorld, false},
                          {"transformed, flipNormals", MeshToWorld, true}};
    const MeshData obj = make_bumpy_mesh();
    for (const Case &c : cases) {
        SCOPED_TRACE(c.name);
        MeshOptions opts;
        opts.to_world = c.to_world;
        opts.flip_normals = c.flip;
        auto mesh = std::make_shared<TriangleMesh>(obj, opts);
        const TestScene scene({mesh});
        const Float sgn = c.flip ? -1 : 1;
        PCG32 rng(5, 105);
        Failures f;
        for (int k = 0; k < 300; ++k) {
            const uint32_t prim = rng.next_bounded(uint32_t(mesh->primitive_count()));
            const uint32_t *idx = &obj.indices[3 * size_t(prim)];
            const Vec2 b = interior_bary(rng);
            const Float b0 = 1 - b.x - b.y;
            // Reference position: barycentric interpolation of the object-space vertices, then
            // toWorld (world vertices and Embree barycentrics are float: tolerance 1e-5).
            const Vec3 q0(obj.positions[idx[0]]), q1(obj.positions[idx[1]]), q2(obj.positions[idx[2]]);
            const Vec3 target = c.to_world.point(q0 * b0 + q1 * b.x + q2 * b.y);
            const Vec3 w0 = mesh->vertex(idx[0]), w1 = mesh->vertex(idx[1]), w2 = mesh->vertex(idx[2]);
            const Vec3 face_n = normalize(cross(w1 - w0, w2 - w0));

            // Aim a ray at the point along the face normal.
            const Ray ray(target + face_n * 0.02, -face_n);
            PreliminaryHit hit;
            SurfaceInteraction si;
            if (!scene.intersect(ray, hit, si) || hit.prim_index != prim) {
                f.add(fmt::format("ray aimed at triangle {} hit {}", prim,
                                  hit.valid() ? int(hit.prim_index) : -1));
                continue;
            }
            f.close("hit barycentrics", Vec3(hit.uv.x, hit.uv.y, 0), Vec3(b.x, b.y, 0), 1e-4);
            f.close("hit p", si.p, target, 1e-5);
            f.close("hit t", si.t, 0.02, 1e-5);
            f.close("n_g = face normal (flipped)", si.n_g, face_n * sgn, 1e-12);

            const TriangleEval eval(*mesh, prim);
            const Vec2 uv = eval.uv_of(hit.uv);
            const SurfaceInteraction sb = eval.at_bary(hit.uv);
            f.close("p = sum b_i v_i", sb.p,
                    w0 * (1 - hit.uv.x - hit.uv.y) + w1 * hit.uv.x + w2 * hit.uv.y, 1e-12);
            check_differentials(eval, uv, false, f);

            // Vertex normals: M^-T applied to the analytic height-field normal.
            for (int v = 0; v < 3; ++v) {
                const Vec2 bv = v == 0 ? Vec2(0, 0) : (v == 1 ? Vec2(1, 0) : Vec2(0, 1));
                const Vec3 qv(obj.positions[idx[v]]);
                const Vec3 n_ref = normalize(c.to_world.normal(bumpy_normal(qv.x, qv.y))) * sgn;
                f.close("vertex shading normal", eval.at_bary(bv).sh_frame.n, n_ref, 1e-6);
            }
        }
        EXPECT_NO_FAILURES(f);
    }
}

// Proves: with faceNormals the mesh has no normal variation within a triangle (dn = 0) and the
// shading normal is the face normal, even though the input carries vertex normals.
TEST(ShapeDifferentials, FaceNormalsMeshIsFlat) {
    MeshOptions opts;
    opts.to_world = MeshToWorld;
    opts.face_normals = true;
    const TriangleMesh mesh(make_bumpy_mesh(), opts);
    PCG32 rng(6, 106);
    Failures f;
    for (int k = 0; k < 100; ++k) {
        const uint32_t prim = rng.next_bounded(uint32_t(mesh.primitive_count()));
        const TriangleEval eval(mesh, prim);
        const Vec2 uv = eval.uv_of(interior_bary(rng));
        check_differentials(eval, uv, false, f);
        const SurfaceInteraction si = eval(uv);
        f.close("shading normal = n_g", si.sh_frame.n, si.n_g, 1e-12);
        f.close("dndu", si.dndu, Vec3(), 0);
        f.close("dndv", si.dndv, Vec3(), 0);
    }
    EXPECT_NO_FAILURES(f);
}

// --- Intersection -----------------------------------------------------------------------------

/// Random ray: origin uniform in the box [lo, hi]; direction towards a uniform point of the
/// box [alo, ahi] (mostly hits) or uniform on the sphere (mostly misses); for a third of them
/// a random [tmin, tmax] window of the given length scale.
Ray random_ray(PCG32 &rng, const Vec3 &lo, const Vec3 &hi, const Vec3 &alo, const Vec3 &ahi,
               Float scale) {
    const auto in_box = [&](const Vec3 &a, const Vec3 &b) {
        return Vec3(lerp(rng.next_double(), a.x, b.x), lerp(rng.next_double(), a.y, b.y),
                    lerp(rng.next_double(), a.z, b.z));
    };
    const Vec3 o = in_box(lo, hi);
    Vec3 d;
    if (rng.next_double() < 0.7) {
        d = in_box(alo, ahi) - o;
        if (norm(d) < 1e-6) d = Vec3(0, 0, 1);
        d = normalize(d);
    } else {
        d = warp::square_to_uniform_sphere(next_vec2(rng));
    }
    Ray ray(o, d);
    if (rng.next_double() < 1.0 / 3) {
        ray.tmin = rng.next_double() * 2 * scale;
        ray.tmax = ray.tmin + rng.next_double() * 4 * scale;
    }
    return ray;
}

/// A reference hit: t, or nothing; `ambiguous` if the answer depends on rounding (grazing
/// hits, hits on an edge or a boundary, or at the ends of the ray interval).
struct RefHit {
    bool hit = false;
    Float t = Infinity;
    uint32_t prim = 0;
    bool ambiguous = false;
};

bool near_window(const Ray &r, Float t) {
    return std::abs(t - r.tmin) < 1e-7 * (1 + t) || std::abs(t - r.tmax) < 1e-7 * (1 + t);
}

/// Sphere: closest approach of the line to the center, then the two chord ends.
RefHit ref_sphere(const Ray &r, const Vec3 &c, Float radius) {
    RefHit h;
    const Float tc = dot(c - r.o, r.d) / dot(r.d, r.d);
    const Float h2 = squared_norm(r(tc) - c);
    if (std::abs(h2 - radius * radius) < 1e-6 * radius * radius) h.ambiguous = true;
    if (h2 >= radius * radius) return h;
    const Float half = std::sqrt(radius * radius - h2) / norm(r.d);
    for (Float t : {tc - half, tc + half}) {
        if (near_window(r, t)) h.ambiguous = true;
        if (t > r.tmin && t < r.tmax) {
            h.hit = true;
            h.t = t;
            return h;
        }
    }
    return h;
}

/// Cylinder in the space before toWorld: the tube of points at distance `radius` from the
/// axis a->b with axis fraction in [0, 1]; |(w + t d) x ax|^2 = radius^2 |ax|^2.
RefHit ref_cylinder(const Ray &wr, const Transform &to_world, const Vec3 &a, const Vec3 &b,
                    Float radius) {
    RefHit h;
    const Transform inv = to_world.inverse();
    const Vec3 o = inv.point(wr.o), d = inv.vector(wr.d), ax = b - a;
    const Vec3 wx = cross(o - a, ax), dx = cross(d, ax);
    const Float A = squared_norm(dx), B = 2 * dot(wx, dx),
                C = squared_norm(wx) - radius * radius * squared_norm(ax);
    const Float disc = B * B - 4 * A * C;
    if (A < 1e-12 * squared_norm(ax) * squared_norm(d)) {
        h.ambiguous = true;
        return h;
    }
    if (std::abs(disc) < 1e-6 * B * B + 1e-12) h.ambiguous = true;
    if (disc < 0) return h;
    const Float s = std::sqrt(disc);
    for (Float t : {(-B - s) / (2 * A), (-B + s) / (2 * A)}) {
        const Float frac = dot(o + d * t - a, ax) / squared_norm(ax);
        if (std::abs(frac) < 1e-7 || std::abs(frac - 1) < 1e-7 || near_window(wr, t))
            h.ambiguous = true;
        if (t > wr.tmin && t < wr.tmax && frac >= 0 && frac <= 1) {
            h.hit = true;
            h.t = t;
            return h;
        }
    }
    return h;
}

/// Disk: the world-space plane through M(0) with normal M^-T z, inside the image of the unit
/// circle.
RefHit ref_disk(const Ray &r, const Transform &to_world) {
    RefHit h;
    const Vec3 c = to_world.point({0, 0, 0}), n = normalize(to_world.normal({0, 0, 1}));
    const Float dn = dot(r.d, n);
    if (std::abs(dn) < 1e-9) {
        h.ambiguous = true;
        return h;
    }
    const Float t = dot(c - r.o, n) / dn;
    const Vec3 q = to_world.inverse().point(r(t));
    const Float rho2 = q.x * q.x + q.y * q.y;
    if (std::abs(rho2 - 1) < 1e-7 || near_window(r, t)) h.ambiguous = true;
    if (t > r.tmin && t < r.tmax && rho2 <= 1) {
        h.hit = true;
        h.t = t;
    }
    return h;
}

/// Double-precision ray/triangle [Moeller & Trumbore 1997]: t and barycentrics (b1, b2).
bool ray_triangle(const Ray &r, const Vec3 &p0, const Vec3 &p1, const Vec3 &p2, Float &t,
                  Float &b1, Float &b2) {
    const Vec3 e1 = p1 - p0, e2 = p2 - p0, pv = cross(r.d, e2);
    const Float det = dot(e1, pv);
    if (std::abs(det) < 1e-300) return false;
    const Float inv = 1 / det;
    const Vec3 tv = r.o - p0, qv = cross(tv, e1);
    b1 = dot(tv, pv) * inv;
    b2 = dot(r.d, qv) * inv;
    t = dot(e2, qv) * inv;
    return true;
}

/// Nearest triangle by brute force over the (float) world vertices; hits within 1e-5 of an
/// edge in barycentric terms make the answer ambiguous if they could be the nearest.
RefHit ref_mesh(const Ray &r, const TriangleMesh &mesh) {
    RefHit h;
    Float t_amb = Infinity;
    const auto &ind = mesh.data().indices;
    for (size_t f = 0; f < mesh.primitive_count(); ++f) {
        Float t, b1, b2;
        if (!ray_triangle(r, mesh.vertex(ind[3 * f]), mesh.vertex(ind[3 * f + 1]),
                          mesh.vertex(ind[3 * f + 2]), t, b1, b2))
            continue;
        const Float mb = std::min({b1, b2, 1 - b1 - b2});
        if (mb < -1e-5) continue;
        const bool in_window = t > r.tmin && t < r.tmax;
        if (mb < 1e-5 || near_window(r, t)) {
            if (in_window || near_window(r, t)) t_amb = std::min(t_amb, t);
            continue;
        }
        if (in_window && t < h.t) {
            h.hit = true;
            h.t = t;
            h.prim = uint32_t(f);
        }
    }
    if (t_amb < Infinity && t_amb <= h.t * (1 + 1e-6) + 1e-9) h.ambiguous = true;
    return h;
}

/// Compares Accel's hit for `ray` with the reference; `t_tol` is relative.
void compare_hit(const TestScene &scene, const Ray &ray, const RefHit &ref, Float t_tol,
                 bool check_prim, Failures &f, size_t &hits) {
    if (ref.ambiguous) return;
    PreliminaryHit hit;
    SurfaceInteraction si;
    const bool got = scene.intersect(ray, hit, si);
    f.check(got == ref.hit, [&] {
        return fmt::format("ray o={} d={} [{}, {}]: Accel hit={} (t={}), reference hit={} (t={})",
                           vs(ray.o), vs(ray.d), ray.tmin, ray.tmax, got, hit.t, ref.hit, ref.t);
    });
    f.check(scene.accel->occluded(ray) == ref.hit, [&] {
        return fmt::format("occluded() != reference hit={} for o={} d={}", ref.hit, vs(ray.o),
                           vs(ray.d));
    });
    if (!got || !ref.hit) return;
    ++hits;
    f.close("t", hit.t, ref.t, t_tol * (1 + ref.t));
    f.check(hit.t > ray.tmin && hit.t < ray.tmax, [&] { return "t outside [tmin, tmax]"; });
    f.close("p = ray(t)", si.p, ray(hit.t), t_tol * (1 + norm(ray.o) + hit.t));
    if (check_prim)
        f.check(hit.prim_index == ref.prim, [&] {
            return fmt::format("nearest triangle {} but Accel returned {}", ref.prim, hit.prim_index);
        });
}

// Proves: rays through Accel (Embree user geometry calling Sphere::intersect) hit the sphere
// exactly where the closest-approach reference says, including from inside and within random
// [tmin, tmax] windows, and the hit points lie on |p - c| = r; occluded() agrees.
TEST(ShapeIntersection, SphereHitsLieOnSurface) {
    auto sphere = std::make_shared<Sphere>(SphereCenter, SphereRadius, SphereToWorld, false);
    const TestScene scene({sphere});
    const Vec3 c = sphere->center();
    const Float r = sphere->radius();
    const Vec3 ext(3 * r, 3 * r, 3 * r), box(r, r, r);
    PCG32 rng(7, 107);
    Failures f;
    size_t hits = 0;
    for (int k = 0; k < 3000; ++k) {
        const Ray ray = random_ray(rng, c - ext, c + ext, c - box, c + box, r);
        const RefHit ref = ref_sphere(ray, c, r);
        compare_hit(scene, ray, ref, 1e-10, false, f, hits);
        PreliminaryHit hit;
        SurfaceInteraction si;
        if (!ref.ambiguous && scene.intersect(ray, hit, si))
            f.close("|ray(t) - c|", norm(ray(hit.t) - c), r, 1e-12 * (r + norm(c)));
    }
    EXPECT_NO_FAILURES(f);
    EXPECT_GT(hits, 1000u);
}

// Proves: hits on the affine cylinder map back to points at distance r from the axis with axis
// fraction in [0, 1] (an independent cross-product formulation in the pre-toWorld space), the
// nearest of the two roots inside the window is returned, and the open ends let rays through.
TEST(ShapeIntersection, CylinderHitsLieOnSurface) {
    auto cyl = std::make_shared<Cylinder>(CylP0, CylP1, CylRadius, CylToWorld, false);
    const TestScene scene({cyl});
    const Bounds3 b = cyl->bounds();
    const Vec3 ext = b.extent();
    PCG32 rng(8, 108);
    Failures f;
    size_t hits = 0;
    for (int k = 0; k < 3000; ++k) {
        const Ray ray = random_ray(rng, b.min - ext, b.max + ext, b.min, b.max, norm(ext) * 0.3);
        const RefHit ref = ref_cylinder(ray, CylToWorld, CylP0, CylP1, CylRadius);
        compare_hit(scene, ray, ref, 1e-9, false, f, hits);
        PreliminaryHit hit;
        SurfaceInteraction si;
        if (!ref.ambiguous && scene.intersect(ray, hit, si)) {
            Float dist, frac;
            axis_coords(CylToWorld.inverse().point(ray(hit.t)), CylP0, CylP1, dist, frac);
            f.close("distance from axis", dist, CylRadius, 1e-9);
            f.check(frac >= -1e-9 && frac <= 1 + 1e-9, [&] { return "hit beyond the caps"; });
        }
    }
    EXPECT_NO_FAILURES(f);
    EXPECT_GT(hits, 500u);
}

// Proves: hits on the sheared disk lie in its world-space plane (normal M^-T z) inside the
// image of the unit circle, both sides are hit, and rays outside the rim pass.
TEST(ShapeIntersection, DiskHitsLieOnSurface) {
    const Transform to_world = disk_to_world();
    auto disk = std::make_shared<Disk>(to_world, false);
    const TestScene scene({disk});
    const Bounds3 b = disk->bounds();
    const Vec3 ext = b.extent() + Vec3(0.5, 0.5, 0.5);
    const Vec3 c = to_world.point({0, 0, 0}), n = normalize(to_world.normal({0, 0, 1}));
    PCG32 rng(9, 109);
    Failures f;
    size_t hits = 0;
    for (int k = 0; k < 3000; ++k) {
        const Ray ray = random_ray(rng, b.min - ext, b.max + ext, b.min, b.max, norm(ext) * 0.3);
        const RefHit ref = ref_disk(ray, to_world);
        compare_hit(scene, ray, ref, 1e-9, false, f, hits);
        PreliminaryHit hit;
        SurfaceInteraction si;
        if (!ref.ambiguous && scene.intersect(ray, hit, si)) {
            f.close("distance from plane", dot(ray(hit.t) - c, n), 0, 1e-12 * (1 + norm(c)));
            const Vec3 q = to_world.inverse().point(ray(hit.t));
            f.check(q.x * q.x + q.y * q.y <= 1 + 1e-9, [] { return "hit outside the rim"; });
            f.close("n_g = M^-T z", si.n_g, n, 1e-12);
        }
    }
    EXPECT_NO_FAILURES(f);
    EXPECT_GT(hits, 500u);
}

// Proves: Embree's triangle hits on the transformed bumpy mesh are the nearest triangle of a
// brute-force double-precision search (same triangle, t within float precision), so multiple
// overlapping layers along a ray resolve to the nearest; occluded() and tmin/tmax agree.
TEST(ShapeIntersection, MeshHitsNearestTriangle) {
    MeshOptions opts;
    opts.to_world = MeshToWorld;
    auto mesh = std::make_shared<TriangleMesh>(make_bumpy_mesh(), opts);
    const TestScene scene({mesh});
    const Bounds3 b = mesh->bounds();
    const Vec3 ext = b.extent();
    PCG32 rng(10, 110);
    Failures f;
    size_t hits = 0;
    for (int k = 0; k < 2000; ++k) {
        const Ray ray = random_ray(rng, b.min - ext, b.max + ext, b.min, b.max, norm(ext) * 0.3);
        const RefHit ref = ref_mesh(ray, *mesh);
        compare_hit(scene, ray, ref, 1e-5, true, f, hits);
    }
    EXPECT_NO_FAILURES(f);
    EXPECT_GT(hits, 500u);
}

// Proves: with several overlapping shapes (two spheres, cylinder, disk, mesh), Accel returns the
// nearest hit of all of them (the shape and t of the smallest reference hit), occluded() agrees
// with intersect(), a tmax just short of the nearest hit sees nothing, and a tmin just past it
// returns the next surface along the ray.
TEST(ShapeIntersection, AccelReturnsNearestOfSeveralShapes) {
    MeshOptions opts;
    opts.to_world = Transform::translate({-3.5, 2.5, -1}) * MeshToWorld;
    auto mesh = std::make_shared<TriangleMesh>(make_bumpy_mesh(), opts);
    const Transform disk_tw = Transform::translate({-0.5, 1, -2}) * disk_to_world();
    const Transform cyl_tw = Transform::translate({1, -0.5, -2}) * CylToWorld;
    auto s1 = std::make_shared<Sphere>(Vec3(0, 0, 0), 1.0, Transform(), false);
    auto s2 = std::make_shared<Sphere>(Vec3(0.8, 0.4, -0.2), 0.6,
                                       Transform::rotate({0, 1, 1}, 20), false);
    auto cyl = std::make_shared<Cylinder>(CylP0, CylP1, CylRadius, cyl_tw, false);
    auto disk = std::make_shared<Disk>(disk_tw, false);
    const TestScene scene({s1, mesh, s2, cyl, disk});

    // Reference: the smallest t among the shapes' own references.
    const auto reference = [&](const Ray &ray, uint32_t &shape) {
        RefHit best;
        const RefHit refs[] = {ref_sphere(ray, s1->center(), s1->radius()), ref_mesh(ray, *mesh),
                               ref_sphere(ray, s2->center(), s2->radius()),
                               ref_cylinder(ray, cyl_tw, CylP0, CylP1, CylRadius),
                               ref_disk(ray, disk_tw)};
        std::vector<Float> ts;
        for (uint32_t i = 0; i < 5; ++i) {
            if (refs[i].ambiguous) best.ambiguous = true;
            if (!refs[i].hit) continue;
            ts.push_back(refs[i].t);
            if (refs[i].t < best.t) {
                best.hit = true;
                best.t = refs[i].t;
                shape = i;
            }
        }
        std::sort(ts.begin(), ts.end());
        if (ts.size() > 1 && ts[1] - ts[0] < 1e-5 * (1 + ts[0])) best.ambiguous = true;
        return best;
    };

    const Bounds3 b = [&] {
        Bounds3 bb;
        for (const auto &s : scene.shapes) bb.expand(s->bounds());
        return bb;
    }();
    const Vec3 ext = b.extent();
    PCG32 rng(11, 111);
    Failures f;
    size_t hits = 0, by_shape[5] = {0, 0, 0, 0, 0}, windows = 0;
    for (int k = 0; k < 5000; ++k) {
        Ray ray = random_ray(rng, b.min - ext * 0.5, b.max + ext * 0.5, b.min, b.max, 2);
        uint32_t ref_shape = 0;
        const RefHit ref = reference(ray, ref_shape);
        if (ref.ambiguous) continue;
        PreliminaryHit hit;
        const bool got = scene.accel->intersect(ray, hit);
        f.check(got == ref.hit, [&] {
            return fmt::format("o={} d={}: Accel hit={} reference hit={}", vs(ray.o), vs(ray.d),
                               got, ref.hit);
        });
        f.check(scene.accel->occluded(ray) == ref.hit, [] { return "occluded() != intersect()"; });
        if (!got || !ref.hit) continue;
        ++hits;
        ++by_shape[ref_shape];
        f.check(hit.shape_index == ref_shape, [&] {
            return fmt::format("nearest shape {} at t={}, Accel returned shape {} at t={}",
                               ref_shape, ref.t, hit.shape_index, hit.t);
        });
        f.close("nearest t", hit.t, ref.t, (ref_shape == 1 ? 1e-5 : 1e-9) * (1 + ref.t));

        // tmax just short of the nearest hit: nothing.
        Ray short_ray = ray;
        short_ray.tmax = ref.t * (1 - 1e-4);
        if (short_ray.tmax > ray.tmin) {
            PreliminaryHit h2;
            f.check(!scene.accel->intersect(short_ray, h2), [] { return "hit before tmax"; });
            f.check(!scene.accel->occluded(short_ray), [] { return "occluded before tmax"; });
        }
        // tmin just past it: the next surface.
        Ray far_ray = ray;
        far_ray.tmin = ref.t * (1 + 1e-4) + 1e-6;
        uint32_t next_shape = 0;
        const RefHit next = reference(far_ray, next_shape);
        if (next.ambiguous || far_ray.tmin >= far_ray.tmax) continue;
        ++windows;
        PreliminaryHit h3;
        const bool got3 = scene.accel->intersect(far_ray, h3);
        f.check(got3 == next.hit && scene.accel->occluded(far_ray) == next.hit,
                [] { return "tmin window: hit/occluded disagree with the reference"; });
        if (got3 && next.hit) {
            f.check(h3.shape_index == next_shape, [] { return "tmin window: wrong shape"; });
            f.close("tmin window t", h3.t, next.t, (next_shape == 1 ? 1e-5 : 1e-9) * (1 + next.t));
        }
    }
    EXPECT_NO_FAILURES(f);
    EXPECT_GT(hits, 1000u);
    EXPECT_GT(windows, 500u);
    for (int i = 0; i < 5; ++i) EXPECT_GT(by_shape[i], 20u) << "shape " << i << " rarely nearest (" << by_shape[i] << ")";
}

// --- Robust ray offsetting --------------------------------------------------------------------

/// Directions around unit n on its positive side: uniform over the hemisphere, plus grazing
/// ones at 89.9 and 89.99 degrees from n.
std::vector<Vec3> hemisphere_dirs(PCG32 &rng, const Vec3 &n) {
    const Frame fr(n);
    std::vector<Vec3> dirs;
    for (int i = 0; i < 4; ++i) dirs.push_back(fr.to_world(warp::square_to_uniform_hemisphere(next_vec2(rng))));
    for (Float deg : {89.9, 89.9, 89.99}) {
        const Float ct = std::cos(deg_to_rad(deg)), st = std::sin(deg_to_rad(deg));
        const Float phi = 2 * Pi * rng.next_double();
        dirs.push_back(fr.to_world(Vec3(st * std::cos(phi), st * std::sin(phi), ct)));
    }
    return dirs;
}

/// Scene at scale s: a sphere of radius s at (2s, s, -3s); quad A of size s about 100 s from
/// the origin facing the sphere (25 degrees off); quad B one s behind A, facing A's back
/// (tilted 10 degrees).
struct OffsetScene {
    Float s;
    std::shared_ptr<Sphere> sphere;
    std::shared_ptr<TriangleMesh> quad_a, quad_b;
    Vec3 n_a;
    std::unique_ptr<TestScene> scene;

    explicit OffsetScene(Float scale) : s(scale) {
        sphere = std::make_shared<Sphere>(Vec3(2 * s, s, -3 * s), s, Transform(), false);
        const Vec3 ca = Vec3(100, -70, 40) * s;
        const Vec3 to_sphere = normalize(sphere->center() - ca);
        n_a = normalize(Transform::rotate(cross(to_sphere, Vec3(0, 0, 1)), 25).vector(to_sphere));
        const Frame fa(n_a);
        MeshOptions oa;
        oa.to_world = frame_transform(ca, fa, s / 2);
        quad_a = std::make_shared<TriangleMesh>(make_rectangle_mesh(), oa);
        const Float tilt = deg_to_rad(10);
        const Vec3 n_b = normalize(n_a * std::cos(tilt) + fa.s * std::sin(tilt));
        MeshOptions ob;
        ob.to_world = frame_transform(ca - n_a * s, Frame(n_b), s / 2);
        quad_b = std::make_shared<TriangleMesh>(make_rectangle_mesh(), ob);
        scene = std::make_unique<TestScene>(std::vector<ShapePtr>{sphere, quad_a, quad_b});
    }

    /// A surface interaction at a random point of a quad (10% of them on the diagonal shared by
    /// its two triangles), found by a ray from a random side.
    std::optional<SurfaceInteraction> quad_point(PCG32 &rng, uint32_t which) const {
        const TriangleMesh &q = which == 1 ? *quad_a : *quad_b;
        const auto &ind = q.data().indices;
        const uint32_t f = rng.next_bounded(2);
        Vec2 b = warp::square_to_uniform_triangle(next_vec2(rng));
        if (rng.next_double() < 0.1) b.x = 0; // the edge v0-v2 of either triangle
        const Vec3 p0 = q.vertex(ind[3 * f]), p1 = q.vertex(ind[3 * f + 1]), p2 = q.vertex(ind[3 * f + 2]);
        const Vec3 p = p0 * (1 - b.x - b.y) + p1 * b.x + p2 * b.y;
        const Vec3 n = normalize(cross(p1 - p0, p2 - p0));
        const Float side = rng.next_double() < 0.5 ? 1 : -1;
        const Vec3 w = normalize(n * side + warp::square_to_uniform_sphere(next_vec2(rng)) * 0.3);
        const Ray ray(p + w * (0.3 * s), -w);
        PreliminaryHit hit;
        SurfaceInteraction si;
        if (!scene->intersect(ray, hit, si) || hit.shape_index != which) return std::nullopt;
        return si;
    }
};

const Float OffsetScales[] = {1e-3, 1, 1e3, 1e5};

/// A surface interaction at a random point of `sphere` (shape 0 of `scene`), found by a ray
/// from outside.
std::optional<SurfaceInteraction> sphere_point(const TestScene &scene, const Sphere &sphere,
                                               PCG32 &rng) {
    const Vec3 w = warp::square_to_uniform_sphere(next_vec2(rng));
    const Ray ray(sphere.center() + w * (1.5 * sphere.radius()), -w);
    PreliminaryHit hit;
    SurfaceInteraction si;
    if (!scene.intersect(ray, hit, si) || hit.shape_index != 0) return std::nullopt;
    return si;
}

/// Spawns rays from `points` random points of the sphere (shape 0 of `scene`, no other shape
/// within 0.5 r of it) on both sides of the surface. Outward rays must not hit the sphere and a
/// 0.5 r shadow ray must be unoccluded; inward rays must hit the far side at the exact distance
/// from their offset origin, near the chord length 2 r cos(theta): within 1e-4 r for
/// cos(theta) >= 0.1 (a bound independent of the shape's own offset), and within the first-order
/// effect of the offset at grazing angles.
void check_sphere_offsetting(const TestScene &scene, const Sphere &sphere, int points,
                             uint64_t seed, Failures &f, size_t &out_rays, size_t &in_rays) {
    const Vec3 c = sphere.center();
    const Float r = sphere.radius();
    PCG32 rng(12, seed);
    for (int k = 0; k < points; ++k) {
        const auto si = sphere_point(scene, sphere, rng);
        if (!si) {
            f.add("sphere point not found");
            continue;
        }
        f.close("|p - c|", norm(si->p - c), r, 1e-12 * (r + norm(c)));
        for (Float side : {1.0, -1.0}) {
            for (const Vec3 &d : hemisphere_dirs(rng, si->n_g * side)) {
                const Ray ray = si->spawn_ray(d);
                PreliminaryHit hit;
                SurfaceInteraction hs;
                const bool got = scene.intersect(ray, hit, hs);
                if (side > 0) {
                    ++out_rays;
                    f.check(!(got && hit.shape_index == 0), [&] {
                        return fmt::format("outward ray re-hit the sphere at t={} (cos={})", hit.t,
                                           dot(d, si->n_g));
                    });
                    Ray shadow = ray;
                    shadow.tmax = 0.5 * r;
                    f.check(!scene.accel->occluded(shadow),
                            [&] { return "short outward shadow ray occluded"; });
                    continue;
                }
                ++in_rays;
                const Float cos_in = -dot(d, si->n_g);
                if (!got || hit.shape_index != 0) {
                    f.add(fmt::format("inward ray (cos={}, offset_eps={}) missed the sphere",
                                      cos_in, si->offset_eps));
                    continue;
                }
                // Exact distance to the far side from the offset origin, and the chord law.
                const Vec3 w = ray.o - c;
                const Float bb = dot(w, d);
                const Float far_t = -bb + std::sqrt(bb * bb - (squared_norm(w) - r * r));
                f.close("far-side distance", hit.t, far_t, 1e-8 * r);
                f.close("chord 2 r cos", hit.t, 2 * r * cos_in,
                        cos_in >= 0.1 ? 1e-4 * r : 2.5 * si->offset_eps / cos_in + 1e-8 * r);
                f.close("far-side point on sphere", norm(hs.p - c), r, 1e-12 * (r + norm(c)));
                f.check(dot(hs.p - si->p, si->n_g) < 0, [] { return "hit on the near side"; });
            }
        }
    }
}

// Proves: rays spawned from sphere points never hit the sphere again when they leave outwards
// (uniform and grazing 89.9/89.99 degree directions), at every scene scale from 1e-3 to 1e5;
// rays spawned inwards hit the far side at the exact chord distance from their offset origin
// (about 2 r cos(theta)), never the near side; short shadow rays outwards are unoccluded.
TEST(RayOffsetting, SphereNoSelfIntersection) {
    for (Float s : OffsetScales) {
        SCOPED_TRACE(fmt::format("scale {}", s));
        const OffsetScene os(s);
        Failures f;
        size_t out_rays = 0, in_rays = 0;
        check_sphere_offsetting(*os.scene, *os.sphere, 1500, 112, f, out_rays, in_rays);
        EXPECT_NO_FAILURES(f);
        EXPECT_GT(out_rays, 10000u);
        EXPECT_GT(in_rays, 10000u);
    }
}

// Proves (regression): the offset of a small sphere far from the origin stays small relative to
// its radius. With an offset proportional to |p| alone (1e-7 |p|), a sphere of radius 1e-3 at
// distance 1e5 was offset by 10 r, so rays spawned into it started beyond its far side and
// missed it (and outward rays started 10 r away from the surface).
TEST(RayOffsetting, SmallSphereFarFromOrigin) {
    for (Float r : {1e-1, 1e-2, 1e-3}) {
        SCOPED_TRACE(fmt::format("radius {}", r));
        auto sphere = std::make_shared<Sphere>(Vec3(1e5, -2e4, 3e4), r, Transform(), false);
        const TestScene scene({sphere});
        Failures f;
        size_t out_rays = 0, in_rays = 0;
        check_sphere_offsetting(scene, *sphere, 300, 120, f, out_rays, in_rays);
        EXPECT_NO_FAILURES(f);
        EXPECT_GT(in_rays, 2000u);
    }
}

// Proves: rays spawned from points of a planar quad placed ~100 s from the origin (so the float
// traversal works with large coordinates) never hit the quad again, on either side, at uniform
// and grazing angles, including from points on the diagonal shared by its two triangles, at
// every scale; short shadow rays are never occluded.
TEST(RayOffsetting, QuadNoSelfIntersection) {
    for (Float s : OffsetScales) {
        SCOPED_TRACE(fmt::format("scale {}", s));
        const OffsetScene os(s);
        PCG32 rng(13, 113);
        Failures f;
        size_t rays = 0;
        for (uint32_t which : {1u, 2u}) {
            for (int k = 0; k < 1000; ++k) {
                const auto si = os.quad_point(rng, which);
                if (!si) {
                    f.add("quad point not found");
                    continue;
                }
                for (Float side : {1.0, -1.0})
                    for (const Vec3 &d : hemisphere_dirs(rng, si->n_g * side)) {
                        const Ray ray = si->spawn_ray(d);
                        ++rays;
                        PreliminaryHit hit;
                        SurfaceInteraction hs;
                        f.check(!(os.scene->intersect(ray, hit, hs) && hit.shape_index == which),
                                [&] {
                                    return fmt::format("self-hit at t={} (cos={}, eps={})", hit.t,
                                                       dot(d, si->n_g), si->offset_eps);
                                });
                        Ray shadow = ray;
                        shadow.tmax = 0.5 * s;
                        f.check(!os.scene->accel->occluded(shadow),
                                [&] { return "short shadow ray from the quad occluded"; });
                    }
            }
        }
        EXPECT_NO_FAILURES(f);
        EXPECT_GT(rays, 25000u);
    }
}

// Proves: spawn_ray_to between two mutually visible points, each offset by its own surface
// (quad A's back and quad B's front facing each other; quad A's front and sphere points facing
// it; two points of the same quad, where the ray runs parallel to it), is never occluded by
// either endpoint's surface, in both directions, at every scale.
TEST(RayOffsetting, ShadowRaysBetweenFacingSurfaces) {
    for (Float s : OffsetScales) {
        SCOPED_TRACE(fmt::format("scale {}", s));
        const OffsetScene os(s);
        PCG32 rng(14, 114);
        Failures f;
        size_t pairs = 0, sphere_pairs = 0;
        const auto test_pair = [&](const SurfaceInteraction &a, const SurfaceInteraction &b,
                                   const char *what) {
            for (int dir = 0; dir < 2; ++dir) {
                const SurfaceInteraction &from = dir ? b : a, &to = dir ? a : b;
                const Ray ray = from.spawn_ray_to(to.p, to.n_g, to.offset_eps);
                PreliminaryHit hit;
                const bool occ = os.scene->accel->occluded(ray);
                const bool got = os.scene->accel->intersect(ray, hit);
                f.check(!occ && !got, [&] {
                    return fmt::format("{}: shadow ray occluded (hit shape {} at t={} of {})",
                                       what, got ? int(hit.shape_index) : -1, hit.t, ray.tmax);
                });
            }
        };
        for (int k = 0; k < 1500; ++k) {
            const auto a = os.quad_point(rng, 1), b = os.quad_point(rng, 2),
                       a2 = os.quad_point(rng, 1);
            const auto sp = sphere_point(*os.scene, *os.sphere, rng);
            if (!a || !b || !a2 || !sp) {
                f.add("surface point not found");
                continue;
            }
            ++pairs;
            test_pair(*a, *b, "quad A <-> quad B");
            test_pair(*a, *a2, "two points of quad A");
            // The sphere point must face A and lie in front of it.
            if (dot(sp->n_g, a->p - sp->p) > 0 && dot(os.n_a, sp->p - a->p) > 0) {
                ++sphere_pairs;
                test_pair(*a, *sp, "quad A <-> sphere");
            }
        }
        EXPECT_NO_FAILURES(f);
        EXPECT_GT(pairs, 1400u);
        EXPECT_GT(sphere_pairs, 300u);
    }
}

// --- Area sampling ----------------------------------------------------------------------------

/// Running mean and variance [Welford 1962].
struct Moments {
    size_t n = 0;
    double mean = 0, m2 = 0;
    void add(double x) {
        ++n;
        const double d = x - mean;
        mean += d / double(n);
        m2 += d * (x - mean);
    }
    double std_error() const { return std::sqrt(m2 / double(n - 1) / double(n)); }
};

/// The sample mean equals `expected` within 5 standard errors estimated from the samples.
void expect_mean(const Moments &m, Float expected, const std::string &what) {
    EXPECT_GT(m.std_error(), 0) << what;
    EXPECT_LE(std::abs(m.mean - expected), 5 * m.std_error() + 1e-12 * std::abs(expected))
        << what << ": sample mean " << m.mean << ", expected " << expected << ", standard error "
        << m.std_error();
}

constexpr int MomentSamples = 100000;

/// Means over MomentSamples samples of sample_position: each coordinate of p vs `centroid`, and
/// g(p) vs `g_mean` (a second moment that tells uniform-in-area sampling apart).
void check_sample_moments(const Shape &shape, const Vec3 &centroid,
                          const std::function<Float(const Vec3 &)> &g, Float g_mean,
                          const char *what, uint64_t seed) {
    PCG32 rng(15, seed);
    Moments mx, my, mz, mg;
    for (int k = 0; k < MomentSamples; ++k) {
        const PositionSample ps = shape.sample_position(next_vec2(rng));
        mx.add(ps.p.x);
        my.add(ps.p.y);
        mz.add(ps.p.z);
        mg.add(g(ps.p));
    }
    expect_mean(mx, centroid.x, fmt::format("{} centroid x", what));
    expect_mean(my, centroid.y, fmt::format("{} centroid y", what));
    expect_mean(mz, centroid.z, fmt::format("{} centroid z", what));
    expect_mean(mg, g_mean, fmt::format("{} second moment", what));
}

/// For analytic shapes: a ray from p + n delta along -n (intersect, then compute_interaction)
/// lands back on the sample with the same normal and uv (`periodic` marks which uv coordinate
/// wraps: 0 for u, 1 for v).
void check_sample_against_hit(const Shape &shape, const PositionSample &ps, Float delta,
                              int periodic, Failures &f) {
    const Ray ray(ps.p + ps.n * delta, -ps.n);
    PreliminaryHit hit;
    if (!shape.intersect(ray, hit)) {
        f.add("ray back to the sample missed");
        return;
    }
    SurfaceInteraction si;
    shape.compute_interaction(ray, hit, si);
    f.close("hit t", hit.t, delta, 1e-9 * (1 + norm(ps.p)));
    f.close("sample p", si.p, ps.p, 1e-9 * (1 + norm(ps.p)));
    f.close("sample normal = compute_interaction n_g", ps.n, si.n_g, 1e-9);
    Vec2 duv = si.uv - ps.uv;
    if (periodic == 0) duv.x -= std::round(duv.x);
    if (periodic == 1) duv.y -= std::round(duv.y);
    f.close("sample uv", Vec3(duv.x, duv.y, 0), Vec3(), 1e-7);
}

// Proves: sphere samples lie on the sphere with the compute_interaction normal (outward, inward
// with flipNormals) and uv, pdf_position = 1/(4 pi r^2) = pdf_a, surface_area = 4 pi r^2, and
// the samples are uniform in area: mean = center, E[(a.(p - c))^2] = r^2 / 3.
TEST(AreaSampling, Sphere) {
    for (bool flip : {false, true}) {
        const Sphere sphere(SphereCenter, SphereRadius, SphereToWorld, flip);
        const Vec3 c = sphere.center();
        const Float r = SphereRadius * 1.5;
        EXPECT_NEAR(sphere.surface_area(), 4 * Pi * r * r, 1e-12);
        PCG32 rng(16, 116);
        Failures f;
        for (int k = 0; k < 2000; ++k) {
            const PositionSample ps = sphere.sample_position(next_vec2(rng));
            f.close("|p - c|", norm(ps.p - c), r, 1e-12);
            f.close("normal", ps.n, (ps.p - c) / r * (flip ? -1.0 : 1.0), 1e-12);
            f.close("pdf_a", ps.pdf_a, 1 / (4 * Pi * r * r), 1e-15);
            f.close("pdf_position", sphere.pdf_position(ps.p), 1 / (4 * Pi * r * r), 1e-15);
            check_sample_against_hit(sphere, ps, 1e-3, 0, f);
        }
        EXPECT_NO_FAILURES(f);
    }
    const Sphere sphere(SphereCenter, SphereRadius, SphereToWorld, false);
    const Vec3 c = sphere.center(), a = normalize(Vec3(1, -2, 0.5));
    const Float r = sphere.radius();
    check_sample_moments(
        sphere, c, [&](const Vec3 &p) { return sqr(dot(p - c, a)); }, r * r / 3, "sphere", 1);
}

/// Perimeter of an ellipse with semi-axes a, b, by the arithmetic-geometric mean (exact):
/// 2 pi / AGM(a, b) * (a^2 - sum 2^(n-1) c_n^2).
Float ellipse_perimeter(Float a, Float b) {
    Float an = a, bn = b, sum = 0.5 * (a * a - b * b), pw = 1;
    for (int i = 0; i < 40; ++i) {
        const Float cn = (an - bn) / 2, a1 = (an + bn) / 2, b1 = std::sqrt(an * bn);
        an = a1;
        bn = b1;
        sum += pw * cn * cn;
        pw *= 2;
    }
    return 2 * Pi / an * (a * a - sum);
}

// Proves: the cylinder's surface area is 2 pi r L under a similarity toWorld and
// L' * perimeter(ellipse) under a non-uniform scale; samples lie on the tube with the
// compute_interaction normal; pdf_a = pdf_position(p) everywhere and equals 1/area for the
// similarity; E[1/pdf] = area (the density integrates to one) for the affine case; mean =
// axis midpoint and the axis fraction has E[f^2] = 1/3.
TEST(AreaSampling, Cylinder) {
    const Vec3 p0(0, 0, 0), p1(0, 0, 2);
    const Float r = 0.5;
    const Transform similarity = trs({1, -2, 0.5}, {1, 1, 0}, 40, {1.5, 1.5, 1.5});
    const Transform affine = trs({1, -2, 0.5}, {1, 1, 0}, 40, {2.5, 0.7, 1.3});
    const Cylinder cs(p0, p1, r, similarity, false), ca(p0, p1, r, affine, false);
    EXPECT_NEAR(cs.surface_area(), 2 * Pi * (1.5 * r) * (1.5 * 2), 1e-9);
    EXPECT_NEAR(ca.surface_area(), ellipse_perimeter(2.5 * r, 0.7 * r) * 1.3 * 2, 1e-9);

    for (const Cylinder *cyl : {&cs, &ca}) {
        const Transform &tw = cyl == &cs ? similarity : affine;
        const char *name = cyl == &cs ? "similarity cylinder" : "affine cylinder";
        SCOPED_TRACE(name);
        PCG32 rng(17, 117);
        Failures f;
        Moments inv_pdf;
        for (int k = 0; k < 20000; ++k) {
            const PositionSample ps = cyl->sample_position(next_vec2(rng));
            inv_pdf.add(1 / ps.pdf_a);
            if (k >= 2000) continue;
            Float dist, frac;
            axis_coords(tw.inverse().point(ps.p), p0, p1, dist, frac);
            f.close("distance from axis", dist, r, 1e-12);
            f.check(frac >= 0 && frac <= 1, [] { return "sample beyond the caps"; });
            f.close("pdf_position = pdf_a", cyl->pdf_position(ps.p), ps.pdf_a, 1e-12 * ps.pdf_a);
            if (cyl == &cs) f.close("pdf_a = 1/area", ps.pdf_a, 1 / cyl->surface_area(), 1e-12);
            check_sample_against_hit(*cyl, ps, 1e-3, 0, f);
        }
        EXPECT_NO_FAILURES(f);
        expect_mean(inv_pdf, cyl->surface_area(), fmt::format("{} E[1/pdf]", name));
        const Transform inv = tw.inverse();
        check_sample_moments(
            *cyl, tw.point((p0 + p1) * 0.5),
            [&](const Vec3 &p) { return sqr(inv.point(p).z / 2); }, 1.0 / 3, name, 2);
    }
}

// Proves: the disk's area is pi a b under scale(a, b, c) + rotation + translation (and
// pi |M x X M y| under a shear); samples lie in the disk's plane inside the rim with the
// compute_interaction normal and uv; pdf_a = pdf_position = 1/area; samples are uniform in area:
// mean = center and E[rho^2] = 1/2 in object space.
TEST(AreaSampling, Disk) {
    const Transform scaled = trs({0.3, 0.2, -1}, {1, 2, 2}, 75, {2, 0.5, 3});
    const Disk ds(scaled, false);
    EXPECT_NEAR(ds.surface_area(), Pi * 2 * 0.5, 1e-12);
    const Transform sheared = disk_to_world();
    const Disk dh(sheared, true);
    EXPECT_NEAR(dh.surface_area(),
                Pi * norm(cross(sheared.vector({1, 0, 0}), sheared.vector({0, 1, 0}))), 1e-12);
    for (const Disk *disk : {&ds, &dh}) {
        const Transform &tw = disk == &ds ? scaled : sheared;
        const char *name = disk == &ds ? "scaled disk" : "sheared, flipped disk";
        SCOPED_TRACE(name);
        const Vec3 n = normalize(tw.normal({0, 0, 1})) * (disk == &dh ? -1.0 : 1.0);
        PCG32 rng(18, 118);
        Failures f;
        for (int k = 0; k < 2000; ++k) {
            const PositionSample ps = disk->sample_position(next_vec2(rng));
            const Vec3 q = tw.inverse().point(ps.p);
            f.close("object z", q.z, 0, 1e-12);
            f.check(q.x * q.x + q.y * q.y <= 1 + 1e-12, [] { return "sample outside the rim"; });
            f.close("normal", ps.n, n, 1e-12);
            f.close("pdf_a", ps.pdf_a, 1 / disk->surface_area(), 1e-12);
            f.close("pdf_position", disk->pdf_position(ps.p), 1 / disk->surface_area(), 1e-12);
            check_sample_against_hit(*disk, ps, 1e-3, 1, f);
        }
        EXPECT_NO_FAILURES(f);
        const Transform inv = tw.inverse();
        check_sample_moments(
            *disk, tw.point({0, 0, 0}),
            [&](const Vec3 &p) {
                const Vec3 q = inv.point(p);
                return q.x * q.x + q.y * q.y;
            },
            0.5, name, 3);
    }
}

// Proves: the mesh's area is the sum of its triangles' areas (computed here from the vertices
// transformed in double precision) and 4 a b for a scaled rectangle; samples lie on a triangle
// whose compute_interaction n_g and uv match the sample's; pdf_a = pdf_position = 1/area; and
// the samples are uniform in area over triangles of very different sizes: the mean equals the
// area centroid and E[|p - centroid|^2] the exact area second moment.
TEST(AreaSampling, Mesh) {
    {
        MeshOptions opts;
        opts.to_world = trs({1, 2, 3}, {0, 1, 1}, 30, {2, 0.25, 5});
        const TriangleMesh rect(make_rectangle_mesh(), opts);
        EXPECT_NEAR(rect.surface_area(), 4 * 2 * 0.25, 1e-6);
    }
    const MeshData obj = make_bumpy_mesh();
    MeshOptions opts;
    opts.to_world = MeshToWorld;
    const TriangleMesh mesh(obj, opts);

    // Area, centroid and second moment about the centroid from double-precision vertices:
    // a triangle's E[x x^T] = (sum v_i v_i^T + S S^T) / 12 with S = sum v_i.
    std::vector<Vec3> wv;
    for (const Vec3f &p : obj.positions) wv.push_back(MeshToWorld.point(Vec3(p)));
    Float area = 0;
    Vec3 centroid;
    const size_t nt = obj.triangle_count();
    for (size_t t = 0; t < nt; ++t) {
        const Vec3 &a = wv[obj.indices[3 * t]], &b = wv[obj.indices[3 * t + 1]],
                   &c = wv[obj.indices[3 * t + 2]];
        const Float at = 0.5 * norm(cross(b - a, c - a));
        area += at;
        centroid += (a + b + c) * (at / 3);
    }
    centroid = centroid / area;
    Float second = 0;
    for (size_t t = 0; t < nt; ++t) {
        const Vec3 a = wv[obj.indices[3 * t]] - centroid, b = wv[obj.indices[3 * t + 1]] - centroid,
                   c = wv[obj.indices[3 * t + 2]] - centroid;
        const Float at = 0.5 * norm(cross(b - a, c - a));
        const Vec3 sum = a + b + c;
        second += at * (squared_norm(a) + squared_norm(b) + squared_norm(c) + squared_norm(sum)) / 12;
    }
    second /= area;
    EXPECT_NEAR(mesh.surface_area(), area, 1e-6 * area);

    PCG32 rng(19, 119);
    Failures f;
    const auto &ind = mesh.data().indices;
    for (int k = 0; k < 2000; ++k) {
        const PositionSample ps = mesh.sample_position(next_vec2(rng));
        f.close("pdf_a", ps.pdf_a, 1 / mesh.surface_area(), 1e-15);
        f.close("pdf_position", mesh.pdf_position(ps.p), 1 / mesh.surface_area(), 1e-15);
        // The triangle containing the sample (the most interior one if on an edge).
        uint32_t best = 0;
        Float best_mb = -Infinity;
        Vec2 best_b;
        for (size_t t = 0; t < nt; ++t) {
            const Vec3 p0 = mesh.vertex(ind[3 * t]), p1 = mesh.vertex(ind[3 * t + 1]),
                       p2 = mesh.vertex(ind[3 * t + 2]);
            const Vec3 n = cross(p1 - p0, p2 - p0);
            if (std::abs(dot(ps.p - p0, n)) > 1e-9 * norm(n)) continue;
            const Float inv = 1 / squared_norm(n);
            const Float b1 = dot(cross(ps.p - p0, p2 - p0), n) * inv;
            const Float b2 = dot(cross(p1 - p0, ps.p - p0), n) * inv;
            const Float mb = std::min({b1, b2, 1 - b1 - b2});
            if (mb > best_mb) {
                best_mb = mb;
                best = uint32_t(t);
                best_b = Vec2(b1, b2);
            }
        }
        if (best_mb < -1e-9) {
            f.add(fmt::format("sample {} lies on no triangle", vs(ps.p)));
            continue;
        }
        const SurfaceInteraction si = TriangleEval(mesh, best).at_bary(best_b);
        f.close("sample p", si.p, ps.p, 1e-9);
        f.close("sample normal = compute_interaction n_g", ps.n, si.n_g, 1e-9);
        f.close("sample uv", Vec3(ps.uv.x, ps.uv.y, 0), Vec3(si.uv.x, si.uv.y, 0), 1e-9);
    }
    EXPECT_NO_FAILURES(f);
    check_sample_moments(
        mesh, centroid, [&](const Vec3 &p) { return squared_norm(p - centroid); }, second,
        "bumpy mesh", 4);
}

} // namespace
