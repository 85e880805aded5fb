// Path tracer: analytic furnace answers, bit-exact reproducibility, image orientation, and the
// Mitsuba 0.6 reference of the Cornell box.

#include "speculum/image/metrics.h"
#include "speculum/integrator/integrator.h"
#include "speculum/scene/loader.h"
#include "support/paths.h"

#include <fmt/format.h>
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>

using namespace speculum;

namespace {

/// A camera inside an emitting diffuse sphere (Le = 1, albedo rho) around a smaller emitting
/// diffuse sphere with the same Le and albedo. Every surface point then sees the same radiance, the geometric
/// series L = Le (1 + rho + ... + rho^(d-1)) for paths of at most d segments.
std::string furnace_scene(double rho, int max_depth, int spp) {
    return fmt::format(R"(<scene version="0.6.0">
  <integrator type="path"><integer name="maxDepth" value="{1}"/><integer name="rrDepth" value="3"/></integrator>
  <sensor type="perspective">
    <float name="fov" value="70"/>
    <transform name="toWorld"><lookat origin="0, 0, -0.7" target="0, 0, 0" up="0, 1, 0"/></transform>
    <sampler type="independent"><integer name="sampleCount" value="{2}"/></sampler>
    <film type="hdrfilm"><integer name="width" value="32"/><integer name="height" value="24"/>
      <rfilter type="box"/></film>
  </sensor>
  <shape type="sphere"><float name="radius" value="1"/><boolean name="flipNormals" value="true"/>
    <bsdf type="diffuse"><spectrum name="reflectance" value="{0}"/></bsdf>
    <emitter type="area"><spectrum name="radiance" value="1"/></emitter>
  </shape>
  <shape type="sphere"><float name="radius" value="0.3"/>
    <bsdf type="diffuse"><spectrum name="reflectance" value="{0}"/></bsdf>
    <emitter type="area"><spectrum name="radiance" value="1"/></emitter>
  </shape>
</scene>)",
                       rho, max_depth, spp);
}

struct PixelStats {
    double mean = 0, std_error = 0;
};

/// Mean of all pixel values and its standard error (box filter: pixels are independent).
PixelStats pixel_stats(const Image &img) {
    const size_t n = size_t(img.width()) * img.height();
    double sum = 0, sum2 = 0;
    for (int y = 0; y < img.height(); ++y)
        for (int x = 0; x < img.width(); ++x) {
            const double v = img.rgb(x, y).average();
            sum += v;
            sum2 += v * v;
        }
    PixelStats s;
    s.mean = sum / n;
    const double var = std::max(0.0, sum2 / n - s.mean * s.mean) * n / (n - 1);
    s.std_error = std::sqrt(var / n);
    return s;
}

RenderResult render(const std::string &xml, uint64_t seed = 1, int threads = 0) {
    auto scene = load_scene_string(xml, "furnace.xml");
    RenderOptions opts;
    opts.seed = seed;
    opts.threads = threads;
    opts.progress = false;
    return scene->integrator()->render(*scene, opts);
}

} // namespace

TEST(PathFurnace, DepthLimitedSeriesAreExact) {
    // maxDepth d counts segments: d = 1 sees only emission; each extra segment adds rho^k.
    // With rho = 0.5 and short paths there is no Russian roulette, so the answer is exact up
    // to the variance of the direct-lighting estimate.
    const double rho = 0.5;
    for (int d : {1, 2, 3}) {
        const RenderResult r = render(furnace_scene(rho, d, 16));
        const double expected = (1 - std::pow(rho, d)) / (1 - rho);
        const PixelStats s = pixel_stats(r.image);
        EXPECT_NEAR(s.mean, expected, 5 * s.std_error + 1e-9) << "maxDepth " << d;
        EXPECT_EQ(r.invalid_samples, 0u);
    }
}

TEST(PathFurnace, UnboundedDepthWithRussianRoulette) {
    // L = Le / (1 - rho): paths of every length, terminated by Russian roulette from depth 3.
    for (double rho : {0.5, 0.8}) {
        const RenderResult r = render(furnace_scene(rho, -1, 32));
        const PixelStats s = pixel_stats(r.image);
        const double expected = 1 / (1 - rho);
        // Five standard errors of the pixel mean, estimated from the image itself.
        EXPECT_NEAR(s.mean, expected, 5 * s.std_error) << "rho " << rho;
        EXPECT_GT(s.std_error, 0);
        EXPECT_LT(s.std_error, 0.02 * expected); // the test has power to detect a 10 % bias
    }
}

TEST(PathDeterminism, SameSeedSameImageForAnyThreadCount) {
    const std::string xml = furnace_scene(0.7, -1, 8);
    const RenderResult a = render(xml, 7, 1), b = render(xml, 7, 2), c = render(xml, 7, 2);
    const RenderResult d = render(xml, 8, 2);
    const size_t bytes = size_t(a.image.width()) * a.image.height() * 3 * sizeof(float);
    EXPECT_EQ(std::memcmp(a.image.data(), b.image.data(), bytes), 0);
    EXPECT_EQ(std::memcmp(b.image.data(), c.image.data(), bytes), 0);
    EXPECT_NE(std::memcmp(b.image.data(), d.image.data(), bytes), 0); // the seed matters
}

TEST(PathOrientation, MatchesMitsubaCameraConventions) {
    // Camera at the origin looking down +Z with +Y up. Mitsuba's camera x axis (left = up x dir)
    // is world +X, which appears on the LEFT of the image; world +Y appears at the TOP. A red
    // emitter is placed at +X and a green one at +Y.
    const std::string xml = R"(<scene version="0.6.0">
  <sensor type="perspective"><float name="fov" value="90"/>
    <transform name="toWorld"><lookat origin="0, 0, 0" target="0, 0, 1" up="0, 1, 0"/></transform>
    <sampler type="independent"><integer name="sampleCount" value="4"/></sampler>
    <film type="hdrfilm"><integer name="width" value="40"/><integer name="height" value="40"/>
      <rfilter type="box"/></film></sensor>
  <shape type="rectangle">
    <transform name="toWorld"><scale value="0.2"/><translate x="0.6" y="0" z="1"/></transform>
    <boolean name="flipNormals" value="true"/>
    <emitter type="area"><rgb name="radiance" value="1, 0, 0"/></emitter></shape>
  <shape type="rectangle">
    <transform name="toWorld"><scale value="0.2"/><translate x="0" y="0.6" z="1"/></transform>
    <boolean name="flipNormals" value="true"/>
    <emitter type="area"><rgb name="radiance" value="0, 1, 0"/></emitter></shape>
</scene>)";
    const RenderResult r = render(xml);
    const Image &img = r.image;
    // The red square is centred at x/z = 0.6 -> sample x = (1 - 0.6) / 2 = 0.2 (left).
    EXPECT_GT(img.rgb(8, 20).r, 0.9);
    EXPECT_LT(img.rgb(31, 20).r, 0.1);
    // The green square at y/z = 0.6 -> sample y = 0.2 (top).
    EXPECT_GT(img.rgb(20, 8).g, 0.9);
    EXPECT_LT(img.rgb(20, 31).g, 0.1);
}

TEST(PathReference, CornellBoxMatchesMitsuba) {
    // The Mitsuba 0.6 reference (4800 spp, ../shared/refs). Mitsuba's own 64 spp render has
    // relMSE 0.001322 against it; at N spp the expected relMSE scales as 64 / N, and the bar
    // (refs/README.md) is at most twice Mitsuba's figure and a mean within 3 %.
    const auto scenes = test::shared_scenes_dir();
    const auto refs = test::shared_refs_dir();
    if (!scenes || !refs) GTEST_SKIP() << "../shared not present";
    LoadOptions lo;
    lo.film_size = Vec2i(256, 256);
    lo.integrator_params = {{"strictNormals", "false"}};
    auto scene = load_scene(*scenes / "cornell-box" / "scene.xml", lo);
    RenderOptions opts;
    opts.spp = 16;
    opts.progress = false;
    const RenderResult r = scene->integrator()->render(*scene, opts);
    const Image ref = read_image((*refs / "cornell-box.exr").string());
    const ImageDifference d = compare_images(r.image, ref);
    EXPECT_NEAR(d.mean_luminance_ratio, 1.0, 0.03);
    EXPECT_LT(d.rel_mse, 2 * 0.001322 * 64.0 / 16.0);
    EXPECT_EQ(d.nonfinite_x, 0u);
}

TEST(TimeBudget, EvenATinyBudgetRendersEveryPixel) {
    // The budget never cuts the first pass short: no block may stay black (a black block is a
    // biased image, not an image of what was done). The furnace is bright everywhere, so every
    // pixel of a camera-path estimator is positive after one pass. (Not ptracer: a light
    // tracer's pixel may receive no splat in a few samples, legitimately.)
    for (const char *integrator : {"path", "bdpt"}) {
        LoadOptions lo;
        lo.integrator_type = integrator;
        auto scene = load_scene_string(furnace_scene(0.5, 3, 64), "furnace.xml", lo);
        RenderOptions opts;
        opts.time_limit = 1e-9;
        opts.progress = false;
        const RenderResult r = scene->integrator()->render(*scene, opts);
        EXPECT_TRUE(r.time_limited) << integrator;
        for (int y = 0; y < r.image.height(); ++y)
            for (int x = 0; x < r.image.width(); ++x)
                ASSERT_GT(r.image.rgb(x, y).average(), 0) << integrator << " pixel " << x << ", " << y;
    }
}
