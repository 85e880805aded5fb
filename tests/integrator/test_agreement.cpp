// The cross-integrator agreement suite (issue 4): path, ptracer and bdpt render the same small
// scenes, and every pair is compared per 4x4 region with a Z-test whose variance comes from K
// independent seeds and whose threshold is the normal quantile with a Sidak correction over the
// regions (as Mitsuba 3's test_renders.py), widened to the Student-t quantile with Welch's degrees
// of freedom since the variances are estimated from K seeds; the image means must agree within a
// few standard errors. The scenes include the asymmetric cases a furnace misses: a point light,
// glass with eta 1.5 over a diffuse plane (caustics), glossy interreflection, a thin lens, and a
// mesh with interpolated shading normals. Long* versions run more samples (ctest label "long").
// Also: MIS weights of all strategies of sampled paths sum to 1, and verify() accepts every
// subpath the walks produce.

#include "speculum/image/image.h"
#include "speculum/integrator/integrator.h"
#include "speculum/pathspace/bidir.h"
#include "speculum/sampler/sampler.h"
#include "speculum/scene/loader.h"
#include "speculum/scene/scene.h"
#include "support/agreement.h"

#include <fmt/format.h>
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>

using namespace speculum;
using namespace speculum::test;

namespace {

struct Budget {
    int path_spp, ptracer_spp, bdpt_spp, K;
};

/// Compares the integrators on one scene. ptracer is left out where pinhole-visible specular
/// surfaces (glass seen directly) make light tracing miss paths by construction.
void check_scene(SceneFn fn, uint64_t seed, int max_depth, const Budget &bud,
                 bool with_ptracer = true, int w = 32, int h = 32) {
    uint64_t invalid = 0;
    const RegionStats p =
        render_stats(fn, "path", max_depth, bud.path_spp, bud.K, w, h, seed + 11, &invalid);
    const RegionStats b =
        render_stats(fn, "bdpt", max_depth, bud.bdpt_spp, bud.K, w, h, seed + 23, &invalid);
    expect_agree(p, b, bud.K, "path vs bdpt");
    if (with_ptracer) {
        const RegionStats l = render_stats(fn, "ptracer", max_depth, bud.ptracer_spp, bud.K, w, h,
                                           seed + 37, &invalid);
        expect_agree(p, l, bud.K, "path vs ptracer");
        expect_agree(b, l, bud.K, "bdpt vs ptracer");
    }
    EXPECT_EQ(invalid, 0u);
}

const Budget Short{8, 8, 4, 16};
const Budget Long{64, 64, 32, 32};

} // namespace

TEST(Agreement, CornellBox) {
    check_scene(cornell_scene, 1000, 5, Short);
}
// A crop window: light-image splats (ptracer, bdpt's t = 1) estimate each pixel with the whole
// film's pixel count over the number of light paths, not the window's (a window of a quarter of
// the film was 4x too dark on the light-traced part before).
TEST(Agreement, CropWindow) {
    check_scene(cropped_cornell_scene, 1500, 5, Short, true, 16, 16);
}
TEST(Agreement, PointLight) {
    check_scene(point_light_scene, 2000, 5, Short);
}
TEST(Agreement, GlassCaustic) {
    check_scene(glass_scene, 3000, 6, Short, false);
}
TEST(Agreement, GlossyInterreflection) {
    check_scene(glossy_scene, 4000, 5, Short);
}
TEST(Agreement, ThinLens) {
    check_scene(thinlens_scene, 5000, 4, Short);
}
TEST(Agreement, ShadingNormalsMesh) {
    check_scene(mesh_scene, 6000, 5, Short);
}
TEST(Agreement, CoarseShadingNormals) {
    check_scene(coarse_mesh_scene, 7777, 5, Short);
}
TEST(Agreement, ShadingNormalsGlassMesh) {
    check_scene(glass_mesh_scene, 7000, 6, Short, false);
}
// Emitters at infinity: light subpaths start on the bounding-sphere disk, escaped camera paths
// end on the environment. The environment is visible directly in these views, which light tracing
// cannot reach (no s = 1, t = 1 for emitters at infinity; t = 0 is no strategy): ptracer is
// compared only under the directional light, which the camera cannot see.
TEST(Agreement, ConstantEnvironment) {
    check_scene(constant_scene, 15000, 5, Short, false);
}
TEST(Agreement, EnvironmentMap) {
    check_scene(envmap_scene, 16000, 5, Short, false);
}
TEST(Agreement, DirectionalLight) {
    check_scene(directional_scene, 17000, 5, Short);
}

TEST(LongAgreement, CornellBox) {
    check_scene(cornell_scene, 8000, -1, Long, true, 64, 48);
}
TEST(LongAgreement, PointLight) {
    check_scene(point_light_scene, 9000, -1, Long, true, 64, 48);
}
TEST(LongAgreement, GlassCaustic) {
    check_scene(glass_scene, 10000, 8, Long, false, 64, 48);
}
TEST(LongAgreement, GlossyInterreflection) {
    check_scene(glossy_scene, 11000, 8, Long, true, 64, 48);
}
TEST(LongAgreement, ThinLens) {
    check_scene(thinlens_scene, 12000, 6, Long, true, 64, 48);
}
TEST(LongAgreement, ShadingNormalsMesh) {
    check_scene(mesh_scene, 13000, 8, Long, true, 64, 48);
}
TEST(LongAgreement, CoarseShadingNormals) {
    check_scene(coarse_mesh_scene, 17777, 5, Long, true, 64, 48);
}
TEST(LongAgreement, ShadingNormalsGlassMesh) {
    check_scene(glass_mesh_scene, 14000, 8, Long, false, 64, 48);
}
TEST(LongAgreement, ConstantEnvironment) {
    check_scene(constant_scene, 18000, -1, Long, false, 64, 48);
}
TEST(LongAgreement, EnvironmentMap) {
    check_scene(envmap_scene, 19000, 8, Long, false, 64, 48);
}
TEST(LongAgreement, DirectionalLight) {
    check_scene(directional_scene, 20000, -1, Long, true, 64, 48);
}

// The bdpt options change the strategies, not the answer.
TEST(Agreement, BDPTWithoutLightImage) {
    const RegionStats p = render_stats(cornell_scene, "path", 5, 8, 16, 32, 32, 8011);
    const RegionStats b =
        render_stats_xml(cornell_scene,
                         R"(<integrator type="bdpt"><integer name="maxDepth" value="5"/>)"
                         R"(<boolean name="lightImage" value="false"/></integrator>)",
                         4, 16, 32, 32, 8023);
    expect_agree(p, b, 16, "path vs bdpt without light image");
}
TEST(Agreement, BDPTWithoutSampleDirect) {
    const RegionStats p = render_stats(point_light_scene, "path", 5, 8, 16, 32, 32, 9011);
    const RegionStats b =
        render_stats_xml(point_light_scene,
                         R"(<integrator type="bdpt"><integer name="maxDepth" value="5"/>)"
                         R"(<boolean name="sampleDirect" value="false"/></integrator>)",
                         4, 16, 32, 32, 9023);
    expect_agree(p, b, 16, "path vs bdpt without direct sampling");
}

// --- Path space -------------------------------------------------------------------------------

namespace {

/// Samples subpaths in a suite scene (the glossy one has a sphere light, whose next-event
/// density differs from its light-tracing density): verify() on each, and for every valid (s, t)
/// connection the MIS weights of all strategies of that path sum to 1.
void check_paths(SceneFn fn, int max_depth, int samples) {
    auto scene = load_scene_string(fn(integrator_block("bdpt", max_depth), 16, 16), "paths.xml");
    IndependentSampler sampler(1);
    WalkSettings cam_cfg, light_cfg;
    cam_cfg.max_vertices = max_depth + 1;
    light_cfg.max_vertices = max_depth;
    cam_cfg.rr_depth = light_cfg.rr_depth = 2; // exercise the roulette factors too
    Subpath cam, light;
    std::vector<MisVertex> x(64), fresh(64);
    std::vector<PathVertex> full(64);
    StrategyOptions opts;
    int connections = 0, verified = 0, contributions = 0;
    for (int i = 0; i < samples; ++i) {
        sampler.start(5, Vec2i(i % 16, (i / 16) % 16), uint32_t(i));
        const Vec2 pos(Float(i % 16) + sampler.next_1d(), Float((i / 16) % 16) + sampler.next_1d());
        const int nc = camera_subpath(*scene, sampler, pos, cam_cfg, cam);
        const int nl = light_subpath(*scene, sampler, light_cfg, light);
        const std::string ec = verify(*scene, cam, TransportMode::Radiance);
        ASSERT_EQ(ec, "") << "camera subpath " << i;
        const std::string el = verify(*scene, light, TransportMode::Importance);
        ASSERT_EQ(el, "") << "light subpath " << i;
        verified += 2;
        for (int t = 1; t <= nc; ++t)
            for (int s = 0; s <= nl; ++s) {
                if (s + t < 2 || s + t - 1 > max_depth) continue;
                for (bool direct : {true, false}) {
                    opts.sample_direct = direct;
                    const Connection c = connect(*scene, sampler, light, s, cam, t, direct, opts,
                                                 x.data(), full.data());
                    if (!c.valid) continue;
                    ++connections;
                    const int n = s + t;

                    bool contributed = false;
                    ASSERT_TRUE(connection_consistent(*scene, full.data(), x.data(), s, t, opts,
                                                      c.value, contributed))
                        << "direct " << direct;
                    contributions += contributed;
                    ASSERT_NEAR(c.weight, mis_weight(x.data(), n, s, opts), 1e-12);
                    ASSERT_GT(c.weight, 0);
                }
            }
    }
    EXPECT_GT(connections, samples / 2);
    EXPECT_GT(contributions, samples / 10);
    EXPECT_EQ(verified, 2 * samples);
}

} // namespace

TEST(PathSpace, VerifyAndMisSumCornell) {
    check_paths(cornell_scene, 6, 3000);
}
TEST(PathSpace, VerifyAndMisSumPointLight) {
    check_paths(point_light_scene, 6, 3000);
}
TEST(PathSpace, VerifyAndMisSumGlass) {
    check_paths(glass_scene, 8, 3000);
}
TEST(PathSpace, VerifyAndMisSumGlossy) {
    check_paths(glossy_scene, 6, 3000);
}
TEST(PathSpace, VerifyAndMisSumThinLens) {
    check_paths(thinlens_scene, 6, 3000);
}
TEST(PathSpace, VerifyAndMisSumShadingNormals) {
    check_paths(coarse_mesh_scene, 6, 3000);
}
TEST(PathSpace, VerifyAndMisSumGlassMesh) {
    check_paths(glass_mesh_scene, 6, 3000);
}
TEST(PathSpace, VerifyAndMisSumConstant) {
    check_paths(constant_scene, 6, 3000);
}
TEST(PathSpace, VerifyAndMisSumEnvmap) {
    check_paths(envmap_scene, 6, 3000);
}
TEST(PathSpace, VerifyAndMisSumDirectional) {
    check_paths(directional_scene, 6, 3000);
}
