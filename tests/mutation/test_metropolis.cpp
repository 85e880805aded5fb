// Stationarity of the mutations: a minimal path-space Metropolis driver (mutator choice by
// suitability, acceptance from Q and the normalised suitabilities, expected-value splatting of
// the luminance into a coarse film histogram) must converge to the luminance distribution over
// the film that BDPT computes (MIS-weighted contributions of the same strategies, same maximum
// depth). Both are normalised to sum 1 (MLT's image is relative); per 4x4 region the means of K
// independent chains and K independent BDPT batches are compared with Welch's t at a
// Sidak-corrected level (support/agreement.h). The real mlt integrator lives elsewhere; this
// test proves the mutations.

#include "mutation_support.h"

#include "speculum/sensor/sensor.h"
#include "support/agreement.h"

#include <gtest/gtest.h>

#include <cmath>

using namespace speculum;
using namespace speculum::test;

namespace {

struct Histogram {
    int w, h, rw, rh;
    std::vector<double> v;
    Histogram(int w_, int h_) : w(w_), h(h_), rw(w_ / 4), rh(h_ / 4), v(rw * rh, 0) {}
    void splat(const Vec2 &p, double weight) {
        const int x = std::clamp(int(p.x / 4), 0, rw - 1), y = std::clamp(int(p.y / 4), 0, rh - 1);
        v[y * rw + x] += weight;
    }
    void normalise() {
        double s = 0;
        for (double x : v) s += x;
        for (double &x : v) x /= s;
    }
};

/// BDPT's luminance histogram with the path-space strategies (no next-event estimation).
Histogram bdpt_histogram(const Scene &scene, int samples, int max_depth, uint64_t seed) {
    const Vec2i size = scene.sensor().film().size();
    Histogram hist(size.x, size.y);
    IndependentSampler rng(1);
    rng.start(seed, Vec2i(0, 0), 0);
    WalkSettings cfg;
    cfg.max_vertices = max_depth + 1;
    cfg.rr_depth = 1 << 30;
    Subpath light, camera;
    std::vector<PathVertex> full(max_depth + 2);
    Path p;
    for (int k = 0; k < samples; ++k) {
        const Vec2 u = rng.next_2d();
        const Vec2 film(u.x * size.x, u.y * size.y);
        const int nc = camera_subpath(scene, rng, film, cfg, camera);
        const int nl = light_subpath(scene, rng, cfg, light);
        for (int t = 1; t <= nc; ++t)
            for (int s = 0; s <= nl; ++s) {
                if (s + t < 2 || s + t > max_depth + 1) continue;
                const Connection c = connect(scene, rng, light, s, camera, t, false,
                                             Path::strategy_options(), nullptr, full.data());
                if (!c.valid) continue;
                const double lum = (c.value * c.weight).luminance();
                if (!(lum > 0)) continue;
                if (t == 1) {
                    hist.splat(c.film_pos, lum);
                } else {
                    hist.splat(film, lum);
                }
            }
    }
    hist.normalise();
    return hist;
}

struct ChainCounters {
    long proposed = 0, invalid = 0;
    double accepted = 0;
};

/// One chain of `steps` mutations from `start`; returns its normalised histogram.
Histogram run_chain(const Scene &scene, std::vector<std::unique_ptr<Mutator>> &muts,
                    const Path &start, long steps, uint64_t seed, ChainCounters &cnt) {
    const Vec2i size = scene.sensor().film().size();
    Histogram hist(size.x, size.y);
    IndependentSampler rng(1);
    rng.start(seed, Vec2i(1, 0), 0);
    Path x = start, y;
    std::vector<Float> sx(muts.size()), sy(muts.size());
    auto suit = [&](const Path &p, std::vector<Float> &s) {
        Float total = 0;
        for (size_t i = 0; i < muts.size(); ++i) total += s[i] = muts[i]->suitability(p);
        return total;
    };
    Float tx = suit(x, sx);
    for (long k = 0; k < steps; ++k) {
        // --- Choose a mutator by suitability ---------------------------------------------------
        Float u = rng.next_1d() * tx;
        size_t i = 0;
        while (i + 1 < muts.size() && (sx[i] == 0 || u >= sx[i])) u -= sx[i++];
        MutationRecord rec;
        rec.kind = int(i);
        ++cnt.proposed;
        if (!muts[i]->sample(scene, rng, x, y, rec)) {
            ++cnt.invalid;
            hist.splat(x.film_pos(), 1);
            continue;
        }
        // --- Acceptance with the normalised suitabilities ----------------------------------------
        const Float ty = suit(y, sy);
        const Float q_xy = muts[i]->Q(scene, x, y, rec);
        const Float q_yx = muts[i]->Q(scene, y, x, muts[i]->reverse(x, y, rec));
        double a = 0;
        if (q_xy > 0 && ty > 0) a = std::min(1.0, (sy[i] / ty) * q_yx / ((sx[i] / tx) * q_xy));
        // --- Expected-value splatting ------------------------------------------------------------
        hist.splat(x.film_pos(), 1 - a);
        hist.splat(y.film_pos(), a);
        cnt.accepted += a;
        if (rng.next_1d() < a) {
            std::swap(x, y);
            tx = ty;
            std::swap(sx, sy);
        }
    }
    hist.normalise();
    return hist;
}

RegionStats stats(const std::vector<Histogram> &hs) {
    RegionStats r;
    const int K = int(hs.size());
    r.rw = hs[0].rw;
    r.rh = hs[0].rh;
    r.mean.assign(hs[0].v.size(), 0);
    r.var.assign(hs[0].v.size(), 0);
    for (const Histogram &h : hs)
        for (size_t i = 0; i < h.v.size(); ++i) r.mean[i] += h.v[i] / K;
    for (const Histogram &h : hs)
        for (size_t i = 0; i < h.v.size(); ++i)
            r.var[i] += (h.v[i] - r.mean[i]) * (h.v[i] - r.mean[i]) / (K - 1) / K;
    r.image_mean = 1;
    r.image_var = 1;
    return r;
}

void check_convergence(const std::string &xml, const std::vector<std::string> &names,
                       int max_depth, int K, long steps, int bdpt_samples, uint64_t seed,
                       const char *what) {
    auto scene = load(xml);
    MutatorSettings ms;
    ms.max_depth = max_depth;
    const auto pool = path_pool(*scene, 4000, max_depth, seed);
    ASSERT_FALSE(pool.empty());
    double total = 0;
    for (const PooledPath &p : pool) total += p.weight;

    std::vector<Histogram> mlt, ref;
    ChainCounters cnt;
    IndependentSampler pick(1);
    pick.start(seed + 1, Vec2i(2, 0), 0);
    for (int k = 0; k < K; ++k) {
        // --- A start state drawn in proportion to its contribution (no start-up bias) ---------
        double u = pick.next_1d() * total;
        size_t s = 0;
        while (s + 1 < pool.size() && u >= pool[s].weight) u -= pool[s++].weight;
        std::vector<std::unique_ptr<Mutator>> muts;
        for (const std::string &n : names) muts.push_back(make_mutator(n, *scene, ms));
        mlt.push_back(run_chain(*scene, muts, pool[s].path, steps, seed + 17 * k, cnt));
        ref.push_back(bdpt_histogram(*scene, bdpt_samples, max_depth, seed + 1000 + 31 * k));
    }
    std::printf("%s: %ld proposals, %.1f%% invalid, acceptance %.3f\n", what, cnt.proposed,
                100.0 * cnt.invalid / cnt.proposed, cnt.accepted / (cnt.proposed - cnt.invalid));
    expect_agree(stats(mlt), stats(ref), K, what);
}

} // namespace

TEST(Metropolis, BidirectionalDiffuseBox) {
    check_convergence(diffuse_box_scene(16, 16), {"bidirectional"}, 4, 16, 60000, 15000, 101,
                      "bidirectional / diffuse box");
}

TEST(Metropolis, AllMutationsGlassPoint) {
    check_convergence(glass_point_scene(16, 16), {"bidirectional", "lens", "caustic", "multichain"},
                      6, 16, 60000, 15000, 202, "all / glass + point light");
}

TEST(Metropolis, AllMutationsGlassBox) {
    check_convergence(glass_box_scene(16, 16), {"bidirectional", "lens", "caustic", "multichain"},
                      6, 16, 60000, 15000, 303, "all / glass in box");
}

TEST(Metropolis, LongBidirectionalDiffuseBox) {
    check_convergence(diffuse_box_scene(16, 16), {"bidirectional"}, 5, 32, 200000, 40000, 111,
                      "long bidirectional / diffuse box");
}

TEST(Metropolis, LongAllMutationsGlassPoint) {
    check_convergence(glass_point_scene(16, 16), {"bidirectional", "lens", "caustic", "multichain"},
                      7, 32, 200000, 40000, 212, "long all / glass + point light");
}

TEST(Metropolis, LongAllMutationsGlassBox) {
    check_convergence(glass_box_scene(16, 16), {"bidirectional", "lens", "caustic", "multichain"},
                      7, 32, 200000, 40000, 313, "long all / glass in box");
}
