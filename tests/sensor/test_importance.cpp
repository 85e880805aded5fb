// Sensor importance (perspective and thin lens): sample_ray and the importance queries agree.
// - Round trip: a ray through film position x lands back on x, and W_e cos / (pdf_pos pdf_dir)
//   equals sample_ray's weight (1).
// - pdf_direction is the density of sample_ray's directions: its integral over a film region
//   (estimated by uniform sphere sampling) equals the region's share of the film, which is the
//   probability that sample_ray's uniform film positions fall there.
// - sample_direct: the chosen lens point sees `ref` through the film position it reports, and
//   value * pdf = W (lens, pdf in solid angle) or W cos_lens / dist^2 (pinhole, discrete).

#include "speculum/core/rng.h"
#include "speculum/core/warp.h"
#include "speculum/scene/loader.h"
#include "speculum/scene/scene.h"

#include <fmt/format.h>
#include <gtest/gtest.h>

using namespace speculum;

namespace {

std::unique_ptr<Scene> camera_scene(bool thin_lens) {
    const std::string lens =
        thin_lens
            ? R"(<float name="apertureRadius" value="0.2"/><float name="focusDistance" value="3"/>)"
            : "";
    return load_scene_string(fmt::format(R"(<scene version="0.6.0">
  <sensor type="{}"><float name="fov" value="50"/>{}
    <transform name="toWorld"><lookat origin="1, 2, -3" target="0, 0.5, 0" up="0, 1, 0"/></transform>
    <film type="hdrfilm"><integer name="width" value="40"/><integer name="height" value="30"/></film>
  </sensor>
  <shape type="sphere"><float name="radius" value="0.1"/></shape>
</scene>)",
                                         thin_lens ? "thinlens" : "perspective", lens),
                             "camera.xml");
}

void round_trip(bool thin_lens) {
    auto scene = camera_scene(thin_lens);
    const Sensor &s = scene->sensor();
    PCG32 rng(3, 1);
    for (int i = 0; i < 1000; ++i) {
        const Vec2 pos(40 * rng.next_double(), 30 * rng.next_double());
        const Vec2 u(rng.next_double(), rng.next_double());
        auto cs = s.sample_ray(pos, u);
        ASSERT_TRUE(cs);
        Vec2 back;
        const Float we = s.eval_importance(cs->ray.o, cs->ray.d, &back);
        ASSERT_GT(we, 0);
        EXPECT_NEAR(back.x, pos.x, 1e-6);
        EXPECT_NEAR(back.y, pos.y, 1e-6);
        const Float c = dot(cs->ray.d, s.forward());
        const Float pd = s.pdf_direction(cs->ray.o, cs->ray.d);
        EXPECT_NEAR(we * c / pd, cs->weight.average(), 1e-6);

        // sample_direct from a point on this ray reproduces the film position.
        const Vec3 ref = cs->ray(2.5);
        auto ds = s.sample_direct(ref, u);
        ASSERT_TRUE(ds);
        EXPECT_NEAR(ds->film_pos.x, pos.x, 1e-5);
        EXPECT_NEAR(ds->film_pos.y, pos.y, 1e-5);
        EXPECT_NEAR(norm(ds->p - cs->ray.o), 0, 1e-6);
        const Float cos_lens = std::abs(dot(ds->d, s.forward()));
        const Float w = s.eval_importance(ds->p, -ds->d) * s.pdf_position(ds->p);
        const Float expected = thin_lens ? w : w * cos_lens / (ds->dist * ds->dist);
        EXPECT_NEAR(ds->value.average() * ds->pdf, expected, 1e-9 * expected + 1e-12);
        EXPECT_EQ(ds->delta, !thin_lens);
    }
}

void direction_density(bool thin_lens) {
    auto scene = camera_scene(thin_lens);
    const Sensor &s = scene->sensor();
    // A fixed lens point: the directions through film region [0, 40) x [0, 15) (upper half)
    // and through the whole film.
    auto cs = s.sample_ray(Vec2(20, 15), Vec2(0.8, 0.3));
    const Vec3 o = cs->ray.o;
    PCG32 rng(9, 1);
    const int n = 400000;
    double sum_all = 0, sum_all2 = 0, sum_part = 0;
    for (int i = 0; i < n; ++i) {
        const Vec3 d = warp::square_to_uniform_sphere(Vec2(rng.next_double(), rng.next_double()));
        const double f = s.pdf_direction(o, d) / warp::square_to_uniform_sphere_pdf();
        Vec2 pos;
        s.eval_importance(o, d, &pos);
        sum_all += f;
        sum_all2 += f * f;
        if (f > 0 && pos.y < 15 && pos.x < 10) sum_part += f;
    }
    const double mean = sum_all / n, se = std::sqrt((sum_all2 / n - mean * mean) / n);
    EXPECT_NEAR(mean, 1.0, 5 * se);
    EXPECT_NEAR(sum_part / n, 0.125, 5 * se);
}

} // namespace

TEST(SensorImportance, PerspectiveRoundTrip) {
    round_trip(false);
}
TEST(SensorImportance, ThinLensRoundTrip) {
    round_trip(true);
}
TEST(SensorImportance, PerspectiveDirectionDensity) {
    direction_density(false);
}
TEST(SensorImportance, ThinLensDirectionDensity) {
    direction_density(true);
}
