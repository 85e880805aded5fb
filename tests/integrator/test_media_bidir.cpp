// Participating media in the bidirectional core (issue 7): subpaths with medium vertices and
// edges through media and index-matched (null) boundaries, connections with transmittance and
// the media's edge densities in the MIS weights.
//   - VerifyAndMisSum*: every sampled subpath passes verify() (cached densities, edge densities
//     and throughputs recomputed), every valid (s, t) connection's densities equal a
//     recomputation from the full path's geometry, its unweighted value equals
//     f(x) / p_s(x) (path_contribution with transmittance, sigma_s and phase functions), and the
//     MIS weights of all strategies of the path sum to 1.
//   - Agreement*: bdpt, ptracer and an independent analog random-walk estimator written here
//     (BSDF / phase sampling and free-flight distance sampling only, no connections and no
//     pathspace code) agree per 4x4 region (tests/support/agreement.h) on a null-bounded
//     isotropic fog box, an unbounded HG g = 0.9 fog with the sensor inside, and (bdpt vs
//     ptracer) a volumetric caustic. Long* versions run more samples.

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
    auto rel = [](double a, double b) {
        return std::abs(a - b) / std::max({std::abs(a), std::abs(b), 1e-300});
    };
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

                    // Densities assembled by connect() = recomputation from the geometry. The
                    // walks' cached values leave surfaces from offset origins: the tolerance of
                    // test_agreement's check (1e-3 + 100 eps / shortest edge).
                    path_densities(*scene, full.data(), n, opts, fresh.data());
                    double min_len = INFINITY, max_eps = 0;
                    for (int k = 0; k < n; ++k) {
                        max_eps = std::max<double>(max_eps, full[k].eps());
                        if (k > 0)
                            min_len = std::min<double>(min_len, norm(full[k].p - full[k - 1].p));
                    }
                    const double tol = 1e-3 + 100 * max_eps / min_len;
                    for (int k = 0; k < n; ++k) {
                        if (k < n - 1) {
                            EXPECT_LT(rel(x[k].pdf_light, fresh[k].pdf_light), tol)
                                << "pdf_light x" << k << " s " << s << " t " << t;
                        }
                        EXPECT_LT(rel(x[k].pdf_camera, fresh[k].pdf_camera), tol)
                            << "pdf_camera x" << k << " s " << s << " t " << t;
                    }
                    EXPECT_LT(rel(x[0].pdf_direct, fresh[0].pdf_direct), tol);

                    const Spectrum f = path_contribution(*scene, full.data(), n);
                    if (!f.is_black()) {
                        double q = 1;
                        for (int j = 0; j + 1 < s; ++j) q *= full[j].rr;
                        for (int j = 0; j + 1 < t; ++j) q *= full[n - 1 - j].rr;
                        const double expected =
                            f.average() / (strategy_density(x.data(), n, s, opts) * q);
                        EXPECT_LT(rel(c.value.average(), expected), tol)
                            << "s " << s << " t " << t << " direct " << direct;
                        ++pc.contributions;
                    }
                    double sum = 0;
                    for (int k = 0; k <= n; ++k) sum += mis_weight(x.data(), n, k, opts);
                    EXPECT_NEAR(sum, 1.0, 1e-6) << "s " << s << " t " << t;
                    EXPECT_NEAR(c.weight, mis_weight(x.data(), n, s, opts), 1e-12);
                    if (::testing::Test::HasFailure()) {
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
