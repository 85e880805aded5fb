// Histogram checks of the vertex densities the bidirectional walks cache (issue 4: "the density
// of a path under a strategy matches a histogram estimate"). Each test draws many subpaths,
// histograms one vertex's position over a floor patch, and compares the counts with the density
// integrated over each bin by a chi-square test (tests/support/chi2.h; vertices that miss the
// patch fall into the failure cell, whose expected mass is what the density leaves). The
// density is written down independently of the library (Lambertian emission / scattering as
// cos cos / (pi d^2), a BSDF's solid-angle pdf times cos / d^2), and every sampled vertex's
// cached pdf_fwd is compared with it (relative 1e-3), so the histogram speaks for pdf_fwd:
//   - y_1 of light subpaths from an area light (marginal over y_0 on the light),
//   - z_2 of camera subpaths through a diffuse bounce (pinhole, fixed film position: z_1 fixed),
//   - z_2 sampled by a rough conductor's (glossy) BSDF at z_1,
//   - a medium vertex z_2 sampled from a medium vertex z_1 by a free-flight distance and the
//     HG phase function (histogram over deflection cosine and distance; issue 7).

#include "speculum/bsdf/bsdf.h"
#include "speculum/pathspace/bidir.h"
#include "speculum/sampler/sampler.h"
#include "speculum/scene/loader.h"
#include "speculum/scene/scene.h"
#include "speculum/sensor/sensor.h"
#include "support/chi2.h"

#include <fmt/format.h>
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>

using namespace speculum;

namespace {

// A floor [-1, 1]^2 at y = 0 (normal +y), a wall at z = 1 (normal -z, y in [0, 2]) with BSDF
// `wall_bsdf`, and a 1 x 1 area light at y = 1.2 facing down; a pinhole camera looks down at
// the wall, so that the wall's scattered rays reach the floor.
constexpr double LightY = 1.2, LightHalf = 0.5;

std::string scene_xml(const std::string &wall_bsdf) {
    return fmt::format(R"(<scene version="0.6.0">
  <sensor type="perspective"><float name="fov" value="40"/>
    <transform name="toWorld"><lookat origin="0, 1.6, -2" target="0, 0.6, 1" up="0, 1, 0"/></transform>
    <sampler type="independent"><integer name="sampleCount" value="1"/></sampler>
    <film type="hdrfilm"><integer name="width" value="16"/><integer name="height" value="16"/></film>
  </sensor>
  <shape type="rectangle"><transform name="toWorld"><rotate x="1" angle="-90"/></transform>
    <bsdf type="diffuse"/></shape>
  <shape type="rectangle"><transform name="toWorld"><rotate y="1" angle="180"/><translate y="1" z="1"/></transform>
    {}</shape>
  <shape type="rectangle"><transform name="toWorld"><scale x="{}" y="{}"/><rotate x="1" angle="90"/><translate y="{}"/></transform>
    <emitter type="area"><rgb name="radiance" value="10, 10, 10"/></emitter></shape>
</scene>)",
                       wall_bsdf, LightHalf, LightHalf, LightY);
}

/// Floor point of the unit-square coordinates (u, v) and back; the square has area 4.
Vec3 floor_point(const Vec2 &uv) {
    return Vec3(2 * uv.x - 1, 0, 2 * uv.y - 1);
}
std::optional<Vec2> floor_uv(const PathVertex &v) {
    if (v.kind != VertexKind::Surface || v.infinite || !(v.si.n_g.y > 0.99)) return std::nullopt;
    if (std::abs(v.p.y) > 1e-4 || std::abs(v.p.x) > 1 || std::abs(v.p.z) > 1) return std::nullopt;
    return Vec2((v.p.x + 1) / 2, (v.p.z + 1) / 2);
}

/// Area density at floor point `p` of a cosine-weighted direction from `x` (normal `nx`):
/// cos_x cos_p / (pi d^2) [Veach97, Eq. 8.10]. `traced` (optional) is the direction the walk
/// traced: its cosine at x is the one the solid-angle density used (the positions carry the ray
/// offsets, which matter at grazing angles).
double lambert_area_density(const Vec3 &x, const Vec3 &nx, const Vec3 &p,
                            const Vec3 *traced = nullptr) {
    const Vec3 d = p - x;
    const double d2 = squared_norm(d);
    const Vec3 w = d / std::sqrt(d2);
    const double cx = dot(nx, traced ? *traced : w), cp = -w.y; // the floor's normal is +y
    if (cx <= 0 || cp <= 0) return 0;
    return cx * cp / (Pi * d2);
}

bool close(double a, double b, double tol) {
    return std::abs(a - b) <= tol * std::max(std::abs(a), std::abs(b)) + 1e-12;
}

test::Chi2Options chi2_options(int samples) {
    test::Chi2Options o;
    o.samples = samples;
    o.res_x = o.res_y = 12;
    o.integration_res = 8;
    o.test_count = 3;
    return o;
}

} // namespace

TEST(StrategyDensity, LightVertexOnTheFloorFromAnAreaLight) {
    auto scene = load_scene_string(scene_xml(R"(<bsdf type="diffuse"/>)"), "density.xml");
    auto sampler = scene->sensor().sampler().clone();
    Subpath path;
    path.reserve(2);
    WalkSettings cfg;
    cfg.max_vertices = 2;
    cfg.rr_depth = 100;
    const double light_area = 4 * LightHalf * LightHalf;
    uint32_t index = 0;
    int checked = 0, mismatches = 0;
    std::string first_mismatch;

    // --- Draw y_1; its cached density must be the Lambertian emission's cos cos / (pi d^2 A) --
    auto sample = [&](PCG32 &) -> std::optional<Vec2> {
        sampler->start(7, Vec2i(0, 0), index++);
        const int n = light_subpath(*scene, *sampler, cfg, path);
        if (n < 2) return std::nullopt;
        const PathVertex &y0 = path[0], &y1 = path[1];
        auto uv = floor_uv(y1);
        if (!uv) return std::nullopt;
        const double expect_y0 = 1 / light_area; // one emitter: pmf 1
        const double expect_y1 = lambert_area_density(y0.p, Vec3(0, -1, 0), y1.p, &path.e[0].d);
        ++checked;
        if (!close(y0.pdf_fwd, expect_y0, 1e-3) || !close(y1.pdf_fwd, expect_y1, 1e-3)) {
            if (!mismatches++)
                first_mismatch = fmt::format(
                    "pdf_fwd y0 {} (expected {}), y1 {} (expected {}) at ({}, {}, {})", y0.pdf_fwd,
                    expect_y0, y1.pdf_fwd, expect_y1, y1.p.x, y1.p.y, y1.p.z);
        }
        return uv;
    };
    // --- The marginal density of y_1 on the floor: the conditional one averaged over y_0 -----
    auto pdf_uv = [&](const Vec2 &uv) {
        const Vec3 p = floor_point(uv);
        constexpr int N = 12;
        double sum = 0;
        for (int i = 0; i < N; ++i)
            for (int j = 0; j < N; ++j) {
                const Vec3 y0(LightHalf * (2 * (i + 0.5) / N - 1), LightY,
                              LightHalf * (2 * (j + 0.5) / N - 1));
                sum += lambert_area_density(y0, Vec3(0, -1, 0), p);
            }
        return 4 * sum / (N * N); // (1 / A) * integral over the light = mean; x4: uv measure
    };
    const test::Chi2Result r = test::chi2_square(sample, pdf_uv, chi2_options(300000));
    std::printf("%s\n", r.message.c_str());
    EXPECT_TRUE(r.passed) << r.message;
    EXPECT_GT(checked, 60000);
    EXPECT_EQ(mismatches, 0) << first_mismatch << " of " << checked;
}

namespace {

/// Camera subpaths through the centre of the film (pinhole: z_0 and z_1 fixed); z_2's position
/// on the floor against `density(z1, p)` (area density at floor point p).
void check_camera_vertex(const std::string &wall_bsdf,
                         const std::function<double(const PathVertex &z0, const PathVertex &z1,
                                                    const Vec3 &p, const Vec3 *traced)> &density) {
    auto scene = load_scene_string(scene_xml(wall_bsdf), "density.xml");
    auto sampler = scene->sensor().sampler().clone();
    Subpath path, first;
    path.reserve(3);
    WalkSettings cfg;
    cfg.max_vertices = 3;
    cfg.rr_depth = 100;
    const Vec2 film_pos(8, 8);
    // The fixed prefix z_0, z_1.
    sampler->start(3, Vec2i(0, 0), 0);
    ASSERT_GE(camera_subpath(*scene, *sampler, film_pos, cfg, path), 2);
    const PathVertex z0 = path[0], z1 = path[1];
    ASSERT_LT(std::abs(z1.p.z - 1), 1e-3) << "z_1 is on the wall";

    uint32_t index = 1;
    int checked = 0, mismatches = 0;
    std::string first_mismatch;
    auto sample = [&](PCG32 &) -> std::optional<Vec2> {
        sampler->start(3, Vec2i(0, 0), index++);
        const int n = camera_subpath(*scene, *sampler, film_pos, cfg, path);
        if (n < 3) return std::nullopt;
        auto uv = floor_uv(path[2]);
        if (!uv) return std::nullopt;
        const double expect = density(z0, z1, path[2].p, &path.e[1].d);
        ++checked;
        if (!close(path[2].pdf_fwd, expect, 1e-3) && !mismatches++)
            first_mismatch =
                fmt::format("pdf_fwd z2 {} (expected {}) at ({}, {}, {})", path[2].pdf_fwd, expect,
                            path[2].p.x, path[2].p.y, path[2].p.z);
        return uv;
    };
    auto pdf_uv = [&](const Vec2 &uv) { return 4 * density(z0, z1, floor_point(uv), nullptr); };
    const test::Chi2Result r = test::chi2_square(sample, pdf_uv, chi2_options(300000));
    std::printf("%s\n", r.message.c_str());
    EXPECT_TRUE(r.passed) << r.message;
    EXPECT_GT(checked, 30000);
    EXPECT_EQ(mismatches, 0) << first_mismatch;
}

} // namespace

TEST(StrategyDensity, CameraVertexAfterADiffuseBounce) {
    check_camera_vertex(R"(<bsdf type="diffuse"/>)", [](const PathVertex &, const PathVertex &z1,
                                                        const Vec3 &p, const Vec3 *traced) {
        return lambert_area_density(z1.p, Vec3(0, 0, -1), p, traced);
    });
}

TEST(StrategyDensity, CameraVertexSampledByAGlossyBSDF) {
    // The BSDF's own solid-angle pdf (checked by the BSDF chi-square tests) converted to area:
    // this checks the walk's measure conversion and its cached density against the sampling.
    check_camera_vertex(
        R"(<bsdf type="roughconductor"><string name="distribution" value="beckmann"/>
             <float name="alpha" value="0.3"/></bsdf>)",
        [](const PathVertex &z0, const PathVertex &z1, const Vec3 &p, const Vec3 *traced) {
            const Vec3 d = p - z1.p;
            const double d2 = squared_norm(d);
            const Vec3 w = d / std::sqrt(d2), wo = traced ? *traced : w;
            const Vec3 wi = normalize(z0.p - z1.p);
            const double pdf_w = z1.si.bsdf()->pdf(BSDFContext{TransportMode::Radiance}, z1.si,
                                                   z1.si.to_local(wi), z1.si.to_local(wo));
            const double cp = -w.y;
            return cp > 0 ? pdf_w * cp / d2 : 0.0;
        });
}

// --- A medium vertex (issue 7) -------------------------------------------------------------------
// A pinhole camera inside unbounded fog (sigma_t = 1, albedo 0.8: Mitsuba's sampling weight 0.8,
// HG g = 0.5). Camera subpaths through the film centre: z_1 is a medium vertex on the fixed
// central ray, z_2 a medium vertex sampled from it by the phase function and a free-flight
// distance. Its position relative to z_1 is histogrammed over (u, v) = ((cos theta + 1) / 2,
// 1 - exp(-t)), theta the deflection angle and t the distance; with sigma_t = 1 the density is
// 0.8 * 4 pi * HG(cos theta), independent of v (the rest, 0.2, is the walk passing to infinity:
// the failure cell). Every z_1 and z_2 is checked against its volume density written down here
// (sensor or phase density / t^2 times 0.8 exp(-t)), and z_1's reverse density (sampled from
// z_2 through the phase function at z_2 towards z_3) likewise.

namespace {

double hg(double g, double cos_theta) {
    return (1 - g * g) / (4 * Pi * std::pow(1 + g * g - 2 * g * cos_theta, 1.5));
}

} // namespace

TEST(StrategyDensity, MediumVertexByDistanceAndPhaseSampling) {
    constexpr double G = 0.5, W = 0.8;
    auto scene = load_scene_string(R"(<scene version="0.6.0">
  <medium type="homogeneous" id="fog"><rgb name="sigmaS" value="0.8, 0.8, 0.8"/>
    <rgb name="sigmaA" value="0.2, 0.2, 0.2"/><phase type="hg"><float name="g" value="0.5"/></phase></medium>
  <sensor type="perspective"><float name="fov" value="40"/><ref id="fog"/>
    <transform name="toWorld"><lookat origin="0, 0, 0" target="0, 0, 1" up="0, 1, 0"/></transform>
    <sampler type="independent"><integer name="sampleCount" value="1"/></sampler>
    <film type="hdrfilm"><integer name="width" value="16"/><integer name="height" value="16"/></film>
  </sensor>
  <shape type="sphere"><point name="center" x="0" y="0" z="-1000"/><float name="radius" value="0.01"/>
    <bsdf type="diffuse"/></shape>
</scene>)",
                                   "medium_density.xml");
    ASSERT_TRUE(scene->has_media());
    auto sampler = scene->sensor().sampler().clone();
    Subpath path;
    WalkSettings cfg;
    cfg.max_vertices = 4;
    cfg.rr_depth = 100;
    uint32_t index = 0;
    int checked = 0, mismatches = 0;
    std::string first_mismatch;
    auto check = [&](const char *what, double cached, double expected) {
        if (close(cached, expected, 1e-6)) return;
        if (!mismatches++)
            first_mismatch = fmt::format("{}: cached {}, expected {}", what, cached, expected);
    };
    auto sample = [&](PCG32 &) -> std::optional<Vec2> {
        // Condition on z_1 being a medium vertex (z_2's distribution given z_1 does not depend
        // on it).
        int n = 0;
        for (int tries = 0; tries < 100; ++tries) {
            sampler->start(9, Vec2i(8, 8), index++);
            n = camera_subpath(*scene, *sampler, Vec2(8, 8), cfg, path);
            if (n >= 2 && path[1].kind == VertexKind::Medium) break;
        }
        if (n < 2 || path[1].kind != VertexKind::Medium) return std::nullopt;
        const PathVertex &z0 = path[0], &z1 = path[1];
        const double t1 = norm(z1.p - z0.p);
        const Vec3 d1 = (z1.p - z0.p) / t1;
        check("z1 pdf_fwd", z1.pdf_fwd,
              scene->sensor().pdf_direction(z0.p, d1) / (t1 * t1) * W * std::exp(-t1));
        if (n < 3 || path[2].kind != VertexKind::Medium) return std::nullopt;
        const PathVertex &z2 = path[2];
        const double t2 = norm(z2.p - z1.p);
        const Vec3 d2 = (z2.p - z1.p) / t2;
        const double cos_theta = std::clamp(dot(d1, d2), -1.0, 1.0);
        check("z2 pdf_fwd", z2.pdf_fwd, hg(G, cos_theta) / (t2 * t2) * W * std::exp(-t2));
        if (n >= 4) {
            const Vec3 d3 = normalize(path[3].p - z2.p);
            // The reverse walk arrives at z_2 along -d3 and turns towards z_1 (direction -d2).
            check("z1 pdf_rev", z1.pdf_rev,
                  hg(G, dot(-d3, -d2)) / (t2 * t2) * W * std::exp(-t2));
        }
        ++checked;
        return Vec2((cos_theta + 1) / 2, 1 - std::exp(-t2));
    };
    auto pdf_uv = [&](const Vec2 &uv) { return W * 4 * Pi * hg(G, 2 * uv.x - 1); };
    const test::Chi2Result r = test::chi2_square(sample, pdf_uv, chi2_options(200000));
    std::printf("%s\n", r.message.c_str());
    EXPECT_TRUE(r.passed) << r.message;
    EXPECT_GT(checked, 100000);
    EXPECT_EQ(mismatches, 0) << first_mismatch << " of " << checked;
}
