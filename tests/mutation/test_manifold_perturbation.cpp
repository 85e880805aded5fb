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
//   converges to BDPT's luminance distribution over film regions and path classes; in media
//   (fog / HG box) with lens + bidirectional + distance or manifold + bidirectional, depth as
//   Path::depth() on both sides and classes that bin medium-vertex distances.

#include "mutation_support.h"

#include "speculum/core/frame.h"
#include "speculum/manifold/geometric.h"
#include "speculum/manifold/walk.h"
#include "speculum/mutation/chain.h"
#include "speculum/mutation/manifold.h"
#include "speculum/pathspace/path_sampler.h"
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
    if (s.generated_media)
        std::printf("  generated with medium vertices %llu, with medium vertices treated as "
                    "specular %llu\n",
                    (unsigned long long)s.generated_media,
                    (unsigned long long)s.generated_specular_media);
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
    std::printf("  endpoint moves: fixed end at infinity %llu, supernode with offsets %llu\n",
                (unsigned long long)s.generated_infinite_end,
                (unsigned long long)s.generated_supernode_glossy);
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
                              bool exclude_direct, PathClassifier classify = path_class) {
    return bdpt_class_histogram(scene, samples, max_depth, seed, true, exclude_direct ? 4 : 2,
                                classify);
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
/// `names`: the mutators (MutatorSet, equal selection weights; check_stationarity: manifold and
/// bidirectional). In media the depth on both sides is Path::depth() (index-matched crossings
/// counted, Connection::depth on BDPT's side), and the direct exclusion is depth <= 2.
void check_chain_stationarity(const std::string &xml, const std::vector<std::string> &names,
                              int max_depth, int K, int chains, int steps, int pool_samples,
                              int bdpt_samples, uint64_t seed, const char *what, Float lambda,
                              bool exclude_direct, ManifoldPerturbationStats *stats_out) {
    auto scene = load(xml);
    // In media the classes tell medium vertices apart and bin their distances (media_path_class)
    const PathClassifier classify = scene->has_media() ? media_path_class : path_class;
    const Vec2i size = scene->sensor().film().size();
    MutatorSettings ms;
    ms.max_depth = max_depth;
    ms.lambda = lambda;
    ms.exclude_direct = exclude_direct;
    MutatorSet set;
    for (const std::string &name : names) set.mutators.push_back(make_mutator(name, *scene, ms));
    const size_t nm = set.mutators.size();
    std::vector<ClassHistogram> mlt, ref;
    IndependentSampler pick(1);
    pick.start(seed + 1, Vec2i(2, 0), 0);
    std::vector<uint64_t> proposed(nm, 0), accepted(nm, 0), invalid(nm, 0);
    for (int k = 0; k < K; ++k) {
        auto pool = path_pool(*scene, pool_samples, max_depth, seed + 7919 * k);
        // The chains' depth range (Path::depth(), index-matched crossings counted)
        std::erase_if(pool, [&](const PooledPath &p) {
            return (max_depth >= 0 && p.path.depth() > max_depth) ||
                   (exclude_direct && p.path.depth() <= 2);
        });
        ASSERT_FALSE(pool.empty());
        double total = 0;
        for (const PooledPath &p : pool) total += p.weight;
        ClassHistogram batch(size.x, size.y);
        auto splat = [&](const Path &p, Float w) { batch.splat(p.film_pos(), classify(p), w); };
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
            for (size_t i = 0; i < nm && i < chain.counters().size(); ++i) {
                proposed[i] += chain.counters()[i].proposed;
                accepted[i] += chain.counters()[i].accepted;
                invalid[i] += chain.counters()[i].invalid;
            }
        }
        batch.normalise();
        mlt.push_back(std::move(batch));
        ref.push_back(bdpt_reference(*scene, bdpt_samples, max_depth,
                                     seed + 1000 + 31 * uint64_t(k), exclude_direct, classify));
    }
    for (size_t i = 0; i < nm; ++i)
        std::printf("%s: %s %llu proposals, %.1f%% invalid, acceptance %.3f (of valid)\n", what,
                    set.mutators[i]->name(), (unsigned long long)proposed[i],
                    100.0 * invalid[i] / std::max<uint64_t>(1, proposed[i]),
                    double(accepted[i]) / std::max<uint64_t>(1, proposed[i] - invalid[i]));
    for (const auto &m : set.mutators)
        if (auto *mp = dynamic_cast<ManifoldPerturbation *>(m.get())) {
            print_stats(*mp);
            if (stats_out) *stats_out = mp->stats();
        }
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

void check_stationarity(const std::string &xml, int max_depth, int K, int chains, int steps,
                        int pool_samples, int bdpt_samples, uint64_t seed, const char *what,
                        Float lambda = 50, bool exclude_direct = false,
                        ManifoldPerturbationStats *stats_out = nullptr) {
    check_chain_stationarity(xml, {"manifold", "bidirectional"}, max_depth, K, chains, steps,
                             pool_samples, bdpt_samples, seed, what, lambda, exclude_direct,
                             stats_out);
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

namespace {

/// |d x_g / d o_g| = 1 / |det d o_g / d(u, v)_g| of the glossy vertex g between b and c (both
/// fixed; b may be a light at infinity), by central differences of the raw constraint (s . h, t . h) as x_g slides in its
/// orthonormal frame (position and shading normal to first order); 0 on failure.
double offset_jacobian_fd(const Path &x, int b, int g, int c) {
    using namespace manifold;
    ManifoldChain chain(3);
    // A light at infinity: a point 1e7 away against its direction (the direction into x_g
    // then stays fixed to 1e-7)
    chain[0] = pinned_position(x.x[b].infinite ? x.x[g].p - x.x[b].n * 1e7 : x.x[b].p);
    if (!surface_vertex(x.x[g].si, chain[1])) return 0;
    chain[2] = movable(x.x[c].p, x.x[c].n);
    if (!classify(chain)) return 0;
    const Float h = 1e-6;
    auto o_at = [&](Float du, Float dv) {
        ManifoldChain cc = chain;
        // Slide along the surface to first order: position and shading normal (the frame
        // rotation of B_1)
        cc[1].p = chain[1].p + chain[1].dpdu * du + chain[1].dpdv * dv;
        cc[1].n = normalize(chain[1].n + chain[1].dndu * du + chain[1].dndv * dv);
        return constraint_raw(cc, 1);
    };
    const Vec2 ou = (o_at(h, 0) - o_at(-h, 0)) / (2 * h);
    const Vec2 ov = (o_at(0, h) - o_at(0, -h)) / (2 * h);
    return 1 / std::abs(ou.x * ov.y - ou.y * ov.x);
}

} // namespace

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
        const Float fd = offset_jacobian_fd(x, 0, 1, 2);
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

// --- Endpoints: emitters at infinity (pinned direction) and supernode moves with offsets --------

namespace {

/// `xml` with its point light replaced by `emitter`.
std::string with_emitter(std::string xml, const std::string &emitter) {
    const size_t at = xml.find(R"(<emitter type="point">)");
    EXPECT_NE(at, std::string::npos);
    const size_t end = xml.find("</emitter>", at);
    xml.replace(at, end + std::string("</emitter>").size() - at, emitter);
    return xml;
}

/// glass_point_scene lit by a directional light: caustics L S S D E whose light end is a
/// pinned direction (the camera cannot see the light; L D S S E has no path-space strategy).
std::string directional_glass_scene(int w, int h) {
    return with_emitter(glass_point_scene(w, h),
                        R"(<emitter type="directional"><vector name="direction" x="0.2" y="-1" z="-0.6"/>
    <rgb name="irradiance" value="2, 2, 2"/></emitter>)");
}

/// glass_point_scene under a constant environment: L S S D E from both ends (light tracing and
/// camera paths that escape through the sphere).
std::string constant_glass_scene(int w, int h) {
    return with_emitter(glass_point_scene(w, h),
                        R"(<emitter type="constant"><rgb name="radiance" value="1, 1, 1"/></emitter>)");
}

/// The glass sphere of glass_point_scene (centre, radius) and its floor y = -1.
const Vec3 SphereCentre(0, -0.45, 0);
constexpr double SphereRadius = 0.55, Eta = 1.5;

/// Refraction of unit d (travelling) at unit normal n facing the incoming side, relative index
/// eta = n_in / n_out; false on total internal reflection (Snell's law, written out).
bool refract_dir(const Vec3 &d, const Vec3 &n, double eta, Vec3 &out) {
    const double c = -dot(d, n), k = 1 - eta * eta * (1 - c * c);
    if (k < 0) return false;
    out = normalize(d * eta + n * (eta * c - std::sqrt(k)));
    return true;
}

/// A ray of direction d through the analytic sphere (refracted in and out) onto the floor:
/// the three hit points, independent of the renderer's intersection and BSDF code.
bool trace_sphere_floor(const Vec3 &o, const Vec3 &d, Vec3 hit[3]) {
    auto sphere_t = [](const Vec3 &o, const Vec3 &d, bool far) {
        const Vec3 oc = o - SphereCentre;
        const double b = dot(oc, d), c = squared_norm(oc) - SphereRadius * SphereRadius;
        const double disc = b * b - c;
        if (disc < 0) return -1.0;
        return far ? -b + std::sqrt(disc) : -b - std::sqrt(disc);
    };
    const double t1 = sphere_t(o, d, false);
    if (!(t1 > 0)) return false;
    hit[0] = o + d * t1;
    Vec3 d1, d2;
    if (!refract_dir(d, normalize(hit[0] - SphereCentre), 1 / Eta, d1)) return false;
    const double t2 = sphere_t(hit[0], d1, true);
    hit[1] = hit[0] + d1 * t2;
    if (!refract_dir(d1, -normalize(hit[1] - SphereCentre), Eta, d2)) return false;
    if (!(d2.y < 0)) return false;
    hit[2] = hit[1] + d2 * ((-1 - hit[1].y) / d2.y);
    return true;
}

/// dA(x_1) / dA(x_3) of a directional-light path L S S D through the analytic sphere by central
/// differences of parallel rays (the pinned direction kept exactly): the perpendicular area
/// ds dt at the light is |n . n_1| dA(x_1).
double directional_area_ratio_fd(const Path &x) {
    const Vec3 n = x.x[0].n;
    const Frame f(n);
    const Vec3 o = x.x[1].p - n * 5.0;
    const double h = 1e-6;
    Vec3 hp[3], hm[3];
    auto floor_at = [&](double s, double t, Vec3 out[3]) {
        return trace_sphere_floor(o + f.s * s + f.t * t, n, out);
    };
    if (!floor_at(h, 0, hp) || !floor_at(-h, 0, hm)) return 0;
    const Vec3 ds = (hp[2] - hm[2]) / (2 * h);
    if (!floor_at(0, h, hp) || !floor_at(0, -h, hm)) return 0;
    const Vec3 dt = (hp[2] - hm[2]) / (2 * h);
    const double area3 = norm(cross(ds, dt));
    const double cos1 = std::abs(dot(n, normalize(x.x[1].p - SphereCentre)));
    return 1 / (cos1 * area3);
}

/// Directional-light L S S D E paths of the pool.
std::vector<const Path *> directional_caustics(const std::vector<PooledPath> &pool, size_t max) {
    std::vector<const Path *> out;
    for (const PooledPath &p : pool)
        if (path_class(p.path) == "LSSDE" && p.path.x[0].infinite && p.path.x[3].p.y < -0.99) {
            out.push_back(&p.path);
            if (out.size() == max) break;
        }
    return out;
}

} // namespace

// Proves: across a specular chain from a directional light (a pinned-direction end) the
// contribution in mu_M is f_k times dA(x_1) / dA(x_3) at fixed direction (the generalized
// geometric term [Jakob12, Sec. 4.2; MANIFOLD.md Sec. 1.4]: dA_perp / dA(x_3) = |cos_1| times
// it), measured by central differences of parallel rays traced through the analytic sphere with
// Snell's law written out in the test. Not statistical: finite differences with h = 1e-6 on the
// renderer's float-precision hits (measured worst ~1e-6 relative).
TEST(ManifoldPerturbation, DirectionalGeneralizedGMatchesRayDifferences) {
    auto scene = load(directional_glass_scene(16, 16));
    const auto pool = path_pool(*scene, 20000, 4, 3);
    const auto paths = directional_caustics(pool, 20);
    ASSERT_EQ(paths.size(), 20u);
    for (const Path *x : paths) {
        const int k = x->reference_strategy();
        const double fk = x->contribution_in(*scene, k).luminance();
        const double fm = ManifoldPerturbation::manifold_contribution(*scene, *x).luminance();
        const double fd = directional_area_ratio_fd(*x);
        ASSERT_GT(fk, 0);
        ASSERT_GT(fd, 0);
        EXPECT_LT(rel_diff(fm / fk, fd), 1e-4) << "ratio " << fm / fk << " ray differences " << fd;
    }
}

// Proves: at an environment emitter (a direction at infinity with solid-angle density) the
// camera-side conversion (infinite_camera_factor: f_0 from a camera path that escapes through
// the sphere) and the light-side one (pinned-direction chain) give the same f_M: the measure at
// the infinite end is consistent with Path's densities. Not statistical (as
// ContributionIndependentOfStrategy).
TEST(ManifoldPerturbation, ContributionIndependentOfStrategyEnvironment) {
    auto scene = load(constant_glass_scene(16, 16));
    const auto pool = path_pool(*scene, 6000, 4, 7);
    int tested = 0;
    for (const PooledPath &pp : pool) {
        const Path &y = pp.path;
        if (!y.x[0].infinite || y.n < 4 || !y.is_specular(1)) continue;
        // Edges of at least 0.2: rays leave a vertex from an offset origin, so over short edges
        // (the sphere touches the floor) the path's specular constraint holds only to
        // offset / length (measured 3e-4 at 0.08)
        bool short_edge = false;
        for (int i = 1; i + 2 < y.n; ++i) short_edge |= norm(y.x[i + 1].p - y.x[i].p) < 0.2;
        if (short_edge) continue;
        std::vector<int> ks;
        for (int k = 0; k < y.n; ++k)
            if (y.strategy_valid(k)) ks.push_back(k);
        if (ks.size() < 2 || ks[0] != 0) continue;
        const double ref =
            ManifoldPerturbation::manifold_contribution(*scene, y, ks[0]).luminance();
        ASSERT_GT(ref, 0) << path_class(y);
        for (size_t j = 1; j < ks.size(); ++j) {
            const double f =
                ManifoldPerturbation::manifold_contribution(*scene, y, ks[j]).luminance();
            EXPECT_LT(rel_diff(f, ref), 1e-4)
                << path_class(y) << " k " << ks[0] << " vs " << ks[j] << ": " << ref << " " << f
                << " cos_w " << dot(y.x[2].n, normalize(y.x[1].p - y.x[2].p)) << " cos_1 "
                << dot(y.x[1].n, normalize(y.x[1].p - y.x[2].p)) << " cos_01 "
                << dot(y.x[0].n, y.x[1].n) << " d " << norm(y.x[1].p - y.x[2].p);
        }
        if (++tested == 200) break;
    }
    std::printf("environment: %d paths with a specular run from infinity and >= 2 strategies\n",
                tested);
    EXPECT_GE(tested, 50);
}

// Proves detailed balance of the sensor-side move on directional caustics (c = the light, a
// pinned-direction end; the walk re-solves x_1, x_2 through the sphere at fixed direction):
// - exact reversibility: an independent walk (library ManifoldWalk, tight tolerance) from the
//   proposal's chain back to the source's x_3 returns the source's x_1, x_2 (1e-6);
// - the acceptance ratio Q(y -> x) / Q(x -> y) equals an independent formula
//   [f(y) T(y -> x)] / [f(x) T(x -> y)] with T = vMF(camera direction) |cos_3| / d^2 and
//   f = f_k times the ray-difference area ratio of the previous test (1e-2: not statistical;
//   the proposal's chain is solved to the walk's tolerance, 1e-4 of the scene scale, so its
//   vertices agree with its x_3 only to that, and near the caustic's focus the area ratio
//   amplifies it: measured worst 6e-4 here (4e-3 at lambda 50), 1e-16 for T, while the area
//   ratio itself changes by up to 99% between x and y at lambda 10: a pinned-direction G
//   without the area ratio, or measured in dA_perp instead of dA(x_1), fails with 99% / 79%).
//   Walk back: measured within 5e-6 (the source path's own float hits), required 1e-4.
// - the light end is refused as a (direction perturbation at x_0, emitter supernode).
TEST(ManifoldPerturbation, DetailedBalanceDirectionalGlass) {
    using namespace manifold;
    auto scene = load(directional_glass_scene(16, 16));
    const auto pool = path_pool(*scene, 20000, 4, 3);
    const auto paths = directional_caustics(pool, 10);
    ASSERT_EQ(paths.size(), 10u);
    const Float lambda = 10;
    ManifoldPerturbation mut(*scene, lambda);
    auto T = [&](const Path &from, const Path &to) {
        const int n = from.n;
        const Vec3 cam = from.x[n - 1].p;
        const Vec3 w_old = normalize(from.x[n - 2].p - cam);
        const Vec3 d = to.x[n - 2].p - cam;
        const double d2 = squared_norm(d);
        const Vec3 w_new = d / std::sqrt(d2);
        const Float pw = std::max(Float(1 / (4 * Pi)),
                                  ManifoldPerturbation::direction_pdf(*scene, from, n - 1, -1));
        const VonMisesFisher vmf = VonMisesFisher::for_peak(pw * lambda * lambda);
        return vmf.eval(dot(w_old, w_new)) * std::abs(dot(w_new, to.x[n - 2].n)) / d2;
    };
    auto f = [&](const Path &p) {
        return p.contribution_in(*scene, p.reference_strategy()).luminance() *
               directional_area_ratio_fd(p);
    };
    int checked = 0;
    double max_back = 0, max_ratio = 0, max_g = 0;
    Path y;
    IndependentSampler rng(1);
    rng.start(3, Vec2i(0, 0), 0);
    for (const Path *x : paths) {
        // The light end is never perturbed: a direction perturbation at x_0 (degenerate in
        // direction) and the emitter supernode are refused
        for (int a : {0, -1}) {
            MutationRecord rec;
            EXPECT_FALSE(mut.sample_from(*scene, rng, *x, a, 1, y, rec)) << a;
            int b, c;
            EXPECT_FALSE(mut.choose_chain(*x, a, 1, rng, b, c)) << a;
        }
        for (int t = 0; t < 100; ++t) {
            MutationRecord rec;
            if (!mut.sample_from(*scene, rng, *x, x->n - 1, -1, y, rec)) continue;
            ASSERT_EQ(rec.l, 0);
            ASSERT_EQ(rec.added_light, 3);
            ASSERT_TRUE(y.x[0].infinite);
            // --- Reversibility: walk y's chain back to x_3 ----------------------------------------
            ManifoldChain chain;
            chain.push_back(pinned_direction(y.x[1].p - y.x[0].n * 5.0, y.x[0].n));
            for (int i = 1; i < 3; ++i) {
                ManifoldVertex v;
                ASSERT_TRUE(surface_vertex(y.x[i].si, v));
                chain.push_back(v);
            }
            const Vec3 up(0, 1, 0);
            chain.push_back(movable(y.x[3].p, up));
            ASSERT_TRUE(classify(chain));
            WalkOptions wo;
            wo.max_iterations = 50;
            wo.epsilon = 1e-10;
            ManifoldWalk walk(*scene, wo);
            ASSERT_EQ(walk.move(chain, x->x[3].p, up), WalkStatus::Success);
            for (int i = 1; i < 3; ++i) {
                max_back = std::max(max_back, double(norm(chain[i].p - x->x[i].p)));
                EXPECT_LT(norm(chain[i].p - x->x[i].p), 1e-4) << i;
            }
            // --- The acceptance ratio ----------------------------------------------------------
            const double qxy = mut.Q(*scene, *x, y, rec), qyx = mut.Q(*scene, y, *x, rec);
            ASSERT_GT(qxy, 0);
            ASSERT_GT(qyx, 0);
            const double indep = (f(y) * T(y, *x)) / (f(*x) * T(*x, y));
            max_ratio = std::max(max_ratio, rel_diff(qyx / qxy, indep));
            max_g = std::max(max_g, rel_diff(directional_area_ratio_fd(y),
                                             directional_area_ratio_fd(*x)));
            EXPECT_LT(rel_diff(qyx / qxy, indep), 1e-2) << qyx / qxy << " vs " << indep;
            ++checked;
        }
    }
    std::printf("directional detailed balance: %d proposals, walk back within %.3g, acceptance "
                "ratio within %.3g relative (the area ratio changes by up to %.3g)\n",
                checked, max_back, max_ratio, max_g);
    print_stats(mut);
    EXPECT_GT(checked, 150);
    EXPECT_EQ(mut.stats().generated_infinite_end, mut.stats().generated);
}

// Proves: the sensor-side move on a directional caustic proposes x_3' on the floor with the
// density transition_density (chi-square, 12x12 window), every in-window proposal surviving the
// walk through the sphere to the light's fixed direction.
static void check_directional_histogram(int samples) {
    auto scene = load(directional_glass_scene(16, 16));
    const auto pool = path_pool(*scene, 20000, 4, 3);
    const auto paths = directional_caustics(pool, 50);
    ASSERT_FALSE(paths.empty());
    // The path whose pilot perturbations succeed most often (away from silhouettes)
    const Path *best = nullptr;
    int best_ok = -1;
    Path y;
    for (const Path *x : paths) {
        ManifoldPerturbation m(*scene, 200);
        IndependentSampler r(1);
        r.start(11, Vec2i(0, 0), 0);
        int ok = 0;
        for (int k = 0; k < 50; ++k) {
            MutationRecord rec;
            ok += m.sample_from(*scene, r, *x, x->n - 1, -1, y, rec);
        }
        if (ok > best_ok) {
            best_ok = ok;
            best = x;
        }
    }
    check_floor_histogram(*scene, *best, best->n - 1, -1, sensor_side_pdf(*scene, *best, 200),
                          samples, "directional caustic, sensor side (walk to the light)", 200);
}
TEST(ManifoldPerturbation, HistogramDirectionalSensorSide) {
    check_directional_histogram(40000);
}
TEST(LongManifoldPerturbation, HistogramDirectionalSensorSide) {
    check_directional_histogram(200000);
}

// Proves detailed balance with the light's end at infinity: chains of manifold + bidirectional
// mutations on the directional caustic converge to BDPT per film region and path class, with
// the pinned-direction moves in use.
static void check_directional_stationarity(int K, int chains, int steps, int pool, int ref,
                                           uint64_t seed, Float lambda, const char *what) {
    ManifoldPerturbationStats st;
    check_stationarity(directional_glass_scene(16, 16), 4, K, chains, steps, pool, ref, seed, what,
                       lambda, false, &st);
    EXPECT_GT(st.generated_infinite_end, st.generated / 4) << what;
}
TEST(ManifoldPerturbation, StationarityDirectionalGlassCaustic) {
    check_directional_stationarity(8, 48, 500, 4000, 20000, 51, 50,
                                   "manifold + bidirectional, directional caustic");
}
TEST(ManifoldPerturbation, StationarityDirectionalGlassCausticLargeSteps) {
    check_directional_stationarity(8, 48, 500, 4000, 20000, 52, 4,
                                   "manifold + bidirectional, directional caustic, lambda 4");
}
TEST(LongManifoldPerturbation, StationarityDirectionalGlassCaustic) {
    check_directional_stationarity(16, 64, 5000, 20000, 100000, 53, 50,
                                   "long: manifold + bidirectional, directional caustic");
}

namespace {

/// glass_box_scene with its sphere rough: `bsdf` replaces the smooth dielectric.
std::string rough_box_scene(const std::string &bsdf) {
    std::string xml = glass_box_scene(16, 16);
    const std::string smooth =
        R"(<bsdf type="dielectric"><float name="intIOR" value="1.5"/><float name="extIOR" value="1"/></bsdf>)";
    const size_t at = xml.find(smooth);
    EXPECT_NE(at, std::string::npos);
    xml.replace(at, smooth.size(), bsdf);
    return xml;
}
std::string rough_glass_box_scene(double alpha) {
    return rough_box_scene(
        R"(<bsdf type="roughdielectric"><string name="distribution" value="beckmann"/><float name="alpha" value=")" +
        std::to_string(alpha) + R"("/><float name="intIOR" value="1.5"/><float name="extIOR" value="1"/></bsdf>)");
}
std::string rough_mirror_box_scene(double alpha) {
    return rough_box_scene(
        R"(<bsdf type="roughconductor"><string name="distribution" value="beckmann"/><float name="alpha" value=")" +
        std::to_string(alpha) + R"("/><string name="material" value="Ag"/></bsdf>)");
}

} // namespace

// Proves: for the emitter supernode (a = -1, x_b = x_0 on the area light) with one glossy vertex
// x_1 treated as specular before x_c = x_2, offset_jacobian is |d x_1 / d(o_1, x_0)| =
// 1 / |det d o_1 / d(u, v)_1| with x_0 and x_2 fixed (x_0's row is the identity), by central
// differences of the raw constraint as x_1 slides in its frame; the sensor supernode of a thin
// lens the same with x_b = x_{n-1}.
TEST(ManifoldPerturbation, SupernodeOffsetJacobianMatchesFiniteDifferences) {
    using namespace manifold;
    auto scene = load(with_thinlens(rough_mirror_box_scene(0.05), 0.2, 3.0));
    const auto pool = path_pool(*scene, 8000, 3, 9);
    int tested[2] = {0, 0};
    for (const PooledPath &p : pool) {
        const Path &x = p.path;
        if (x.n != 4 || x.x[1].kind != VertexKind::Surface || x.x[2].kind != VertexKind::Surface)
            continue;
        for (int side = 0; side < 2; ++side) {
            // side 0: L G D E with the glossy x_1 (the sphere); side 1: L D G E with x_2
            const int g = side ? 2 : 1, a = side ? x.n : -1, b = side ? 3 : 0, c = side ? 1 : 2;
            if (tested[side] >= 10 || x.is_specular(g) || x.x[g].si.bsdf()->has_smooth() == false ||
                std::abs(norm(x.x[g].p - Vec3(0.1, -0.45, 0)) - 0.45) > 1e-4 ||
                std::abs(norm(x.x[c].p - Vec3(0.1, -0.45, 0)) - 0.45) < 1e-3)
                continue;
            if (!(side ? ManifoldPerturbation::lens_perturbable(*scene, x)
                       : ManifoldPerturbation::position_perturbable(x)))
                continue;
            const Float jac = ManifoldPerturbation::offset_jacobian(x, a, b, c);
            const Float fd = offset_jacobian_fd(x, b, g, c);
            EXPECT_NEAR(jac / fd, 1, 1e-5) << "side " << side << ": jacobian " << jac << " fd " << fd;
            ++tested[side];
        }
        if (tested[0] >= 10 && tested[1] >= 10) break;
    }
    EXPECT_EQ(tested[0], 10);
    EXPECT_EQ(tested[1], 10);
}

// Proves detailed balance of the emitter-supernode move followed by a glossy vertex treated as
// specular (L G D E on the rough mirror sphere, x_1 on its offset manifold): the acceptance
// ratio Q(y -> x) / Q(x -> y) equals [f_M(y) J(y) T(y -> x)] / [f_M(x) J(x) T(x -> y)] with J
// the finite-difference offset Jacobian (offset_jacobian_fd) and T the Gaussian position
// density times the treatment probability; lambda 2 so that J(y) / J(x) is far from 1.
// Not statistical (finite differences and the walk's tolerance).
TEST(ManifoldPerturbation, DetailedBalanceSupernodeRoughMirror) {
    auto scene = load(rough_mirror_box_scene(0.05));
    const auto pool = path_pool(*scene, 8000, 3, 9);
    ManifoldPerturbation mut(*scene, 2);
    int checked = 0;
    double max_ratio = 0, max_j = 0;
    Path y;
    IndependentSampler rng(1);
    rng.start(5, Vec2i(0, 0), 0);
    for (const PooledPath &p : pool) {
        const Path &x = p.path;
        if (x.n != 4 || !ManifoldPerturbation::position_perturbable(x) ||
            std::abs(norm(x.x[1].p - Vec3(0.1, -0.45, 0)) - 0.45) > 1e-4 ||
            std::abs(norm(x.x[2].p - Vec3(0.1, -0.45, 0)) - 0.45) < 1e-3)
            continue;
        for (int t = 0; t < 20 && checked < 200; ++t) {
            MutationRecord rec;
            if (!mut.sample_from(*scene, rng, x, -1, 1, y, rec) || rec.m != 2) continue;
            const double qxy = mut.Q(*scene, x, y, rec), qyx = mut.Q(*scene, y, x, rec);
            ASSERT_GT(qxy, 0);
            ASSERT_GT(qyx, 0);
            auto T = [&](const Path &from, const Path &to) {
                return mut.position_density(*scene, from, to) *
                       (1 - mut.nonspecular_prob(from, 1)) * mut.nonspecular_prob(from, 0) *
                       mut.nonspecular_prob(from, 2);
            };
            auto f = [&](const Path &q) {
                return ManifoldPerturbation::manifold_contribution(*scene, q).luminance() *
                       offset_jacobian_fd(q, 0, 1, 2);
            };
            const double indep = f(y) * T(y, x) / (f(x) * T(x, y));
            max_ratio = std::max(max_ratio, rel_diff(qyx / qxy, indep));
            max_j = std::max(max_j, rel_diff(offset_jacobian_fd(y, 0, 1, 2),
                                             offset_jacobian_fd(x, 0, 1, 2)));
            EXPECT_LT(rel_diff(qyx / qxy, indep), 1e-4) << qyx / qxy << " vs " << indep;
            ++checked;
        }
        if (checked >= 200) break;
    }
    std::printf("supernode detailed balance: %d proposals, acceptance ratio within %.3g relative "
                "(the offset Jacobian changes by up to %.3g)\n",
                checked, max_ratio, max_j);
    print_stats(mut);
    EXPECT_GE(checked, 200);
    EXPECT_GE(mut.stats().generated_supernode_glossy, uint64_t(checked));
}

// Proves detailed balance of supernode moves followed by glossy vertices treated as specular
// (offset manifolds between x_b on the light / the lens and x_c, the offset Jacobian in Q): an
// area light over a rough glass (alpha 0.05: P_ns ~ 0.06, so the sphere's vertices are nearly
// always treated as specular) / rough mirror sphere in the box, with a thin lens, converges to
// BDPT per film region and path class, the moves in use; lambda 4 makes the Jacobian ratio of a
// move differ from 1 well beyond the statistical error.
static void check_supernode_stationarity(const std::string &xml, int K, int chains, int steps,
                                         int pool, int ref, uint64_t seed, const char *what) {
    ManifoldPerturbationStats st;
    check_stationarity(xml, 5, K, chains, steps, pool, ref, seed, what, 4, false, &st);
    EXPECT_GT(st.generated_supernode_glossy, st.generated / 50) << what;
}
TEST(ManifoldPerturbation, StationaritySupernodeRoughGlass) {
    check_supernode_stationarity(with_thinlens(rough_glass_box_scene(0.05), 0.2, 3.0), 8, 16, 800,
                                 4000, 12000, 61, "supernode moves, rough glass (alpha 0.05)");
}
TEST(ManifoldPerturbation, StationaritySupernodeRoughMirror) {
    check_supernode_stationarity(with_thinlens(rough_mirror_box_scene(0.05), 0.2, 3.0), 8, 16, 800,
                                 4000, 12000, 62, "supernode moves, rough mirror (alpha 0.05)");
}
TEST(LongManifoldPerturbation, StationaritySupernodeRoughGlass) {
    check_supernode_stationarity(with_thinlens(rough_glass_box_scene(0.05), 0.2, 3.0), 16, 32,
                                 2000, 10000, 50000, 63, "long: supernode moves, rough glass");
}

// Proves: the theta_diff pilot measures the half-vector change at x_b of real proposals (zero for
// an unchanged path; a positive mean over > 1000 proposals on the rough glass, away from the
// 1-degree initial guess) and is deterministic for a fixed seed; a scene without glossy lobes
// runs no pilot.
TEST(ManifoldPerturbation, PilotLearnsAngleChange) {
    auto scene = load(rough_glass_point_scene(16, 16, 0.1));
    PathSamplerSettings st;
    st.max_depth = 4;
    const BidirPathSampler ps(*scene, st);
    MutatorSettings ms;
    ms.lambda = 50;
    const AngleChangePilot a = learn_avg_angle_change(*scene, ps, ms, 7, 20000);
    const AngleChangePilot b = learn_avg_angle_change(*scene, ps, ms, 7, 20000);
    const AngleChangePilot c = learn_avg_angle_change(*scene, ps, ms, 8, 20000);
    std::printf("pilot: %.4f degrees from %llu proposals (%llu samples); seed 8: %.4f degrees\n",
                a.degrees, (unsigned long long)a.measured, (unsigned long long)a.samples,
                c.degrees);
    EXPECT_EQ(a.degrees, b.degrees);
    EXPECT_EQ(a.measured, b.measured);
    EXPECT_GT(a.measured, 1000u);
    EXPECT_GT(a.degrees, 0);
    EXPECT_GT(std::abs(a.degrees - 1), 0.05);
    EXPECT_TRUE(a.needed);
    // Smooth glass only: theta_diff is never used, no pilot
    auto smooth = load(glass_point_scene(16, 16));
    const BidirPathSampler ps_smooth(*smooth, st);
    const AngleChangePilot none = learn_avg_angle_change(*smooth, ps_smooth, ms, 7, 20000);
    EXPECT_FALSE(none.needed);
    EXPECT_EQ(none.measured, 0u);
    EXPECT_EQ(none.degrees, 1);
    const auto pool = path_pool(*scene, 2000, 4, 3);
    int b_vertex = -1;
    for (const PooledPath &p : pool)
        if (p.path.n >= 3 && p.path.x[1].kind == VertexKind::Surface) {
            b_vertex = 1;
            EXPECT_EQ(ManifoldPerturbation::half_vector_change(p.path, p.path, 1), 0);
            break;
        }
    EXPECT_EQ(b_vertex, 1);
}

// Proves: with the fixed end x_c at infinity (a directional light over a rough mirror sphere,
// L G D E, the sensor-side move with x_1 treated as specular between x_b = x_2 and x_c = x_0),
// offset_jacobian (its far proxy for x_0) is |d x_1 / d(o_1, x_2)| at the light's fixed
// direction, by finite differences; and chains of manifold + bidirectional mutations on that
// scene converge to BDPT per film region and path class, such moves in use.
TEST(ManifoldPerturbation, DirectionalRoughMirror) {
    const std::string xml = with_emitter(
        rough_mirror_point_scene(16, 16, 0.05),
        R"(<emitter type="directional"><vector name="direction" x="0.5" y="-1" z="0.2"/>
    <rgb name="irradiance" value="2, 2, 2"/></emitter>)");
    auto scene = load(xml);
    const auto pool = path_pool(*scene, 20000, 3, 4);
    int tested = 0;
    for (const PooledPath &p : pool) {
        const Path &x = p.path;
        if (x.n != 4 || !x.x[0].infinite || x.x[1].kind != VertexKind::Surface ||
            x.x[1].p.y < -0.99 || x.x[2].p.y > -0.99)
            continue;
        const Float jac = ManifoldPerturbation::offset_jacobian(x, 3, 2, 0);
        const Float fd = offset_jacobian_fd(x, 0, 1, 2);
        EXPECT_NEAR(jac / fd, 1, 1e-5) << "jacobian " << jac << " finite differences " << fd;
        if (++tested == 10) break;
    }
    EXPECT_EQ(tested, 10);
    ManifoldPerturbationStats st;
    check_stationarity(xml, 4, 8, 48, 500, 4000, 20000, 71,
                       "manifold + bidirectional, directional light, rough mirror (alpha 0.05)",
                       50, false, &st);
    EXPECT_GT(st.generated_infinite_end, st.generated / 4);
}

// --- Stationarity in media -----------------------------------------------------------------------
// The fog box (a null-bounded cube of isotropic fog) and the HG box (g = 0.9): chains over
// medium vertices and index-matched crossings against BDPT, per film region and path class
// (medium vertices are 'D'). maxDepth counts the crossings on both sides (Path::depth()), so a
// 4-edge path L D D D E that enters and leaves the cube (depth 6) is in neither at maxDepth 4.

namespace {

std::string fog_box_16() { return fog_box_scene(R"(<integrator type="bdpt"/>)", 16, 16); }
std::string hg_box_16() { return hg_box_scene(R"(<integrator type="bdpt"/>)", 16, 16); }

const std::vector<std::string> LensBidirDistance = {"lens", "bidirectional", "distance"};
const std::vector<std::string> ManifoldBidir = {"manifold", "bidirectional"};

} // namespace

// maxDepth 4 with the direct component: the configuration in which the harness used to count
// vertices instead of Path::depth() on BDPT's side (L D D D E: 0.0145 in the chains vs 0.040).
TEST(ManifoldPerturbation, StationarityFogBoxLensBidirectional) {
    check_chain_stationarity(fog_box_16(), LensBidirDistance, 4, 8, 16, 600, 3000, 10000, 41,
                             "lens + bidirectional + distance, fog box", 50, false, nullptr);
}
// Without the direct component (depth <= 2: L E and unoccluded L D E) the media classes carry
// most of the luminance, so the comparison is sensitive to the medium-vertex moves.
TEST(ManifoldPerturbation, StationarityFogBoxLensBidirectionalDirectExcluded) {
    check_chain_stationarity(fog_box_16(), LensBidirDistance, 5, 16, 16, 2000, 3000, 20000, 49,
                             "lens + bidirectional + distance, fog box, direct excluded", 50, true,
                             nullptr);
}
TEST(ManifoldPerturbation, StationarityFogBoxManifold) {
    check_chain_stationarity(fog_box_16(), ManifoldBidir, 5, 8, 32, 2000, 3000, 20000, 43,
                             "manifold + bidirectional, fog box, direct excluded", 50, true,
                             nullptr);
}
// HG g = 0.9: medium vertices are also treated as specular (P_ns 0.82 at theta_diff 1 degree),
// so chains walk through medium vertices on offset manifolds.
TEST(ManifoldPerturbation, StationarityHGBoxManifold) {
    ManifoldPerturbationStats st;
    check_chain_stationarity(hg_box_16(), ManifoldBidir, 5, 8, 32, 2000, 3000, 20000, 45,
                             "manifold + bidirectional, HG box, direct excluded", 50, true, &st);
    EXPECT_GT(st.generated_specular_media, 2000u);
}
// Large steps (lambda 2: the medium distance step 1 / (lambda sigma_t) ~ 0.6 instead of 0.025),
// so the perturbation's own stationary law is not masked by the bidirectional mutation's
// large jumps (a T missing the 1/l'^2 of dV = l^2 dw dl biases chains towards far medium
// vertices; with lambda 50 its per-step effect is ~1%).
TEST(ManifoldPerturbation, StationarityFogBoxManifoldLargeSteps) {
    check_chain_stationarity(fog_box_16(), ManifoldBidir, 5, 16, 16, 2000, 3000, 20000, 51,
                             "manifold (lambda 2) + bidirectional, fog box, direct excluded", 2,
                             true, nullptr);
}
TEST(ManifoldPerturbation, StationarityHGBoxManifoldLargeSteps) {
    ManifoldPerturbationStats st;
    check_chain_stationarity(hg_box_16(), ManifoldBidir, 5, 16, 16, 2000, 3000, 20000, 53,
                             "manifold (lambda 2) + bidirectional, HG box, direct excluded", 2,
                             true, &st);
    EXPECT_GT(st.generated_specular_media, 500u);
}
TEST(LongManifoldPerturbation, StationarityFogBoxManifoldLargeSteps) {
    check_chain_stationarity(fog_box_16(), ManifoldBidir, 5, 16, 32, 3000, 10000, 40000, 52,
                             "long: manifold (lambda 2) + bidirectional, fog box, direct excluded",
                             2, true, nullptr);
}
TEST(LongManifoldPerturbation, StationarityFogBoxLensBidirectional) {
    check_chain_stationarity(fog_box_16(), LensBidirDistance, 4, 16, 32, 2000, 10000, 40000, 42,
                             "long: lens + bidirectional + distance, fog box", 50, false,
                             nullptr);
}
TEST(LongManifoldPerturbation, StationarityFogBoxLensBidirectionalDirectExcluded) {
    check_chain_stationarity(fog_box_16(), LensBidirDistance, 5, 16, 32, 3000, 10000, 40000, 50,
                             "long: lens + bidirectional + distance, fog box, direct excluded",
                             50, true, nullptr);
}
TEST(LongManifoldPerturbation, StationarityFogBoxManifold) {
    check_chain_stationarity(fog_box_16(), ManifoldBidir, 5, 16, 32, 3000, 10000, 40000, 44,
                             "long: manifold + bidirectional, fog box, direct excluded", 50, true,
                             nullptr);
}
TEST(LongManifoldPerturbation, StationarityHGBoxManifold) {
    check_chain_stationarity(hg_box_16(), ManifoldBidir, 5, 16, 32, 3000, 10000, 40000, 46,
                             "long: manifold + bidirectional, HG box, direct excluded", 50, true,
                             nullptr);
}
// Unbounded depth (-1): BDPT's side with Russian roulette up to the chains' own vertex cap.
TEST(LongManifoldPerturbation, StationarityFogBoxUnbounded) {
    check_chain_stationarity(fog_box_16(), LensBidirDistance, -1, 16, 32, 2000, 10000, 40000, 47,
                             "long: lens + bidirectional + distance, fog box, unbounded", 50,
                             false, nullptr);
}
