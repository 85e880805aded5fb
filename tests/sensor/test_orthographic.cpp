// Mitsuba 0.6's orthographic sensor (sensor/orthographic.h):
// - the film mapping: a quad at a known world position lands on the pixels Mitsuba's
//   cameraToSample predicts (film [-1, 1] x [-1/aspect, 1/aspect] in camera space scaled by
//   toWorld, +X to the left of the image, +Y up), rendered from XML with the path tracer;
// - the queries: sample_ray / film_position round trip, the camera axis as the only direction
//   (pdf_direction and eval_importance 1 there, 0 elsewhere), no sample_direct;
// - the film-area density: the share of sample_ray origins inside a world-space square equals
//   its area times pdf_position (a binomial z-test), and 1 / pdf_position is the film's area;
// - bad parameters are SceneErrors naming the parameter, file and line.

#include "speculum/core/error.h"
#include "speculum/core/rng.h"
#include "speculum/image/image.h"
#include "speculum/integrator/integrator.h"
#include "speculum/scene/loader.h"
#include "speculum/scene/scene.h"
#include "speculum/sensor/orthographic.h"

#include <fmt/format.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>

using namespace speculum;

namespace {

constexpr int W = 40, H = 20; // aspect 2: camera-space film [-1, 1] x [-0.5, 0.5]

/// An orthographic camera at z = -5 looking along +Z with toWorld = lookat * scale(2): the
/// film covers world x in [-2, 2], y in [-1, 1]. `quads`: extra shapes.
std::string ortho_xml(const std::string &quads, const std::string &sensor_extra = "",
                      const std::string &transform = R"(<scale x="2" y="2"/>
      <lookat origin="0, 0, -5" target="0, 0, 0" up="0, 1, 0"/>)") {
    return fmt::format(R"(<scene version="0.6.0">
  <integrator type="path"><integer name="maxDepth" value="2"/></integrator>
  <sensor type="orthographic">{}
    <transform name="toWorld">{}</transform>
    <sampler type="independent"><integer name="sampleCount" value="4"/></sampler>
    <film type="hdrfilm"><integer name="width" value="{}"/><integer name="height" value="{}"/>
      <rfilter type="box"/></film>
  </sensor>{}
</scene>)",
                       sensor_extra, transform, W, H, quads);
}

/// An emitting square of half-size `r` centred at (x, y, 0), facing the camera (-Z).
std::string emitter_quad(double x, double y, double r, const char *rgb) {
    return fmt::format(R"(
  <shape type="rectangle"><transform name="toWorld"><scale x="{2}" y="{2}"/><rotate y="1" angle="180"/>
      <translate x="{0}" y="{1}"/></transform>
    <emitter type="area"><rgb name="radiance" value="{3}"/></emitter></shape>)",
                       x, y, r, rgb);
}

} // namespace

// Mitsuba's cameraToSample (without a crop) predicts where a world point (x, y) lands:
// camera-space (x, y) / 2 (toWorld scales by 2), sx = (1 - x_c) / 2, sy = (1 - aspect y_c) / 2.
// Each pixel's expected value is the emitter's radiance times the share of the pixel the
// predicted film rectangle covers. The quad at (1.5, 0.5) lands at film x, y in [3.5, 6.5]
// (top left: +X is the image's left, +Y its top); the one at (-1.05, -0.55) at x in
// [29.5, 31.5], y in [14.5, 16.5]. Fully covered and empty pixels are exact; partly covered ones
// are binomial, tested at 5 standard errors.
TEST(Orthographic, FilmMappingFollowsMitsuba) {
    struct Quad {
        double x, y, r, L;
        const char *rgb;
    };
    const Quad quads[] = {{1.5, 0.5, 0.15, 2, "1, 2, 3"}, {-1.05, -0.55, 0.1, 4, "4, 4, 4"}};
    std::string shapes;
    for (const Quad &q : quads) shapes += emitter_quad(q.x, q.y, q.r, q.rgb);
    const int spp = 256;
    const auto scene = load_scene_string(ortho_xml(shapes), "ortho_film.xml");
    RenderOptions o;
    o.spp = spp;
    o.seed = 7;
    o.progress = false;
    const RenderResult r = scene->integrator()->render(*scene, o);
    ASSERT_EQ(r.image.width(), W);
    ASSERT_EQ(r.image.height(), H);
    auto film_x = [](double wx) { return (1 - wx / 2) / 2 * W; };
    auto film_y = [](double wy) { return (1 - 2 * (wy / 2)) / 2 * H; };
    auto overlap = [](double a0, double a1, double b0, double b1) {
        return std::max(0.0, std::min(a1, b1) - std::max(a0, b0));
    };
    int covered = 0;
    for (int y = 0; y < H; ++y)
        for (int x = 0; x < W; ++x) {
            double expected = 0, var = 0;
            for (const Quad &q : quads) {
                const double x0 = film_x(q.x + q.r), x1 = film_x(q.x - q.r);
                const double y0 = film_y(q.y + q.r), y1 = film_y(q.y - q.r);
                const double c = overlap(x, x + 1, x0, x1) * overlap(y, y + 1, y0, y1);
                expected += c * q.L;
                var += c * (1 - c) / spp * q.L * q.L;
            }
            covered += expected > 0;
            const double v = r.image.rgb(x, y).average();
            if (var == 0)
                EXPECT_NEAR(v, expected, 1e-6 * (1 + expected)) << "pixel (" << x << ", " << y << ")";
            else
                EXPECT_NEAR(v, expected, 5 * std::sqrt(var)) << "pixel (" << x << ", " << y << ")";
        }
    EXPECT_EQ(covered, 16 + 9);
    // The colour of a fully covered pixel is the first quad's radiance.
    const Spectrum c = r.image.rgb(4, 5);
    EXPECT_NEAR(c[0], 1, 1e-6);
    EXPECT_NEAR(c[2], 3, 1e-6);
}

TEST(Orthographic, QueriesAndRoundTrip) {
    const auto scene = load_scene_string(ortho_xml(emitter_quad(0, 0, 0.1, "1, 1, 1"),
                                                   R"(<float name="nearClip" value="0.5"/>
    <float name="farClip" value="20"/>)"),
                                         "ortho_queries.xml");
    const Sensor &s = scene->sensor();
    ASSERT_TRUE(s.delta_direction());
    EXPECT_FALSE(s.is_pinhole());
    EXPECT_NEAR(norm(s.forward() - Vec3(0, 0, 1)), 0, 1e-12);
    // Film world area 4 x 2 = 8.
    EXPECT_NEAR(s.pdf_position(Vec3(0, 0, -5)), 1.0 / 8, 1e-12);
    const auto *ortho = dynamic_cast<const OrthographicCamera *>(&s);
    ASSERT_NE(ortho, nullptr);
    Vec2 pos;
    ASSERT_TRUE(ortho->film_position(Vec3(1.5, 0.5, 3), pos)); // any depth
    EXPECT_NEAR(pos.x, 5, 1e-9);
    EXPECT_NEAR(pos.y, 5, 1e-9);
    EXPECT_FALSE(ortho->film_position(Vec3(2.1, 0, 0), pos));
    EXPECT_FALSE(ortho->film_position(Vec3(0, -1.1, 0), pos));

    PCG32 rng(5, 2);
    for (int i = 0; i < 1000; ++i) {
        const Vec2 p(W * rng.next_double(), H * rng.next_double());
        auto cs = s.sample_ray(p, Vec2(rng.next_double(), rng.next_double()));
        ASSERT_TRUE(cs);
        EXPECT_NEAR(cs->ray.o.z, -5, 1e-9);
        EXPECT_NEAR(cs->ray.o.x, 2 * (1 - 2 * p.x / W), 1e-9);
        EXPECT_NEAR(cs->ray.o.y, 2 * (1 - 2 * p.y / H) / 2, 1e-9);
        EXPECT_NEAR(norm(cs->ray.d - s.forward()), 0, 1e-12);
        EXPECT_EQ(cs->ray.tmin, 0.5);
        EXPECT_EQ(cs->ray.tmax, 20);
        EXPECT_EQ(cs->weight.average(), 1);
        Vec2 back;
        EXPECT_EQ(s.eval_importance(cs->ray.o, cs->ray.d, &back), 1);
        EXPECT_NEAR(back.x, p.x, 1e-9);
        EXPECT_NEAR(back.y, p.y, 1e-9);
        EXPECT_EQ(s.pdf_direction(cs->ray.o, cs->ray.d), 1);
        // Any other direction has no importance and no density (a Dirac direction).
        const Vec3 off = normalize(cs->ray.d + Vec3(1e-3, 0, 0));
        EXPECT_EQ(s.eval_importance(cs->ray.o, off), 0);
        EXPECT_EQ(s.pdf_direction(cs->ray.o, off), 0);
        // No connection reaches it.
        EXPECT_FALSE(s.sample_direct(cs->ray(3), Vec2(0.5, 0.5)));
    }
}

// sample_ray's origins are uniform on the film with area density pdf_position: the share in the
// world square [0.3, 1.3] x [-0.2, 0.8] (area 1) is pdf_position (1/8 here). N = 200000 draws:
// the binomial z-test at 5 sigma.
TEST(Orthographic, FilmAreaDensity) {
    const auto scene = load_scene_string(ortho_xml(emitter_quad(0, 0, 0.1, "1, 1, 1")),
                                         "ortho_density.xml");
    const Sensor &s = scene->sensor();
    PCG32 rng(11, 3);
    const int n = 200000;
    int inside = 0;
    for (int i = 0; i < n; ++i) {
        auto cs = s.sample_ray(Vec2(W * rng.next_double(), H * rng.next_double()), Vec2(0, 0));
        const Vec3 o = cs->ray.o;
        inside += o.x >= 0.3 && o.x < 1.3 && o.y >= -0.2 && o.y < 0.8;
    }
    const double p = s.pdf_position(Vec3()) * 1.0;
    const double share = double(inside) / n, se = std::sqrt(p * (1 - p) / n);
    EXPECT_NEAR(share, p, 5 * se) << "pdf_position " << p;
    // And the density integrates to one over the film's world area (4 x 2).
    EXPECT_NEAR(s.pdf_position(Vec3()) * 8, 1, 1e-12);
}

TEST(Orthographic, BadParametersAreSceneErrors) {
    auto expect_error = [](const std::string &xml, const std::string &what) {
        try {
            load_scene_string(xml, "ortho_bad.xml");
            ADD_FAILURE() << "no error for " << what;
        } catch (const SceneError &e) {
            const std::string msg = e.what();
            EXPECT_NE(msg.find(what), std::string::npos) << msg;
            EXPECT_NE(msg.find("ortho_bad.xml:"), std::string::npos) << msg;
        }
    };
    const std::string quad = emitter_quad(0, 0, 0.1, "1, 1, 1");
    expect_error(ortho_xml(quad, R"(<float name="nearClip" value="-1"/>)"), "nearClip");
    expect_error(ortho_xml(quad, R"(<float name="nearClip" value="2"/><float name="farClip" value="1"/>)"),
                 "farClip");
    expect_error(ortho_xml(quad, R"(<float name="fov" value="45"/>)"), "fov");
    expect_error(ortho_xml(quad, "", R"(<scale x="0" y="1"/>)"), "zero scale"); // the loader's check
    // A shear that tilts the viewing axis against the film.
    expect_error(ortho_xml(quad, "", R"(<matrix value="1 0 0.5 0  0 1 0 0  0 0 1 0  0 0 0 1"/>)"),
                 "perpendicular");
}
