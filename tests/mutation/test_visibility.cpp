// path_visible between coincident vertices: no edge, so not visible, and no shadow ray with a
// NaN direction (Embree asserts on one). The manifold perturbation met this on
// bench/scenes/glossy-chain (mept, seed 0, 4 spp: the walk collapsed a vertex onto its
// neighbour on the same face of the window's box and the render aborted in rtcOccluded1).

#include "mutation_support.h"

#include "speculum/pathspace/bidir.h"

#include <gtest/gtest.h>

#include <cmath>

using namespace speculum;
using namespace speculum::test;

TEST(Visibility, CoincidentVerticesAreNotVisible) {
    auto scene = load(glass_point_scene());
    // Two hits on the diffuse plane (y = -1), away from the sphere.
    PathVertex a, b;
    ASSERT_TRUE(trace_vertex(*scene, Ray(Vec3(1, 0.5, 0), Vec3(0, -1, 0)), a));
    ASSERT_TRUE(trace_vertex(*scene, Ray(Vec3(1.2, 0.5, 0.1), Vec3(0, -1, 0)), b));
    ASSERT_NEAR(a.p.y, -1, 1e-6);
    // Two points of the same plane see each other along it (sanity: the test can say true).
    EXPECT_TRUE(vertices_visible(*scene, a, b));
    // The same point twice: no edge.
    const PathVertex a2 = a;
    EXPECT_FALSE(vertices_visible(*scene, a, a2));
    EXPECT_FALSE(path_visible(*scene, a, a2));
    // A non-finite position: no edge either.
    PathVertex bad = b;
    bad.p.x = std::nan("");
    EXPECT_FALSE(vertices_visible(*scene, a, bad));
}
