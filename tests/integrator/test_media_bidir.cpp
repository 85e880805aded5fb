// Participating media in the bidirectional core (issue 7): subpaths with medium vertices and
// edges through media and index-matched (null) boundaries, connections with transmittance and
// the media's edge densities in the MIS weights.
//   - MediaPaths.VerifyAndMisSum*: every sampled subpath passes verify() (cached densities, edge
//     densities and throughputs recomputed), every valid (s, t) connection's densities equal a
//     recomputation from the full path's geometry, its unweighted value equals f(x) / p_s(x)
//     (path_contribution with transmittance, sigma_s and phase functions), and the MIS weights
//     of all strategies of the path sum to 1 (fog box, HG fog around the sensor, volumetric
//     caustic).
//   - MediaAgreement.*: bdpt, ptracer and an independent analog random-walk estimator written
//     here (BSDF / phase sampling and free-flight distance sampling only, no connections and no
//     pathspace code) agree per 4x4 region (tests/support/agreement.h) on a null-bounded
//     isotropic fog box and its HG g = 0.9 variant, bdpt and the analog estimator on unbounded
//     HG fog around the sensor, bdpt and ptracer on a volumetric caustic; bdpt against volpath,
//     and pssmlt, mlt and erpt against bdpt on the fog box.
//   - LongMediaReference: the shared volumetric-caustic scene against Mitsuba 0.6's bdpt.
// Long* versions run more samples.

#include "speculum/bsdf/bsdf.h"
#include "speculum/emitter/emitter.h"
#include "speculum/geometry/shape.h"
#include "speculum/image/image.h"
#include "speculum/integrator/integrator.h"
#include "speculum/medium/medium.h"
#include "speculum/pathspace/bidir.h"
#include "speculum/sampler/sampler.h"
#include "speculum/scene/loader.h"
#include "speculum/scene/scene.h"
#include "speculum/sensor/sensor.h"
#include "support/agreement.h"
#include "support/reference_check.h"

#include <fmt/format.h>
#include <gtest/gtest.h>

#include <cmath>

using namespace speculum;
using namespace speculum::test;

namespace {

// --- Path-space checks --------------------------------------------------------------------------

struct PathCounts {
    int connections = 0, contributions = 0, medium_vertices = 0, medium_connections = 0;
};

PathCounts check_paths(SceneFn fn, int max_depth, int samples, uint64_t seed) {
    auto scene = load_scene_string(fn(integrator_block("bdpt", max_depth), 16, 16), "media.xml");
    EXPECT_TRUE(scene->has_media());
    IndependentSampler sampler(1);
    WalkSettings cam_cfg, light_cfg;
    cam_cfg.max_vertices = max_depth + 1;
    light_cfg.max_vertices = max_depth;
    cam_cfg.rr_depth = light_cfg.rr_depth = 2;
    Subpath cam, light;
    std::vector<MisVertex> x(64), fresh(64);
    std::vector<PathVertex> full(64);
    StrategyOptions opts;
    PathCounts pc;
    for (int i = 0; i < samples; ++i) {
        sampler.start(seed, Vec2i(i % 16, (i / 16) % 16), uint32_t(i));
        const Vec2 pos(Float(i % 16) + sampler.next_1d(), Float((i / 16) % 16) + sampler.next_1d());
        const int nc = camera_subpath(*scene, sampler, pos, cam_cfg, cam);
        const int nl = light_subpath(*scene, sampler, light_cfg, light);
        const std::string ec = verify(*scene, cam, TransportMode::Radiance);
        EXPECT_EQ(ec, "") << "camera subpath " << i;
        const std::string el = verify(*scene, light, TransportMode::Importance);
        EXPECT_EQ(el, "") << "light subpath " << i;
        if (!ec.empty() || !el.empty()) {
            for (const Subpath *sp : {&cam, &light})
                for (int k = 0; k < sp->n; ++k)
                    fmt::print(
                        "v{} kind {} p ({}, {}, {}) pdf_fwd {} medium {} | edge len {} pdf {} {}\n",
                        k, int((*sp)[k].kind), (*sp)[k].p.x, (*sp)[k].p.y, (*sp)[k].p.z,
                        (*sp)[k].pdf_fwd, (const void *)(*sp)[k].medium, sp->e[k].length,
                        sp->e[k].pdf_fwd, sp->e[k].pdf_rev);
            return pc;
        }
        for (int k = 0; k < nc; ++k) pc.medium_vertices += cam[k].kind == VertexKind::Medium;
        for (int k = 0; k < nl; ++k) pc.medium_vertices += light[k].kind == VertexKind::Medium;
        for (int t = 1; t <= nc; ++t)
            for (int s = 0; s <= nl; ++s) {
                if (s + t < 2 || s + t - 1 > max_depth) continue;
                for (bool direct : {true, false}) {
                    opts.sample_direct = direct;
                    const Connection c = connect(*scene, sampler, light, s, cam, t, direct, opts,
                                                 x.data(), full.data());
                    if (!c.valid) continue;
                    ++pc.connections;
                    const int n = s + t;
                    bool any_medium = false;
                    for (int k = 0; k < n; ++k) any_medium |= full[k].kind == VertexKind::Medium;
                    pc.medium_connections += any_medium;

                    bool contributed = false;
                    EXPECT_TRUE(connection_consistent(*scene, full.data(), x.data(), s, t, opts,
                                                      c.value, contributed))
                        << "direct " << direct;
                    pc.contributions += contributed;
                    EXPECT_NEAR(c.weight, mis_weight(x.data(), n, s, opts), 1e-12);
                    if (::testing::Test::HasFailure()) {
                        path_densities(*scene, full.data(), n, opts, fresh.data());
                        for (int k = 0; k < n; ++k)
                            fmt::print(
                                "x{} kind {} p ({}, {}, {}) medium {} delta {} L {} C {} / {} {}\n",
                                k, int(full[k].kind), full[k].p.x, full[k].p.y, full[k].p.z,
                                (const void *)full[k].medium, full[k].delta, x[k].pdf_light,
                                x[k].pdf_camera, fresh[k].pdf_light, fresh[k].pdf_camera);
                        for (int k = 0; k < nc; ++k)
                            fmt::print(
                                "cam v{} kind {} medium {} e len {} medium {} pdf {} {} T {}\n", k,
                                int(cam[k].kind), (const void *)cam[k].medium, cam.e[k].length,
                                (const void *)cam.e[k].medium, cam.e[k].pdf_fwd, cam.e[k].pdf_rev,
                                cam.e[k].transmittance.r);
                        return pc;
                    }
                }
            }
    }
    return pc;
}

void expect_counts(const PathCounts &pc, int samples) {
    fmt::print("connections {}, with medium vertices {}, contributions {}, medium vertices {}\n",
               pc.connections, pc.medium_connections, pc.contributions, pc.medium_vertices);
    EXPECT_GT(pc.connections, samples / 2);
    EXPECT_GT(pc.medium_connections, samples / 10);
    EXPECT_GT(pc.contributions, samples / 10);
}

} // namespace

TEST(MediaPaths, VerifyAndMisSumFogBox) {
    const PathCounts pc = check_paths(fog_box_scene, 6, 2000, 11);
    expect_counts(pc, 2000);
}
TEST(MediaPaths, VerifyAndMisSumHG) {
    const PathCounts pc = check_paths(hg_fog_scene, 6, 2000, 12);
    expect_counts(pc, 2000);
}
TEST(MediaPaths, VerifyAndMisSumVolumetricCaustic) {
    const PathCounts pc = check_paths(volumetric_caustic_scene, 7, 2000, 13);
    expect_counts(pc, 2000);
}

// --- Agreement ----------------------------------------------------------------------------------

namespace {

/// An analog estimator independent of the bidirectional core: camera rays scattered by BSDF and
/// phase-function sampling, distances by Medium::sample_distance, index-matched boundaries
/// passed, emission added where a ray meets an emitter; paths of at most `max_depth` edges,
/// each crossed boundary counting as one more (Mitsuba's depth).
Spectrum analog_radiance(const Scene &scene, Sampler &sampler, const Vec2 &pos, int max_depth) {
    auto cs = scene.sensor().sample_ray(pos, sampler.next_2d());
    if (!cs) return {};
    Ray ray = cs->ray;
    Spectrum beta = cs->weight, L;
    const Medium *medium = scene.sensor().medium();
    int edges = 1;
    for (int guard = 0; guard < 10000; ++guard) {
        SurfaceInteraction si;
        const bool hit = scene.intersect(ray, si);
        if (medium) {
            const MediumSample ms =
                medium->sample_distance(Ray(ray.o, ray.d), hit ? si.t : Infinity, sampler);
            beta *= ms.weight;
            if (beta.is_black()) break;
            if (ms.scattered) {
                if (edges >= max_depth) break;
                auto ps = medium->phase().sample(-ray.d, sampler.next_2d());
                if (!ps) break;
                beta *= ps->weight;
                ray = Ray(ray.o + ray.d * ms.t, ps->wo);
                ++edges;
                continue;
            }
        }
        if (!hit) break;
        if (const Emitter *e = si.emitter()) L += beta * e->eval(si, si.wi);
        const BSDF *bsdf = si.bsdf();
        if (!bsdf) break;
        const bool transition = si.shape->interior() || si.shape->exterior();
        if (bsdf->flags() == BSDFFlags::Null) {
            // Mitsuba counts the crossing as a path vertex (maxDepth).
            if (edges >= max_depth) break;
            ++edges;
            if (transition) medium = si.target_medium(ray.d);
            ray = si.spawn_ray(ray.d);
            continue;
        }
        if (edges >= max_depth) break;
        const Float u_lobe = sampler.next_1d();
        auto bs = bsdf->sample(BSDFContext{}, si, si.to_local(si.wi), u_lobe, sampler.next_2d());
        if (!bs) break;
        beta *= bs->weight;
        const Vec3 wo = si.to_world(bs->wo);
        if (transition) medium = si.target_medium(wo);
        ray = si.spawn_ray(wo);
        ++edges;
    }
    return L;
}

/// Region statistics of the analog estimator (as render_stats_xml gathers them).
RegionStats analog_stats(SceneFn fn, int max_depth, int spp, int K, int w, int h, uint64_t seed0) {
    auto scene = load_scene_string(fn(integrator_block("bdpt", max_depth), w, h), "analog.xml");
    constexpr int R = 4;
    RegionStats st;
    st.rw = w / R;
    st.rh = h / R;
    const size_t nr = size_t(st.rw) * st.rh;
    RegionAccumulator acc(st.rw, st.rh);
    IndependentSampler sampler(1);
    for (int k = 0; k < K; ++k) {
        std::vector<double> region(nr);
        for (int y = 0; y < h; ++y)
            for (int x = 0; x < w; ++x)
                for (int i = 0; i < spp; ++i) {
                    sampler.start(seed0 + 7919 * k, Vec2i(x, y), uint32_t(i));
                    const Float ux = sampler.next_1d(), uy = sampler.next_1d();
                    const Spectrum L =
                        analog_radiance(*scene, sampler, Vec2(x + ux, y + uy), max_depth);
                    region[(y / R) * st.rw + x / R] += L.average() / (spp * R * R);
                }
        acc.add(region);
    }
    return acc.finish();
}

struct MediaBudget {
    int bdpt_spp, ptracer_spp, analog_spp, K;
};

/// bdpt against ptracer and / or the analog estimator. A sensor inside a medium gives light
/// tracing infinite variance (medium vertices next to the lens splat with 1 / d^2, whose square
/// is not integrable over the volume): ptracer is left out there, its K-seed variance would
/// mean nothing.
void check_media_scene(SceneFn fn, uint64_t seed, int max_depth, const MediaBudget &bud,
                       bool with_ptracer, bool with_analog) {
    constexpr int W = 32, H = 32;
    uint64_t invalid = 0;
    const RegionStats b =
        render_stats(fn, "bdpt", max_depth, bud.bdpt_spp, bud.K, W, H, seed, &invalid);
    fmt::print("image mean: bdpt {:.5f} +- {:.5f}\n", b.image_mean, std::sqrt(b.image_var));
    EXPECT_GT(b.image_mean, 0);
    RegionStats p;
    if (with_ptracer) {
        p = render_stats(fn, "ptracer", max_depth, bud.ptracer_spp, bud.K, W, H, seed + 1,
                         &invalid);
        fmt::print("image mean: ptracer {:.5f} +- {:.5f}\n", p.image_mean, std::sqrt(p.image_var));
        expect_agree(b, p, bud.K, "bdpt vs ptracer");
    }
    EXPECT_EQ(invalid, 0u);
    if (with_analog) {
        const RegionStats a = analog_stats(fn, max_depth, bud.analog_spp, bud.K, W, H, seed + 2);
        fmt::print("image mean: analog {:.5f} +- {:.5f}\n", a.image_mean, std::sqrt(a.image_var));
        expect_agree(b, a, bud.K, "bdpt vs analog");
        if (with_ptracer) expect_agree(p, a, bud.K, "ptracer vs analog");
    }
}

constexpr MediaBudget ShortMedia{16, 16, 96, 8};
constexpr MediaBudget LongMedia{128, 128, 1024, 16};

} // namespace

TEST(MediaAgreement, FogBox) {
    check_media_scene(fog_box_scene, 100, 5, ShortMedia, true, true);
}
TEST(MediaAgreement, HGBox) {
    check_media_scene(hg_box_scene, 150, 5, ShortMedia, true, true);
}
TEST(MediaAgreement, HGFogAroundTheSensor) {
    check_media_scene(hg_fog_scene, 200, 5, ShortMedia, false, true);
}
TEST(MediaAgreement, VolumetricCaustic) {
    check_media_scene(volumetric_caustic_scene, 300, 6, ShortMedia, true, false);
}
// volpath (Mitsuba's volumetric path tracer, an independent implementation) counts
// index-matched crossings as depth steps, the bidirectional core does not: unbounded depth.
TEST(MediaAgreement, BDPTAgreesWithVolpathFogBox) {
    const RegionStats b = render_stats(fog_box_scene, "bdpt", -1, 8, 8, 32, 32, 400);
    const RegionStats v = render_stats(fog_box_scene, "volpath", -1, 16, 8, 32, 32, 401);
    fmt::print("image means: bdpt {:.5f} +- {:.5f}, volpath {:.5f} +- {:.5f}\n", b.image_mean,
               std::sqrt(b.image_var), v.image_mean, std::sqrt(v.image_var));
    expect_agree(b, v, 8, "bdpt vs volpath");
}

// pssmlt samples its paths with the bidirectional core (BidirPathSampler): its media come with
// it. Stationarity against bdpt as in test_pssmlt, with the direct component in the chains
// (directSamples = -1): the separate direct pass (markov_driver's render_direct) is the surface
// path tracer, which ignores media.
TEST(MediaAgreement, PSSMLTAgreesWithBDPTFogBox) {
    const std::string block = R"(<integrator type="pssmlt"><integer name="maxDepth" value="5"/>)"
                              R"(<integer name="luminanceSamples" value="5000"/>)"
                              R"(<integer name="directSamples" value="-1"/></integrator>)";
    uint64_t invalid = 0;
    const RegionStats b = render_stats(fog_box_scene, "bdpt", 5, 16, 8, 16, 16, 500);
    const RegionStats m = render_stats_xml(fog_box_scene, block, 64, 8, 16, 16, 501, &invalid);
    fmt::print("image means: bdpt {:.5f} +- {:.5f}, pssmlt {:.5f} +- {:.5f}\n", b.image_mean,
               std::sqrt(b.image_var), m.image_mean, std::sqrt(m.image_var));
    expect_agree(b, m, 8, "bdpt vs pssmlt");
    EXPECT_EQ(invalid, 0u);
}

// The same with Mitsuba's default separate direct pass (directSamples = 16): in a scene with
// media it is BDPT at maxDepth 2 (crossings counted), so single scattering and attenuated
// direct light are neither lost nor counted twice.
TEST(MediaAgreement, PSSMLTWithSeparateDirectPassAgreesWithBDPTFogBox) {
    const std::string block = R"(<integrator type="pssmlt"><integer name="maxDepth" value="5"/>)"
                              R"(<integer name="luminanceSamples" value="5000"/></integrator>)";
    uint64_t invalid = 0;
    const RegionStats b = render_stats(fog_box_scene, "bdpt", 5, 16, 8, 16, 16, 510);
    const RegionStats m = render_stats_xml(fog_box_scene, block, 64, 8, 16, 16, 511, &invalid);
    fmt::print("image means: bdpt {:.5f} +- {:.5f}, pssmlt+direct {:.5f} +- {:.5f}\n", b.image_mean,
               std::sqrt(b.image_var), m.image_mean, std::sqrt(m.image_var));
    expect_agree(b, m, 8, "bdpt vs pssmlt with direct pass");
    EXPECT_EQ(invalid, 0u);
}

// Path-space MLT and ERPT with their default mutations (the perturbations in media are tested
// on their own in test_media_mcmc); the direct component stays in the chains (directSamples =
// -1, see above).
void check_mcmc_fog_box(const std::string &type, const std::string &extra, int spp, uint64_t seed,
                        int direct_samples = -1) {
    const std::string block =
        fmt::format(R"(<integrator type="{}"><integer name="maxDepth" value="5"/>)"
                    R"(<integer name="luminanceSamples" value="20000"/>)"
                    R"(<integer name="directSamples" value="{}"/>{}</integrator>)",
                    type, direct_samples, extra);
    uint64_t invalid = 0;
    const RegionStats b = render_stats(fog_box_scene, "bdpt", 5, 16, 8, 16, 16, seed);
    const RegionStats m =
        render_stats_xml(fog_box_scene, block, spp, 8, 16, 16, seed + 1, &invalid);
    fmt::print("image means: bdpt {:.5f} +- {:.5f}, {} {:.5f} +- {:.5f}\n", b.image_mean,
               std::sqrt(b.image_var), type, m.image_mean, std::sqrt(m.image_var));
    expect_agree(b, m, 8, ("bdpt vs " + type).c_str());
    EXPECT_EQ(invalid, 0u);
}

TEST(MediaAgreement, MLTAgreesWithBDPTFogBox) {
    check_mcmc_fog_box("mlt", "", 64, 600);
}
// With the separate direct pass (volpath at depth 2) the bidirectional mutation must still
// reach the 2-edge paths that index-matched crossings make deeper than 2.
TEST(MediaAgreement, MLTWithSeparateDirectPassAgreesWithBDPTFogBox) {
    check_mcmc_fog_box("mlt", "", 64, 620, 16);
}
TEST(MediaAgreement, ERPTAgreesWithBDPTFogBox) {
    check_mcmc_fog_box("erpt",
                       R"(<integer name="chainLength" value="20"/>)"
                       R"(<boolean name="bidirectionalMutation" value="true"/>)",
                       8, 700);
}

TEST(LongMediaAgreement, FogBox) {
    check_media_scene(fog_box_scene, 1100, 8, LongMedia, true, true);
}
TEST(LongMediaAgreement, HGBox) {
    check_media_scene(hg_box_scene, 1150, 8, LongMedia, true, true);
}
TEST(LongMediaAgreement, HGFogAroundTheSensor) {
    check_media_scene(hg_fog_scene, 1200, 8, LongMedia, false, true);
}
TEST(LongMediaAgreement, VolumetricCaustic) {
    check_media_scene(volumetric_caustic_scene, 1300, 8, LongMedia, true, false);
}

// The shared volumetric-caustic scene (a glass sphere in a fog-filled Cornell box behind a null
// front wall) against its Mitsuba 0.6 bdpt reference (refs/README.md; bdpt maxDepth 7). The
// relMSE bar's Mitsuba figure: chunk-to-chunk relMSE 0.0018-0.0020 at ~120 spp per chunk, i.e.
// ~0.00095 per chunk against the 966-spp average, ~0.0018 at 64 spp. Measured (48 spp, seed 3):
// mean ratio 1.0001, relMSE 0.0025. Without counting the null front wall in maxDepth (as
// Mitsuba does, Connection::depth) the image was 9 % too bright.
TEST(LongMediaReference, VolumetricCausticBDPT16spp) {
    const test::ReferenceCase ref{"volumetric-caustic", 7, {256, 256}, 0.0018};
    test::check_reference("bdpt", ref, 16, /*seed=*/1);
}
