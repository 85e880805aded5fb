// Stationarity of the mutations: a minimal path-space Metropolis driver (mutator choice by
// suitability, acceptance from Q and the normalised suitabilities, expected-value splatting of
// the luminance into a coarse film histogram) must converge to the luminance distribution over
// the film that BDPT computes (MIS-weighted contributions of the same strategies, same maximum
// depth). Both are normalised to sum 1 (MLT's image is relative); per 4x4 region the means of K
// independent chains and K independent BDPT batches are compared with Welch's t at a
// Sidak-corrected level (support/agreement.h). The same comparison is made per path class (the
// L/D/S/E pattern, e.g. LDSSDE), which is sharper than the film: a wrong density ratio between
// classes (say across a refraction) shows even where the film averages it out. The real mlt
// integrator lives elsewhere; this test proves the mutations.

#include "mutation_support.h"

#include "speculum/sensor/sensor.h"
#include "support/agreement.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <map>

using namespace speculum;
using namespace speculum::test;

namespace {

using Histogram = ClassHistogram;

/// BDPT's luminance histogram with the path-space strategies (no next-event estimation).
Histogram bdpt_histogram(const Scene &scene, int samples, int max_depth, uint64_t seed) {
    return bdpt_class_histogram(scene, samples, max_depth, seed, false);
}

struct ChainCounters {
    long proposed = 0, invalid = 0;
    double accepted = 0;
    /// Per mutator: proposals, invalid ones, expected acceptances.
    std::map<std::string, std::array<double, 3>> per;
};

/// One chain of `steps` mutations from `start`, splatted into `hist` (total mass `steps`).
void run_chain(const Scene &scene, std::vector<std::unique_ptr<Mutator>> &muts, const Path &start,
               long steps, uint64_t seed, ChainCounters &cnt, Histogram &hist) {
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
        auto &per = cnt.per[muts[i]->name()];
        per[0] += 1;
        if (!muts[i]->sample(scene, rng, x, y, rec)) {
            ++cnt.invalid;
            per[1] += 1;
            hist.splat(x, 1);
            continue;
        }
        // --- Acceptance with the normalised suitabilities ----------------------------------------
        const Float ty = suit(y, sy);
        const Float q_xy = muts[i]->Q(scene, x, y, rec);
        const Float q_yx = muts[i]->Q(scene, y, x, muts[i]->reverse(x, y, rec));
        double a = 0;
        if (q_xy > 0 && ty > 0) a = std::min(1.0, (sy[i] / ty) * q_yx / ((sx[i] / tx) * q_xy));
        // --- Expected-value splatting ------------------------------------------------------------
        hist.splat(x, 1 - a);
        hist.splat(y, a);
        cnt.accepted += a;
        per[2] += a;
        if (rng.next_1d() < a) {
            std::swap(x, y);
            tx = ty;
            std::swap(sx, sy);
        }
    }
}

/// Per-class statistics over the classes holding at least 0.5% of the reference's luminance
/// (the rest pooled into one class).
RegionStats class_stats(const std::vector<Histogram> &hs, const std::vector<Histogram> &ref) {
    std::map<std::string, double> mean_ref;
    for (const Histogram &h : ref)
        for (const auto &[k, x] : h.classes) mean_ref[k] += x / ref.size();
    std::vector<std::string> keys;
    for (const auto &[k, x] : mean_ref)
        if (x >= 0.005) keys.push_back(k);
    const int K = int(hs.size()), m = int(keys.size()) + 1;
    RegionStats r;
    r.rw = m;
    r.rh = 1;
    r.mean.assign(m, 0);
    r.var.assign(m, 0);
    std::vector<std::vector<double>> vals(K, std::vector<double>(m, 0));
    for (int k = 0; k < K; ++k) {
        for (const auto &[key, x] : hs[k].classes) {
            const auto it = std::find(keys.begin(), keys.end(), key);
            vals[k][it == keys.end() ? m - 1 : int(it - keys.begin())] += x;
        }
        for (int i = 0; i < m; ++i) r.mean[i] += vals[k][i] / K;
    }
    for (int k = 0; k < K; ++k)
        for (int i = 0; i < m; ++i)
            r.var[i] += (vals[k][i] - r.mean[i]) * (vals[k][i] - r.mean[i]) / (K - 1) / K;
    r.image_mean = 1;
    r.image_var = 1;
    for (int i = 0; i < m; ++i)
        std::printf("  class %d %s: %.5f +- %.5f\n", i, i + 1 < m ? keys[i].c_str() : "other",
                    r.mean[i], std::sqrt(r.var[i]));
    return r;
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

/// K independent batches; each draws a fresh BDPT pool of `pool_samples` samples, starts
/// `chains` chains from it in proportion to contribution (approximately the stationary
/// distribution: no start-up bias, and rare path classes get their share of starts), runs
/// `steps` mutations per chain, and is compared with an independent BDPT batch.
void check_convergence(const std::string &xml, const std::vector<std::string> &names, int max_depth,
                       int K, int chains, long steps, int pool_samples, int bdpt_samples,
                       uint64_t seed, const char *what) {
    auto scene = load(xml);
    MutatorSettings ms;
    ms.max_depth = max_depth;
    const Vec2i size = scene->sensor().film().size();
    std::vector<Histogram> mlt, ref;
    ChainCounters cnt;
    IndependentSampler pick(1);
    pick.start(seed + 1, Vec2i(2, 0), 0);
    std::vector<std::unique_ptr<Mutator>> muts;
    for (const std::string &n : names) muts.push_back(make_mutator(n, *scene, ms));
    for (int k = 0; k < K; ++k) {
        const auto pool = path_pool(*scene, pool_samples, max_depth, seed + 7919 * k);
        ASSERT_FALSE(pool.empty());
        double total = 0;
        for (const PooledPath &p : pool) total += p.weight;
        Histogram batch(size.x, size.y);
        for (int c = 0; c < chains; ++c) {
            // --- A start state drawn in proportion to its contribution ---------------------
            double u = pick.next_1d() * total;
            size_t s = 0;
            while (s + 1 < pool.size() && u >= pool[s].weight) u -= pool[s++].weight;
            run_chain(*scene, muts, pool[s].path, steps, seed + 17 * (k * chains + c), cnt, batch);
        }
        batch.normalise();
        mlt.push_back(std::move(batch));
        ref.push_back(bdpt_histogram(*scene, bdpt_samples, max_depth, seed + 1000 + 31 * k));
    }
    std::printf("%s: %ld proposals, %.1f%% invalid, acceptance %.3f\n", what, cnt.proposed,
                100.0 * cnt.invalid / cnt.proposed, cnt.accepted / (cnt.proposed - cnt.invalid));
    for (const auto &[name, v] : cnt.per)
        std::printf("  %s: %.0f proposals, %.1f%% invalid, acceptance of valid ones %.3f\n",
                    name.c_str(), v[0], 100 * v[1] / v[0], v[2] / std::max(1.0, v[0] - v[1]));
    expect_agree(stats(mlt), stats(ref), K, what);
    std::printf("MLT:\n");
    const RegionStats cm = class_stats(mlt, ref);
    std::printf("BDPT:\n");
    const RegionStats cr = class_stats(ref, ref);
    expect_agree(cm, cr, K, (std::string(what) + " (path classes)").c_str());
}

} // namespace

TEST(Metropolis, BidirectionalDiffuseBox) {
    check_convergence(diffuse_box_scene(16, 16), {"bidirectional"}, 4, 16, 32, 1250, 3000, 15000,
                      101, "bidirectional / diffuse box");
}

TEST(Metropolis, AllMutationsGlassPoint) {
    check_convergence(glass_point_scene(16, 16), {"bidirectional", "lens", "caustic", "multichain"},
                      6, 16, 32, 1250, 3000, 15000, 202, "all / glass + point light");
}

TEST(Metropolis, AllMutationsGlassBox) {
    check_convergence(glass_box_scene(16, 16), {"bidirectional", "lens", "caustic", "multichain"},
                      6, 16, 32, 1250, 3000, 15000, 303, "all / glass in box");
}

TEST(Metropolis, BidirectionalLensGlossy) {
    check_convergence(glossy_scene(R"(<integrator type="bdpt"/>)", 16, 16),
                      {"bidirectional", "lens"}, 4, 16, 32, 600, 2000, 8000, 404,
                      "bidirectional + lens / glossy");
}

TEST(Metropolis, AllMutationsEnvironment) {
    check_convergence(constant_scene(R"(<integrator type="bdpt"/>)", 16, 16),
                      {"bidirectional", "lens", "caustic", "multichain"}, 4, 16, 32, 600, 2000,
                      8000, 505, "all / constant environment");
}

TEST(Metropolis, BidirectionalLensThinLens) {
    check_convergence(thinlens_scene(R"(<integrator type="bdpt"/>)", 16, 16),
                      {"bidirectional", "lens"}, 4, 16, 32, 600, 2000, 8000, 606,
                      "bidirectional + lens / thin lens");
}

TEST(LongMetropolis, BidirectionalDiffuseBox) {
    check_convergence(diffuse_box_scene(16, 16), {"bidirectional"}, 5, 32, 64, 5000, 10000, 60000,
                      111, "long bidirectional / diffuse box");
}

TEST(LongMetropolis, AllMutationsGlassPoint) {
    check_convergence(glass_point_scene(16, 16), {"bidirectional", "lens", "caustic", "multichain"},
                      7, 32, 64, 5000, 10000, 60000, 212, "long all / glass + point light");
}

TEST(LongMetropolis, AllMutationsGlassBox) {
    check_convergence(glass_box_scene(16, 16), {"bidirectional", "lens", "caustic", "multichain"},
                      7, 32, 64, 5000, 10000, 60000, 313, "long all / glass in box");
}

TEST(LongMetropolis, BidirectionalLensGlossy) {
    check_convergence(glossy_scene(R"(<integrator type="bdpt"/>)", 16, 16),
                      {"bidirectional", "lens"}, 5, 32, 64, 3000, 8000, 40000, 414,
                      "long bidirectional + lens / glossy");
}

TEST(LongMetropolis, AllMutationsEnvironment) {
    check_convergence(constant_scene(R"(<integrator type="bdpt"/>)", 16, 16),
                      {"bidirectional", "lens", "caustic", "multichain"}, 5, 32, 64, 3000, 8000,
                      40000, 515, "long all / constant environment");
}

TEST(LongMetropolis, BidirectionalLensThinLens) {
    check_convergence(thinlens_scene(R"(<integrator type="bdpt"/>)", 16, 16),
                      {"bidirectional", "lens"}, 5, 32, 64, 3000, 8000, 40000, 616,
                      "long bidirectional + lens / thin lens");
}
