// The proposal densities that Q uses, against histograms of many proposals from a fixed x
// (chi-square, support/chi2.h):
// - bidirectional mutation with fixed choices (l = 1, kd = 2, ka = 2 on a 5-vertex path in an
//   empty box): the new vertex's position on the floor has density
//   (p_light(y_2) + p_camera(y_2)) / 2 (the two splits), each recomputed with vertex_pdf;
// - lens perturbation: the film offset, in (log r, angle) coordinates where Veach's 1/r
//   density on [r1, r2] is uniform;
// - caustic perturbation: the direction change at x_b, likewise in (log theta, azimuth), with
//   Veach's distance scaling of the angle range.

#include "mutation_support.h"

#include "speculum/mutation/bidirectional.h"
#include "speculum/mutation/caustic.h"
#include "speculum/mutation/lens.h"
#include "speculum/sensor/sensor.h"
#include "support/chi2.h"

#include <gtest/gtest.h>

#include <cmath>

using namespace speculum;
using namespace speculum::test;

namespace {

bool on_floor(const PathVertex &v) {
    return std::abs(v.p.y + 1) < 1e-4;
}
bool on_side_or_back(const PathVertex &v) {
    return v.kind == VertexKind::Surface &&
           (std::abs(std::abs(v.p.x) - 1) < 1e-4 || std::abs(v.p.z - 1) < 1e-4) && v.p.y < 0.9;
}

} // namespace

TEST(ProposalHistogram, BidirectionalNewVertexOnFloor) {
    auto scene = load(empty_box_scene(16, 16));
    const auto pool = path_pool(*scene, 3000, 4, 21);
    const Path *x = nullptr;
    for (const PooledPath &p : pool)
        if (p.path.n == 5 && on_side_or_back(p.path.x[1]) && on_side_or_back(p.path.x[3])) {
            x = &p.path;
            break;
        }
    ASSERT_NE(x, nullptr);
    BidirectionalMutation mut(MutatorSettings{});
    Path y;
    auto sample = [&](PCG32 &pcg) -> std::optional<Vec2> {
        IndependentSampler rng(1);
        rng.start(pcg.next_u32(), Vec2i(0, 0), 0);
        MutationRecord rec;
        if (!mut.sample_choice(*scene, rng, *x, y, rec, 1, 2, 2)) return std::nullopt;
        if (!on_floor(y.x[2])) return std::nullopt;
        return Vec2((y.x[2].p.x + 1) / 2, (y.x[2].p.z + 1) / 2);
    };
    // The density on the unit square: area density on the floor times 4 (the floor is 2 x 2).
    auto pdf = [&](const Vec2 &u) {
        PathVertex v;
        v.kind = VertexKind::Surface;
        v.p = Vec3(2 * u.x - 1, -1, 2 * u.y - 1);
        v.n = Vec3(0, 1, 0);
        const PathVertex *xv = x->x.data();
        const double pl = vertex_pdf(*scene, xv[1], &xv[0], v, TransportMode::Importance);
        const double pc = vertex_pdf(*scene, xv[3], &xv[4], v, TransportMode::Radiance);
        return 4 * 0.5 * (pl + pc);
    };
    Chi2Options opts;
    opts.samples = 200000;
    opts.res_x = opts.res_y = 16;
    const Chi2Result r = chi2_square(sample, pdf, opts);
    EXPECT_TRUE(r.passed) << r.message;
    std::printf("bidirectional floor vertex: %s\n", r.message.c_str());
}

TEST(ProposalHistogram, LensFilmOffset) {
    auto scene = load(empty_box_scene(32, 32));
    const auto pool = path_pool(*scene, 2000, 2, 22);
    const Path *x = nullptr;
    for (const PooledPath &p : pool) {
        const Vec2 f = p.path.film_pos();
        if (p.path.n == 3 && std::abs(p.path.x[1].p.z - 1) < 1e-4 && f.x > 10 && f.x < 22 &&
            f.y > 10 && f.y < 22) {
            x = &p.path;
            break;
        }
    }
    ASSERT_NE(x, nullptr);
    auto mut = make_mutator("lens", *scene, {});
    const LogRadius film = static_cast<LensPerturbation &>(*mut).sizes().film;
    Path y;
    auto sample = [&](PCG32 &pcg) -> std::optional<Vec2> {
        IndependentSampler rng(1);
        rng.start(pcg.next_u32(), Vec2i(0, 0), 0);
        MutationRecord rec;
        if (!mut->sample(*scene, rng, *x, y, rec)) return std::nullopt;
        const Vec2 d = y.film_pos() - x->film_pos();
        const double r = std::sqrt(d.x * d.x + d.y * d.y);
        const double phi = std::atan2(d.y, d.x);
        return Vec2(std::log(r / film.r1) / std::log(film.r2 / film.r1),
                    (phi < 0 ? phi + 2 * M_PI : phi) / (2 * M_PI));
    };
    // Veach's density g(r) = 1 / (2 pi r^2 ln(r2 / r1)) in the film plane is uniform here.
    Chi2Options opts;
    opts.samples = 200000;
    opts.res_x = opts.res_y = 16;
    const Chi2Result r = chi2_square(
        sample, [](const Vec2 &) { return 1.0; }, opts);
    EXPECT_TRUE(r.passed) << r.message;
    std::printf("lens film offset: %s\n", r.message.c_str());
}

TEST(ProposalHistogram, CausticDirectionChange) {
    // A point light above a large glass pane, a floor below it and a camera between the two:
    // caustic paths L S D E whose perturbations all stay valid.
    auto scene = load(R"(<scene version="0.6.0">
  <integrator type="bdpt"/>
  <sensor type="perspective"><float name="fov" value="45"/>
    <transform name="toWorld"><lookat origin="0, -0.4, -3" target="0, -1, 0" up="0, 1, 0"/></transform>
    <sampler type="independent"/>
    <film type="hdrfilm"><integer name="width" value="32"/><integer name="height" value="32"/></film>
  </sensor>
  <shape type="rectangle"><transform name="toWorld"><scale x="6" y="6"/><rotate x="1" angle="-90"/><translate y="-1"/></transform>
    <bsdf type="diffuse"/></shape>
  <shape type="rectangle"><transform name="toWorld"><scale x="6" y="6"/><rotate x="1" angle="-90"/></transform>
    <bsdf type="dielectric"/></shape>
  <emitter type="point"><point name="position" x="0" y="1.5" z="0"/><rgb name="intensity" value="4, 4, 4"/></emitter>
</scene>)");
    const auto pool = path_pool(*scene, 3000, 3, 23);
    auto mut = make_mutator("caustic", *scene, {});
    auto &caustic = static_cast<CausticPerturbation &>(*mut);
    // A caustic path whose perturbations stay valid: the one most proposals accept.
    const Path *x = nullptr;
    int best = -1;
    IndependentSampler probe(1);
    probe.start(5, Vec2i(0, 0), 0);
    Path y;
    for (const PooledPath &p : pool) {
        if (p.path.n != 4 || caustic.chain_start(p.path) != 0) continue;
        int ok = 0;
        for (int k = 0; k < 200; ++k) {
            MutationRecord rec;
            ok += mut->sample(*scene, probe, p.path, y, rec);
        }
        if (ok > best) best = ok, x = &p.path;
        if (best == 200) break;
    }
    ASSERT_NE(x, nullptr);
    ASSERT_EQ(best, 200) << "no caustic path with only valid perturbations";
    // Angles as the Q formula reads them, in Veach's range from the factory.
    const Vec2i size = scene->sensor().film().size();
    const double r2 = std::sqrt(0.05 * size.x * size.y / M_PI);
    const double pixel = 45 * M_PI / 180 / size.x;
    // Veach's scale: the camera edge's length over the light chain's.
    const double f =
        norm(x->x[3].p - x->x[2].p) / (norm(x->x[1].p - x->x[0].p) + norm(x->x[2].p - x->x[1].p));
    const double t1 = 0.1 * pixel * f, t2 = r2 * pixel * f;
    const Vec3 w0 = edge_direction(x->x[0], x->x[1]);
    const Frame frame(w0);
    auto sample = [&](PCG32 &pcg) -> std::optional<Vec2> {
        IndependentSampler rng(1);
        rng.start(pcg.next_u32(), Vec2i(0, 0), 0);
        MutationRecord rec;
        // Rounding rejects a proposal at the edge of the angle range now and then (about 1 in
        // 1e5): condition on success.
        bool ok = false;
        for (int k = 0; k < 100 && !ok; ++k) ok = mut->sample(*scene, rng, *x, y, rec);
        if (!ok) return std::nullopt;
        const Vec3 w = frame.to_local(edge_direction(y.x[0], y.x[1]));
        const double theta = angle_between(w0, edge_direction(y.x[0], y.x[1]));
        const double phi = std::atan2(w.y, w.x);
        return Vec2(std::log(theta / t1) / std::log(t2 / t1),
                    (phi < 0 ? phi + 2 * M_PI : phi) / (2 * M_PI));
    };
    Chi2Options opts;
    opts.samples = 100000;
    opts.res_x = opts.res_y = 12;
    const Chi2Result r = chi2_square(
        sample, [](const Vec2 &) { return 1.0; }, opts);
    EXPECT_TRUE(r.passed) << r.message;
    std::printf("caustic direction change: %s\n", r.message.c_str());
}
