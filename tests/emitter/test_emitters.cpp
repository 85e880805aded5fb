// Emitters: chi-square tests of every direction sampler (next-event samples of constant and
// envmap, light-tracing rays of spot, constant and envmap) against the densities the emitters
// report; weights and values consistent with eval; the envmap's orientation (Mitsuba 0.6's
// lat-long convention); spot falloff; directional rays; the 2D distribution; furnaces under
// constant and envmap emitters through the path tracer; XML parameter names and bad input; the
// teapot scene loading without fallbacks.

#include "speculum/core/distribution2d.h"
#include "speculum/core/error.h"
#include "speculum/core/transform.h"
#include "speculum/core/warp.h"
#include "speculum/emitter/constant.h"
#include "speculum/emitter/directional.h"
#include "speculum/emitter/envmap.h"
#include "speculum/emitter/spot.h"
#include "speculum/image/image.h"
#include "speculum/integrator/integrator.h"
#include "speculum/scene/loader.h"
#include "support/chi2.h"
#include "support/paths.h"

#include <fmt/format.h>
#include <gtest/gtest.h>

#include <fstream>

using namespace speculum;
using namespace speculum::test;

namespace {

constexpr int kChi2Samples = 200000;

Chi2Options chi2_options(int test_count = 1) {
    Chi2Options o;
    o.samples = kChi2Samples;
    o.res_x = 16;
    o.res_y = 32;
    // The densities tested here are discontinuous along curves of the (cos theta, phi) grid
    // (cone edges, pixel edges of a rotated map): integrate the cells finely.
    o.integration_res = 96;
    o.test_count = test_count;
    return o;
}

/// A scene with one emitter (given as XML) and a small sphere, so that the bounds are
/// [-1, 1]^3 around (0, 0.5, 0).
std::unique_ptr<Scene> scene_with(const std::string &emitter_xml,
                                  const std::string &name = "em.xml") {
    const std::string xml = R"(<scene version="0.6.0">
  <sensor type="perspective"><float name="fov" value="45"/></sensor>
  <shape type="sphere"><point name="center" x="0" y="0.5" z="0"/><float name="radius" value="1"/></shape>
  )" + emitter_xml + "\n</scene>";
    return load_scene_string(xml, name);
}

void expect_error(const std::string &emitter_xml, std::initializer_list<std::string> parts) {
    try {
        scene_with(emitter_xml, "bad.xml");
        FAIL() << "expected a SceneError for " << emitter_xml;
    } catch (const SceneError &e) {
        for (auto &p : parts)
            EXPECT_NE(std::string(e.what()).find(p), std::string::npos)
                << "message '" << e.what() << "' lacks '" << p << "'";
    }
}

/// A 32x16 lat-long image: a smooth background and one small bright region.
Image synthetic_envmap() {
    Image img(32, 16, 3);
    for (int y = 0; y < 16; ++y)
        for (int x = 0; x < 32; ++x)
            img.set_rgb(x, y, Spectrum(0.2 + 0.3 * x / 32.0, 0.1 + 0.05 * y, 0.3));
    for (int y = 4; y < 6; ++y)
        for (int x = 20; x < 23; ++x) img.set_rgb(x, y, Spectrum(40, 30, 20));
    return img;
}

std::string write_temp_image(const Image &img, const std::string &name) {
    const auto dir = temp_dir("emitter-" + name);
    const std::string path = (dir / (name + ".exr")).string();
    write_image(img, path);
    return path;
}

std::string envmap_xml(const std::string &file, const std::string &extra = {}) {
    return fmt::format(R"(<emitter type="envmap"><string name="filename" value="{}"/>{}</emitter>)",
                       file, extra);
}

/// Chi-square of `sample_direct` directions from `ref` against `pdf_environment`, and the
/// value of every sample against eval_environment / pdf.
void check_environment_direct(const Emitter &e, const Vec3 &ref, int test_count) {
    int checked = 0;
    auto sample = [&](PCG32 &rng) -> std::optional<DirectionSample> {
        auto ds = e.sample_direct(ref, Vec2(rng.next_double(), rng.next_double()));
        if (!ds) return std::nullopt;
        if (checked < 2000) {
            ++checked;
            EXPECT_TRUE(std::isinf(ds->dist));
            EXPECT_FALSE(ds->delta);
            const Float pdf = e.pdf_environment(ref, ds->d);
            EXPECT_NEAR(ds->pdf_w, pdf, 1e-6 * pdf);
            const Spectrum L = e.eval_environment(ds->d);
            const Spectrum got = ds->value * ds->pdf_w;
            EXPECT_NEAR(got.r, L.r, 1e-5 * (1 + L.r));
            EXPECT_NEAR(got.g, L.g, 1e-5 * (1 + L.g));
        }
        return DirectionSample{ds->d};
    };
    auto pdf = [&](const Vec3 &d) { return e.pdf_environment(ref, d); };
    const Chi2Result r = chi2_directions(sample, pdf, {}, chi2_options(test_count));
    EXPECT_TRUE(r.passed) << r.message;
}

/// Chi-square of light-tracing ray directions against `pdf_dir_of`, and the weights.
void check_ray_directions(const Emitter &e, const std::function<double(const Vec3 &)> &pdf_dir_of,
                          const std::function<Spectrum(const EmitterRaySample &)> &le_cos,
                          int test_count) {
    int checked = 0;
    auto sample = [&](PCG32 &rng) -> std::optional<DirectionSample> {
        auto rs = e.sample_ray(Vec2(rng.next_double(), rng.next_double()),
                               Vec2(rng.next_double(), rng.next_double()));
        if (!rs) return std::nullopt;
        if (checked < 2000) {
            ++checked;
            EXPECT_NEAR(norm(rs->d), 1, 1e-9);
            // weight == Le cos / (pdf_a pdf_dir)
            const Spectrum want = le_cos(*rs) / (rs->pdf_a * rs->pdf_dir);
            EXPECT_NEAR(rs->weight.r, want.r, 1e-6 * (1 + want.r));
            EXPECT_NEAR(rs->weight.b, want.b, 1e-6 * (1 + want.b));
        }
        return DirectionSample{rs->d};
    };
    const Chi2Result r = chi2_directions(sample, pdf_dir_of, {}, chi2_options(test_count));
    EXPECT_TRUE(r.passed) << r.message;
}

} // namespace

// --- Distribution2D ----------------------------------------------------------------------------

TEST(Distribution2D, SamplesMatchPdf) {
    const int nu = 6, nv = 4;
    std::vector<Float> w(nu * nv);
    for (int v = 0; v < nv; ++v)
        for (int u = 0; u < nu; ++u)
            w[v * nu + u] = (u == 2 || v == 1) ? 0 : 1 + u * v + (u + 3 * v) % 5;
    const Distribution2D d(w, nu, nv);
    // The density integrates to one: sum over cells of pdf * cell area.
    double total = 0;
    for (int v = 0; v < nv; ++v)
        for (int u = 0; u < nu; ++u)
            total += d.pdf(Vec2((u + 0.5) / nu, (v + 0.5) / nv)) / (nu * nv);
    EXPECT_NEAR(total, 1, 1e-12);
    auto sample = [&](PCG32 &rng) -> std::optional<Vec2> {
        const auto s = d.sample(Vec2(rng.next_double(), rng.next_double()));
        EXPECT_NEAR(s.pdf, d.pdf(s.p), 1e-12);
        EXPECT_GT(s.pdf, 0); // zero cells are never returned
        return s.p;
    };
    Chi2Options o = chi2_options(2);
    o.res_x = 12;
    o.res_y = 8;
    const Chi2Result good = chi2_square(
        sample, [&](const Vec2 &p) { return d.pdf(p); }, o);
    EXPECT_TRUE(good.passed) << good.message;
    // A wrong density (uniform) must be rejected: the test can fail.
    const Chi2Result bad = chi2_square(
        sample, [](const Vec2 &) { return 1.0; }, o);
    EXPECT_FALSE(bad.passed) << bad.message;
}

TEST(Distribution2D, EmptyDistributionSamplesNothing) {
    const Distribution2D d(std::vector<Float>(12, 0.0), 4, 3);
    EXPECT_FALSE(d.valid());
    EXPECT_EQ(d.sample(Vec2(0.3, 0.4)).pdf, 0);
    EXPECT_EQ(d.pdf(Vec2(0.3, 0.4)), 0);
}

// --- constant ----------------------------------------------------------------------------------

TEST(Constant, DirectSamplingAndRays) {
    auto scene = scene_with(R"(<emitter type="constant"><rgb name="radiance" value="1, 2, 3"/>
        <float name="samplingWeight" value="2"/></emitter>)");
    const Emitter *e = scene->environment();
    ASSERT_NE(e, nullptr);
    EXPECT_EQ(e->sampling_weight(), 2);
    EXPECT_EQ(e->eval_environment(Vec3(0, 0, 1)), Spectrum(1, 2, 3));
    check_environment_direct(*e, Vec3(0.2, 0.3, -0.1), 2);
    // Rays: origins on the bounding sphere, directions cosine-distributed inwards; over all
    // origins the directions are uniform on the sphere.
    const BoundingSphere bs = BoundingSphere::of(scene->bounds());
    check_ray_directions(
        *e, [](const Vec3 &) { return Inv4Pi; },
        [&](const EmitterRaySample &rs) {
            EXPECT_NEAR(norm(rs.p - bs.center), bs.radius, 1e-9 * bs.radius);
            EXPECT_NEAR(rs.pdf_dir, std::max(0.0, dot(rs.n, rs.d)) * InvPi, 1e-12);
            return Spectrum(1, 2, 3) * dot(rs.n, rs.d);
        },
        2);
}

// --- envmap ------------------------------------------------------------------------------------

TEST(Envmap, OrientationFollowsMitsuba) {
    // 8x4 image. Horizon rows (1, 2) by column: cols 1-2 red, 3-4 green, 5-6 blue, 7 and 0
    // white; row 0 cyan, row 3 magenta. Mitsuba's mapping u = atan2(x, -z) / 2 pi,
    // v = acos(y) / pi puts u = 1/4 (between columns 1 and 2) at +X, u = 1/2 at +Z, u = 3/4 at
    // -X, u = 0 at -Z, and the top row at +Y.
    const Spectrum red(1, 0, 0), green(0, 1, 0), blue(0, 0, 1), white(1, 1, 1), cyan(0, 1, 1),
        magenta(1, 0, 1);
    Image img(8, 4, 3);
    for (int x = 0; x < 8; ++x) {
        const Spectrum c = (x == 1 || x == 2)   ? red
                           : (x == 3 || x == 4) ? green
                           : (x == 5 || x == 6) ? blue
                                                : white;
        img.set_rgb(x, 0, cyan);
        img.set_rgb(x, 1, c);
        img.set_rgb(x, 2, c);
        img.set_rgb(x, 3, magenta);
    }
    const std::string file = write_temp_image(img, "orientation");
    auto check = [&](const std::string &extra, const Transform &to_world) {
        auto scene = scene_with(envmap_xml(file, extra));
        const Emitter *e = scene->environment();
        ASSERT_NE(e, nullptr);
        auto at = [&](const Vec3 &local) {
            return e->eval_environment(normalize(to_world.vector(local)));
        };
        auto expect = [&](const Spectrum &got, const Spectrum &want, const char *what) {
            EXPECT_NEAR(got.r, want.r, 1e-6) << what << extra;
            EXPECT_NEAR(got.g, want.g, 1e-6) << what << extra;
            EXPECT_NEAR(got.b, want.b, 1e-6) << what << extra;
        };
        expect(at({1, 0, 0}), red, "+X");
        expect(at({0, 0, 1}), green, "+Z");
        expect(at({-1, 0, 0}), blue, "-X");
        expect(at({0, 0, -1}), white, "-Z");
        expect(at({0, 1, 0}), cyan, "+Y");
        expect(at({0, -1, 0}), magenta, "-Y");
        // Pixel centres read the pixel exactly.
        auto *env = dynamic_cast<const EnvironmentMap *>(e);
        ASSERT_NE(env, nullptr);
        for (int y = 0; y < 4; ++y)
            for (int x = 0; x < 8; ++x) {
                const Vec3 d = env->direction_of(Vec2((x + 0.5) / 8, (y + 0.5) / 4));
                expect(e->eval_environment(d), img.rgb(x, y), "pixel centre");
            }
    };
    check("", Transform());
    // toWorld rotates the map: 90 degrees about +Y takes local +X to world -Z.
    const Transform rot = Transform::rotate(Vec3(0, 1, 0), 90);
    EXPECT_NEAR(rot.vector(Vec3(1, 0, 0)).z, -1, 1e-12);
    check(R"(<transform name="toWorld"><rotate y="1" angle="90"/></transform>)", rot);
}

TEST(Envmap, DirectSamplingMatchesPdf) {
    const std::string file = write_temp_image(synthetic_envmap(), "synthetic");
    auto scene = scene_with(envmap_xml(file, R"(<float name="scale" value="2"/>)"));
    const Emitter *e = scene->environment();
    ASSERT_NE(e, nullptr);
    check_environment_direct(*e, Vec3(0.1, 0.2, 0.3), 3);
    // The same with a rotated map (sampling and pdf must agree in world space).
    auto rotated = scene_with(envmap_xml(
        file, R"(<transform name="toWorld"><rotate x="1" y="1" z="0" angle="50"/></transform>)"));
    check_environment_direct(*rotated->environment(), Vec3(0, 0, 0), 3);
    // The bright region attracts most samples: its solid angle is small, its mass large.
    auto *env = dynamic_cast<const EnvironmentMap *>(e);
    const Vec3 bright = env->direction_of(Vec2(21.5 / 32, 5.0 / 16));
    const Vec3 dark = env->direction_of(Vec2(2.5 / 32, 8.0 / 16));
    EXPECT_GT(e->pdf_environment(Vec3(0, 0, 0), bright),
              20 * e->pdf_environment(Vec3(0, 0, 0), dark));
    // scale multiplies the radiance.
    auto unscaled = scene_with(envmap_xml(file));
    const Spectrum a = e->eval_environment(bright),
                   b = unscaled->environment()->eval_environment(bright);
    EXPECT_NEAR(a.r, 2 * b.r, 1e-9 * a.r);
}

TEST(Envmap, RaysMatchPdfAndWeights) {
    const std::string file = write_temp_image(synthetic_envmap(), "rays");
    auto scene = scene_with(envmap_xml(file));
    const Emitter *e = scene->environment();
    const BoundingSphere bs = BoundingSphere::of(scene->bounds());
    // A ray travelling along d comes from the environment direction -d.
    check_ray_directions(
        *e, [&](const Vec3 &d) { return e->pdf_environment(Vec3(0, 0, 0), -d); },
        [&](const EmitterRaySample &rs) {
            // The origin lies on the disk one radius behind the centre: every ray crosses
            // the bounding sphere.
            const Vec3 oc = rs.p - bs.center;
            EXPECT_NEAR(dot(oc, rs.d), -bs.radius, 1e-9 * bs.radius);
            EXPECT_LE(norm(oc - rs.d * dot(oc, rs.d)), bs.radius * (1 + 1e-9));
            EXPECT_NEAR(rs.pdf_a, 1 / (Pi * bs.radius * bs.radius), 1e-12);
            return e->eval_environment(-rs.d); // cos = 1 on the disk
        },
        1);
}

// --- spot --------------------------------------------------------------------------------------

TEST(Spot, FalloffAndDirectSamples) {
    // At (1, 2, 3) pointing along +X; cutoff 30, beam 20 degrees.
    auto scene = scene_with(R"(<emitter type="spot">
        <rgb name="intensity" value="1, 2, 3"/>
        <float name="cutoffAngle" value="30"/><float name="beamWidth" value="20"/>
        <transform name="toWorld"><lookat origin="1, 2, 3" target="2, 2, 3" up="0, 1, 0"/></transform>
      </emitter>)");
    auto *spot = dynamic_cast<const SpotEmitter *>(scene->emitters().at(0).get());
    ASSERT_NE(spot, nullptr);
    EXPECT_TRUE(spot->is_delta());
    const Vec3 pos(1, 2, 3), axis(1, 0, 0), perp(0, 0.6, 0.8);
    const Spectrum I(1, 2, 3);
    const double r = 2.5;
    // Inside the beam: full intensity; between: linear in angle; outside: nothing.
    const struct {
        double angle, falloff;
    } cases[] = {{0, 1}, {10, 1}, {19.9, 1}, {22.5, 0.75}, {25, 0.5}, {29, 0.1}, {31, 0}, {90, 0}};
    for (auto c : cases) {
        const double t = deg_to_rad(c.angle);
        const Vec3 w = axis * std::cos(t) + perp * std::sin(t);
        const Vec3 ref = pos + w * r;
        const auto ds = spot->sample_direct(ref, Vec2(0.3, 0.7));
        if (c.falloff == 0) {
            EXPECT_FALSE(ds.has_value()) << c.angle;
            continue;
        }
        ASSERT_TRUE(ds.has_value()) << c.angle;
        EXPECT_TRUE(ds->delta);
        EXPECT_NEAR(ds->dist, r, 1e-12);
        EXPECT_NEAR(norm(ds->d + w), 0, 1e-12);
        EXPECT_NEAR(ds->value.g, I.g * c.falloff / (r * r), 1e-9) << c.angle;
        EXPECT_NEAR(ds->value.b, I.b * c.falloff / (r * r), 1e-9) << c.angle;
    }
    // `position` (as `point`) and samplingWeight.
    auto placed = scene_with(R"(<emitter type="spot"><point name="position" x="0" y="1" z="0"/>
        <float name="samplingWeight" value="3"/></emitter>)");
    auto *s1 = dynamic_cast<const SpotEmitter *>(placed->emitters().at(0).get());
    EXPECT_NEAR(norm(s1->position() - Vec3(0, 1, 0)), 0, 1e-12);
    EXPECT_EQ(s1->sampling_weight(), 3);
    // Defaults: cutoff 20, beamWidth 15.
    auto def = scene_with(R"(<emitter type="spot"/>)");
    auto *s2 = dynamic_cast<const SpotEmitter *>(def->emitters().at(0).get());
    EXPECT_NEAR(s2->intensity(Vec3(0, 0, 1)).r, 1, 1e-12);
    const double t = deg_to_rad(17.5);
    EXPECT_NEAR(s2->intensity(Vec3(std::sin(t), 0, std::cos(t))).r, 0.5, 1e-9);
    EXPECT_EQ(s2->intensity(Vec3(std::sin(deg_to_rad(21)), 0, std::cos(deg_to_rad(21)))).r, 0);
}

TEST(Spot, RaysMatchPdfAndWeights) {
    auto scene = scene_with(R"(<emitter type="spot">
        <spectrum name="intensity" value="4"/><float name="cutoffAngle" value="40"/>
        <transform name="toWorld"><lookat origin="0, 0, 0" target="0, 1, 1" up="1, 0, 0"/></transform>
      </emitter>)");
    auto *spot = dynamic_cast<const SpotEmitter *>(scene->emitters().at(0).get());
    const Vec3 axis = normalize(Vec3(0, 1, 1));
    const double cos_cutoff = std::cos(deg_to_rad(40));
    check_ray_directions(
        *spot,
        [&](const Vec3 &d) {
            return dot(d, axis) >= cos_cutoff ? 1 / (2 * Pi * (1 - cos_cutoff)) : 0.0;
        },
        [&](const EmitterRaySample &rs) {
            EXPECT_EQ(rs.pdf_a, 1);
            EXPECT_NEAR(norm(rs.p), 0, 1e-12);
            return spot->intensity(rs.d);
        },
        1);
}

TEST(Spot, ProjectedTexture) {
    // A checkerboard projected over the cone: uv = 0.5 + 0.5 (x, y) / (z tan(cutoff)).
    auto scene = scene_with(R"(<emitter type="spot"><float name="cutoffAngle" value="45"/>
        <float name="beamWidth" value="45"/>
        <texture type="checkerboard" name="texture"><spectrum name="color0" value="1"/>
          <spectrum name="color1" value="0.25"/></texture></emitter>)");
    auto *spot = dynamic_cast<const SpotEmitter *>(scene->emitters().at(0).get());
    // Local direction (x, y, 1) with tan(45) = 1: uv = 0.5 + 0.5 (x, y).
    EXPECT_NEAR(spot->intensity(normalize(Vec3(-0.3, -0.3, 1))).r, 1, 1e-12);   // uv (0.35, 0.35)
    EXPECT_NEAR(spot->intensity(normalize(Vec3(0.3, -0.3, 1))).r, 0.25, 1e-12); // uv (0.65, 0.35)
}

// --- directional -------------------------------------------------------------------------------

TEST(Directional, DirectSamplesAndRays) {
    auto scene =
        scene_with(R"(<emitter type="directional"><vector name="direction" x="1" y="-1" z="0"/>
        <rgb name="irradiance" value="3, 2, 1"/></emitter>)");
    const Emitter *e = scene->emitters().at(0).get();
    EXPECT_EQ(scene->environment(), nullptr); // delta: escaped rays do not see it
    EXPECT_TRUE(e->is_delta());
    const Vec3 dir = normalize(Vec3(1, -1, 0));
    const auto ds = e->sample_direct(Vec3(0.1, 0.2, 0.3), Vec2(0.5, 0.5));
    ASSERT_TRUE(ds.has_value());
    EXPECT_TRUE(ds->delta);
    EXPECT_TRUE(std::isinf(ds->dist));
    EXPECT_NEAR(norm(ds->d + dir), 0, 1e-12);
    EXPECT_EQ(ds->value, Spectrum(3, 2, 1));
    // Rays along the direction from a disk of radius 1.1 r covering the scene.
    const BoundingSphere bs = BoundingSphere::of(scene->bounds());
    const double R = 1.1 * bs.radius;
    PCG32 rng(3, 1);
    double max_offset = 0;
    for (int i = 0; i < 20000; ++i) {
        const auto rs = e->sample_ray(Vec2(rng.next_double(), rng.next_double()), Vec2(0.5, 0.5));
        ASSERT_TRUE(rs.has_value());
        EXPECT_NEAR(norm(rs->d - dir), 0, 1e-12);
        const Vec3 oc = rs->p - bs.center;
        EXPECT_NEAR(dot(oc, dir), -R, 1e-9);
        max_offset = std::max(max_offset, norm(oc - dir * dot(oc, dir)));
        EXPECT_NEAR(rs->pdf_a, 1 / (Pi * R * R), 1e-12);
        EXPECT_NEAR(rs->weight.r, 3 / rs->pdf_a, 1e-9);
    }
    EXPECT_LE(max_offset, R * (1 + 1e-9));
    EXPECT_GT(max_offset, 0.99 * R);
    // toWorld: +Z rotated.
    auto rot = scene_with(R"(<emitter type="directional">
        <transform name="toWorld"><rotate x="1" angle="90"/></transform></emitter>)");
    const auto ds2 = rot->emitters().at(0)->sample_direct(Vec3(0, 0, 0), Vec2(0.5, 0.5));
    const Vec3 want = Transform::rotate(Vec3(1, 0, 0), 90).vector(Vec3(0, 0, 1));
    EXPECT_NEAR(norm(ds2->d + want), 0, 1e-12);
    EXPECT_EQ(ds2->value, Spectrum(1));
}

// --- textured area lights ----------------------------------------------------------------------

TEST(Area, TexturedRadianceInSamplesAndEval) {
    // A 2 x 2 rectangle at z = 1 facing -z with a checkerboard radiance.
    auto scene = load_scene_string(R"(<scene version="0.6.0">
  <sensor type="perspective"><float name="fov" value="45"/></sensor>
  <shape type="rectangle"><boolean name="flipNormals" value="true"/>
    <transform name="toWorld"><translate z="1"/></transform>
    <emitter type="area"><texture type="checkerboard" name="radiance">
      <spectrum name="color0" value="5"/><spectrum name="color1" value="1"/></texture></emitter>
  </shape></scene>)",
                                   "area.xml");
    const Emitter *e = scene->emitters().at(0).get();
    PCG32 rng(5, 1);
    int seen[2] = {0, 0};
    for (int i = 0; i < 2000; ++i) {
        const Vec3 ref(0.1, -0.2, 0);
        const auto ds = e->sample_direct(ref, Vec2(rng.next_double(), rng.next_double()));
        ASSERT_TRUE(ds.has_value());
        SurfaceInteraction si;
        ASSERT_TRUE(scene->intersect(Ray(ref, ds->d), si));
        const Spectrum L = e->eval(si, si.wi);
        const Spectrum got = ds->value * ds->pdf_w;
        EXPECT_NEAR(got.r, L.r, 1e-6 * L.r);
        ++seen[L.r > 3 ? 1 : 0];
    }
    EXPECT_GT(seen[0], 100); // both colours are sampled
    EXPECT_GT(seen[1], 100);
}

// --- furnaces through the path tracer ----------------------------------------------------------

namespace {

struct PixelStats {
    double mean = 0, std_error = 0, min = 1e30, max = -1e30;
};

PixelStats pixel_stats(const Image &img) {
    const size_t n = size_t(img.width()) * img.height();
    double sum = 0, sum2 = 0;
    PixelStats s;
    for (int y = 0; y < img.height(); ++y)
        for (int x = 0; x < img.width(); ++x) {
            const double v = img.rgb(x, y).average();
            sum += v;
            sum2 += v * v;
            s.min = std::min(s.min, v);
            s.max = std::max(s.max, v);
        }
    s.mean = sum / n;
    s.std_error = std::sqrt(std::max(0.0, sum2 / n - s.mean * s.mean) / (n - 1));
    return s;
}

/// A diffuse sphere (albedo rho) under `emitter_xml`; the camera either fills its view with
/// the sphere or looks away from it.
std::string furnace(const std::string &emitter_xml, double rho, bool look_at_sphere,
                    bool hide = false) {
    return fmt::format(R"(<scene version="0.6.0">
  <integrator type="path"><boolean name="hideEmitters" value="{3}"/></integrator>
  <sensor type="perspective"><float name="fov" value="30"/>
    <transform name="toWorld"><lookat origin="0, 0, -1.5" target="0, 0, {0}" up="0, 1, 0"/></transform>
    <sampler type="independent"><integer name="sampleCount" value="16"/></sampler>
    <film type="hdrfilm"><integer name="width" value="32"/><integer name="height" value="24"/>
      <rfilter type="box"/></film></sensor>
  <shape type="sphere"><float name="radius" value="1"/>
    <bsdf type="diffuse"><spectrum name="reflectance" value="{1}"/></bsdf></shape>
  {2}
</scene>)",
                       look_at_sphere ? "0" : "-3", rho, emitter_xml, hide ? "true" : "false");
}

RenderResult render(const std::string &xml) {
    auto scene = load_scene_string(xml, "furnace.xml");
    RenderOptions opts;
    opts.seed = 11;
    opts.progress = false;
    return scene->integrator()->render(*scene, opts);
}

} // namespace

TEST(EnvironmentFurnace, DiffuseSphereUnderConstantEmitter) {
    // A convex diffuse sphere under uniform radiance L reflects rho L everywhere; rays that
    // miss it see L.
    const std::string constant =
        R"(<emitter type="constant"><rgb name="radiance" value="1, 2, 3"/></emitter>)";
    const double rho = 0.6, L = 2; // channel average
    const PixelStats s = pixel_stats(render(furnace(constant, rho, true)).image);
    EXPECT_NEAR(s.mean, rho * L, 5 * s.std_error + 1e-9);
    EXPECT_GT(s.std_error, 0);
    EXPECT_LT(s.std_error, 0.01 * rho * L); // power to detect a few per cent of bias
    // Looking away: the environment itself, exactly.
    const PixelStats bg = pixel_stats(render(furnace(constant, rho, false)).image);
    EXPECT_NEAR(bg.min, L, 1e-6);
    EXPECT_NEAR(bg.max, L, 1e-6);
    // hideEmitters hides the environment seen directly.
    const PixelStats hidden = pixel_stats(render(furnace(constant, rho, false, true)).image);
    EXPECT_EQ(hidden.max, 0);
}

TEST(EnvironmentFurnace, DiffuseSphereUnderUniformEnvmap) {
    // The same through the envmap's importance sampling and MIS: a uniform image of 1.5.
    Image img(16, 8, 3);
    for (int y = 0; y < 8; ++y)
        for (int x = 0; x < 16; ++x) img.set_rgb(x, y, Spectrum(1.5));
    const std::string file = write_temp_image(img, "uniform");
    const double rho = 0.6;
    const PixelStats s = pixel_stats(render(furnace(envmap_xml(file), rho, true)).image);
    EXPECT_NEAR(s.mean, rho * 1.5, 5 * s.std_error + 1e-9);
    EXPECT_LT(s.std_error, 0.01 * rho * 1.5);
}

// --- loader: parameter names and bad input -----------------------------------------------------

TEST(EmitterLoader, BadParameters) {
    expect_error(R"(<emitter type="spot"><float name="cutoffAngle" value="-5"/></emitter>)",
                 {"bad.xml:4", "cutoffAngle", "-5"});
    expect_error(R"(<emitter type="spot"><float name="cutoffAngle" value="10"/>
        <float name="beamWidth" value="15"/></emitter>)",
                 {"beamWidth", "15"});
    expect_error(R"(<emitter type="spot"><spectrum name="intensity" value="-1"/></emitter>)",
                 {"intensity"});
    expect_error(R"(<emitter type="directional"><vector name="direction" x="0" y="0" z="1"/>
        <transform name="toWorld"><rotate x="1" angle="10"/></transform></emitter>)",
                 {"direction", "toWorld"});
    expect_error(
        R"(<emitter type="directional"><vector name="direction" x="0" y="0" z="0"/></emitter>)",
        {"direction"});
    expect_error(
        R"(<emitter type="directional"><transform name="toWorld"><scale value="2"/></transform></emitter>)",
        {"toWorld", "scale"});
    expect_error(R"(<emitter type="constant"><float name="radiance" value="nan"/></emitter>)",
                 {"radiance"});
    expect_error(R"(<emitter type="constant"><float name="wobble" value="1"/></emitter>)",
                 {"wobble", "not used"});
    // Two environments.
    expect_error(R"(<emitter type="constant"/><emitter type="constant"/>)",
                 {"only one environment"});
}

TEST(EmitterLoader, EnvmapFiles) {
    const auto dir = temp_dir("envmap-bad");
    expect_error(envmap_xml("missing_env.exr"), {"bad.xml:4", "missing_env.exr", "not found"});
    // Not an image at all.
    const std::string text = (dir / "notes.txt").string();
    std::ofstream(text) << "an environment map, honestly\n";
    expect_error(envmap_xml(text), {"bad.xml:4", "notes.txt"});
    // A corrupt EXR.
    const std::string corrupt = (dir / "corrupt.exr").string();
    std::ofstream(corrupt) << "\x76\x2f\x31\x01garbage garbage garbage";
    expect_error(envmap_xml(corrupt), {"bad.xml:4", "corrupt.exr"});
    // Black and non-finite maps.
    const std::string black = write_temp_image(Image(8, 4, 3), "black");
    expect_error(envmap_xml(black), {"black"});
    Image nan_img(8, 4, 3);
    nan_img.set_rgb(3, 2, Spectrum(std::nan(""), 1, 1));
    expect_error(envmap_xml(write_temp_image(nan_img, "nan")), {"NaN"});
    // Parameters.
    const std::string good = write_temp_image(synthetic_envmap(), "params");
    expect_error(envmap_xml(good, R"(<float name="scale" value="-1"/>)"), {"scale", "-1"});
    expect_error(envmap_xml(good, R"(<transform name="toWorld"><scale value="2"/></transform>)"),
                 {"toWorld", "rotation"});
    expect_error(envmap_xml(good, R"(<float name="intensityScale" value="2"/>)"),
                 {"intensityScale"});
    // Every Mitsuba parameter name is read.
    auto scene = scene_with(envmap_xml(good, R"(<float name="scale" value="1.5"/>
        <float name="gamma" value="1"/><boolean name="cache" value="false"/>
        <float name="samplingWeight" value="0.5"/>
        <transform name="toWorld"><rotate y="1" angle="30"/></transform>)"));
    EXPECT_EQ(scene->environment()->sampling_weight(), 0.5);
}

TEST(EmitterLoader, TeapotLoadsEnvmapAndCheckerboardWithoutFallbacks) {
    const auto dir = shared_scenes_dir();
    if (!dir) GTEST_SKIP() << "../shared/scenes not present";
    auto scene = load_scene(*dir / "teapot" / "scene.xml");
    const SceneStats &st = scene->stats();
    EXPECT_EQ(st.fallbacks.count("emitter:envmap"), 0u);
    EXPECT_EQ(st.fallbacks.count("texture:checkerboard"), 0u);
    EXPECT_EQ(st.plugin_counts.at("emitter:envmap"), 1u);
    EXPECT_EQ(st.plugin_counts.at("texture:checkerboard"), 1u);
    ASSERT_NE(scene->environment(), nullptr);
    // The sky (+Y) is brighter than the ground direction (-Y) in this map.
    const Spectrum up = scene->environment()->eval_environment(Vec3(0, 1, 0));
    EXPECT_GT(up.luminance(), 0);
}
