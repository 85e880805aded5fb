// The manifold perturbation (mutation/manifold.h) [Jakob12, Sec. 5; MANIFOLD.md Sec. 5 items 8,
// 9, 14, 15]:
// - the vMF lobe against its density (chi-square on the sphere);
// - the contribution in the manifold measure f_M = f_k * (area ratios) does not depend on the
//   strategy k it is computed from (catches a wrong Jacobian or transport-mode asymmetry
//   across refractions);
// - proposal histograms of x_b' on the floor against T(x -> y): light-side perturbations
//   propagated through a glass sphere / a curved mirror (T from an independent manifold walk
//   to each cell point and the library's generalized G), sensor-side perturbations (T from the
//   camera direction density; every in-window proposal must survive the walk through the
//   sphere to the light and the reversibility check);
// - stationarity: a minimal Metropolis driver with the manifold and bidirectional mutations
//   converges to BDPT's luminance distribution over film regions and path classes.

#include "mutation_support.h"

#include "speculum/core/frame.h"
#include "speculum/manifold/geometric.h"
#include "speculum/manifold/walk.h"
#include "speculum/mutation/chain.h"
#include "speculum/mutation/manifold.h"
#include "speculum/sensor/sensor.h"
#include "support/agreement.h"
#include "support/chi2.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <map>

using namespace speculum;
using namespace speculum::test;

namespace {

/// A curved mirror (conductor sphere) above a diffuse plane, point light, pinhole: L S D E.
std::string mirror_point_scene(int w = 16, int h = 16) {
    return header(R"(<integrator type="bdpt"/>)", w, h, "", "perspective", "0, 1.2, -3.2",
                  "0, -0.5, 0") +
           R"(
  <shape type="rectangle"><transform name="toWorld"><scale x="3" y="3"/><rotate x="1" angle="-90"/><translate y="-1"/></transform>
    <bsdf type="diffuse"><rgb name="reflectance" value="0.6, 0.6, 0.6"/></bsdf></shape>
  <shape type="sphere"><point name="center" x="0" y="-0.3" z="0.3"/><float name="radius" value="0.5"/>
    <bsdf type="conductor"><string name="material" value="Ag"/></bsdf></shape>
  <emitter type="point"><point name="position" x="-0.9" y="0.9" z="-0.4"/><rgb name="intensity" value="4, 4, 4"/></emitter>
</scene>)";
}

/// Among the first 150 paths of class `cls` ending on the floor, the one on which pilot
/// perturbations (jump size `lambda`) from both ends succeed most often (a path far from
/// silhouettes, occluders and the caustic's focal singularity, so a histogram window around x_b is
/// well covered).
const Path *find_path(const Scene &scene, const std::vector<PooledPath> &pool,
                      const std::string &cls, Float lambda) {
    const Path *best = nullptr;
    int best_score = -1, seen = 0;
    Path y;
    for (const PooledPath &p : pool) {
        const Path &x = p.path;
        if (path_class(x) != cls || !(x.x[x.n - 2].p.y < -0.99)) continue;
        if (++seen > 150) break;
        ManifoldPerturbation mut(scene, lambda);
        IndependentSampler rng(1);
        rng.start(seen, Vec2i(0, 0), 0);
        int ok[2] = {0, 0};
        for (int k = 0; k < 50; ++k)
            for (int side = 0; side < 2; ++side) {
                MutationRecord rec;
                ok[side] +=
                    mut.sample_from(scene, rng, x, side ? x.n - 1 : 0, side ? -1 : 1, y, rec);
            }
        if (std::min(ok[0], ok[1]) > best_score) {
            best_score = std::min(ok[0], ok[1]);
            best = &x;
        }
    }
    return best;
}

void print_stats(const ManifoldPerturbation &m) {
    const ManifoldPerturbationStats &s = m.stats();
    const manifold::WalkStats &w = m.walk_stats();
    std::printf("  proposals %llu: generated %.2f%%, propagate failed %.2f%%, walks %llu (failed "
                "%.2f%%, non-reversible %.3f%%), reconnect failed %.2f%%; walker: %llu walks, "
                "success %.2f%%, %.2f iterations/walk\n",
                (unsigned long long)s.proposals,
                100.0 * s.generated / std::max<uint64_t>(1, s.proposals),
                100.0 * s.propagate_failed / std::max<uint64_t>(1, s.proposals),
                (unsigned long long)s.walks, 100.0 * s.walk_failed / std::max<uint64_t>(1, s.walks),
                100.0 * s.non_reversible / std::max<uint64_t>(1, s.walks),
                100.0 * s.reconnect_failed / std::max<uint64_t>(1, s.proposals),
                (unsigned long long)w.walks, 100 * w.success_rate(), w.mean_iterations());
    std::printf("  walker failures: non-manifold %llu, max-iterations %llu, coincident %llu; steps "
                "accepted %llu, too far %llu; projection: miss %llu, shape %llu, TIR %llu, type "
                "%llu, plane %llu\n",
                (unsigned long long)w.non_manifold, (unsigned long long)w.max_iterations,
                (unsigned long long)w.coincident, (unsigned long long)w.steps_accepted,
                (unsigned long long)w.steps_too_far, (unsigned long long)w.proj_miss,
                (unsigned long long)w.proj_wrong_shape, (unsigned long long)w.proj_tir,
                (unsigned long long)w.proj_type_changed, (unsigned long long)w.proj_plane);
}

} // namespace

static void check_vmf_density(int samples) {
    for (Float peak : {Float(0.05), Float(0.5), Float(3), Float(8)}) {
        const VonMisesFisher v = VonMisesFisher::for_peak(peak);
        if (peak > 1 / (4 * Pi)) EXPECT_NEAR(v.eval(1), peak, 1e-9 * peak);
        Chi2Options opts;
        opts.samples = samples;
        opts.test_count = 4;
        // The density varies by e^{-kappa (1 - z)} across a cell: integrate finely (the
        // midpoint integration of the checker limits the peak that can be tested here). Its
        // error is O(res^-2) of the mass and must stay well below one expected sample: at
        // 256 it misses 6.4e-5 of peak 8's mass (64 of 1e6 samples in the no-sample cell).
        opts.integration_res = samples > 200000 ? 1024 : 256;
        const Chi2Result r = chi2_directions(
            [&](PCG32 &pcg) -> std::optional<DirectionSample> {
                return DirectionSample{v.sample(Vec2(pcg.next_double(), pcg.next_double()))};
            },
            [&](const Vec3 &d) { return double(v.eval(d.z)); }, {}, opts);
        EXPECT_TRUE(r.passed) << "peak " << peak << ": " << r.message;
    }
}

TEST(ManifoldPerturbation, VonMisesFisherDensity) {
    check_vmf_density(100000);
}
TEST(LongManifoldPerturbation, VonMisesFisherDensity) {
    check_vmf_density(1000000);
}

// Proves: for_peak inverts the peak density kappa / (2 pi (1 - e^{-2 kappa})) to 1e-12 from
// just above the uniform density 1/(4 pi) to the peaks lambda^2 p_w of real proposals (1e8),
// and peaks at or below 1/(4 pi) give the uniform sphere.
TEST(ManifoldPerturbation, VonMisesFisherForPeakInverts) {
    const Float u = 1 / (4 * Pi);
    EXPECT_EQ(VonMisesFisher::for_peak(u).kappa, 0);
    EXPECT_EQ(VonMisesFisher::for_peak(0.5 * u).kappa, 0);
    for (Float peak : {Float(1.001) * u, Float(1.1) * u, Float(0.1), Float(0.3), Float(1),
                       Float(7.3), Float(50), Float(1e3), Float(2.5e5), Float(1e8)}) {
        const VonMisesFisher v = VonMisesFisher::for_peak(peak);
        ASSERT_GT(v.kappa, 0) << peak;
        const Float back = v.kappa / (2 * Pi * -std::expm1(-2 * v.kappa));
        EXPECT_NEAR(back / peak, 1, 1e-12) << "peak " << peak << " kappa " << v.kappa;
        EXPECT_NEAR(v.eval(1) / peak, 1, 1e-12) << peak;
    }
}

TEST(ManifoldPerturbation, ContributionIndependentOfStrategy) {
    auto scene = load(glass_box_scene(16, 16));
    const auto pool = path_pool(*scene, 3000, 6, 5);
    int tested = 0;
    for (const PooledPath &pp : pool) {
        const Path &y = pp.path;
        bool has_run = false;
        for (int i = 1; i + 1 < y.n; ++i) has_run |= y.is_specular(i);
        if (!has_run) continue;
        std::vector<int> ks;
        for (int k = 0; k < y.n; ++k)
            if (y.strategy_valid(k)) ks.push_back(k);
        if (ks.size() < 2) continue;
        const double ref =
            ManifoldPerturbation::manifold_contribution(*scene, y, ks[0]).luminance();
        ASSERT_GT(ref, 0);
        for (size_t j = 1; j < ks.size(); ++j) {
            const double f =
                ManifoldPerturbation::manifold_contribution(*scene, y, ks[j]).luminance();
            // Not statistical: the path's specular vertices come from ray hits, so the chain
            // satisfies its constraints only to ~1e-6 relative and the area ratios inherit that
            // (measured worst ~2e-5)
            EXPECT_LT(rel_diff(f, ref), 1e-4)
                << path_class(y) << " k " << ks[0] << " vs " << ks[j] << ": " << ref << " " << f;
        }
        ++tested;
    }
    std::printf("manifold contribution: %d paths with specular runs and >= 2 strategies\n", tested);
    EXPECT_GT(tested, 20);
}

namespace {

/// Histogram of x_b' on the floor (a square window around x_b) for perturbations from (a, step)
/// of x, against `pdf_area(p)`, the area density T at floor point p.
void check_floor_histogram(const Scene &scene, const Path &x, int a, int step,
                           const std::function<double(const Vec3 &)> &pdf_area, int samples,
                           const char *what, Float lambda, int integration_res = 8) {
    ManifoldPerturbation mut(scene, lambda);
    int b, c;
    ASSERT_TRUE(ManifoldPerturbation::chain_ends(x, a, step, b, c));
    const Vec3 pb = x.x[b].p;
    // --- Window: 4 standard deviations of a pilot run ------------------------------------------
    std::vector<double> dev;
    int ok = 0;
    Path y;
    IndependentSampler rng(1);
    rng.start(99, Vec2i(0, 0), 0);
    for (int k = 0; k < 2000; ++k) {
        MutationRecord rec;
        if (!mut.sample_from(scene, rng, x, a, step, y, rec)) continue;
        dev.push_back(std::max(std::abs(y.x[b].p.x - pb.x), std::abs(y.x[b].p.z - pb.z)));
        ++ok;
    }
    if (ok <= 1000) print_stats(mut);
    ASSERT_GT(ok, 1000) << what;
    // Window half-size: twice the median deviation (robust to the heavy tails of the mapped
    // vMF lobe); the samples outside are the chi-square test's extra cell
    std::nth_element(dev.begin(), dev.begin() + dev.size() / 2, dev.end());
    const double R = 2 * dev[dev.size() / 2];
    auto to_floor = [&](const Vec2 &u) {
        return Vec3(pb.x + (2 * u.x - 1) * R, -1, pb.z + (2 * u.y - 1) * R);
    };
    ManifoldPerturbation fresh(scene, lambda);
    auto sample = [&](PCG32 &pcg) -> std::optional<Vec2> {
        IndependentSampler r(1);
        r.start(pcg.next_u32(), Vec2i(0, 0), 0);
        MutationRecord rec;
        if (!fresh.sample_from(scene, r, x, a, step, y, rec)) return std::nullopt;
        const Vec3 p = y.x[b].p;
        if (std::abs(p.y + 1) > 1e-4) return std::nullopt;
        // Q must be the reciprocal of T / f: its T part is checked here through the sampler
        // (where the independent walk converges: it can fail far out in the tails). Not
        // statistical: far in the vMF tail (kappa ~ 2e4) direction errors of ~1e-6 from float
        // ray hits change the density by ~1e-3 (measured worst 1.1e-3)
        const double ref = pdf_area(p);
        if (ref > 0) EXPECT_NEAR(fresh.transition_density(scene, x, y, rec), ref, 5e-3 * ref);
        return Vec2((p.x - pb.x) / (2 * R) + 0.5, (p.z - pb.z) / (2 * R) + 0.5);
    };
    Chi2Options opts;
    opts.samples = samples;
    opts.res_x = opts.res_y = 12;
    opts.integration_res = integration_res;
    const Chi2Result r = chi2_square(
        sample, [&](const Vec2 &u) { return pdf_area(to_floor(u)) * 4 * R * R; }, opts);
    EXPECT_TRUE(r.passed) << what << ": " << r.message;
    std::printf("%s (window %.4f): %s\n", what, R, r.message.c_str());
    print_stats(fresh);
}

/// T at floor point p for a light-side perturbation from the point light x_0 through the
/// specular vertices of x to x_b: an independent manifold walk from x's chain to p gives the
/// direction at x_0; the library's generalized G converts the vMF density to area at p.
std::function<double(const Vec3 &)> light_side_pdf(const Scene &scene, const Path &x, int b,
                                                   Float lambda) {
    return [&scene, &x, b, lambda](const Vec3 &p) -> double {
        using namespace manifold;
        ManifoldChain chain;
        chain.push_back(pinned_position(x.x[0].p));
        for (int i = 1; i < b; ++i) {
            ManifoldVertex v;
            if (!surface_vertex(x.x[i].si, v)) return 0;
            chain.push_back(v);
        }
        const Vec3 up(0, 1, 0);
        chain.push_back(movable(x.x[b].p, up));
        if (!classify(chain)) return 0;
        store_offsets(chain);
        // Converged far below the histogram's resolution (the vMF density is steep)
        WalkOptions wo;
        wo.max_iterations = 50;
        wo.epsilon = 1e-10;
        ManifoldWalk walk(scene, wo);
        if (walk.move(chain, p, up) != WalkStatus::Success) return 0;
        const Vec3 w_old = normalize(x.x[1].p - x.x[0].p);
        const Vec3 w_new = normalize(chain[1].p - chain[0].p);
        const Float pw =
            std::max(Float(1 / (4 * Pi)), ManifoldPerturbation::direction_pdf(scene, x, 0, 1));
        const VonMisesFisher vmf = VonMisesFisher::for_peak(pw * lambda * lambda);
        return vmf.eval(dot(w_old, w_new)) * generalized_G(chain, up);
    };
}

/// T at floor point p for a sensor-side perturbation: the camera direction's vMF density times
/// |cos| / d^2 at p.
std::function<double(const Vec3 &)> sensor_side_pdf(const Scene &scene, const Path &x,
                                                    Float lambda) {
    return [&scene, &x, lambda](const Vec3 &p) -> double {
        const Vec3 cam = x.x[x.n - 1].p;
        const Vec3 w_old = normalize(x.x[x.n - 2].p - cam);
        const Vec3 d = p - cam;
        const double d2 = squared_norm(d);
        const Vec3 w_new = d / std::sqrt(d2);
        const Float pw = std::max(Float(1 / (4 * Pi)),
                                  ManifoldPerturbation::direction_pdf(scene, x, x.n - 1, -1));
        const VonMisesFisher vmf = VonMisesFisher::for_peak(pw * lambda * lambda);
        return vmf.eval(dot(w_old, w_new)) * std::abs(w_new.y) / d2;
    };
}

void histogram_CausticLightSide(int samples) {
    auto scene = load(glass_point_scene(16, 16));
    const auto pool = path_pool(*scene, 20000, 4, 3);
    const Path *x = find_path(*scene, pool, "LSSDE", 200);
    ASSERT_NE(x, nullptr);
    check_floor_histogram(*scene, *x, 0, 1, light_side_pdf(*scene, *x, 3, 200), samples,
                          "glass caustic, light side", 200);
}

void histogram_CausticSensorSide(int samples) {
    auto scene = load(glass_point_scene(16, 16));
    const auto pool = path_pool(*scene, 20000, 4, 3);
    const Path *x = find_path(*scene, pool, "LSSDE", 200);
    ASSERT_NE(x, nullptr);
    check_floor_histogram(*scene, *x, x->n - 1, -1, sensor_side_pdf(*scene, *x, 200), samples,
                          "glass caustic, sensor side (walk through the sphere)", 200);
}

void histogram_MirrorLightSide(int samples) {
    auto scene = load(mirror_point_scene(16, 16));
    const auto pool = path_pool(*scene, 20000, 3, 4);
    const Path *x = find_path(*scene, pool, "LSDE", 50);
    ASSERT_NE(x, nullptr);
    check_floor_histogram(*scene, *x, 0, 1, light_side_pdf(*scene, *x, 2, 50), samples,
                          "curved mirror, light side", 50);
}

void histogram_MirrorSensorSide(int samples) {
    auto scene = load(mirror_point_scene(16, 16));
    const auto pool = path_pool(*scene, 20000, 3, 4);
    const Path *x = find_path(*scene, pool, "LSDE", 50);
    ASSERT_NE(x, nullptr);
    check_floor_histogram(*scene, *x, x->n - 1, -1, sensor_side_pdf(*scene, *x, 50), samples,
                          "curved mirror, sensor side (walk via the mirror)", 50);
}

} // namespace

// Proposal histograms of x_b' (chi-square p from the counts; the Long versions have 5x the
// samples).
TEST(ManifoldPerturbation, HistogramCausticLightSide) {
    histogram_CausticLightSide(40000);
}
TEST(ManifoldPerturbation, HistogramCausticSensorSide) {
    histogram_CausticSensorSide(40000);
}
TEST(ManifoldPerturbation, HistogramMirrorLightSide) {
    histogram_MirrorLightSide(40000);
}
TEST(ManifoldPerturbation, HistogramMirrorSensorSide) {
    histogram_MirrorSensorSide(40000);
}
TEST(LongManifoldPerturbation, HistogramCausticLightSide) {
    histogram_CausticLightSide(200000);
}
TEST(LongManifoldPerturbation, HistogramCausticSensorSide) {
    histogram_CausticSensorSide(200000);
}
TEST(LongManifoldPerturbation, HistogramMirrorLightSide) {
    histogram_MirrorLightSide(200000);
}
TEST(LongManifoldPerturbation, HistogramMirrorSensorSide) {
    histogram_MirrorSensorSide(200000);
}

// --- Stationarity ------------------------------------------------------------------------------

namespace {

ClassHistogram bdpt_reference(const Scene &scene, int samples, int max_depth, uint64_t seed,
                              bool exclude_direct) {
    return bdpt_class_histogram(scene, samples, max_depth, seed, true, exclude_direct ? 4 : 2);
}

RegionStats region_stats(const std::vector<std::vector<double>> &vals, int rw, int rh) {
    const int K = int(vals.size()), m = int(vals[0].size());
    RegionStats r;
    r.rw = rw;
    r.rh = rh;
    r.mean.assign(size_t(m), 0);
    r.var.assign(size_t(m), 0);
    for (int k = 0; k < K; ++k)
        for (int i = 0; i < m; ++i) r.mean[i] += vals[k][i] / K;
    for (int k = 0; k < K; ++k)
        for (int i = 0; i < m; ++i)
            r.var[i] += (vals[k][i] - r.mean[i]) * (vals[k][i] - r.mean[i]) / (K - 1) / K;
    r.image_mean = 1;
    r.image_var = 1;
    return r;
}

/// K batches of `chains` chains (MutationChain, the step mlt/erpt use) with the manifold and
/// bidirectional mutations, started in proportion to contribution from a BDPT pool, against K
/// BDPT batches: per film region and per path class (classes >= 0.5% of the reference).
/// `exclude_direct`: as mlt with its separate direct pass (the default directSamples), the
/// chains hold only paths of >= 3 edges (the bidirectional mutation proposes no shorter ones;
/// the pool and the reference leave them out), so the film regions and classes compare the
/// part where the manifold perturbation and the bidirectional mutation mix.
void check_stationarity(const std::string &xml, int max_depth, int K, int chains, int steps,
                        int pool_samples, int bdpt_samples, uint64_t seed, const char *what,
                        Float lambda = 50, bool exclude_direct = false) {
    auto scene = load(xml);
    const Vec2i size = scene->sensor().film().size();
    MutatorSettings ms;
    ms.max_depth = max_depth;
    ms.lambda = lambda;
    ms.exclude_direct = exclude_direct;
    MutatorSet set;
    set.mutators.push_back(make_mutator("manifold", *scene, ms));
    set.mutators.push_back(make_mutator("bidirectional", *scene, ms));
    std::vector<ClassHistogram> mlt, ref;
    IndependentSampler pick(1);
    pick.start(seed + 1, Vec2i(2, 0), 0);
    uint64_t proposed[2] = {0, 0}, accepted[2] = {0, 0}, invalid[2] = {0, 0};
    for (int k = 0; k < K; ++k) {
        auto pool = path_pool(*scene, pool_samples, max_depth, seed + 7919 * k);
        if (exclude_direct) std::erase_if(pool, [](const PooledPath &p) { return p.path.n < 4; });
        ASSERT_FALSE(pool.empty());
        double total = 0;
        for (const PooledPath &p : pool) total += p.weight;
        ClassHistogram batch(size.x, size.y);
        auto splat = [&](const Path &p, Float w) { batch.splat(p.film_pos(), path_class(p), w); };
        for (int c = 0; c < chains; ++c) {
            double u = pick.next_1d() * total;
            size_t s = 0;
            while (s + 1 < pool.size() && u >= pool[s].weight) u -= pool[s++].weight;
            MutationChain chain;
            ASSERT_TRUE(chain.start(*scene, pool[s].path.x.data(), pool[s].path.n));
            IndependentSampler rng(1);
            rng.start(seed + 17 * uint64_t(k * chains + c), Vec2i(1, 0), 0);
            for (int st = 0; st < steps; ++st) chain.step(*scene, rng, set, splat);
            chain.flush(splat);
            for (size_t i = 0; i < 2 && i < chain.counters().size(); ++i) {
                proposed[i] += chain.counters()[i].proposed;
                accepted[i] += chain.counters()[i].accepted;
                invalid[i] += chain.counters()[i].invalid;
            }
        }
        batch.normalise();
        mlt.push_back(std::move(batch));
        ref.push_back(bdpt_reference(*scene, bdpt_samples, max_depth,
                                     seed + 1000 + 31 * uint64_t(k), exclude_direct));
    }
    for (int i = 0; i < 2; ++i)
        std::printf("%s: %s %llu proposals, %.1f%% invalid, acceptance %.3f (of valid)\n", what,
                    set.mutators[i]->name(), (unsigned long long)proposed[i],
                    100.0 * invalid[i] / std::max<uint64_t>(1, proposed[i]),
                    double(accepted[i]) / std::max<uint64_t>(1, proposed[i] - invalid[i]));
    print_stats(*static_cast<ManifoldPerturbation *>(set.mutators[0].get()));
    // --- Film regions ----------------------------------------------------------------------------
    std::vector<std::vector<double>> vm, vr;
    for (int k = 0; k < K; ++k) {
        vm.push_back(mlt[k].v);
        vr.push_back(ref[k].v);
    }
    expect_agree(region_stats(vm, mlt[0].rw, mlt[0].rh), region_stats(vr, ref[0].rw, ref[0].rh), K,
                 what);
    // --- Path classes ----------------------------------------------------------------------------
    std::map<std::string, double> mean_ref;
    for (const ClassHistogram &h : ref)
        for (const auto &[c, x] : h.classes) mean_ref[c] += x / K;
    std::vector<std::string> keys;
    for (const auto &[c, x] : mean_ref)
        if (x >= 0.005) keys.push_back(c);
    auto class_vals = [&](const std::vector<ClassHistogram> &hs) {
        std::vector<std::vector<double>> out;
        for (const ClassHistogram &h : hs) {
            std::vector<double> row(keys.size() + 1, 0);
            for (const auto &[c, x] : h.classes) {
                const auto it = std::find(keys.begin(), keys.end(), c);
                row[it == keys.end() ? keys.size() : size_t(it - keys.begin())] += x;
            }
            out.push_back(row);
        }
        return out;
    };
    const RegionStats cm = region_stats(class_vals(mlt), int(keys.size()) + 1, 1);
    const RegionStats cr = region_stats(class_vals(ref), int(keys.size()) + 1, 1);
    for (size_t i = 0; i <= keys.size(); ++i)
        std::printf("  %s: chains %.5f +- %.5f, BDPT %.5f +- %.5f\n",
                    i < keys.size() ? keys[i].c_str() : "other", cm.mean[i], std::sqrt(cm.var[i]),
                    cr.mean[i], std::sqrt(cr.var[i]));
    expect_agree(cm, cr, K, (std::string(what) + " (path classes)").c_str());
}

} // namespace

TEST(ManifoldPerturbation, StationarityGlassCaustic) {
    check_stationarity(glass_point_scene(16, 16), 4, 8, 48, 500, 4000, 20000, 11,
                       "manifold + bidirectional, glass caustic");
}

// An area light over a glass sphere: light-side moves include the Gaussian position
// perturbation of x_0 with a walk from the floor through the sphere back to the light's plane.
TEST(ManifoldPerturbation, StationarityGlassBoxAreaLight) {
    check_stationarity(glass_box_scene(16, 16), 5, 8, 16, 800, 4000, 12000, 31,
                       "manifold + bidirectional, glass sphere in the box (area light)");
}
TEST(LongManifoldPerturbation, StationarityGlassBoxAreaLight) {
    check_stationarity(glass_box_scene(16, 16), 5, 16, 32, 2000, 10000, 50000, 32,
                       "long: manifold + bidirectional, glass sphere in the box (area light)");
}

TEST(ManifoldPerturbation, StationarityDiffuseBox) {
    check_stationarity(diffuse_box_scene(16, 16), 4, 8, 8, 2000, 3000, 8000, 12,
                       "manifold + bidirectional, Cornell box");
}

namespace {

/// glass_point_scene with a rough glass sphere (Beckmann alpha): its vertices are glossy, so
/// the manifold perturbation treats each as specular with probability 1 - P_ns (alpha 0.1:
/// P_ns = 0.32 for theta_diff = 1 degree) and moves them on offset manifolds.
std::string rough_glass_point_scene(int w, int h, double alpha) {
    std::string xml = glass_point_scene(w, h);
    const std::string smooth =
        R"(<bsdf type="dielectric"><float name="intIOR" value="1.5"/><float name="extIOR" value="1"/></bsdf>)";
    const size_t at = xml.find(smooth);
    EXPECT_NE(at, std::string::npos);
    xml.replace(
        at, smooth.size(),
        R"(<bsdf type="roughdielectric"><string name="distribution" value="beckmann"/><float name="alpha" value=")" +
            std::to_string(alpha) +
            R"("/><float name="intIOR" value="1.5"/><float name="extIOR" value="1"/></bsdf>)");
    return xml;
}

/// mirror_point_scene with a rough silver sphere.
std::string rough_mirror_point_scene(int w, int h, double alpha) {
    std::string xml = mirror_point_scene(w, h);
    const std::string smooth =
        R"(<bsdf type="conductor"><string name="material" value="Ag"/></bsdf>)";
    const size_t at = xml.find(smooth);
    EXPECT_NE(at, std::string::npos);
    xml.replace(
        at, smooth.size(),
        R"(<bsdf type="roughconductor"><string name="distribution" value="beckmann"/><float name="alpha" value=")" +
            std::to_string(alpha) + R"("/><string name="material" value="Ag"/></bsdf>)");
    return xml;
}

} // namespace

// Proves: P_ns follows Mitsuba's formula (0 for Dirac, 1 for diffuse, between for glossy, and
// decreasing with the mean angle change), and choose_chain treats a rough glass vertex as
// specular with probability 1 - P_ns (binomial count over 20000 draws, 5 sigma).
TEST(ManifoldPerturbation, NonspecularProbability) {
    const Float deg = Pi / 180;
    EXPECT_EQ(ManifoldPerturbation::nonspecular_prob_surface(0, deg), 0);
    EXPECT_EQ(ManifoldPerturbation::nonspecular_prob_surface(INFINITY, deg), 1);
    const Float p1 = ManifoldPerturbation::nonspecular_prob_surface(0.1, deg);
    // theta_dom = atan(ln(10) 0.01) = 1.319 deg: P = (1 - cos 1.319) / (1 - cos 2.319)
    const Float td = std::atan(std::log(10.0) * 0.01);
    EXPECT_NEAR(p1, (1 - std::cos(td)) / (1 - std::cos(td + deg)), 1e-12);
    EXPECT_NEAR(p1, 0.3235, 1e-3);
    EXPECT_LT(ManifoldPerturbation::nonspecular_prob_surface(0.1, 2 * deg), p1);
    EXPECT_GT(ManifoldPerturbation::nonspecular_prob_surface(0.3, deg), p1);

    auto scene = load(rough_glass_point_scene(16, 16, 0.1));
    const auto pool = path_pool(*scene, 20000, 4, 3);
    const Path *x = nullptr;
    for (const PooledPath &p : pool) {
        const Path &q = p.path;
        if (path_class(q) == "LDDDE" && q.x[1].p.y > -0.99 && q.x[2].p.y > -0.99 &&
            q.x[3].p.y < -0.99)
            x = &q;
    }
    ASSERT_NE(x, nullptr) << "no light -> sphere -> sphere -> floor -> camera path";
    ManifoldPerturbation mut(*scene);
    EXPECT_NEAR(mut.nonspecular_prob(*x, 1), p1, 1e-12);
    // avgAngleChangeSurface reaches the mutator through MutatorSettings (0: 1 degree)
    MutatorSettings ms;
    ms.avg_angle_change_surface = 2;
    const auto two = make_mutator("manifold", *scene, ms);
    EXPECT_NEAR(static_cast<const ManifoldPerturbation &>(*two).nonspecular_prob(*x, 1),
                ManifoldPerturbation::nonspecular_prob_surface(0.1, 2 * deg), 1e-12);
    ms.avg_angle_change_surface = 0;
    const auto one = make_mutator("manifold", *scene, ms);
    EXPECT_NEAR(static_cast<const ManifoldPerturbation &>(*one).nonspecular_prob(*x, 1), p1, 1e-12);
    EXPECT_NEAR(mut.nonspecular_prob(*x, 2), p1, 1e-12);
    EXPECT_EQ(mut.nonspecular_prob(*x, 3), 1); // the diffuse floor
    // From a = 0 (the light): (b, c) = (1, 2), (1, 3), (2, 3), (3, 4) with probabilities
    // p^2, p (1 - p), (1 - p) p, (1 - p)^2
    const double q = p1;
    const std::map<std::pair<int, int>, double> expected = {
        {{1, 2}, q * q}, {{1, 3}, q * (1 - q)}, {{2, 3}, (1 - q) * q}, {{3, 4}, (1 - q) * (1 - q)}};
    std::map<std::pair<int, int>, int> count;
    IndependentSampler rng(1);
    rng.start(5, Vec2i(0, 0), 0);
    const int N = 20000;
    for (int k = 0; k < N; ++k) {
        int b, c;
        ASSERT_TRUE(mut.choose_chain(*x, 0, 1, rng, b, c));
        ++count[{b, c}];
        ASSERT_TRUE(expected.count({b, c})) << b << " " << c;
        EXPECT_NEAR(mut.treatment_prob(*x, 0, b, c), expected.at({b, c}), 1e-12);
    }
    for (const auto &[bc, p] : expected) {
        const double e = N * p, sd = std::sqrt(N * p * (1 - p));
        EXPECT_NEAR(count[bc], e, 5 * sd) << "b " << bc.first << " c " << bc.second;
        std::printf("P_ns: (b, c) = (%d, %d): %d of %d, expected %.1f\n", bc.first, bc.second,
                    count[bc], N, e);
    }
}

// Proves: offset_jacobian on a path with one glossy vertex x_1 treated as specular between
// a = x_0 and b = x_2 is |d x_1 / d o_1| = 1 / |det d o_1 / d(u, v)_1| with the neighbours
// fixed, measured by central differences of the raw constraint (s . h, t . h) while x_1 slides
// in its orthonormal frame (position and shading normal to first order); and it is 1 when x_b
// is the only glossy vertex.
TEST(ManifoldPerturbation, OffsetJacobianMatchesFiniteDifferences) {
    using namespace manifold;
    auto scene = load(rough_glass_point_scene(16, 16, 0.1));
    const auto pool = path_pool(*scene, 20000, 4, 3);
    int tested = 0;
    for (const PooledPath &p : pool) {
        const Path &x = p.path;
        if (path_class(x) != "LDDDE" || !(x.x[1].p.y > -0.99) || !(x.x[2].p.y > -0.99)) continue;
        const Float jac = ManifoldPerturbation::offset_jacobian(x, 0, 2, 3);
        EXPECT_EQ(ManifoldPerturbation::offset_jacobian(x, 0, 1, 2), 1);
        ManifoldChain chain(3);
        chain[0] = pinned_position(x.x[0].p);
        ASSERT_TRUE(surface_vertex(x.x[1].si, chain[1]));
        chain[2] = movable(x.x[2].p, x.x[2].n);
        ASSERT_TRUE(classify(chain));
        const Float h = 1e-6;
        auto o_at = [&](Float du, Float dv) {
            ManifoldChain c = chain;
            // Slide along the surface to first order: position and shading normal (the frame
            // rotation of B_1)
            c[1].p = chain[1].p + chain[1].dpdu * du + chain[1].dpdv * dv;
            c[1].n = normalize(chain[1].n + chain[1].dndu * du + chain[1].dndv * dv);
            return constraint_raw(c, 1);
        };
        const Vec2 ou = (o_at(h, 0) - o_at(-h, 0)) / (2 * h);
        const Vec2 ov = (o_at(0, h) - o_at(0, -h)) / (2 * h);
        const Float fd = 1 / std::abs(ou.x * ov.y - ou.y * ov.x);
        EXPECT_NEAR(jac / fd, 1, 1e-5) << "jacobian " << jac << " finite differences " << fd;
        if (++tested == 10) break;
    }
    EXPECT_EQ(tested, 10);
}

// Proves: the emitter-supernode move (a = -1) proposes x_0' on the area light with the density
// position_density (a Gaussian of sigma 1 / sqrt(2 pi lambda^2 p_A) in the light's plane),
// chi-square over a 12x12 window of +-3 sigma; transition_density returns the same value.
static void check_emitter_position(int samples) {
    auto scene = load(diffuse_box_scene(16, 16));
    const auto pool = path_pool(*scene, 4000, 4, 3);
    const Float lambda = 10;
    const Path *x = nullptr;
    for (const PooledPath &p : pool) {
        const Path &q = p.path;
        // light -> floor -> camera with x_0 well inside the light (half-size 0.35)
        if (path_class(q) == "LDE" && ManifoldPerturbation::position_perturbable(q) &&
            std::abs(q.x[0].p.x) < 0.15 && std::abs(q.x[0].p.z) < 0.15) {
            x = &q;
            break;
        }
    }
    ASSERT_NE(x, nullptr);
    ManifoldPerturbation mut(*scene, lambda);
    const Vec3 p0 = x->x[0].p;
    // The light: a rectangle in the plane y = 0.99 facing down; p_A = 1 / area
    const Float sigma = 1 / std::sqrt(2 * Pi * lambda * lambda / (0.7 * 0.7));
    const double R = 3 * sigma;
    Path y;
    auto sample = [&](PCG32 &pcg) -> std::optional<Vec2> {
        IndependentSampler r(1);
        r.start(pcg.next_u32(), Vec2i(0, 0), 0);
        MutationRecord rec;
        if (!mut.sample_from(*scene, r, *x, -1, 1, y, rec)) return std::nullopt;
        EXPECT_EQ(rec.l, -1);
        EXPECT_EQ(rec.added_light, 0);
        const Vec3 p = y.x[0].p;
        EXPECT_NEAR(p.y, p0.y, 1e-6);
        const double t = mut.transition_density(*scene, *x, y, rec);
        EXPECT_NEAR(t, mut.position_density(*scene, *x, y), 1e-9 * t);
        return Vec2((p.x - p0.x) / (2 * R) + 0.5, (p.z - p0.z) / (2 * R) + 0.5);
    };
    auto pdf = [&](const Vec2 &u) {
        const double dx = (2 * u.x - 1) * R, dz = (2 * u.y - 1) * R;
        return std::exp(-(dx * dx + dz * dz) / (2 * sigma * sigma)) / (2 * Pi * sigma * sigma) * 4 *
               R * R;
    };
    // The analytic Gaussian and the mutator's density agree at the old position
    {
        Path same = *x;
        EXPECT_NEAR(mut.position_density(*scene, *x, same), 1 / (2 * Pi * sigma * sigma),
                    1e-6 / (sigma * sigma));
    }
    Chi2Options opts;
    opts.samples = samples;
    opts.res_x = opts.res_y = 12;
    const Chi2Result r = chi2_square(sample, pdf, opts);
    EXPECT_TRUE(r.passed) << r.message;
    std::printf("emitter position perturbation (sigma %.4f): %s\n", sigma, r.message.c_str());
    print_stats(mut);
}

TEST(ManifoldPerturbation, HistogramEmitterPosition) {
    check_emitter_position(40000);
}
TEST(LongManifoldPerturbation, HistogramEmitterPosition) {
    check_emitter_position(200000);
}

// Proves detailed balance with offset manifolds: chains of manifold + bidirectional mutations
// on scenes whose specular surfaces are rough (glossy vertices treated as specular with
// probability 1 - P_ns, offsets kept, offset Jacobian in Q) converge to BDPT per film region
// and per path class.
TEST(ManifoldPerturbation, StationarityRoughGlassCaustic) {
    check_stationarity(rough_glass_point_scene(16, 16, 0.1), 4, 8, 48, 500, 4000, 20000, 21,
                       "manifold + bidirectional, rough glass (alpha 0.1) caustic");
}

// The same with large jumps (lambda 4): the offset Jacobian det(y) / det(x) then differs
// from 1 by far more than the statistical error (without it this test fails).
TEST(ManifoldPerturbation, StationarityRoughGlassLargeSteps) {
    check_stationarity(rough_glass_point_scene(16, 16, 0.1), 4, 8, 48, 500, 4000, 20000, 24,
                       "manifold + bidirectional, rough glass, lambda 4", 4);
}

TEST(ManifoldPerturbation, StationarityRoughMirror) {
    check_stationarity(rough_mirror_point_scene(16, 16, 0.05), 4, 8, 48, 500, 4000, 20000, 22,
                       "manifold + bidirectional, rough mirror (alpha 0.05)");
}

TEST(LongManifoldPerturbation, StationarityRoughGlassCaustic) {
    check_stationarity(rough_glass_point_scene(16, 16, 0.1), 5, 16, 64, 5000, 20000, 100000, 23,
                       "long: manifold + bidirectional, rough glass caustic");
}

TEST(LongManifoldPerturbation, StationarityGlassCaustic) {
    check_stationarity(glass_point_scene(16, 16), 5, 16, 64, 5000, 20000, 100000, 13,
                       "long: manifold + bidirectional, glass caustic");
}

// --- The sensor supernode: lens position perturbation (thinlens) ------------------------------

namespace {

/// `xml` with its perspective sensor replaced by a thin lens of aperture radius `radius`.
std::string with_thinlens(std::string xml, double radius, double focus) {
    const std::string pinhole = R"(<sensor type="perspective">)";
    const size_t at = xml.find(pinhole);
    EXPECT_NE(at, std::string::npos);
    xml.replace(at, pinhole.size(),
                R"(<sensor type="thinlens"><float name="apertureRadius" value=")" +
                    std::to_string(radius) + R"("/><float name="focusDistance" value=")" +
                    std::to_string(focus) + R"("/>)");
    return xml;
}

} // namespace

// Proves: the sensor-supernode move (a = n) proposes x_{n-1}' on the thin lens with the density
// lens_density (a Gaussian of sigma 1 / sqrt(2 pi lambda^2 p_A), p_A = 1 / (pi r^2), in the
// lens plane), chi-square over a 12x12 window of +-3 sigma; every proposal stays in the lens
// plane and transition_density returns the same value; a pinhole camera never offers the move.
static void check_lens_position(int samples) {
    const double radius = 0.15;
    auto scene = load(with_thinlens(diffuse_box_scene(16, 16), radius, 3.5));
    const auto pool = path_pool(*scene, 4000, 4, 5);
    const Float lambda = 10;
    const Vec3 centre = scene->sensor().to_world().point(Vec3(0, 0, 0));
    const Vec3 axis = scene->sensor().forward();
    const Path *x = nullptr;
    for (const PooledPath &p : pool) {
        const Path &q = p.path;
        // light -> wall -> lens with the lens point well inside the aperture
        if (path_class(q) == "LDE" && ManifoldPerturbation::lens_perturbable(*scene, q) &&
            norm(q.x[q.n - 1].p - centre) < 0.1) {
            x = &q;
            break;
        }
    }
    ASSERT_NE(x, nullptr);
    const int n = x->n;
    ManifoldPerturbation mut(*scene, lambda);
    const Vec3 p0 = x->x[n - 1].p;
    const Float sigma = 1 / std::sqrt(2 * Pi * lambda * lambda / (Pi * radius * radius));
    EXPECT_NEAR(mut.lens_sigma(*scene, *x), sigma, 1e-9);
    const double R = 3 * sigma;
    const Frame f(axis);
    Path y;
    auto sample = [&](PCG32 &pcg) -> std::optional<Vec2> {
        IndependentSampler r(1);
        r.start(pcg.next_u32(), Vec2i(0, 0), 0);
        MutationRecord rec;
        if (!mut.sample_from(*scene, r, *x, n, -1, y, rec)) return std::nullopt;
        EXPECT_EQ(rec.m, n);
        EXPECT_EQ(rec.l, n - 2);
        EXPECT_EQ(rec.added_light, n - 1);
        const Vec3 d = y.x[n - 1].p - p0;
        EXPECT_NEAR(dot(d, axis), 0, 1e-9);
        const double t = mut.transition_density(*scene, *x, y, rec);
        EXPECT_NEAR(t, mut.lens_density(*scene, *x, y), 1e-9 * t);
        return Vec2(dot(d, f.s) / (2 * R) + 0.5, dot(d, f.t) / (2 * R) + 0.5);
    };
    auto pdf = [&](const Vec2 &u) {
        const double dx = (2 * u.x - 1) * R, dz = (2 * u.y - 1) * R;
        return std::exp(-(dx * dx + dz * dz) / (2 * sigma * sigma)) / (2 * Pi * sigma * sigma) * 4 *
               R * R;
    };
    {
        Path same = *x;
        EXPECT_NEAR(mut.lens_density(*scene, *x, same), 1 / (2 * Pi * sigma * sigma),
                    1e-6 / (sigma * sigma));
    }
    Chi2Options opts;
    opts.samples = samples;
    opts.res_x = opts.res_y = 12;
    opts.seed = 7; // not the emitter test's sample sequence
    const Chi2Result r = chi2_square(sample, pdf, opts);
    EXPECT_TRUE(r.passed) << r.message;
    std::printf("lens position perturbation (sigma %.4f): %s\n", sigma, r.message.c_str());
    print_stats(mut);

    // A pinhole: the sensor supernode is never usable
    auto pinhole = load(diffuse_box_scene(16, 16));
    const auto pool2 = path_pool(*pinhole, 500, 4, 5);
    ManifoldPerturbation mut2(*pinhole, lambda);
    for (const PooledPath &p : pool2) {
        EXPECT_FALSE(ManifoldPerturbation::lens_perturbable(*pinhole, p.path));
        IndependentSampler r2(1);
        r2.start(1, Vec2i(0, 0), 0);
        MutationRecord rec;
        EXPECT_FALSE(mut2.sample_from(*pinhole, r2, p.path, p.path.n, -1, y, rec));
    }
}

TEST(ManifoldPerturbation, HistogramLensPosition) {
    check_lens_position(40000);
}
TEST(LongManifoldPerturbation, HistogramLensPosition) {
    check_lens_position(200000);
}

// Proves detailed balance of the lens move with walks: a thin lens looking at a glass sphere in
// the box (paths E S S D ..., the lens move re-solves the chain through the sphere) converges
// to BDPT per film region and path class.
TEST(ManifoldPerturbation, StationarityThinLensGlassBox) {
    check_stationarity(with_thinlens(glass_box_scene(16, 16), 0.2, 3.0), 5, 8, 16, 600, 3000, 10000,
                       41, "manifold + bidirectional, glass sphere through a thin lens, lambda 4",
                       4);
}
TEST(LongManifoldPerturbation, StationarityThinLensGlassBox) {
    check_stationarity(with_thinlens(glass_box_scene(16, 16), 0.2, 3.0), 5, 16, 32, 2000, 10000,
                       50000, 42, "long: manifold + bidirectional, thin lens, lambda 4", 4);
}

// --- The mixture as mlt runs it: the direct component excluded ----------------------------------
// MEMLT's chains (manifold perturbation + bidirectional mutation, directSamples >= 0) hold only
// paths of >= 3 edges, where the two mutations mix on every class (L D S S E, L S S D E,
// L D S E, ...): the glass caustic, pinhole and thin lens (the sensor supernode's lens move
// included). A point light: with the area light of the integrator tests, L S S D S E (only
// BDPT's s = 0 strategy, a camera walk through the sphere that hits the light, generates it)
// is so rare in a pool of this size that the self-normalised start distribution and 1e4-step
// chains under-represent it whatever the mutations (measured: 0 to 0.014 against 0.012 with
// either mutator set).
TEST(LongManifoldPerturbation, StationarityGlassCausticDirectExcluded) {
    check_stationarity(glass_point_scene(16, 16), 6, 16, 128, 10000, 8000, 200000, 41,
                       "long: manifold + bidirectional, glass caustic, direct excluded", 50, true);
}
TEST(LongManifoldPerturbation, StationarityThinLensGlassCausticDirectExcluded) {
    check_stationarity(
        with_thinlens(glass_point_scene(16, 16), 0.2, 3.0), 6, 16, 128, 10000, 8000, 200000, 43,
        "long: manifold + bidirectional, thin-lens glass caustic, direct excluded", 50, true);
}
