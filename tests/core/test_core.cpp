#include "speculum/core/frame.h"
#include "speculum/core/properties.h"
#include "speculum/core/rng.h"
#include "speculum/core/transform.h"
#include "support/chi2.h"

#include <gtest/gtest.h>

#include <vector>

using namespace speculum;

TEST(Transform, InverseAndComposition) {
    const Transform t = Transform::translate({1, 2, 3}) * Transform::rotate({0.3, 1, 0.2}, 37) *
                        Transform::scale({2, 0.5, 3});
    const Vec3 p(0.4, -1.2, 2.5);
    const Vec3 q = t.inverse().point(t.point(p));
    EXPECT_NEAR(q.x, p.x, 1e-12);
    EXPECT_NEAR(q.y, p.y, 1e-12);
    EXPECT_NEAR(q.z, p.z, 1e-12);
    // Applied in document order: scale first, then rotate, then translate.
    const Vec3 s = Transform::translate({1, 0, 0}).point(Transform::scale({2, 2, 2}).point({1, 0, 0}));
    EXPECT_EQ(s, Vec3(3, 0, 0));
}

TEST(Transform, NormalsStayPerpendicular) {
    const Transform t = Transform::scale({1, 4, 0.25}) * Transform::rotate({1, 1, 0}, 30);
    const Vec3 a(1, 0.2, 0.1), b(-0.3, 1, 0.5);
    const Vec3 n = cross(a, b);
    EXPECT_NEAR(dot(t.normal(n), t.vector(a)), 0, 1e-12);
    EXPECT_NEAR(dot(t.normal(n), t.vector(b)), 0, 1e-12);
}

TEST(Transform, LookAtMatchesMitsubaConvention) {
    // Camera at the origin looking at +X with +Z up: local +Z maps to +X, local +Y to +Z,
    // local +X ("left") to up x dir = +Y.
    const Transform t = Transform::look_at({0, 0, 0}, {5, 0, 0}, {0, 0, 1});
    const Vec3 z = t.vector({0, 0, 1}), y = t.vector({0, 1, 0}), x = t.vector({1, 0, 0});
    EXPECT_NEAR(z.x, 1, 1e-12);
    EXPECT_NEAR(y.z, 1, 1e-12);
    EXPECT_NEAR(x.y, 1, 1e-12);
    EXPECT_THROW(Transform::look_at({0, 0, 0}, {0, 0, 1}, {0, 0, 1}), std::invalid_argument);
}

TEST(Transform, RotationIsRightHanded) {
    const Vec3 v = Transform::rotate({0, 0, 1}, 90).vector({1, 0, 0});
    EXPECT_NEAR(v.x, 0, 1e-12);
    EXPECT_NEAR(v.y, 1, 1e-12);
}

TEST(Frame, Orthonormal) {
    PCG32 rng;
    for (int i = 0; i < 1000; ++i) {
        const Float z = 2 * rng.next_double() - 1, phi = 2 * Pi * rng.next_double();
        const Float r = safe_sqrt(1 - z * z);
        const Vec3 n(r * std::cos(phi), r * std::sin(phi), z);
        const Frame f(n);
        EXPECT_NEAR(dot(f.s, f.t), 0, 1e-12);
        EXPECT_NEAR(dot(f.s, f.n), 0, 1e-12);
        EXPECT_NEAR(norm(f.s), 1, 1e-12);
        EXPECT_NEAR(norm(f.t), 1, 1e-12);
        const Vec3 c = cross(f.s, f.t);
        EXPECT_NEAR(dot(c, n), 1, 1e-12);
    }
}

TEST(PCG32, ReferenceSequenceAndAdvance) {
    // Reference values of pcg32_random_r with seed 42, stream 54 (pcg-c's demo output).
    PCG32 rng(54, 42);
    const uint32_t expected[] = {0xa15c02b7, 0x7b47f409, 0xba1d3330, 0x83d2f293, 0xbfa4784b,
                                 0xcbed606e};
    for (uint32_t e : expected) EXPECT_EQ(rng.next_u32(), e);
    PCG32 a(7, 9), b(7, 9);
    for (int i = 0; i < 1000; ++i) a.next_u32();
    b.advance(1000);
    EXPECT_EQ(a, b);
    b.advance(-1000);
    EXPECT_EQ(b, PCG32(7, 9));
}

TEST(PermuteIndex, IsAPermutationForEveryKey) {
    for (uint32_t n : {1u, 2u, 3u, 5u, 8u, 100u, 1000u, 19200u, 65537u}) {
        for (uint64_t key : {0ull, 1ull, 0x9e3779b97f4a7c15ull, 12345ull}) {
            std::vector<char> seen(n, 0);
            for (uint32_t i = 0; i < n; ++i) {
                const uint32_t j = permute_index(i, n, key);
                ASSERT_LT(j, n) << "n " << n << " key " << key << " i " << i;
                ASSERT_FALSE(seen[j]) << "n " << n << " key " << key << " i " << i;
                seen[j] = 1;
            }
        }
    }
    // Two keys give two orders: of 1000 positions about one agrees by chance.
    int same = 0;
    for (uint32_t i = 0; i < 1000; ++i) same += permute_index(i, 1000, 1) == permute_index(i, 1000, 2);
    EXPECT_LT(same, 10);
}

TEST(PermuteIndex, ElementsAreUniformOverKeys) {
    // Over random keys each element of a permutation of n is uniform on 0..n-1 (what makes
    // ERPT's stratified seeds unbiased): Pearson at 1e-3 for elements 0 and 3 of n = 10 and
    // element 5 of n = 7.
    struct Case {
        uint32_t n, i;
    };
    constexpr int draws = 200000;
    for (const Case c : {Case{10, 0}, Case{10, 3}, Case{7, 5}}) {
        PCG32 rng(3, 17 + c.i);
        std::vector<double> counts(c.n, 0);
        for (int k = 0; k < draws; ++k) {
            const uint64_t key = (uint64_t(rng.next_u32()) << 32) | rng.next_u32();
            counts[permute_index(c.i, c.n, key)] += 1;
        }
        const test::PooledChi2 r =
            test::pearson_pooled(counts, std::vector<double>(c.n, double(draws) / c.n));
        EXPECT_GT(test::chi2_survival(r.chi2, r.dof), 1e-3)
            << "n " << c.n << " i " << c.i << ": chi2 " << r.chi2 << " dof " << r.dof;
    }
}

TEST(Properties, TypedAccessAndUnusedTracking) {
    Properties p("diffuse", {"scene.xml", 3, 5});
    p.set_float("alpha", 0.5, {"scene.xml", 4, 9});
    p.set_int("count", 3, {"scene.xml", 5, 9});
    p.set_string("name", "x", {"scene.xml", 6, 9});
    EXPECT_EQ(p.get_float("alpha"), 0.5);
    EXPECT_EQ(p.get_float("count"), 3.0); // integers widen to float
    EXPECT_EQ(p.get_spectrum("alpha", Spectrum(1)), Spectrum(0.5));
    const auto unused = p.unqueried();
    ASSERT_EQ(unused.size(), 1u);
    EXPECT_EQ(unused[0].first, "name");
    EXPECT_EQ(unused[0].second.line, 6);
    try {
        p.get_int("name");
        FAIL() << "expected a type error";
    } catch (const SceneError &e) {
        EXPECT_EQ(e.location().line, 6);
        EXPECT_NE(std::string(e.what()).find("scene.xml:6:9"), std::string::npos);
    }
    EXPECT_THROW(p.set_float("alpha", 1.0), SceneError);
    EXPECT_THROW(p.get_float("missing"), SceneError);
}
