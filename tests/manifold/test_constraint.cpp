// Per-vertex constraints and their 2x2 blocks A_i, B_i, C_i against central finite differences
// (MANIFOLD.md Sec. 5 item 2): reflection, refraction with eta = 1.5 from both sides,
// index-matched transmission and pinned-direction endpoints, on a sphere, a cylinder, a smooth
// (interpolated-normal) triangle mesh and a flat rectangle.
//
// Two finite-difference models:
// - "linear": the analytic blocks are exact derivatives of c_i when each vertex moves as
//   p + u dp/du + v dp/dv with the normal n + u dn/du + v dn/dv (second derivatives of p
//   neglected, [Jakob12, App. A]); this holds at any configuration, on or off the manifold, so
//   it checks the algebra (including the frame-rotation terms of B_i) at 1e-6.
// - "surface": on the manifold (c_i = 0) the neglected terms vanish, so re-intersecting the real
//   surface at the displaced point (new position, normal and frame from the shape) must give the
//   same B_i; this checks the shapes' dn/du, dn/dv as the constraint uses them.

#include "manifold_util.h"
#include "speculum/geometry/mesh.h"

using namespace speculum;
using namespace speculum::manifold;
using namespace speculum::manifold::test;

namespace {

enum class Config { Reflection, RefractionOutside, RefractionInside, IndexMatched };

const char *name(Config c) {
    switch (c) {
    case Config::Reflection:
        return "reflection";
    case Config::RefractionOutside:
        return "refraction from outside";
    case Config::RefractionInside:
        return "refraction from inside";
    case Config::IndexMatched:
        return "index-matched";
    }
    return "?";
}

Float max_diff(const Mat2 &a, const Mat2 &b) {
    return (a - b).max_abs();
}

/// Random neighbour of surface vertex v on side `sign` of its geometric normal.
Vec3 neighbour(const ManifoldVertex &v, Float sign, PCG32 &rng) {
    Vec3 d = random_dir(rng);
    if (dot(d, v.n_g) * sign < 0.1)
        d = normalize(d + v.n_g * (sign * (0.1 + std::abs(dot(d, v.n_g)) * 2)));
    return v.p + d * (0.5 + 2.5 * rng.next_double());
}

struct ShapeCase {
    const char *label;
    std::string xml;
    /// Random ray hitting the shape.
    Vec3 centre;
    Float radius;
};

std::vector<ShapeCase> shape_cases() {
    return {
        {"sphere",
         R"(<shape type="sphere"><point name="center" x="0.2" y="-0.1" z="0.3"/><float name="radius" value="0.8"/>)" +
             glass() + "</shape>",
         Vec3(0.2, -0.1, 0.3), 0.8},
        {"cylinder",
         R"(<shape type="cylinder"><point name="p0" x="0" y="0" z="-1"/><point name="p1" x="0" y="0" z="1"/><float name="radius" value="0.6"/>)" +
             glass() + "</shape>",
         Vec3(0, 0, 0), 0.6},
        {"cylinder-flipped",
         R"(<shape type="cylinder"><point name="p0" x="0" y="0" z="-1"/><point name="p1" x="0" y="0" z="1"/><float name="radius" value="0.6"/><boolean name="flipNormals" value="true"/>)" +
             glass() + "</shape>",
         Vec3(0, 0, 0), 0.6},
        {"smooth-mesh",
         R"(<shape type="obj"><string name="filename" value=")" + write_smooth_sphere_obj() +
             "\"/>" + glass() + "</shape>",
         Vec3(0, 0, 0), 1.0},
        {"rectangle",
         R"(<shape type="rectangle"><transform name="toWorld"><rotate x="1" angle="30"/></transform>)" +
             glass() + "</shape>",
         Vec3(0, 0, 0), 0.9},
    };
}

/// A random hit on the shape of the scene.
bool random_hit(const Scene &scene, const ShapeCase &sc, PCG32 &rng, SurfaceInteraction &si) {
    const Vec3 o = sc.centre + random_dir(rng) * 4;
    const Vec3 target = sc.centre + random_dir(rng) * (0.5 * sc.radius * rng.next_double());
    return scene.intersect(Ray(o, normalize(target - o)), si);
}

/// Builds [prev, cur, next] around surface vertex `cur` for a configuration; on-manifold if
/// `on_manifold` (next along the exact specular direction), else random neighbours.
bool build_chain(const ManifoldVertex &cur, Config cfg, bool on_manifold, PCG32 &rng,
                 ManifoldChain &chain) {
    const Float in_sign = cfg == Config::RefractionInside ? -1 : 1;
    const Float out_sign = cfg == Config::Reflection ? in_sign : -in_sign;
    ManifoldVertex c = cur;
    if (cfg == Config::IndexMatched) c.eta = 1;
    const Vec3 prev = neighbour(c, in_sign, rng);
    Vec3 next = neighbour(c, out_sign, rng);
    if (on_manifold) {
        const Vec3 wi = normalize(prev - c.p);
        Vec3 wo;
        if (cfg == Config::Reflection)
            wo = reflect(wi, c.n);
        else if (cfg == Config::IndexMatched)
            wo = -wi;
        else if (!refract(wi, c.n, dot(wi, c.n_g) >= 0 ? c.eta : 1 / c.eta, wo))
            return false;
        // Shading normals may push the specular direction to the wrong geometric side
        if (dot(wi, c.n_g) * in_sign <= 0 || dot(wo, c.n_g) * out_sign <= 0) return false;
        next = c.p + normalize(wo) * (0.5 + 2 * rng.next_double());
    }
    chain = {free_point(prev, rng), c, free_point(next, rng)};
    if (!classify(chain)) return false;
    const VertexType want = cfg == Config::Reflection     ? VertexType::Reflection
                            : cfg == Config::IndexMatched ? VertexType::IndexMatched
                                                          : VertexType::Refraction;
    EXPECT_EQ(chain[1].type, want) << name(cfg);
    return chain[1].type == want;
}

} // namespace

// Proves: A_i, B_i, C_i are the exact derivatives of c_i = (s.h, t.h) under the linear vertex
// model at random (off-manifold) configurations, for every vertex type and shape, including the
// eta inversion from inside and the unnormalised index-matched H.
TEST(ManifoldConstraint, BlocksMatchFiniteDifferencesLinearModel) {
    PCG32 rng(7, 11);
    const Float eps = 1e-5;
    for (const ShapeCase &sc : shape_cases()) {
        auto scene = make_scene(sc.xml);
        for (Config cfg : {Config::Reflection, Config::RefractionOutside, Config::RefractionInside,
                           Config::IndexMatched}) {
            int tested = 0;
            Float worst = 0;
            for (int trial = 0; trial < 400 && tested < 40; ++trial) {
                SurfaceInteraction si;
                if (!random_hit(*scene, sc, rng, si)) continue;
                ManifoldChain chain;
                if (!build_chain(vertex_of(si), cfg, false, rng, chain)) continue;
                BlockRow row;
                ASSERT_TRUE(constraint_blocks(chain, 1, row));
                const Mat2 fa = fd_block(chain, 1, 0, eps, displaced_linear);
                const Mat2 fb = fd_block(chain, 1, 1, eps, displaced_linear);
                const Mat2 fc = fd_block(chain, 1, 2, eps, displaced_linear);
                const Float scale =
                    1 + std::max({row.A.max_abs(), row.B.max_abs(), row.C.max_abs()});
                const Float e =
                    std::max({max_diff(fa, row.A), max_diff(fb, row.B), max_diff(fc, row.C)}) /
                    scale;
                worst = std::max(worst, e);
                EXPECT_LT(e, 1e-6) << sc.label << ", " << name(cfg) << ": A " << max_diff(fa, row.A)
                                   << " B " << max_diff(fb, row.B) << " C " << max_diff(fc, row.C);
                ++tested;
            }
            EXPECT_GE(tested, 20) << sc.label << ", " << name(cfg);
            RecordProperty(std::string(sc.label) + "/" + name(cfg), std::to_string(worst));
            std::printf("[linear FD] %-16s %-24s n=%d worst rel err %.2e\n", sc.label, name(cfg),
                        tested, worst);
        }
    }
}

// Proves: on the manifold, re-intersecting the real curved surface at the displaced vertex
// (true position, shading normal and tangent frame) gives the analytic B_i, i.e. the shapes'
// dn/du, dn/dv enter B_i correctly and the neglected second derivatives of p do not matter
// where c_i = 0. Also checks c_i ~ 0 at the constructed specular configurations.
TEST(ManifoldConstraint, CurvatureBlockMatchesRealSurfaceOnManifold) {
    PCG32 rng(3, 5);
    const Float eps = 1e-5;
    for (const ShapeCase &sc : shape_cases()) {
        auto scene = make_scene(sc.xml);
        uint32_t prim_of[3] = {0, 0, 0};
        // Re-intersection of the surface at the displaced point, along -n_g
        auto displace_surface = [&](ManifoldChain chain, size_t j, Float du, Float dv) {
            ManifoldVertex &v = chain[j];
            if (!v.is_surface()) return displaced_linear(chain, j, du, dv);
            const Vec3 q = v.p + v.dpdu * du + v.dpdv * dv;
            SurfaceInteraction si;
            if (auto *mesh = dynamic_cast<const TriangleMesh *>(v.shape)) {
                // Embree's single-precision barycentrics would swamp the differences: solve
                // for the barycentrics of q in the hit triangle in double precision
                const uint32_t *idx = &mesh->data().indices[3 * size_t(prim_of[j])];
                const Vec3 p0 = mesh->vertex(idx[0]), e1 = mesh->vertex(idx[1]) - p0,
                           e2 = mesh->vertex(idx[2]) - p0, w = q - p0;
                const Float a = dot(e1, e1), b = dot(e1, e2), c = dot(e2, e2);
                const Float r1 = dot(e1, w), r2 = dot(e2, w), det = a * c - b * b;
                PreliminaryHit ph;
                ph.t = 1e-3;
                ph.uv = Vec2((c * r1 - b * r2) / det, (a * r2 - b * r1) / det);
                ph.prim_index = prim_of[j];
                ph.shape_index = 0;
                mesh->compute_interaction(Ray(q + v.n_g * 1e-3, -v.n_g), ph, si);
                si.shape = v.shape;
            } else {
                const bool ok = scene->intersect(Ray(q + v.n_g * 1e-3, -v.n_g), si);
                EXPECT_TRUE(ok && si.shape == v.shape);
            }
            ManifoldVertex nv = vertex_of(si);
            nv.type = v.type;
            nv.eta = v.eta;
            v = nv;
            return chain;
        };
        for (Config cfg : {Config::Reflection, Config::RefractionOutside, Config::RefractionInside,
                           Config::IndexMatched}) {
            int tested = 0;
            Float worst = 0;
            for (int trial = 0; trial < 400 && tested < 30; ++trial) {
                SurfaceInteraction si;
                if (!random_hit(*scene, sc, rng, si)) continue;
                ManifoldChain chain;
                if (!build_chain(vertex_of(si), cfg, true, rng, chain)) continue;
                prim_of[1] = si.prim_index;
                const Vec2 c = constraint_raw(chain, 1);
                EXPECT_LT(std::max(std::abs(c.x), std::abs(c.y)), 1e-12)
                    << sc.label << ", " << name(cfg);
                BlockRow row;
                ASSERT_TRUE(constraint_blocks(chain, 1, row));
                const Mat2 fb = fd_block(chain, 1, 1, eps, displace_surface);
                const Float e = max_diff(fb, row.B) / (1 + row.B.max_abs());
                worst = std::max(worst, e);
                EXPECT_LT(e, 1e-5)
                    << sc.label << ", " << name(cfg) << ": B " << max_diff(fb, row.B);
                ++tested;
            }
            EXPECT_GE(tested, 10) << sc.label << ", " << name(cfg);
            std::printf("[surface FD] %-16s %-24s n=%d worst rel err %.2e\n", sc.label, name(cfg),
                        tested, worst);
        }
    }
}

// Proves: the pinned-direction row (derivatives of unit(x_1 - x_0) projected on x_0's plane
// frame) matches finite differences, and its residual is zero for the fixed direction.
TEST(ManifoldConstraint, PinnedDirectionBlocksMatchFiniteDifferences) {
    PCG32 rng(1, 2);
    const Float eps = 1e-5;
    for (int trial = 0; trial < 50; ++trial) {
        const Vec3 d = random_dir(rng);
        ManifoldChain chain = {
            pinned_direction(Vec3(0.3, -0.2, 0.5), d),
            free_point(Vec3(0.3, -0.2, 0.5) + d * (1 + 3 * rng.next_double()), rng)};
        const Vec2 c0 = constraint_raw(chain, 0);
        EXPECT_LT(std::max(std::abs(c0.x), std::abs(c0.y)), 1e-14);
        // Off the fixed direction as well
        chain[1].p += random_dir(rng) * 0.3;
        BlockRow row;
        ASSERT_TRUE(constraint_blocks(chain, 0, row));
        const Mat2 fb = fd_block(chain, 0, 0, eps, displaced_linear);
        const Mat2 fc = fd_block(chain, 0, 1, eps, displaced_linear);
        EXPECT_LT(max_diff(fb, row.B), 1e-8);
        EXPECT_LT(max_diff(fc, row.C), 1e-8);
        EXPECT_EQ(row.A.max_abs(), 0);
    }
}

// Proves: classification uses the geometric normal; refraction picks eta or 1/eta by the side
// of wi; a pinned position has the row [0 I 0]; an interior movable vertex is reported as unsupported.
TEST(ManifoldConstraint, ClassificationEtaAndEndpointRows) {
    auto scene = make_scene(R"(<shape type="sphere"><float name="radius" value="1"/>)" + glass() +
                            "</shape>");
    // Off the pole (the sphere's dp/du vanishes there)
    const SurfaceInteraction si = hit(*scene, Vec3(0.3, 0.2, 3), Vec3(0, 0, -1));
    ManifoldVertex v = vertex_of(si);
    EXPECT_NEAR(v.eta, 1.5, 1e-12);
    ManifoldChain chain = {pinned_position(v.p + v.n_g), v, movable(v.p - v.n_g, v.n_g)};
    ASSERT_TRUE(classify(chain));
    EXPECT_EQ(chain[1].type, VertexType::Refraction);
    EXPECT_NEAR(relative_eta(chain[1], v.n_g), 1.5, 1e-12);
    EXPECT_NEAR(relative_eta(chain[1], -v.n_g), 1 / 1.5, 1e-12);
    chain[2].p = v.p + normalize(v.n_g + v.dpdu);
    ASSERT_TRUE(classify(chain));
    EXPECT_EQ(chain[1].type, VertexType::Reflection);
    EXPECT_EQ(relative_eta(chain[1], v.n_g), 1);
    // A pole: degenerate parameterisation is refused
    ManifoldVertex pole;
    EXPECT_FALSE(surface_vertex(hit(*scene, Vec3(0, 0, 3), Vec3(0, 0, -1)), pole));
    BlockRow row;
    ASSERT_TRUE(constraint_blocks(chain, 0, row));
    EXPECT_EQ(max_diff(row.B, Mat2::identity()), 0);
    EXPECT_EQ(row.A.max_abs() + row.C.max_abs(), 0);
    // An interior vertex that is neither a surface nor a medium vertex has no row (medium
    // vertices have rows since issue 7: tests/manifold/test_medium_vertex.cpp)
    chain[1].type = VertexType::Movable;
    EXPECT_FALSE(constraint_blocks(chain, 1, row));
}
