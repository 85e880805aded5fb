// Medium vertices in specular chains (issue 7; MANIFOLD.md Sec. 1.2 "Medium vertex", Sec. 1.8,
// Sec. 5 item 2 "medium vertices (frame derivatives)"): the direction-space constraint
// c_i = (s(wi) . wo, t(wi) . wo) - o_i with Mitsuba's branch frame, its blocks A_i, B_i, C_i
// against central finite differences on chains mixing surface and medium vertices, and walks
// through chains with medium vertices (convergence with the constraints satisfied, forward then
// back returning the original path).

#include "manifold_util.h"
#include "speculum/manifold/geometric.h"

using namespace speculum;
using namespace speculum::manifold;
using namespace speculum::manifold::test;

namespace {

Float norm_inf(const Vec3 &v) {
    return std::max(std::abs(v.x), std::max(std::abs(v.y), std::abs(v.z)));
}

/// Largest |analytic - FD| over every block of every interior row, relative to the largest
/// entry of that block (plus 1, as entries are O(1/distance)).
Float worst_block_error(const ManifoldChain &chain, Float eps, std::string &where) {
    Float worst = 0;
    for (size_t i = 1; i + 1 < chain.size(); ++i) {
        BlockRow row;
        EXPECT_TRUE(constraint_blocks(chain, i, row)) << "row " << i;
        const Mat2 blocks[3] = {row.A, row.B, row.C};
        for (int k = 0; k < 3; ++k) {
            const Mat2 fd = fd_block(chain, i, i - 1 + k, eps, displaced_linear);
            const Float err = (blocks[k] - fd).max_abs() / (1 + fd.max_abs());
            if (err > worst) {
                worst = err;
                where = std::string(to_string(chain[i].type)) + " row " + std::to_string(i) +
                        " block " + "ABC"[k];
            }
        }
    }
    return worst;
}

/// A unit direction whose Mitsuba frame branch is unambiguous (| |w.x| - |w.y| | > margin).
Vec3 clear_dir(PCG32 &rng, Float margin = 0.05) {
    while (true) {
        const Vec3 d = random_dir(rng);
        if (std::abs(std::abs(d.x) - std::abs(d.y)) > margin) return d;
    }
}

/// Rotates unit w by angle theta towards a random perpendicular direction.
Vec3 tilt(const Vec3 &w, Float theta, PCG32 &rng) {
    Vec3 a, b;
    coordinate_system(w, a, b);
    const Float phi = 2 * M_PI * rng.next_double();
    return normalize(w * std::cos(theta) +
                     (a * std::cos(phi) + b * std::sin(phi)) * std::sin(theta));
}

} // namespace

// Proves: medium_frame is Mitsuba's branch construction (explicit values on both branches),
// orthonormal and right-handed with s = t x w, and medium_frame_derivative is its exact
// directional derivative (central differences along the sphere of directions, 1e-7).
TEST(ManifoldMediumVertex, FrameAndFrameDerivative) {
    Vec3 s, t;
    // |w.x| > |w.y|: t = (w.z, 0, -w.x)/|.|
    EXPECT_EQ(medium_frame(Vec3(0.8, 0.6, 0), s, t), 0);
    EXPECT_NEAR(norm_inf(t - Vec3(0, 0, -1)), 0, 1e-15);
    EXPECT_NEAR(norm_inf(s - Vec3(0.6, -0.8, 0)), 0, 1e-15);
    // otherwise t = (0, w.z, -w.y)/|.|
    EXPECT_EQ(medium_frame(Vec3(0, 0, 1), s, t), 1);
    EXPECT_NEAR(norm_inf(t - Vec3(0, 1, 0)), 0, 1e-15);
    EXPECT_NEAR(norm_inf(s - Vec3(1, 0, 0)), 0, 1e-15);

    PCG32 rng(7, 1);
    Float worst_ortho = 0, worst_d = 0;
    for (int k = 0; k < 200; ++k) {
        const Vec3 w = clear_dir(rng);
        medium_frame(w, s, t);
        worst_ortho = std::max({worst_ortho, std::abs(norm(s) - 1), std::abs(norm(t) - 1),
                                std::abs(dot(s, t)), std::abs(dot(s, w)), std::abs(dot(t, w)),
                                norm_inf(cross(s, t) - w)});
        Vec3 a, b;
        coordinate_system(w, a, b);
        const Vec3 dw = a * (2 * rng.next_double() - 1) + b * (2 * rng.next_double() - 1);
        Vec3 ds, dt;
        medium_frame_derivative(w, dw, ds, dt);
        const Float eps = 1e-6;
        Vec3 sp, tp, sm, tm;
        medium_frame(normalize(w + dw * eps), sp, tp);
        medium_frame(normalize(w - dw * eps), sm, tm);
        worst_d = std::max(
            {worst_d, norm_inf(ds - (sp - sm) / (2 * eps)), norm_inf(dt - (tp - tm) / (2 * eps))});
    }
    std::printf("medium frame: orthonormality %.2e, derivative vs FD %.2e\n", worst_ortho, worst_d);
    EXPECT_LT(worst_ortho, 1e-14);
    EXPECT_LT(worst_d, 1e-7);
}

// Proves: the medium vertex's local data follow Mitsuba's `init` (frame of the incident
// direction, dn = frame / d, no normal, not degenerate) and store_offsets records
// m = (s . wo, t . wo, wi . wo), a unit vector, with o = (m_0, m_1) so the constraint is zero,
// and offset_scatter rebuilds wo from m in the frame of wi.
TEST(ManifoldMediumVertex, VertexOffsetsAndScatter) {
    PCG32 rng(11, 1);
    const Vec3 pred(0.3, -0.2, 2.0), p(0.1, 0.05, 0.2);
    ManifoldVertex v;
    ASSERT_TRUE(medium_vertex(p, pred, v));
    const Vec3 wi = normalize(pred - p);
    Vec3 s, t;
    medium_frame(wi, s, t);
    EXPECT_EQ(v.type, VertexType::Medium);
    EXPECT_FALSE(v.degenerate);
    EXPECT_EQ(squared_norm(v.n), 0);
    EXPECT_NEAR(norm_inf(v.dpdu - s) + norm_inf(v.dpdv - t), 0, 1e-15);
    EXPECT_NEAR(norm_inf(v.dndu - s / norm(pred - p)), 0, 1e-15);
    EXPECT_FALSE(medium_vertex(p, p, v));
    ASSERT_TRUE(medium_vertex(p, pred, v));

    const Vec3 wo = tilt(-wi, 0.4, rng);
    ManifoldChain chain = {pinned_position(pred), v, movable(p + wo * 1.5, Vec3(0, 0, 1))};
    store_offsets(chain);
    const ManifoldVertex &m = chain[1];
    EXPECT_NEAR(m.m.x, dot(s, wo), 1e-14);
    EXPECT_NEAR(m.m.y, dot(t, wo), 1e-14);
    EXPECT_NEAR(m.m.z, dot(wi, wo), 1e-14);
    EXPECT_NEAR(norm(m.m), 1, 1e-14);
    EXPECT_NEAR(std::abs(constraint(chain, 1).x) + std::abs(constraint(chain, 1).y), 0, 1e-14);
    Vec3 out;
    EXPECT_EQ(offset_scatter(m, wi, out), ScatterResult::Ok);
    EXPECT_NEAR(norm_inf(out - wo), 0, 1e-14);
    // The scattering angle is preserved rigidly for another incident direction
    const Vec3 wi2 = tilt(wi, 0.05, rng);
    ASSERT_EQ(offset_scatter(m, wi2, out), ScatterResult::Ok);
    EXPECT_NEAR(dot(out, wi2), dot(wo, wi), 1e-14);
    EXPECT_NEAR(norm(out), 1, 1e-14);
    // Moving the endpoint sideways violates the constraint; max_constraint sees it
    chain[2].p += Vec3(0.01, 0, 0);
    EXPECT_GT(max_constraint(chain), 1e-3);
}

// Proves: every block A_i, B_i, C_i of medium rows, and of surface rows next to medium vertices,
// matches central finite differences, on random chains pinned -> sphere (glass, refraction into
// it) -> medium -> sphere (refraction out) -> movable (surface -> medium -> surface), pinned ->
// medium -> medium -> movable (medium -> medium) and pinned -> medium -> mirror sphere -> medium ->
// movable, on and off the manifold. MANIFOLD.md Sec. 5 item 2.
TEST(ManifoldMediumVertex, BlocksAgainstFiniteDifferences) {
    auto scene = make_scene(R"(<shape type="sphere"><float name="radius" value="1"/>)" + glass() +
                            "</shape>");
    PCG32 rng(3, 1);
    const Float eps = 1e-6;
    Float worst[3] = {0, 0, 0};
    std::string where[3];
    int cases[3] = {0, 0, 0};
    for (int k = 0; k < 300; ++k) {
        const int kind = k % 3;
        ManifoldChain chain;
        if (kind == 0) {
            // Surface -> medium -> surface: two sphere hits with a medium point between them
            const Vec3 a = clear_dir(rng), b = clear_dir(rng);
            if (dot(a, b) > 0.9) continue;
            const SurfaceInteraction s1 = hit(*scene, a * 3, -a), s2 = hit(*scene, b * 3, -b);
            ManifoldVertex v1, v2, vm;
            if (!surface_vertex(s1, v1) || !surface_vertex(s2, v2)) continue;
            const Vec3 pm =
                s1.p + (s2.p - s1.p) * (0.2 + 0.6 * rng.next_double()) + random_dir(rng) * 0.2;
            if (norm(pm) > 0.95) continue;
            if (std::abs(std::abs(normalize(s1.p - pm).x) - std::abs(normalize(s1.p - pm).y)) <
                0.02)
                continue;
            ASSERT_TRUE(medium_vertex(pm, s1.p, vm));
            chain = {pinned_position(a * 3 + random_dir(rng) * 0.5), v1, vm, v2,
                     movable(b * 3 + random_dir(rng) * 0.5, clear_dir(rng))};
        } else if (kind == 1) {
            // Medium -> medium in free space
            const Vec3 p0 = random_dir(rng) * 2,
                       p1 = p0 + clear_dir(rng) * (0.5 + rng.next_double());
            const Vec3 p2 = p1 + tilt(normalize(p1 - p0), 0.3 + rng.next_double(), rng) *
                                     (0.5 + rng.next_double());
            const Vec3 p3 = p2 + tilt(normalize(p2 - p1), 0.3 + rng.next_double(), rng) *
                                     (0.5 + rng.next_double());
            ManifoldVertex m1, m2;
            if (!medium_vertex(p1, p0, m1) || !medium_vertex(p2, p1, m2)) continue;
            const Vec3 w1 = normalize(p0 - p1), w2 = normalize(p1 - p2);
            if (std::abs(std::abs(w1.x) - std::abs(w1.y)) < 0.02 ||
                std::abs(std::abs(w2.x) - std::abs(w2.y)) < 0.02)
                continue;
            chain = {free_point(p0, rng), m1, m2, movable(p3, clear_dir(rng))};
        } else {
            // Medium -> mirror (curved) -> medium
            const Vec3 a = clear_dir(rng);
            const SurfaceInteraction s1 = hit(*scene, a * 3, -a);
            ManifoldVertex vs;
            if (!surface_vertex(s1, vs)) continue;
            const Vec3 pm1 =
                s1.p + tilt(s1.n_g, 0.8 * rng.next_double(), rng) * (0.5 + rng.next_double());
            const Vec3 pm2 =
                s1.p + tilt(s1.n_g, 0.8 * rng.next_double(), rng) * (0.5 + rng.next_double());
            const Vec3 p0 = pm1 + clear_dir(rng) * (0.5 + rng.next_double());
            ManifoldVertex m1, m2;
            if (!medium_vertex(pm1, p0, m1) || !medium_vertex(pm2, s1.p, m2)) continue;
            const Vec3 w1 = normalize(p0 - pm1), w2 = normalize(s1.p - pm2);
            if (std::abs(std::abs(w1.x) - std::abs(w1.y)) < 0.02 ||
                std::abs(std::abs(w2.x) - std::abs(w2.y)) < 0.02)
                continue;
            chain = {pinned_position(p0), m1, vs, m2,
                     movable(pm2 + random_dir(rng) * (0.5 + rng.next_double()), clear_dir(rng))};
        }
        ASSERT_TRUE(classify(chain));
        std::string w;
        const Float err = worst_block_error(chain, eps, w);
        ++cases[kind];
        if (err > worst[kind]) {
            worst[kind] = err;
            where[kind] = w;
        }
    }
    const char *names[3] = {"surface-medium-surface", "medium-medium", "medium-mirror-medium"};
    for (int kind = 0; kind < 3; ++kind) {
        std::printf("%s: %d chains, worst relative block error %.2e (%s)\n", names[kind],
                    cases[kind], worst[kind], where[kind].c_str());
        EXPECT_GT(cases[kind], 50) << names[kind];
        EXPECT_LT(worst[kind], 1e-6) << names[kind] << ": " << where[kind];
    }
}

namespace {

/// Glass sphere (radius 1) filled with a medium point: light at `light` -> refraction in ->
/// medium vertex at distance `depth` along the refracted ray -> scattered by `angle` -> refraction
/// out -> plane x = -3. Returns the classified chain with stored offsets.
bool glass_medium_chain(const Scene &scene, const Vec3 &light, const Vec3 &dir, Float depth,
                        Float angle, PCG32 &rng, ManifoldChain &chain) {
    SurfaceInteraction s1, s2;
    if (!intersect_precise(scene, Ray(light, normalize(dir)), s1)) return false;
    const Vec3 wi1 = -normalize(dir);
    Vec3 w1;
    if (!refract(wi1, s1.sh_frame.n, s1.bsdf()->eta(), w1)) return false;
    w1 = normalize(w1);
    const Vec3 pm = s1.p + w1 * depth;
    if (norm(pm) > 0.95) return false;
    const Vec3 w2 = tilt(w1, angle, rng);
    if (!intersect_precise(scene, Ray(pm, w2), s2)) return false;
    Vec3 w3;
    if (!refract(-w2, s2.sh_frame.n, 1 / s2.bsdf()->eta(), w3)) return false;
    w3 = normalize(w3);
    if (!(w3.x < -0.2)) return false;
    const Float tz = (-3 - s2.p.x) / w3.x;
    ManifoldVertex v1, vm, v2;
    if (!surface_vertex(s1, v1) || !surface_vertex(s2, v2) || !medium_vertex(pm, s1.p, vm))
        return false;
    chain = {pinned_position(light), v1, vm, v2, movable(s2.p + w3 * tz, Vec3(1, 0, 0))};
    if (!classify(chain)) return false;
    if (chain[1].type != VertexType::Refraction || chain[3].type != VertexType::Refraction)
        return false;
    store_offsets(chain);
    return true;
}

Float max_position_diff(const ManifoldChain &a, const ManifoldChain &b) {
    Float d = 0;
    for (size_t i = 0; i < a.size(); ++i) d = std::max(d, norm(a[i].p - b[i].p));
    return d;
}

struct WalkResult {
    int tried = 0, forward = 0, back = 0;
    Float worst_constraint = 0, worst_return = 0, worst_distance = 0;
};

/// Walks each chain to a displaced target in its endpoint plane and back to the start.
void walk_there_and_back(ManifoldWalk &walk, const ManifoldChain &start, const Vec3 &offset,
                         WalkResult &r) {
    ++r.tried;
    ManifoldChain c = start;
    const Vec3 n_end = start.back().n, target = start.back().p + offset;
    if (walk.move(c, target, n_end) != WalkStatus::Success) return;
    ++r.forward;
    r.worst_constraint = std::max(r.worst_constraint, max_constraint(c));
    r.worst_distance = std::max(r.worst_distance, norm(c.back().p - target));
    // The medium vertex kept its distance from its predecessor
    for (size_t i = 1; i + 1 < c.size(); ++i)
        if (c[i].type == VertexType::Medium) {
            EXPECT_NEAR(norm(c[i].p - c[i - 1].p), norm(start[i].p - start[i - 1].p),
                        1e-9 * (1 + norm(start[i].p - start[i - 1].p)));
        }
    if (walk.move(c, start.back().p, n_end) != WalkStatus::Success) return;
    ++r.back;
    r.worst_constraint = std::max(r.worst_constraint, max_constraint(c));
    r.worst_return = std::max(r.worst_return, max_position_diff(c, start));
}

/// walk_there_and_back to an endpoint offset by 0.05 in a uniformly random direction of the
/// endpoint plane x = const.
void walk_random_offset(ManifoldWalk &walk, const ManifoldChain &chain, PCG32 &rng, WalkResult &r) {
    const Float phi = 2 * M_PI * rng.next_double();
    walk_there_and_back(walk, chain, Vec3(0, std::cos(phi), std::sin(phi)) * 0.05, r);
}

/// Prints the walks' statistics and checks them: at least 40 chains tried, 90% of them reach
/// their target and 90% of those walk back, constraints below 1e-8 at the end, the endpoint
/// within the walk's tolerance at `end` and the return within 100 times that.
void expect_walks_succeed(const char *what, const WalkResult &r, ManifoldWalk &walk,
                          const Vec3 &end) {
    std::printf("%s: %d chains, %d forward, %d back; worst |c| %.2e, endpoint distance %.2e, "
                "return error %.2e\n%s\n",
                what, r.tried, r.forward, r.back, r.worst_constraint, r.worst_distance,
                r.worst_return, walk.stats().summary().c_str());
    ASSERT_GE(r.tried, 40);
    EXPECT_GE(r.forward, r.tried * 9 / 10);
    EXPECT_GE(r.back, r.forward * 9 / 10);
    EXPECT_LT(r.worst_constraint, 1e-8);
    EXPECT_LT(r.worst_distance, walk.tolerance(end));
    EXPECT_LT(r.worst_return, 100 * walk.tolerance(end));
}

} // namespace

// Proves: the walk moves chains surface -> medium -> surface (a medium point inside a glass
// sphere) to targets in the endpoint plane: it converges, every constraint (the medium one
// with its offset) holds at the end, the medium vertex keeps its distance along the ray, and
// walking back to the original endpoint returns the original path (all vertices).
TEST(ManifoldMediumVertex, WalkSurfaceMediumSurface) {
    auto scene = make_scene(R"(<shape type="sphere"><float name="radius" value="1"/>)" + glass() +
                            "</shape>");
    WalkOptions opt;
    opt.epsilon = 1e-9;
    ManifoldWalk walk(*scene, opt);
    PCG32 rng(5, 1);
    WalkResult r;
    for (int k = 0; k < 200 && r.tried < 60; ++k) {
        const Vec3 light(4, 0.3 * (2 * rng.next_double() - 1), 0.3 * (2 * rng.next_double() - 1));
        const Vec3 aim(0, 0.5 * (2 * rng.next_double() - 1), 0.5 * (2 * rng.next_double() - 1));
        ManifoldChain chain;
        if (!glass_medium_chain(*scene, light, aim - light, 0.3 + 0.8 * rng.next_double(),
                                0.1 + 0.4 * rng.next_double(), rng, chain))
            continue;
        walk_random_offset(walk, chain, rng, r);
    }
    expect_walks_succeed("surface-medium-surface", r, walk, Vec3(-3, 0, 0));
}

// Proves: the same for medium -> medium chains in free space (pinned light, two medium vertices,
// movable endpoint on a plane): convergence, constraints at the end, forward then back.
TEST(ManifoldMediumVertex, WalkMediumMedium) {
    // A far-away shape: the scene needs one, and it sets the walk's length scale
    auto scene = make_scene(R"(<shape type="sphere"><point name="center" x="20" y="20" z="20"/>
        <float name="radius" value="1"/>)" +
                            mirror() + "</shape>");
    WalkOptions opt;
    opt.epsilon = 1e-9;
    ManifoldWalk walk(*scene, opt);
    PCG32 rng(9, 1);
    WalkResult r;
    for (int k = 0; k < 60; ++k) {
        const Vec3 p0(3, 0, 0);
        const Vec3 p1 = p0 + tilt(Vec3(-1, 0, 0), 0.3 * rng.next_double(), rng) * 1.2;
        const Vec3 w1 = normalize(p1 - p0);
        const Vec3 p2 = p1 + tilt(w1, 0.1 + 0.3 * rng.next_double(), rng) * 1.0;
        const Vec3 w2 = normalize(p2 - p1);
        const Vec3 w3 = tilt(w2, 0.1 + 0.3 * rng.next_double(), rng);
        if (!(w3.x < -0.3)) continue;
        const Vec3 end = p2 + w3 * ((-1 - p2.x) / w3.x);
        ManifoldVertex m1, m2;
        ASSERT_TRUE(medium_vertex(p1, p0, m1));
        ASSERT_TRUE(medium_vertex(p2, p1, m2));
        ManifoldChain chain = {pinned_position(p0), m1, m2, movable(end, Vec3(1, 0, 0))};
        store_offsets(chain);
        walk_random_offset(walk, chain, rng, r);
    }
    expect_walks_succeed("medium-medium", r, walk, Vec3(-1, 0, 0));
}

// Proves: a projection that would move a medium vertex's incident direction across the branch
// switch of Mitsuba's frame (|wi.x| = |wi.y|) is rejected and counted, and an occluded segment
// to a medium vertex fails the projection.
TEST(ManifoldMediumVertex, ProjectionRejectsBranchSwitchAndOcclusion) {
    auto scene = make_scene(R"(<shape type="sphere"><point name="center" x="0" y="0" z="0"/>
        <float name="radius" value="0.2"/>)" +
                            mirror() + "</shape>");
    ManifoldWalk walk(*scene);
    // wi = unit(p0 - p1) with |wi.x| just above |wi.y|; the endpoint moves so wi.y grows
    const Vec3 p1(0, 0, 1), p0 = p1 + normalize(Vec3(0.501, 0.5, 0.3)) * 1.0;
    ManifoldVertex m1;
    ASSERT_TRUE(medium_vertex(p1, p0, m1));
    EXPECT_EQ(m1.frame_branch, 0);
    const Vec3 end = p1 + normalize(Vec3(-0.1, 0.2, 1)) * 1.0;
    ManifoldChain chain = {pinned_position(p0), m1, movable(end, Vec3(0, 0, 1))};
    store_offsets(chain);
    std::vector<Mat2> Tp;
    ASSERT_TRUE(compute_tangents(chain, Tp));
    // Find an endpoint displacement that turns wi across the switch
    bool rejected = false;
    for (int k = 0; k < 16 && !rejected; ++k) {
        const Float phi = 2 * M_PI * k / 16;
        const Vec3 d = Vec3(std::cos(phi), std::sin(phi), 0) * 0.2;
        ManifoldChain out;
        const Vec3 p1_pred =
            p1 + m1.map(Tp[1] * Vec2(dot(d, chain[2].dpdu), dot(d, chain[2].dpdv)));
        const Vec3 wi = normalize(p0 - p1_pred);
        const bool crosses = std::abs(wi.x) <= std::abs(wi.y);
        const bool ok = walk.project(chain, Tp, d, out);
        if (crosses) {
            EXPECT_FALSE(ok);
            rejected = true;
        } else {
            EXPECT_TRUE(ok);
        }
    }
    EXPECT_TRUE(rejected);
    EXPECT_GT(walk.stats().proj_frame_branch, 0u);

    // Occluder between the light and the medium vertex
    const Vec3 q0(0, 0, 1), q1(0, 0, -1);
    ManifoldVertex mq;
    ASSERT_TRUE(medium_vertex(q1, q0, mq));
    ManifoldChain occluded = {pinned_position(q0), mq, movable(Vec3(0.5, 0, -2), Vec3(0, 0, 1))};
    store_offsets(occluded);
    ASSERT_TRUE(compute_tangents(occluded, Tp));
    ManifoldChain out;
    const uint64_t misses = walk.stats().proj_miss;
    EXPECT_FALSE(walk.project(occluded, Tp, Vec3(0.01, 0, 0), out));
    EXPECT_EQ(walk.stats().proj_miss, misses + 1);
}

namespace {

/// Traces a chain's vertex sequence from its pinned x_0 in direction d the way the projection
/// does: medium vertices at their original distance from the predecessor, scattered by their
/// stored offsets; surface vertices re-intersected and refracted/reflected about their offsets;
/// the last ray meets the plane (p_end, n_end). False on a failure.
bool trace_chain(const Scene &scene, const ManifoldChain &chain, const Vec3 &d, Vec3 &end) {
    Ray ray(chain[0].p, normalize(d));
    const size_t n = chain.size() - 1;
    for (size_t i = 1; i < n; ++i) {
        const ManifoldVertex &old = chain[i];
        ManifoldVertex v = old;
        if (old.type == VertexType::Medium) {
            v.p = ray(norm(old.p - chain[i - 1].p));
        } else {
            SurfaceInteraction si;
            if (!intersect_precise(scene, ray, si) || !surface_vertex(si, v)) return false;
            v.type = old.type;
            v.eta = old.eta;
            v.m = old.m;
        }
        Vec3 wo;
        if (offset_scatter(v, -ray.d, wo) != ScatterResult::Ok) return false;
        ray = old.type == VertexType::Medium ? Ray(v.p, wo) : Ray(v.p, wo, 1e-7);
    }
    const Float t = dot(chain[n].p - ray.o, chain[n].n) / dot(ray.d, chain[n].n);
    if (!(t > 0)) return false;
    end = ray(t);
    return true;
}

/// domega(x_0) / dA(x_n) by central differences of the traced endpoint over a small square of
/// directions at x_0.
Float fd_G(const Scene &scene, const ManifoldChain &chain, Float eps) {
    const Vec3 d0 = normalize(chain[1].p - chain[0].p);
    Vec3 a, b;
    coordinate_system(d0, a, b);
    Vec3 e[4];
    const Vec3 dirs[4] = {d0 + a * eps, d0 - a * eps, d0 + b * eps, d0 - b * eps};
    for (int k = 0; k < 4; ++k)
        if (!trace_chain(scene, chain, dirs[k], e[k])) return -1;
    // Directions d0 + alpha a + beta b span solid angle ~ d alpha d beta at first order
    const Vec3 du = (e[0] - e[1]) / (2 * eps), dv = (e[2] - e[3]) / (2 * eps);
    return 1 / std::abs(dot(cross(du, dv), chain.back().n));
}

} // namespace

// Proves: generalized_G through chains with medium vertices matches the finite-difference area
// ratio d omega(x_0)/dA(x_n) of chains traced as the projection traces them (medium vertices at
// a fixed distance from their predecessors) [Jakob12, Eq. 9; MANIFOLD.md Sec. 5 item 5], at 1e-6:
// light -> medium -> glass sphere in and out -> plane; light -> medium -> medium -> plane and
// surface -> medium -> surface, where a medium vertex follows a moving vertex and the tangent
// map must include the distance coupling (`compute_tangents`; without it, Mitsuba 0.6's
// tridiagonal model, these two cases are off by up to 3% and 10%).
TEST(ManifoldMediumVertex, GeneralizedGAgainstFiniteDifferences) {
    auto scene = make_scene(R"(<shape type="sphere"><float name="radius" value="1"/>)" + glass() +
                            "</shape>");
    PCG32 rng(21, 1);
    Float worst[2] = {0, 0}, worst_moving = 0;
    int cases[2] = {0, 0}, moving = 0;
    for (int k = 0; k < 200; ++k) {
        const int kind = k % 2;
        ManifoldChain chain;
        const Vec3 light(4, 0.3 * (2 * rng.next_double() - 1), 0.3 * (2 * rng.next_double() - 1));
        if (kind == 0) {
            // light -> medium (outside the sphere) -> T -> T -> plane x = -3
            const Vec3 pm = light + Vec3(-1.5, 0.4 * (2 * rng.next_double() - 1),
                                         0.4 * (2 * rng.next_double() - 1));
            const Vec3 aim(0, 0.5 * (2 * rng.next_double() - 1), 0.5 * (2 * rng.next_double() - 1));
            ManifoldVertex vm;
            ASSERT_TRUE(medium_vertex(pm, light, vm));
            std::vector<SurfaceInteraction> hits;
            Vec3 end;
            if (!trace_specular(*scene, pm, aim - pm, "TT", Vec3(-3, 0, 0), Vec3(1, 0, 0), hits,
                                end))
                continue;
            chain = {pinned_position(light), vm};
            for (const SurfaceInteraction &si : hits) chain.push_back(vertex_of(si));
            chain.push_back(movable(end, Vec3(1, 0, 0)));
        } else {
            // light -> medium -> medium -> plane x = -1
            const Vec3 p1 = light + tilt(Vec3(-1, 0, 0), 0.3 * rng.next_double(), rng) * 1.2;
            const Vec3 p2 = p1 + tilt(normalize(p1 - light), 0.1 + 0.3 * rng.next_double(), rng);
            const Vec3 w3 = tilt(normalize(p2 - p1), 0.1 + 0.3 * rng.next_double(), rng);
            if (!(w3.x < -0.3)) continue;
            ManifoldVertex m1, m2;
            ASSERT_TRUE(medium_vertex(p1, light, m1));
            ASSERT_TRUE(medium_vertex(p2, p1, m2));
            chain = {pinned_position(light), m1, m2,
                     movable(p2 + w3 * ((-1 - p2.x) / w3.x), Vec3(1, 0, 0))};
        }
        ASSERT_TRUE(classify(chain));
        store_offsets(chain);
        const Float g = generalized_G(chain, Vec3(1, 0, 0)), fd = fd_G(*scene, chain, 1e-5);
        if (!(fd > 0)) continue;
        ++cases[kind];
        worst[kind] = std::max(worst[kind], std::abs(g / fd - 1));
    }
    // Surface -> medium -> surface (the medium vertex follows a moving refraction vertex)
    for (int k = 0; k < 100; ++k) {
        const Vec3 light(4, 0.3 * (2 * rng.next_double() - 1), 0.3 * (2 * rng.next_double() - 1));
        const Vec3 aim(0, 0.5 * (2 * rng.next_double() - 1), 0.5 * (2 * rng.next_double() - 1));
        ManifoldChain chain;
        if (!glass_medium_chain(*scene, light, aim - light, 0.3 + 0.8 * rng.next_double(),
                                0.1 + 0.4 * rng.next_double(), rng, chain))
            continue;
        const Float g = generalized_G(chain, Vec3(1, 0, 0)), fd = fd_G(*scene, chain, 1e-5);
        if (!(fd > 0)) continue;
        ++moving;
        worst_moving = std::max(worst_moving, std::abs(g / fd - 1));
    }
    std::printf("G vs FD, worst relative error: light-medium-T-T %d chains %.2e, "
                "light-medium-medium %d chains %.2e, surface-medium-surface %d chains %.2e\n",
                cases[0], worst[0], cases[1], worst[1], moving, worst_moving);
    EXPECT_GT(cases[0], 40);
    EXPECT_LT(worst[0], 1e-6);
    EXPECT_GT(cases[1], 40);
    EXPECT_LT(worst[1], 1e-6);
    EXPECT_GT(moving, 40);
    EXPECT_LT(worst_moving, 1e-6);
}

// Proves: the tangent map of chains with medium vertices (surface -> medium -> surface, and
// light -> medium -> medium) is the derivative of the projection: for an endpoint displacement
// +-eps d, the central difference of every projected vertex equals its first-order displacement
// S_i Tp_i d (plus, for a medium vertex, w_i (w_i . dx_{i-1}) along its incoming ray).
TEST(ManifoldMediumVertex, TangentMapIsTheProjectionDerivative) {
    auto scene = make_scene(R"(<shape type="sphere"><float name="radius" value="1"/>)" + glass() +
                            "</shape>");
    ManifoldWalk walk(*scene);
    PCG32 rng(31, 1);
    Float worst = 0;
    int cases = 0;
    for (int k = 0; k < 200 && cases < 60; ++k) {
        ManifoldChain chain;
        const Vec3 light(4, 0.3 * (2 * rng.next_double() - 1), 0.3 * (2 * rng.next_double() - 1));
        if (k % 2 == 0) {
            const Vec3 aim(0, 0.5 * (2 * rng.next_double() - 1), 0.5 * (2 * rng.next_double() - 1));
            if (!glass_medium_chain(*scene, light, aim - light, 0.3 + 0.8 * rng.next_double(),
                                    0.1 + 0.4 * rng.next_double(), rng, chain))
                continue;
        } else {
            const Vec3 p1 = light + tilt(Vec3(-1, 0, 0), 0.3 * rng.next_double(), rng) * 0.8;
            const Vec3 p2 = p1 + tilt(normalize(p1 - light), 0.1 + 0.3 * rng.next_double(), rng);
            const Vec3 w3 = tilt(normalize(p2 - p1), 0.1 + 0.3 * rng.next_double(), rng);
            if (!(w3.x < -0.3)) continue;
            ManifoldVertex m1, m2;
            ASSERT_TRUE(medium_vertex(p1, light, m1));
            ASSERT_TRUE(medium_vertex(p2, p1, m2));
            // Endpoint plane outside the sphere (x = 1.5), so nothing occludes the chain
            chain = {pinned_position(light), m1, m2,
                     movable(p2 + w3 * ((1.5 - p2.x) / w3.x), Vec3(1, 0, 0))};
            store_offsets(chain);
        }
        std::vector<Mat2> Tp;
        ASSERT_TRUE(compute_tangents(chain, Tp));
        const size_t n = chain.size() - 1;
        const Float eps = 1e-6;
        const Vec3 d = chain[n].dpdu * (2 * rng.next_double() - 1) +
                       chain[n].dpdv * (2 * rng.next_double() - 1);
        ManifoldChain plus, minus;
        if (!walk.project(chain, Tp, d * eps, plus) || !walk.project(chain, Tp, -d * eps, minus))
            continue;
        ++cases;
        const Vec2 duv(dot(d, chain[n].dpdu), dot(d, chain[n].dpdv));
        Vec3 prev(0, 0, 0);
        for (size_t i = 1; i < n; ++i) {
            Vec3 dx = chain[i].map(Tp[i] * duv);
            if (chain[i].type == VertexType::Medium) {
                const Vec3 w = normalize(chain[i - 1].p - chain[i].p);
                dx += w * dot(w, prev);
            }
            const Vec3 fd = (plus[i].p - minus[i].p) / (2 * eps);
            worst = std::max(worst, norm(fd - dx) / (1 + norm(dx)));
            prev = dx;
        }
    }
    std::printf("tangent map vs projection FD: %d chains, worst relative error %.2e\n", cases,
                worst);
    EXPECT_GT(cases, 40);
    EXPECT_LT(worst, 1e-5);
}
