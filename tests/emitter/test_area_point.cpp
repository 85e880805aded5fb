// Area and point emitters: chi-square tests of next-event direction sampling (sphere cone and
// mesh area sampling, converted to solid angle) against pdf_direct, and of light-tracing ray
// directions against their density; weights consistent with the emitted radiance.

#include "speculum/emitter/emitter.h"
#include "speculum/scene/loader.h"
#include "support/chi2.h"

#include <gtest/gtest.h>

using namespace speculum;
using namespace speculum::test;

namespace {

std::unique_ptr<Scene> emitter_scene(const std::string &shape) {
    return load_scene_string(R"(<scene version="0.6.0">
  <sensor type="perspective"><float name="fov" value="45"/></sensor>
  )" + shape + "</scene>",
                             "emitters.xml");
}

/// Chi-square of sample_direct from `ref` against pdf_direct at the hit point.
void check_direct(const Scene &scene, const Vec3 &ref, const char *label) {
    const Emitter &e = *scene.emitters().at(0);
    auto sample = [&](PCG32 &rng) -> std::optional<DirectionSample> {
        auto ds = e.sample_direct(ref, {rng.next_double(), rng.next_double()});
        if (!ds) return std::nullopt;
        // The value is the radiance over the density.
        EXPECT_NEAR(ds->value.g * ds->pdf_w, 2.0, 1e-6 * 2);
        return DirectionSample{ds->d};
    };
    auto pdf = [&](const Vec3 &d) -> double {
        SurfaceInteraction si;
        if (!scene.intersect(Ray(ref, d), si) || si.emitter() != &e) return 0;
        return e.pdf_direct(ref, si);
    };
    Chi2Options o;
    o.samples = 200000;
    // The support ends sharply (cone edge, rectangle border): integrate finely.
    o.res_x = 10;
    o.res_y = 20;
    o.integration_res = 128;
    o.test_count = 4;
    const Chi2Result r = chi2_directions(sample, pdf, {}, o);
    EXPECT_TRUE(r.passed) << label << ": " << r.message;
}

} // namespace

TEST(AreaEmitter, SphereConeSamplingMatchesPdf) {
    auto scene = emitter_scene(R"(<shape type="sphere"><point name="center" x="2" y="0.3" z="0.2"/>
      <float name="radius" value="0.8"/><emitter type="area"><spectrum name="radiance" value="2"/></emitter></shape>)");
    check_direct(*scene, Vec3(0, 0, 0), "sphere from outside");
}

TEST(AreaEmitter, SphereFromInsideUsesAreaSampling) {
    auto scene = emitter_scene(R"(<shape type="sphere"><float name="radius" value="1"/><boolean name="flipNormals" value="true"/>
      <emitter type="area"><spectrum name="radiance" value="2"/></emitter></shape>)");
    check_direct(*scene, Vec3(0.2, -0.3, 0.1), "sphere from inside");
}

TEST(AreaEmitter, MeshAreaSamplingMatchesPdf) {
    auto scene = emitter_scene(R"(<shape type="rectangle"><transform name="toWorld">
        <scale x="1" y="0.5" z="1"/><rotate x="1" angle="30"/><translate z="1.5"/></transform>
      <boolean name="flipNormals" value="true"/>
      <emitter type="area"><spectrum name="radiance" value="2"/></emitter></shape>)");
    check_direct(*scene, Vec3(0, 0, 0), "rectangle");
}

TEST(AreaEmitter, RaysAreCosineDistributedWithConsistentWeights) {
    auto scene = emitter_scene(R"(<shape type="rectangle"><transform name="toWorld"><scale value="0.5"/></transform>
      <emitter type="area"><spectrum name="radiance" value="2"/></emitter></shape>)");
    const Emitter &e = *scene->emitters().at(0);
    const Float area = scene->shapes()[0]->surface_area();
    auto sample = [&](PCG32 &rng) -> std::optional<DirectionSample> {
        auto rs = e.sample_ray({rng.next_double(), rng.next_double()}, {rng.next_double(), rng.next_double()});
        if (!rs) return std::nullopt;
        EXPECT_NEAR(rs->pdf_a, 1 / area, 1e-9);
        const Float cos = dot(rs->n, rs->d);
        EXPECT_NEAR(rs->weight.g, 2.0 * cos / (rs->pdf_a * rs->pdf_dir), 1e-6);
        return DirectionSample{rs->d};
    };
    // The rectangle's normal is +z: a cosine lobe around it.
    auto pdf = [](const Vec3 &d) { return d.z > 0 ? d.z * InvPi : 0.0; };
    Chi2Options o;
    o.samples = 200000;
    const Chi2Result r = chi2_directions(sample, pdf, {}, o);
    EXPECT_TRUE(r.passed) << r.message;
}

TEST(PointEmitter, DirectAndRays) {
    auto scene = emitter_scene(R"(<shape type="sphere"><float name="radius" value="0.1"/><point name="center" x="5" y="5" z="5"/></shape>
      <emitter type="point"><point name="position" x="1" y="2" z="3"/><spectrum name="intensity" value="4"/></emitter>)");
    const Emitter &e = *scene->emitters().at(0);
    auto ds = e.sample_direct(Vec3(1, 2, 1), {0.3, 0.7});
    ASSERT_TRUE(ds);
    EXPECT_TRUE(ds->delta);
    EXPECT_NEAR(ds->dist, 2, 1e-12);
    EXPECT_NEAR(ds->value.r, 4.0 / 4.0, 1e-12); // I / d^2
    auto sample = [&](PCG32 &rng) -> std::optional<DirectionSample> {
        auto rs = e.sample_ray({rng.next_double(), rng.next_double()}, {rng.next_double(), rng.next_double()});
        if (!rs) return std::nullopt;
        EXPECT_NEAR(rs->weight.r, 4.0 / rs->pdf_dir, 1e-9);
        return DirectionSample{rs->d};
    };
    Chi2Options o;
    o.samples = 100000;
    const Chi2Result r = chi2_directions(sample, [](const Vec3 &) { return Inv4Pi; }, {}, o);
    EXPECT_TRUE(r.passed) << r.message;
}
