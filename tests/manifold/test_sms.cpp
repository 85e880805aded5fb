// Specular manifold sampling (pathspace/sms.h, manifold/sms.h) [Zeltner20]: the solve finds the
// analytic solution on a planar mirror (reflection point at the fraction h1/(h1+h3), G of the
// unfolded path), a planar refractor (Snell's law, coplanarity) and spheres (mirror: the
// symmetric apex; glass: the radial path from the centre); and the Bernoulli estimate N of 1/p
// is unbiased: on two coplanar mirrors sampled by area only the one holding the solution finds it
// (p = A1 / (A1 + A2) exactly), and the mean of N over K estimates equals the capped geometric
// mean (1 - (1 - p)^M) / p (z-test, K = 4000, two caps).

#include "manifold_util.h"
#include "speculum/manifold/geometric.h"
#include "speculum/manifold/sms.h"
#include "speculum/pathspace/sms.h"

#include <cmath>

using namespace speculum;
using namespace speculum::manifold;
using namespace speculum::manifold::test;

namespace {

std::string rectangle(const std::string &bsdf, Float sx, Float sy, Float tx = 0, Float z = 0) {
    return "<shape type=\"rectangle\"><transform name=\"toWorld\"><scale x=\"" +
           std::to_string(sx) + "\" y=\"" + std::to_string(sy) + "\"/><translate x=\"" +
           std::to_string(tx) + "\" z=\"" + std::to_string(z) + "\"/></transform>" + bsdf +
           "</shape>";
}

std::string sphere(const std::string &bsdf, Float r) {
    return "<shape type=\"sphere\"><float name=\"radius\" value=\"" + std::to_string(r) + "\"/>" +
           bsdf + "</shape>";
}

/// A walk converging to `eps` of the scene scale (planes are exact in double; the sphere's
/// intersection reaches ~1e-8).
WalkOptions precise(Float eps = 1e-10) {
    WalkOptions o;
    o.epsilon = eps;
    return o;
}

} // namespace

// Proves: a planar mirror solve from an arbitrary initial direction converges to the reflection
// point at h1/(h1+h3) of the horizontal way, and G (with the cosine at x) is the unfolded path's
// cos cos / L^2.
TEST(SmsSolve, PlanarMirrorAnalytic) {
    auto scene = make_scene(rectangle(mirror(), 10, 10));
    ManifoldWalk walk(*scene, precise());
    const Float h1 = 1, h3 = 2;
    const SmsStart x{Vec3(0, 0, h1), Vec3(0, 0, 1), 0};
    const Vec3 targets[] = {Vec3(2.5, 0.5, h3), Vec3(-3, 1, h3), Vec3(0.1, -4, h3)};
    for (const Vec3 &yp : targets) {
        const SmsTarget y{yp, Vec3(0, 0, -1)};
        ManifoldChain chain;
        ASSERT_EQ(sms_solve(walk, *scene, x, normalize(Vec3(0.4, -0.2, -1)), y, chain),
                  WalkStatus::Success);
        ASSERT_EQ(chain.size(), 3u);
        EXPECT_EQ(chain[1].type, VertexType::Reflection);
        const Float f = h1 / (h1 + h3);
        EXPECT_NEAR(chain[1].p.x, f * yp.x, 1e-8);
        EXPECT_NEAR(chain[1].p.y, f * yp.y, 1e-8);
        EXPECT_NEAR(chain[1].p.z, 0, 1e-12);
        const Float D2 = yp.x * yp.x + yp.y * yp.y, H = h1 + h3;
        const Float L2 = D2 + H * H;
        EXPECT_NEAR(generalized_G(chain, y.n) * L2 / (H * H / L2), 1, 1e-6);
    }
}

// Proves: a planar refractor (eta 1.5, x below, y above) gives a point on the plane, in the
// vertical plane through x and y, satisfying Snell's law sin_i = 1.5 sin_t to 1e-8 (walks
// converged to 1e-10 of the scene scale).
TEST(SmsSolve, PlanarRefractionSnell) {
    auto scene = make_scene(rectangle(glass(1.5), 10, 10));
    ManifoldWalk walk(*scene, precise());
    const SmsStart x{Vec3(0.2, -0.1, -1), Vec3(0, 0, 1), 0};
    for (const Vec3 &yp : {Vec3(1.5, 0.7, 2), Vec3(-2, 1, 0.5), Vec3(0.2, -0.1, 3)}) {
        const SmsTarget y{yp, Vec3(0, 0, -1)};
        ManifoldChain chain;
        ASSERT_EQ(sms_solve(walk, *scene, x, Vec3(0, 0, 1), y, chain), WalkStatus::Success);
        EXPECT_EQ(chain[1].type, VertexType::Refraction);
        const Vec3 s = chain[1].p;
        EXPECT_NEAR(s.z, 0, 1e-12);
        // Coplanar with the vertical plane through x and y
        const Vec3 hor(yp.x - x.p.x, yp.y - x.p.y, 0);
        EXPECT_NEAR(cross(hor, Vec3(s.x - x.p.x, s.y - x.p.y, 0)).z, 0, 1e-8);
        // Snell: inside (below, eta 1.5) sin_t, outside sin_i
        const Vec3 a = normalize(s - x.p), b = normalize(yp - s);
        const Float sin_in = std::sqrt(a.x * a.x + a.y * a.y);
        const Float sin_out = std::sqrt(b.x * b.x + b.y * b.y);
        EXPECT_NEAR(1.5 * sin_in, sin_out, 1e-8);
    }
}

// Proves: on a mirror sphere with x and y placed symmetrically about the z axis the solution is
// the apex (0, 0, R); on a glass sphere seen from its centre, the radial point R y / |y| (1e-6,
// walks converged to 1e-6 of the scene scale).
TEST(SmsSolve, SphereAnalytic) {
    const Float R = 0.5;
    {
        auto scene = make_scene(sphere(mirror(), R));
        ManifoldWalk walk(*scene, precise(1e-6));
        const SmsStart x{Vec3(-1, 0, 2), Vec3(0, 0, -1), 0};
        const SmsTarget y{Vec3(1, 0, 2), Vec3(0, 0, -1)};
        ManifoldChain chain;
        ASSERT_EQ(sms_solve(walk, *scene, x, normalize(Vec3(1.1, 0.1, -1.6)), y, chain),
                  WalkStatus::Success);
        EXPECT_EQ(chain[1].type, VertexType::Reflection);
        EXPECT_LT(norm(chain[1].p - Vec3(0, 0, R)), 1e-6);
    }
    {
        auto scene = make_scene(sphere(glass(1.5), R));
        ManifoldWalk walk(*scene, precise(1e-6));
        const SmsStart x{Vec3(0, 0, 0), Vec3(), 0};
        const Vec3 yp(0.8, -0.6, 1.5);
        const SmsTarget y{yp, -normalize(yp)};
        ManifoldChain chain;
        ASSERT_EQ(sms_solve(walk, *scene, x, normalize(Vec3(0.3, -0.1, 1)), y, chain),
                  WalkStatus::Success);
        EXPECT_EQ(chain[1].type, VertexType::Refraction);
        EXPECT_LT(norm(chain[1].p - normalize(yp) * R), 1e-6);
    }
}

// Proves: the Bernoulli estimate is unbiased for the capped geometric mean. Two coplanar mirror
// rectangles of areas 4 and 12 (p = 1/4 by area sampling, cone sampling off); the solution lies
// on the first; from the second no walk reaches it (the walk keeps its shape). Mean of N over K
// estimates against (1 - (1 - p)^M) / p at M = 100 (~ 1/p) and M = 3, |z| < 3.89 (two-sided
// 1e-4 Bonferroni over 2). A deliberate off-by-one (N counting only the failed trials) gives
// z -16 (M = 100) and -76 (M = 3).
TEST(SmsEstimator, ReciprocalProbabilityUnbiased) {
    auto scene =
        make_scene(rectangle(mirror(), 1, 1, 0, 0) + rectangle(mirror(), 3, 1, 4, 0) +
                   R"(<shape type="rectangle"><transform name="toWorld"><scale x="0.05" y="0.05"/>
                                 <rotate x="1" angle="180"/><translate x="0.3" y="0.1" z="2"/></transform>
                                 <emitter type="area"><rgb name="radiance" value="1, 1, 1"/></emitter></shape>)");
    const Float p = 4.0 / 16.0;
    const SmsStart x{Vec3(-0.2, 0.3, 1), Vec3(0, 0, 1), 0};
    const SmsTarget y{Vec3(0.3, 0.1, 2), Vec3(0, 0, -1)};
    ManifoldWalk walk(*scene);
    for (const int M : {100, 3}) {
        SmsSettings st;
        st.enabled = true;
        st.cone_fraction = 0;
        st.max_trials = M;
        const SpecularManifoldSampler sms(*scene, st);
        ASSERT_TRUE(sms.active());
        PCG32 rng(7, uint64_t(M));
        ManifoldChain solution;
        while (!sms.sample_solution(rng, walk, x, y, solution)) {
        }
        // The reflection point at 1/3 of the way (h1 = 1, h3 = 2)
        ASSERT_LT(norm(solution[1].p - Vec3(-0.2 + 0.5 / 3, 0.3 - 0.2 / 3, 0)), 1e-6);
        const int K = 4000;
        double sum = 0, sum2 = 0;
        for (int k = 0; k < K; ++k) {
            const double N = sms.reciprocal_probability(rng, walk, x, y, solution);
            sum += N;
            sum2 += N * N;
        }
        const double mean = sum / K, var = (sum2 / K - mean * mean) / (K - 1);
        const double expected = (1 - std::pow(1 - p, M)) / p;
        const double z = (mean - expected) / std::sqrt(var);
        std::printf("M %d: mean N %.4f, expected %.4f, z %.2f\n", M, mean, expected, z);
        EXPECT_LT(std::abs(z), 3.89) << "M " << M;
    }
}
