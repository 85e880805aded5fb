// The manifold walk (MANIFOLD.md Sec. 5 items 4, 6, 7): planar mirror in closed form (reflection
// point, tangent map h1/(h1+h3) I, generalized G of the unfolded path, convergence in one step),
// planar refraction against a 1-D Snell solve, a pinned-direction light, and walks through a
// smooth glass sphere (convergence with |c_i| ~ 0, forward-then-back reversibility, refraction
// chains never accepting reflection solutions).

#include "manifold_util.h"
#include "speculum/manifold/geometric.h"
#include "speculum/manifold/walk.h"

using namespace speculum;
using namespace speculum::manifold;
using namespace speculum::manifold::test;

namespace {

std::string big_rectangle(const std::string &bsdf, Float z = 0) {
    return R"(<shape type="rectangle"><transform name="toWorld"><scale x="10" y="10"/><translate z=")" +
           std::to_string(z) + "\"/></transform>" + bsdf + "</shape>";
}

/// Types of the interior vertices after re-classifying the chain from its positions.
std::vector<VertexType> reclassified(ManifoldChain chain) {
    EXPECT_TRUE(classify(chain));
    std::vector<VertexType> t;
    for (size_t i = 1; i + 1 < chain.size(); ++i) t.push_back(chain[i].type);
    return t;
}

} // namespace

// Proves: for a planar mirror, with x1 at height h1 and the endpoint plane at height h3, the walk
// reaches the target in one iteration (the predictor is exact), the reflection point lies at the
// fraction h1/(h1+h3) of the horizontal way, dx2/dx3 = h1/(h1+h3) I, and
// G = |cos||cos| / (D^2 + (h1+h3)^2) with the cosines of the unfolded path.
TEST(ManifoldWalk, PlanarMirrorAnalytic) {
    auto scene = make_scene(big_rectangle(mirror()));
    const Float h1 = 1, h3 = 2;
    const Vec3 x1(0, 0, h1), up(0, 0, 1);
    std::vector<SurfaceInteraction> hits;
    Vec3 end;
    ASSERT_TRUE(
        trace_specular(*scene, x1, Vec3(0.3, 0.1, -h1), "R", Vec3(0, 0, h3), up, hits, end));
    ManifoldChain chain;
    ASSERT_TRUE(make_chain(pinned_position(x1, -up), hits, end, up, chain));
    ASSERT_EQ(chain[1].type, VertexType::Reflection);

    ManifoldWalk walk(*scene);
    const Vec3 targets[] = {Vec3(2.5, 0.5, h3), Vec3(-3, 1, h3), Vec3(0.1, -4, h3)};
    for (const Vec3 &target : targets) {
        ASSERT_EQ(walk.move(chain, target, up), WalkStatus::Success);
        EXPECT_LE(walk.last_iterations(), 1);
        EXPECT_LT(norm(chain[2].p - target), 1e-10);
        // Reflection point
        const Float f = h1 / (h1 + h3);
        EXPECT_NEAR(chain[1].p.x, f * target.x, 1e-10);
        EXPECT_NEAR(chain[1].p.y, f * target.y, 1e-10);
        EXPECT_NEAR(chain[1].p.z, 0, 1e-12);
        // Tangent map (endpoint frame (1,0,0), (0,1,0); mirror frame the same)
        std::vector<Mat2> Tp;
        ASSERT_TRUE(compute_tangents(chain, Tp));
        const Mat2 T1 = Tp[1];
        const Vec3 du = chain[1].map(T1 * Vec2(1, 0)), dv = chain[1].map(T1 * Vec2(0, 1));
        const Vec3 eu = chain[2].dpdu, ev = chain[2].dpdv;
        EXPECT_LT(norm(du - eu * f), 1e-12);
        EXPECT_LT(norm(dv - ev * f), 1e-12);
        EXPECT_EQ(Tp[0].max_abs(), 0);
        // Generalized G of the unfolded path
        const Float D2 = target.x * target.x + target.y * target.y;
        const Float L2 = D2 + sqr(h1 + h3), cos_u = (h1 + h3) / std::sqrt(L2);
        EXPECT_NEAR(generalized_G(chain, up) / (cos_u * cos_u / L2), 1, 1e-10);
        EXPECT_LT(max_constraint(chain), 1e-12);
    }
    EXPECT_EQ(walk.stats().successes, 3u);
}

// Proves: through a planar glass interface (eta 1.5) the walk converges to the refraction point
// of a 1-D Snell solve (bisection), from above and from below the interface.
TEST(ManifoldWalk, PlanarRefractionMatchesSnellSolve) {
    auto scene = make_scene(big_rectangle(glass()));
    ManifoldWalk walk(*scene);
    for (Float side : {1.0, -1.0}) {
        const Float h1 = 1.2, h3 = 0.7, eta = side > 0 ? 1.5 : 1 / 1.5;
        const Vec3 x1(0, 0, side * h1), n_end(0, 0, side);
        std::vector<SurfaceInteraction> hits;
        Vec3 end;
        ASSERT_TRUE(trace_specular(*scene, x1, Vec3(0.2, 0, -side * h1), "T",
                                   Vec3(0, 0, -side * h3), n_end, hits, end));
        ManifoldChain chain;
        ASSERT_TRUE(make_chain(pinned_position(x1), hits, end, n_end, chain));
        ASSERT_EQ(chain[1].type, VertexType::Refraction);
        for (Float D : {0.5, 1.5, 3.0}) {
            // Snell: sin1 = eta sin3 along the x axis
            auto residual = [&](Float a) {
                return a / std::hypot(a, h1) - eta * (D - a) / std::hypot(D - a, h3);
            };
            Float lo = 0, hi = D;
            for (int it = 0; it < 200; ++it) {
                const Float mid = 0.5 * (lo + hi);
                (residual(mid) > 0 ? hi : lo) = mid;
            }
            const Float a = 0.5 * (lo + hi);
            const Vec3 target(D, 0, -side * h3);
            ASSERT_EQ(walk.move(chain, target, n_end), WalkStatus::Success) << "D=" << D;
            EXPECT_NEAR(chain[1].p.x, a, 1e-6) << "side " << side << " D=" << D;
            EXPECT_NEAR(chain[1].p.y, 0, 1e-9);
            EXPECT_LT(max_constraint(chain), 1e-10);
            std::printf("[planar refraction] side %+g D=%.1f: x2=%.9f snell=%.9f, %d iterations\n",
                        side, D, chain[1].p.x, a, walk.last_iterations());
        }
    }
}

// Proves: with a pinned-direction start (directional light) and a planar mirror, the walk
// slides x0 in its plane so that x2 = target - t r (r the mirrored fixed direction) and the
// direction x0 -> x1 stays the fixed one; G is the area ratio of the map at x0 (here 1: a
// planar mirror maps parallel beams rigidly... projected onto the endpoint plane).
TEST(ManifoldWalk, PinnedDirectionMirror) {
    auto scene = make_scene(big_rectangle(mirror()));
    const Vec3 d = normalize(Vec3(0.2, -0.1, -1)), up(0, 0, 1);
    const Vec3 p0(0, 0, 5);
    std::vector<SurfaceInteraction> hits;
    Vec3 end;
    ASSERT_TRUE(trace_specular(*scene, p0, d, "R", Vec3(0, 0, 2), up, hits, end));
    ManifoldChain chain;
    ASSERT_TRUE(make_chain(pinned_direction(p0, d), hits, end, up, chain));
    ManifoldWalk walk(*scene);
    const Vec3 target(1.0, 0.3, 2);
    ASSERT_EQ(walk.move(chain, target, up), WalkStatus::Success);
    EXPECT_LE(walk.last_iterations(), 2);
    const Vec3 r(d.x, d.y, -d.z);
    const Vec3 x2 = target - r * (2 / r.z);
    EXPECT_LT(norm(chain[1].p - x2), 1e-9);
    EXPECT_LT(norm(normalize(chain[1].p - chain[0].p) - d), 1e-12);
    // The beam cross-section dA_perp(x0) maps to dA(x3) = dA_perp / |cos theta_3|
    EXPECT_NEAR(generalized_G(chain, up), std::abs(r.z), 1e-10);
}

namespace {

struct SphereSetup {
    std::unique_ptr<Scene> scene;
    ManifoldChain chain;
    Vec3 n_end{0, 0, 1};
};

/// Point x1 above a smooth glass sphere (r = 1), two refractions, endpoint plane z = -1.3 (well
/// before the focus at z ~ -3, so the map from x_2 to the endpoint does not fold).
SphereSetup glass_sphere_setup() {
    SphereSetup s;
    s.scene = make_scene(R"(<shape type="sphere"><float name="radius" value="1"/>)" + glass() +
                         "</shape>");
    const Vec3 x1(0.2, 0.1, 3);
    std::vector<SurfaceInteraction> hits;
    Vec3 end;
    EXPECT_TRUE(trace_specular(*s.scene, x1, Vec3(0.1, 0.25, 0) - x1, "TT", Vec3(0, 0, -1.3),
                               s.n_end, hits, end));
    EXPECT_TRUE(make_chain(pinned_position(x1), hits, end, s.n_end, s.chain));
    return s;
}

} // namespace

// Proves (Sec. 5 item 6): walks through a glass sphere to random nearby targets converge to the
// target within epsilon * scale with all constraints ~ 0; walking back to the original endpoint
// returns the original chain; the non-reversible fraction is reported and small. Item 7: no
// accepted chain ever changes a refraction into a reflection (re-classification of the final
// positions), also for far targets where many walks fail.
TEST(ManifoldWalk, GlassSphereConvergesAndIsReversible) {
    SphereSetup s = glass_sphere_setup();
    ASSERT_EQ(s.chain.size(), 4u);
    const std::vector<VertexType> types = reclassified(s.chain);
    ASSERT_EQ(types, std::vector<VertexType>(2, VertexType::Refraction));
    ManifoldWalk walk(*s.scene);
    const Float tol = walk.tolerance(s.chain.back().p);
    PCG32 rng(99, 4);
    const int N = 600;
    int forward_ok = 0, back_ok = 0, non_reversible = 0, near_ok = 0, near_non_reversible = 0;
    Float worst_c = 0, worst_back = 0;
    std::vector<SurfaceInteraction> hits;
    Vec3 target;
    Float worst_sol = 0;
    for (int k = 0; k < N; ++k) {
        // Targets: endpoints of rays aimed within radius 0.5 of the sphere's centre line, where
        // the map from x_2 to the endpoint does not fold (it folds at ~0.7), so the solution of
        // the central branch is known: the traced chain itself. "Near": aimed within 0.3.
        const Float r = 0.5 * std::sqrt(rng.next_double()), phi = 2 * Pi * rng.next_double();
        const bool near = r < 0.3;
        ASSERT_TRUE(trace_specular(*s.scene, s.chain[0].p,
                                   Vec3(r * std::cos(phi), r * std::sin(phi), 0) - s.chain[0].p,
                                   "TT", s.chain.back().p, s.n_end, hits, target));
        ManifoldChain c = s.chain;
        if (walk.move(c, target, s.n_end) != WalkStatus::Success) continue;
        ++forward_ok;
        near_ok += near;
        EXPECT_LT(norm(c.back().p - target), tol);
        for (size_t i = 0; i < hits.size(); ++i)
            worst_sol = std::max(worst_sol, norm(c[i + 1].p - hits[i].p));
        worst_c = std::max(worst_c, max_constraint(c));
        EXPECT_EQ(reclassified(c), types);
        // Back to the original endpoint
        bool reversed = walk.move(c, s.chain.back().p, s.n_end) == WalkStatus::Success;
        Float dev = 0;
        for (size_t i = 0; reversed && i < c.size(); ++i)
            dev = std::max(dev, norm(c[i].p - s.chain[i].p));
        reversed = reversed && dev < 100 * tol;
        if (reversed) {
            ++back_ok;
            worst_back = std::max(worst_back, dev);
        } else {
            ++non_reversible;
            near_non_reversible += near;
        }
    }
    EXPECT_LT(worst_c, 1e-9);
    EXPECT_LT(worst_sol, 100 * tol);
    EXPECT_GT(forward_ok, N * 9 / 10);
    // Non-reversible: the way back lands on another root (the outer branch beyond the fold)
    const Float frac = Float(non_reversible) / std::max(1, forward_ok);
    const Float near_frac = Float(near_non_reversible) / std::max(1, near_ok);
    EXPECT_LT(near_frac, 0.01);
    EXPECT_LT(frac, 0.1);
    std::printf("[glass sphere] non-reversible: near targets %d/%d = %.4f, all %d/%d = %.4f\n",
                near_non_reversible, near_ok, near_frac, non_reversible, forward_ok, frac);
    const WalkStats &st = walk.stats();
    std::printf("[glass sphere] tol %.1e, forward %d/%d, back %d, non-reversible fraction %.4f, "
                "worst |c| %.2e, "
                "worst |x - traced solution| %.2e, worst back deviation (reversed) %.2e, mean "
                "iterations %.2f, steps accepted %llu, too far %llu, "
                "proj fail: miss %llu wrong shape %llu TIR %llu type %llu plane %llu\n",
                tol, forward_ok, N, back_ok, frac, worst_c, worst_sol, worst_back,
                st.mean_iterations(), (unsigned long long)st.steps_accepted,
                (unsigned long long)st.steps_too_far, (unsigned long long)st.proj_miss,
                (unsigned long long)st.proj_wrong_shape, (unsigned long long)st.proj_tir,
                (unsigned long long)st.proj_type_changed, (unsigned long long)st.proj_plane);

    // Far targets: many walks fail, but none accepts a changed vertex type
    ManifoldWalk far(*s.scene);
    int far_ok = 0;
    for (int k = 0; k < 300; ++k) {
        const Float r = 4 * rng.next_double(), phi = 2 * Pi * rng.next_double();
        const Vec3 target = s.chain.back().p + Vec3(r * std::cos(phi), r * std::sin(phi), 0);
        ManifoldChain c = s.chain;
        const WalkStatus status = far.move(c, target, s.n_end);
        // Whatever the outcome, the chain left behind is an accepted iterate of the same type
        EXPECT_EQ(reclassified(c), types);
        if (status == WalkStatus::Success) ++far_ok;
    }
    const WalkStats &fs = far.stats();
    EXPECT_LT(far_ok, 300);
    std::printf(
        "[glass sphere, far targets] success %d/300; failures: max-iter %llu non-manifold %llu; "
        "proj fail: miss %llu wrong shape %llu TIR %llu type %llu plane %llu\n",
        far_ok, (unsigned long long)fs.max_iterations, (unsigned long long)fs.non_manifold,
        (unsigned long long)fs.proj_miss, (unsigned long long)fs.proj_wrong_shape,
        (unsigned long long)fs.proj_tir, (unsigned long long)fs.proj_type_changed,
        (unsigned long long)fs.proj_plane);
}

// Proves (item 7): the projection refuses a refraction vertex whose re-traced direction is a
// reflection, and a reflection vertex that would transmit: on a mirror, a chain classified as
// refraction cannot be projected at all.
TEST(ManifoldWalk, ProjectionRejectsTypeChange) {
    auto scene = make_scene(big_rectangle(glass()));
    const Vec3 x1(0, 0, 1), up(0, 0, 1);
    std::vector<SurfaceInteraction> hits;
    Vec3 end;
    // A reflection chain on the glass plane (Fresnel reflection): reflection stays reflection
    ASSERT_TRUE(trace_specular(*scene, x1, Vec3(0.3, 0, -1), "R", Vec3(0, 0, 2), up, hits, end));
    ManifoldChain chain;
    ASSERT_TRUE(make_chain(pinned_position(x1), hits, end, up, chain));
    ASSERT_EQ(chain[1].type, VertexType::Reflection);
    ManifoldWalk walk(*scene);
    ASSERT_EQ(walk.move(chain, Vec3(1, 0.5, 2), up), WalkStatus::Success);
    EXPECT_EQ(reclassified(chain), std::vector<VertexType>{VertexType::Reflection});
    // Force the type to refraction: the re-traced ray goes below the plane, never to z = 2
    chain[1].type = VertexType::Refraction;
    ManifoldChain out;
    std::vector<Mat2> Tp(3, Mat2::identity());
    Tp[0] = Mat2();
    EXPECT_FALSE(walk.project(chain, Tp, Vec3(0.01, 0, 0), out));
    EXPECT_GT(walk.stats().proj_plane + walk.stats().proj_type_changed, 0u);
}

// Proves: walks report failure causes: an unsupported chain (interior movable vertex), a target already
// reached (zero iterations), the iteration cap, and a stall (step size below min_beta).
TEST(ManifoldWalk, StatusAndStatistics) {
    SphereSetup s = glass_sphere_setup();
    ManifoldWalk walk(*s.scene);
    ManifoldChain c = s.chain;
    EXPECT_EQ(walk.move(c, s.chain.back().p, s.n_end), WalkStatus::Success);
    EXPECT_EQ(walk.last_iterations(), 0);
    c[1].type = VertexType::Movable; // not an interior type (medium vertices are supported)
    EXPECT_EQ(walk.move(c, s.chain.back().p, s.n_end), WalkStatus::Unsupported);
    // A target off the endpoint plane can never be reached
    c = s.chain;
    WalkOptions o;
    o.max_iterations = 5;
    ManifoldWalk capped(*s.scene, o);
    EXPECT_EQ(capped.move(c, s.chain.back().p + Vec3(0, 0, 0.5), s.n_end),
              WalkStatus::MaxIterations);
    EXPECT_EQ(capped.last_iterations(), 5);
    EXPECT_EQ(walk.stats().walks, 2u);
    EXPECT_EQ(walk.stats().unsupported, 1u);
    EXPECT_EQ(capped.stats().max_iterations, 1u);
    EXPECT_EQ(capped.stats().stalled, 0u);
    // The same walk with a step-size floor stalls before the cap: counted apart.
    WalkOptions so;
    so.max_iterations = 100;
    so.min_beta = 0.3;
    ManifoldWalk stalling(*s.scene, so);
    c = s.chain;
    // Far out in the endpoint plane: every long step leaves the sphere, so beta only halves.
    const Vec3 side = normalize(cross(s.n_end, std::abs(s.n_end.x) < 0.9 ? Vec3(1, 0, 0)
                                                                          : Vec3(0, 1, 0)));
    EXPECT_EQ(stalling.move(c, s.chain.back().p + side * 50.0, s.n_end),
              WalkStatus::MaxIterations);
    EXPECT_LT(stalling.last_iterations(), 100);
    EXPECT_EQ(stalling.stats().stalled, 1u);
    EXPECT_EQ(stalling.stats().max_iterations, 0u);
    EXPECT_NE(stalling.stats().summary().find("stalled 1"), std::string::npos);
    WalkStats sum = walk.stats();
    sum.merge(capped.stats());
    EXPECT_EQ(sum.walks, 3u);
    EXPECT_EQ(sum.successes, 1u);
    EXPECT_NE(sum.summary().find("walks 3, success 33.33%"), std::string::npos) << sum.summary();
}

// Proves: the tangent map is the first-order map of the projection: projecting the chain for an
// endpoint displacement delta lands within O(delta^2) of the displaced endpoint (the error
// ratio for delta and delta/2 is ~4), through the curved glass sphere.
TEST(ManifoldWalk, TangentMapIsFirstOrderOfProjection) {
    SphereSetup s = glass_sphere_setup();
    ManifoldWalk walk(*s.scene);
    ManifoldChain chain = s.chain;
    chain.back() = movable(chain.back().p, s.n_end);
    std::vector<Mat2> Tp;
    ASSERT_TRUE(compute_tangents(chain, Tp));
    for (const Vec3 &dir :
         {chain.back().dpdu, chain.back().dpdv, normalize(chain.back().dpdu + chain.back().dpdv)}) {
        Float err[2];
        for (int k = 0; k < 2; ++k) {
            const Vec3 d = dir * (k == 0 ? 1e-3 : 5e-4);
            ManifoldChain out;
            ASSERT_TRUE(walk.project(chain, Tp, d, out));
            err[k] = norm(out.back().p - (chain.back().p + d));
        }
        std::printf("[first order] err(1e-3) = %.3e, err(5e-4) = %.3e, ratio %.2f\n", err[0],
                    err[1], err[0] / err[1]);
        EXPECT_LT(err[0], 1e-3 * 1e-1);
        EXPECT_NEAR(err[0] / err[1], 4, 0.5);
    }
}

// Proves (item 7): when targets demand total internal reflection (a source inside a glass
// sphere, exiting downwards) or push smooth-shading-normal refractions to the reflection side
// of the geometric normal (low-poly glass sphere with interpolated normals), the projection
// rejects those steps and no walk ever accepts a chain whose re-classified types differ from
// the original refraction types.
TEST(ManifoldWalk, RefractionChainsNeverAcceptReflectionSolutions) {
    PCG32 rng(12, 34);
    struct Case {
        const char *label;
        std::string xml;
        Vec3 x1, aim;
        std::string types;
        Float plane_z;
    };
    const Case cases[] = {
        {"inside analytic sphere",
         R"(<shape type="sphere"><float name="radius" value="1"/>)" + glass() + "</shape>",
         Vec3(0.6, 0.05, 0.2), Vec3(0, 0.1, -1), "T", -1.5},
        {"outside smooth mesh sphere",
         R"(<shape type="obj"><string name="filename" value=")" + write_smooth_sphere_obj(6, 12) +
             "\"/>" + glass() + "</shape>",
         Vec3(0.2, 0.1, 3), Vec3(0.1, 0.25, 0), "TT", -1.3},
    };
    uint64_t rejected_tir = 0, rejected_type = 0;
    for (const Case &cs : cases) {
        auto scene = make_scene(cs.xml);
        std::vector<SurfaceInteraction> hits;
        Vec3 end;
        const Vec3 n_end(0, 0, 1);
        ASSERT_TRUE(trace_specular(*scene, cs.x1, cs.aim - cs.x1, cs.types, Vec3(0, 0, cs.plane_z),
                                   n_end, hits, end))
            << cs.label;
        ManifoldChain chain;
        ASSERT_TRUE(make_chain(pinned_position(cs.x1), hits, end, n_end, chain));
        const std::vector<VertexType> types = reclassified(chain);
        for (VertexType t : types) ASSERT_EQ(t, VertexType::Refraction);
        ManifoldWalk walk(*scene);
        int ok = 0;
        for (int k = 0; k < 300; ++k) {
            const Float r = 5 * rng.next_double(), phi = 2 * Pi * rng.next_double();
            ManifoldChain c = chain;
            const WalkStatus st =
                walk.move(c, end + Vec3(r * std::cos(phi), r * std::sin(phi), 0), n_end);
            ok += st == WalkStatus::Success;
            EXPECT_EQ(reclassified(c), types) << cs.label;
            if (st == WalkStatus::Success) {
                EXPECT_LT(max_constraint(c), 1e-9) << cs.label;
            }
        }
        const WalkStats &s = walk.stats();
        std::printf(
            "[item 7] %s: %d/300 succeed; rejected steps: TIR %llu, type changed %llu, miss %llu, "
            "wrong shape %llu, too far %llu\n",
            cs.label, ok, (unsigned long long)s.proj_tir, (unsigned long long)s.proj_type_changed,
            (unsigned long long)s.proj_miss, (unsigned long long)s.proj_wrong_shape,
            (unsigned long long)s.steps_too_far);
        rejected_tir += s.proj_tir;
        rejected_type += s.proj_type_changed;
    }
    // The mechanisms were exercised (the smooth mesh produces both)
    EXPECT_GT(rejected_tir, 0u);
    EXPECT_GT(rejected_type, 0u);
}

// Proves: walks along longer chains (two glass spheres in a row: 4 refractions; glass sphere then
// a tilted planar mirror: T T R; a pinned-direction beam through a glass sphere) reach targets
// whose solutions are known (endpoints of traced rays from nearby start directions) and land on
// those solutions, with all constraints ~ 0.
TEST(ManifoldWalk, LongerChainsReachTracedSolutions) {
    struct Case {
        const char *label;
        std::string xml;
        Vec3 x1, aim;
        std::string types;
        Vec3 plane_p, plane_n;
        Float spread;
        bool pinned_dir;
    };
    const std::string sphere =
        R"(<shape type="sphere"><float name="radius" value="1"/>)" + glass() + "</shape>";
    const Case cases[] = {
        {"two glass spheres (TTTT)",
         sphere +
             R"(<shape type="sphere"><point name="center" x="0" y="0" z="-4"/><float name="radius" value="1"/>)" +
             glass() + "</shape>",
         Vec3(0.1, 0.05, 4), Vec3(0.05, 0.1, 0), "TTTT", Vec3(0, 0, -6), Vec3(0, 0, 1), 0.08,
         false},
        {"glass sphere + tilted mirror (TTR)",
         sphere +
             R"(<shape type="rectangle"><transform name="toWorld"><scale x="3" y="3"/><rotate y="1" angle="30"/><translate z="-2.5"/></transform>)" +
             mirror() + "</shape>",
         Vec3(0.2, 0.1, 3), Vec3(0.1, 0.15, 0), "TTR", Vec3(3, 0, 0), Vec3(-1, 0, 0), 0.3, false},
        {"pinned direction through glass sphere (TT)", sphere, Vec3(0.1, 0.2, 3), Vec3(0, 0, -1),
         "TT", Vec3(0, 0, -1.2), Vec3(0, 0, 1), 0.3, true},
    };
    PCG32 rng(77, 1);
    for (const Case &cs : cases) {
        auto scene = make_scene(cs.xml);
        std::vector<SurfaceInteraction> hits;
        Vec3 end;
        const Vec3 d0 = cs.pinned_dir ? cs.aim : cs.aim - cs.x1;
        ASSERT_TRUE(trace_specular(*scene, cs.x1, d0, cs.types, cs.plane_p, cs.plane_n, hits, end))
            << cs.label;
        ManifoldChain chain;
        ASSERT_TRUE(make_chain(cs.pinned_dir ? pinned_direction(cs.x1, normalize(d0))
                                             : pinned_position(cs.x1),
                               hits, end, cs.plane_n, chain));
        ManifoldWalk walk(*scene);
        const int N = 200;
        int ok = 0, traced = 0;
        Float worst_sol = 0, worst_c = 0;
        for (int k = 0; k < N; ++k) {
            // A nearby traced path gives a target with a known solution
            const Float r = cs.spread * std::sqrt(rng.next_double()),
                        phi = 2 * Pi * rng.next_double();
            Vec3 s, t;
            coordinate_system(normalize(d0), s, t);
            const Vec3 off = (s * std::cos(phi) + t * std::sin(phi)) * r;
            std::vector<SurfaceInteraction> th;
            Vec3 target;
            const bool hit_ok = cs.pinned_dir
                                    ? trace_specular(*scene, cs.x1 + off, d0, cs.types, cs.plane_p,
                                                     cs.plane_n, th, target)
                                    : trace_specular(*scene, cs.x1, normalize(cs.aim + off - cs.x1),
                                                     cs.types, cs.plane_p, cs.plane_n, th, target);
            if (!hit_ok) continue;
            ++traced;
            ManifoldChain c = chain;
            if (walk.move(c, target, cs.plane_n) != WalkStatus::Success) continue;
            ++ok;
            EXPECT_LT(norm(c.back().p - target), walk.tolerance(target));
            for (size_t i = 0; i < th.size(); ++i)
                worst_sol = std::max(worst_sol, norm(c[i + 1].p - th[i].p));
            worst_c = std::max(worst_c, max_constraint(c));
        }
        std::printf("[longer chains] %-44s %d/%d traced targets reached, worst |x - traced| %.2e, "
                    "worst |c| %.2e, "
                    "mean iterations %.2f\n",
                    cs.label, ok, traced, worst_sol, worst_c, walk.stats().mean_iterations());
        EXPECT_GT(traced, N * 9 / 10) << cs.label;
        EXPECT_GE(ok, traced * 95 / 100) << cs.label;
        EXPECT_LT(worst_c, 1e-9) << cs.label;
        EXPECT_LT(worst_sol, 1e-3) << cs.label;
    }
}

// Proves: offset manifolds (glossy vertices treated as specular, Sec. 1.7): a chain traced about
// tilted microfacet normals stores those normals as offsets; walks keep every vertex's local half
// vector equal to its stored offset (the path slides along the offset manifold), so c_i - o_i
// stays ~ 0, and the offsets are never resampled.
TEST(ManifoldWalk, OffsetManifoldKeepsHalfVectors) {
    auto scene = make_scene(R"(<shape type="sphere"><float name="radius" value="1"/>)" + glass() +
                            "</shape>");
    const Vec3 x1(0.2, 0.1, 3), n_end(0, 0, 1);
    const Vec3 m_local[2] = {normalize(Vec3(0.06, -0.03, 1)), normalize(Vec3(-0.02, 0.05, 1))};
    // Trace about the tilted normals
    std::vector<SurfaceInteraction> hits;
    Ray ray(x1, normalize(Vec3(0.1, 0.25, 0) - x1));
    for (int k = 0; k < 2; ++k) {
        SurfaceInteraction si;
        ASSERT_TRUE(intersect_precise(*scene, ray, si));
        const Frame f = Frame::from_normal_and_tangent(si.sh_frame.n, si.dpdu);
        Vec3 m = f.to_world(m_local[k]), wo;
        const Vec3 wi = -ray.d;
        ASSERT_TRUE(refract(wi, m, dot(wi, si.n_g) >= 0 ? 1.5 : 1 / 1.5, wo));
        hits.push_back(si);
        ray = Ray(si.p, normalize(wo), 1e-6);
    }
    const Float t = (-1.3 - ray.o.z) / ray.d.z;
    ManifoldChain chain;
    ASSERT_TRUE(make_chain(pinned_position(x1), hits, ray.o + ray.d * t, n_end, chain));
    for (int k = 0; k < 2; ++k) {
        chain[k + 1].degenerate = false;
        EXPECT_LT(norm(chain[k + 1].m - m_local[k]), 1e-12);
        EXPECT_GT(std::max(std::abs(chain[k + 1].o.x), std::abs(chain[k + 1].o.y)), 0.01);
    }
    ManifoldWalk walk(*scene);
    PCG32 rng(5, 5);
    int ok = 0;
    Float worst_c = 0, worst_m = 0;
    for (int k = 0; k < 100; ++k) {
        const Float r = 0.05 * std::sqrt(rng.next_double()), phi = 2 * Pi * rng.next_double();
        ManifoldChain c = chain;
        if (walk.move(c, chain.back().p + Vec3(r * std::cos(phi), r * std::sin(phi), 0), n_end) !=
            WalkStatus::Success)
            continue;
        ++ok;
        worst_c = std::max(worst_c, max_constraint(c));
        for (int j = 1; j <= 2; ++j) {
            const Frame f = Frame::from_normal_and_tangent(c[j].n, c[j].dpdu);
            Vec3 h = f.to_local(half_vector(c, j));
            if (h.z < 0) h = -h;
            worst_m = std::max(worst_m, norm(h - chain[j].m));
            EXPECT_EQ(c[j].m, chain[j].m);
        }
    }
    std::printf("[offset manifold] %d/100 walks, worst |c - o| %.2e, worst |h_local - m| %.2e\n",
                ok, worst_c, worst_m);
    EXPECT_GE(ok, 95);
    EXPECT_LT(worst_c, 1e-9);
    EXPECT_LT(worst_m, 1e-9);
}

// Proves: WalkOptions::min_beta stops a stalled walk (a target beyond the sphere's silhouette:
// steps keep missing the sphere and beta keeps halving) early, with the MaxIterations status,
// and leaves a walk that needs no small steps unchanged (same iterations, same endpoint).
TEST(ManifoldWalk, MinBetaStopsStalledWalks) {
    SphereSetup s = glass_sphere_setup();
    WalkOptions early;
    early.min_beta = 0.05;
    ManifoldWalk plain(*s.scene), stopping(*s.scene, early);
    const Vec3 far = s.chain.back().p + Vec3(6, 0, 0);
    ManifoldChain a = s.chain, b = s.chain;
    EXPECT_EQ(plain.move(a, far, s.n_end), WalkStatus::MaxIterations);
    EXPECT_EQ(plain.last_iterations(), 20);
    EXPECT_EQ(stopping.move(b, far, s.n_end), WalkStatus::MaxIterations);
    EXPECT_LT(stopping.last_iterations(), 20);
    EXPECT_GE(stopping.last_iterations(), 5); // at least the halvings 1 -> 1/32
    // A short, well-conditioned walk never halves beta below 1/32
    const Vec3 near = s.chain.back().p + Vec3(0.01, -0.005, 0);
    a = s.chain;
    b = s.chain;
    ASSERT_EQ(plain.move(a, near, s.n_end), WalkStatus::Success);
    const int it = plain.last_iterations();
    ASSERT_EQ(stopping.move(b, near, s.n_end), WalkStatus::Success);
    EXPECT_EQ(stopping.last_iterations(), it);
    EXPECT_EQ(norm(a.back().p - b.back().p), 0);
}
