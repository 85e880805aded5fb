#include "speculum/core/frame.h"
#include "speculum/core/properties.h"
#include "speculum/core/rng.h"
#include "speculum/core/transform.h"

#include <gtest/gtest.h>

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
