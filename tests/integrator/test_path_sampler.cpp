// The Markov chain machinery shared by pssmlt, mlt and erpt: the BDPT path sampler (replaying a
// bootstrap seed rebuilds the identical path; a sample's records are what bdpt adds, so the
// bootstrap's mean luminance equals bdpt's image mean luminance), seed selection proportional to
// luminance (chi-square), and the chain driver (bit-identical images for any thread count,
// steps accounting, cancellation, expected image of a toy chain).

#include "speculum/integrator/markov_driver.h"
#include "speculum/pathspace/bidir.h"
#include "speculum/pathspace/path.h"
#include "speculum/pathspace/path_sampler.h"
#include "speculum/sampler/sampler.h"
#include "speculum/scene/loader.h"
#include "speculum/scene/scene.h"
#include "support/agreement.h"
#include "support/chi2.h"

#include <gtest/gtest.h>

#include <atomic>
#include <cmath>
#include <cmath>
#include <cstring>
#include <map>

using namespace speculum;
using namespace speculum::test;

namespace {

std::unique_ptr<Scene> load(SceneFn fn, int max_depth, int w = 16, int h = 16) {
    return load_scene_string(fn(integrator_block("bdpt", max_depth), w, h), "ps.xml");
}

/// Replays bootstrap candidates: the rebuilt path equals the vertices a plain replay of the
/// sample produces (bit for bit), its MIS-weighted luminance equals the candidate's, and two
/// rebuilds agree exactly.
void check_replay(SceneFn fn, int max_depth, bool sample_direct, int candidates) {
    auto scene = load(fn, max_depth);
    PathSamplerSettings cfg;
    cfg.max_depth = max_depth;
    cfg.sample_direct = sample_direct;
    BidirPathSampler ps(*scene, cfg);
    const uint64_t seed = 77;
    const Bootstrap b = bootstrap(ps, 4000, seed, true, 2);
    ASSERT_GT(b.candidates.size(), size_t(candidates));
    auto ws = ps.make_workspace(), ws2 = ps.make_workspace();
    IndependentSampler sampler(1);
    std::vector<PathSampleRecord> records;
    StrategyOptions opts;
    opts.sample_direct = sample_direct;
    std::vector<MisVertex> mis(600);
    int checked = 0, specular = 0;
    const size_t step = b.candidates.size() / candidates;
    for (size_t ci = 0; ci < b.candidates.size(); ci += step) {
        const PathSeed &c = b.candidates[ci];
        seed_sampler_start(sampler, seed, c.index);
        Spectrum value;
        const int n = ps.rebuild(sampler, ws, c.s, c.t, &value);
        ASSERT_EQ(n, c.s + c.t) << "candidate " << ci;
        seed_sampler_start(sampler, seed, c.index);
        Spectrum value2;
        ASSERT_EQ(ps.rebuild(sampler, ws2, c.s, c.t, &value2), n);
        EXPECT_EQ(value, value2);
        for (int i = 0; i < n; ++i) {
            ASSERT_EQ(std::memcmp(&ws.full[i].p, &ws2.full[i].p, sizeof(Vec3)), 0);
        }
        // A plain replay gives the same subpath vertices.
        seed_sampler_start(sampler, seed, c.index);
        ps.sample(sampler, ws2, records);
        for (int i = 0; i < c.s; ++i) {
            if (i == 0 && c.s == 1 && sample_direct) continue; // fresh emitter point
            ASSERT_EQ(std::memcmp(&ws.full[i].p, &ws2.light[i].p, sizeof(Vec3)), 0);
        }
        for (int j = 0; j < c.t; ++j) {
            if (j == 0 && c.t == 1 && sample_direct) continue; // fresh lens point
            ASSERT_EQ(std::memcmp(&ws.full[n - 1 - j].p, &ws2.camera[j].p, sizeof(Vec3)), 0);
        }
        // The record of (s, t) in the replayed sample has the candidate's luminance.
        bool found = false;
        for (const PathSampleRecord &r : records)
            if (r.s == c.s && r.t == c.t) {
                EXPECT_EQ(r.value.luminance(), c.luminance);
                found = true;
            }
        EXPECT_TRUE(found);
        // The rebuilt path's MIS weight, recomputed from its geometry, reproduces it.
        bool has_delta = false;
        for (int i = 0; i < n; ++i) has_delta |= ws.full[i].delta;
        specular += has_delta;
        path_densities(*scene, ws.full.data(), n, opts, mis.data());
        const double w = mis_weight(mis.data(), n, c.s, opts);
        EXPECT_NEAR((value * w).luminance() / c.luminance, 1.0, 2e-3)
            << "s " << c.s << " t " << c.t;
        ++checked;
    }
    EXPECT_GE(checked, candidates);
    if (fn == glass_scene) {
        EXPECT_GT(specular, checked / 10);
    }
}

} // namespace

TEST(PathSampler, ReplayRebuildsGlassPaths) {
    check_replay(glass_scene, 8, true, 300);
}
TEST(PathSampler, ReplayRebuildsGlassPathsWithoutSampleDirect) {
    check_replay(glass_scene, 8, false, 200);
}
TEST(PathSampler, ReplayRebuildsCornellPaths) {
    check_replay(cornell_scene, 6, true, 200);
}

TEST(PathSampler, SpecularChainsAreLeftToTheDirectPass) {
    // With exclude_chains the records are exactly those without it less the specular chains
    // (specular_chain_path: every interior vertex specular), which are s = 0 records (the only
    // strategy that samples them) and which render_direct's chain pass renders instead.
    auto scene = load(light_behind_glass_scene, 8);
    PathSamplerSettings all;
    all.max_depth = 8;
    all.exclude_direct = true;
    PathSamplerSettings ex = all;
    ex.exclude_chains = true;
    const BidirPathSampler ps_all(*scene, all), ps_ex(*scene, ex);
    auto ws = ps_all.make_workspace(), ws_ex = ps_ex.make_workspace();
    IndependentSampler sampler(1);
    std::vector<PathSampleRecord> ra, re;
    Path path;
    uint64_t chains = 0, others = 0, mismatches = 0, assigned = 0;
    for (uint64_t i = 0; i < 20000; ++i) {
        seed_sampler_start(sampler, 5, i);
        ps_all.sample(sampler, ws, ra);
        seed_sampler_start(sampler, 5, i);
        ps_ex.sample(sampler, ws_ex, re);
        size_t j = 0;
        for (const PathSampleRecord &r : ra) {
            seed_sampler_start(sampler, 5, i);
            const int n = ps_all.rebuild(sampler, ws, r.s, r.t);
            ASSERT_GT(n, 0);
            bool chain = true;
            for (int k = 1; k + 1 < n; ++k) chain &= ws.full[k].delta;
            // As the chains classify it (Path::assign rejects a few records' paths).
            if (path.assign(*scene, ws.full.data(), n)) {
                ++assigned;
                EXPECT_EQ(specular_chain_path(path), chain);
            }
            if (chain) {
                EXPECT_EQ(r.s, 0);
                ++chains;
                continue;
            }
            ++others;
            if (j >= re.size() || re[j].s != r.s || re[j].t != r.t || !(re[j].value == r.value))
                ++mismatches;
            ++j;
        }
        EXPECT_EQ(j, re.size());
    }
    std::printf("%llu specular-chain records left out, %llu others kept, %llu paths assigned\n",
                (unsigned long long)chains, (unsigned long long)others,
                (unsigned long long)assigned);
    EXPECT_EQ(mismatches, 0u);
    EXPECT_GT(chains, 100u);
    EXPECT_GT(others, chains);
    EXPECT_GT(assigned, (chains + others) * 9 / 10);
}

TEST(PathSampler, SampleAtGivenFilmPositionReplays) {
    // Per-pixel seeds (ERPT): the caller places the film position; rebuild_at replays it.
    auto scene = load(glass_scene, 6);
    BidirPathSampler ps(*scene, PathSamplerSettings{});
    auto ws = ps.make_workspace(), ws2 = ps.make_workspace();
    IndependentSampler sampler(1);
    std::vector<PathSampleRecord> records;
    int rebuilt = 0;
    for (int i = 0; i < 400; ++i) {
        const Vec2i pixel(i % 16, (i / 16) % 16);
        sampler.start(3, pixel, uint32_t(i));
        const Vec2 pos = Vec2(pixel.x, pixel.y) + sampler.next_2d();
        ps.sample_at(sampler, pos, ws, records);
        for (const PathSampleRecord &r : records) {
            if (r.t >= 2) {
                EXPECT_EQ(r.film_pos.x, pos.x);
                EXPECT_EQ(r.film_pos.y, pos.y);
            }
            sampler.start(3, pixel, uint32_t(i));
            const Vec2 again = Vec2(pixel.x, pixel.y) + sampler.next_2d();
            Spectrum v;
            const int n = ps.rebuild_at(sampler, again, ws2, r.s, r.t, &v);
            ASSERT_EQ(n, r.s + r.t);
            if (r.t >= 2) {
                EXPECT_EQ(ws2.full[n - 1].film_pos.x, pos.x);
                EXPECT_EQ(ws2.full[n - 1].film_pos.y, pos.y);
            }
            EXPECT_GT(v.luminance(), 0);
            ++rebuilt;
        }
    }
    EXPECT_GT(rebuilt, 100);
}

TEST(PathSampler, StratifiedFilmPositionsVisitEveryPixelOncePerPass) {
    // ERPT's seed positions over a 7 x 5 crop window at (3, 2): each pass of 35 samples puts one
    // in every pixel of the window, at the given offset u within it, in an order of its own.
    const Vec2i off(3, 2), size(7, 5);
    const int P = size.x * size.y;
    std::vector<std::vector<int>> order(3);
    for (int q = 0; q < 3; ++q) {
        std::vector<int> seen(P, 0);
        for (int j = 0; j < P; ++j) {
            const Vec2 u(0.25 + 0.01 * j, 0.75 - 0.01 * j);
            const Vec2 p = stratified_film_position(uint64_t(q) * P + j, off, size, 77, u);
            const int px = int(std::floor(p.x)), py = int(std::floor(p.y));
            ASSERT_GE(px, off.x);
            ASSERT_GE(py, off.y);
            ASSERT_LT(px, off.x + size.x);
            ASSERT_LT(py, off.y + size.y);
            EXPECT_NEAR(p.x - px, u.x, 1e-12);
            EXPECT_NEAR(p.y - py, u.y, 1e-12);
            const int k = (py - off.y) * size.x + (px - off.x);
            EXPECT_EQ(seen[k]++, 0) << "pass " << q << " sample " << j;
            order[q].push_back(k);
        }
    }
    EXPECT_NE(order[0], order[1]);
    EXPECT_NE(order[1], order[2]);
    // Another key, another order.
    std::vector<int> other;
    for (int j = 0; j < P; ++j) {
        const Vec2 p = stratified_film_position(uint64_t(j), off, size, 78, Vec2(0.5, 0.5));
        other.push_back((int(p.y) - off.y) * size.x + (int(p.x) - off.x));
    }
    EXPECT_NE(order[0], other);
}

TEST(PathSampler, BootstrapDeterministicAcrossThreads) {
    auto scene = load(glass_scene, 6);
    BidirPathSampler ps(*scene, PathSamplerSettings{});
    const Bootstrap a = bootstrap(ps, 3000, 5, true, 1), b = bootstrap(ps, 3000, 5, true, 2);
    EXPECT_EQ(a.mean_luminance, b.mean_luminance);
    ASSERT_EQ(a.candidates.size(), b.candidates.size());
    for (size_t i = 0; i < a.candidates.size(); ++i) {
        EXPECT_EQ(a.candidates[i].index, b.candidates[i].index);
        EXPECT_EQ(a.candidates[i].luminance, b.candidates[i].luminance);
        EXPECT_EQ(a.candidates[i].s, b.candidates[i].s);
    }
    const Bootstrap c = bootstrap(ps, 3000, 6, true, 2);
    EXPECT_NE(a.mean_luminance, c.mean_luminance);
}

namespace {

/// b from K bootstrap seeds vs the mean luminance of K bdpt images with the same number of
/// samples; Welch z-test. exclude_direct: compared with the path tracer's image of paths with
/// more than 2 edges (full minus maxDepth 2), through bdpt's images.
void check_normalisation(SceneFn fn, int max_depth, int K, int spp, uint64_t seed) {
    const int w = 16, h = 16;
    auto scene = load(fn, max_depth, w, h);
    PathSamplerSettings cfg;
    cfg.max_depth = max_depth;
    BidirPathSampler ps(*scene, cfg);
    double bs = 0, bs2 = 0, is = 0, is2 = 0;
    for (int k = 0; k < K; ++k) {
        const double b = bootstrap(ps, uint64_t(spp) * w * h, seed + k, false).mean_luminance;
        bs += b;
        bs2 += b * b;
        RenderOptions o;
        o.seed = seed + 1000 + k;
        o.spp = spp;
        o.progress = false;
        const Image img = scene->integrator()->render(*scene, o).image;
        double m = 0;
        for (int y = 0; y < h; ++y)
            for (int x = 0; x < w; ++x) m += img.rgb(x, y).luminance();
        m /= w * h;
        is += m;
        is2 += m * m;
    }
    const double bm = bs / K, im = is / K;
    const double bv = (bs2 - K * bm * bm) / (K - 1) / K, iv = (is2 - K * im * im) / (K - 1) / K;
    const double z = std::abs(bm - im) / std::sqrt(bv + iv);
    std::printf("bootstrap b %.5f +- %.5f, bdpt image mean luminance %.5f +- %.5f, z %.2f\n", bm,
                std::sqrt(bv), im, std::sqrt(iv), z);
    EXPECT_LT(z, 4.0);
    EXPECT_GT(bm, 0);
}

} // namespace

TEST(PathSampler, BootstrapLuminanceMatchesBDPTCornell) {
    check_normalisation(cornell_scene, 5, 8, 8, 100);
}
TEST(PathSampler, BootstrapLuminanceMatchesBDPTGlass) {
    check_normalisation(glass_scene, 6, 8, 8, 200);
}
TEST(LongPathSampler, BootstrapLuminanceMatchesBDPTGlass) {
    check_normalisation(glass_scene, 8, 32, 64, 300);
}

TEST(PathSampler, SelectSeedsProportionalToLuminance) {
    Bootstrap b;
    const int cells = 12;
    double total = 0;
    for (int i = 0; i < cells; ++i) {
        const double l = i == 3 ? 0.05 : 1 + i * 0.7;
        b.candidates.push_back({uint64_t(i), l, -1, -1});
        total += l;
    }
    const size_t k = 200000;
    const auto seeds = select_seeds(b, k, 42);
    ASSERT_EQ(seeds.size(), k);
    std::vector<double> count(cells);
    for (const PathSeed &s : seeds) count[s.index] += 1;
    double chi2 = 0;
    for (int i = 0; i < cells; ++i) {
        const double e = k * b.candidates[i].luminance / total;
        chi2 += (count[i] - e) * (count[i] - e) / e;
    }
    const double p = chi2_survival(chi2, cells - 1);
    std::printf("select_seeds chi2 %.2f, dof %d, p %.3f\n", chi2, cells - 1, p);
    EXPECT_GT(p, 0.001);
    // Deterministic for a seed, different for another.
    const auto again = select_seeds(b, 100, 42), other = select_seeds(b, 100, 43);
    int same = 0, diff = 0;
    for (size_t i = 0; i < 100; ++i) {
        same += again[i].index == seeds[i].index;
        diff += other[i].index != seeds[i].index;
    }
    EXPECT_EQ(same, 100);
    EXPECT_GT(diff, 10);
}

TEST(PathSampler, SeedReservoirsAndMergeProportionalToLuminance) {
    // 90 candidates (one of them 100 times lighter than the rest) offered to three reservoirs
    // in turn, then merged: every draw must pick a candidate in proportion to its luminance
    // over the union. A reservoir that kept its first candidate, or a merge that ignored the
    // parts' totals, fails the chi-square test by far.
    const int cells = 90;
    const size_t k = 60000;
    std::vector<double> lum(cells);
    double total = 0;
    for (int i = 0; i < cells; ++i) total += lum[i] = i == 7 ? 0.02 : 1 + (i % 11) * 0.6;
    std::vector<SeedReservoir> res;
    for (int p = 0; p < 3; ++p) res.emplace_back(k, 100 + p);
    for (int i = 0; i < cells; ++i) {
        // Part 0 takes every other candidate, parts 1 and 2 the rest: unequal totals.
        const int p = i % 2 == 0 ? 0 : i % 4 == 1 ? 1 : 2;
        res[p].add({uint64_t(i), Float(lum[i]), -1, -1});
        res[p].add({uint64_t(1000 + i), 0, -1, -1}); // ignored
    }
    std::vector<SeedDraws> parts;
    for (const SeedReservoir &r : res) parts.push_back({r.total(), r.slots()});
    parts.push_back({}); // an empty part is skipped
    const auto draws = merge_seed_draws(parts, k, 7);
    ASSERT_EQ(draws.size(), k);
    std::vector<double> count(cells);
    for (const auto &[part, seed] : draws) {
        ASSERT_LT(seed.index, uint64_t(cells));
        const int i = int(seed.index);
        EXPECT_EQ(part, uint32_t(i % 2 == 0 ? 0 : i % 4 == 1 ? 1 : 2));
        count[i] += 1;
    }
    double chi2 = 0;
    for (int i = 0; i < cells; ++i) {
        const double e = double(k) * lum[i] / total;
        chi2 += (count[i] - e) * (count[i] - e) / e;
    }
    const double p = chi2_survival(chi2, cells - 1);
    std::printf("reservoirs chi2 %.2f, dof %d, p %.3f\n", chi2, cells - 1, p);
    EXPECT_GT(p, 0.001);
    // A part with fewer draws than asked lends draw j mod m to draw j, and is still taken in
    // proportion to its total (here 3 of 4).
    const auto few = merge_seed_draws(
        {{1, {{5, 1, -1, -1}}}, {3, {{6, 1, -1, -1}, {7, 1, -1, -1}}}}, 4000, 9);
    int sixes = 0, sevens = 0;
    for (size_t j = 0; j < few.size(); ++j) {
        const auto &[part, seed] = few[j];
        EXPECT_EQ(seed.index, part == 0 ? 5u : j % 2 == 0 ? 6u : 7u);
        sixes += seed.index == 6;
        sevens += seed.index == 7;
    }
    EXPECT_NEAR(sixes + sevens, 3000, 5 * std::sqrt(4000 * 0.75 * 0.25));
    // The same stream and seeds give the same draws.
    SeedReservoir again(k, 100);
    for (int i = 0; i < cells; i += 2) again.add({uint64_t(i), Float(lum[i]), -1, -1});
    EXPECT_DOUBLE_EQ(again.total(), res[0].total());
    for (size_t j = 0; j < k; ++j) ASSERT_EQ(again.slots()[j].index, res[0].slots()[j].index);
}

// --- The driver ------------------------------------------------------------------------------

namespace {

/// A toy chain: independent uniform film positions (a "chain" that always accepts a large
/// step), splatting radiance 1 per step: the summed image is steps / pixels per pixel.
class ToyChains final : public MarkovChains {
public:
    ToyChains(const Scene &scene, uint64_t n, uint64_t seed)
        : m_film(scene.sensor().film()), m_rng(n), m_steps(n, 0), m_seed(seed) {}
    void advance(uint64_t chain, uint64_t steps, ChainSplatter &out) override {
        if (m_steps[chain] == 0) m_rng[chain].set_sequence(chain, m_seed);
        const Vec2i size = m_film.crop_size();
        for (uint64_t i = 0; i < steps; ++i) {
            const Vec2 p(m_rng[chain].next_double() * size.x, m_rng[chain].next_double() * size.y);
            out.splat(p, Spectrum(1.0 + 0.25 * m_rng[chain].next_double()));
        }
        m_steps[chain] += steps;
    }
    void finish(uint64_t chain, ChainSplatter &out) override {
        out.splat(Vec2(0.5, 0.5), Spectrum(NAN)); // counted as invalid
        ++finished;
    }
    std::atomic<int> finished{0};
    const Film &m_film;
    std::vector<PCG32> m_rng;
    std::vector<uint64_t> m_steps;
    uint64_t m_seed;
};

} // namespace

TEST(MarkovDriver, DeterministicAcrossThreadsAndCounts) {
    auto scene = load(cornell_scene, 3, 24, 20);
    const MarkovWork work{37, 5000, 0};
    std::vector<std::vector<double>> sums;
    for (int threads : {1, 2, 3}) {
        ToyChains toy(*scene, work.chains, 9);
        RenderOptions o;
        o.threads = threads;
        o.progress = false;
        const MarkovResult r = run_markov_chains(*scene, o, work, toy);
        EXPECT_EQ(r.steps, work.chains * work.steps_per_chain);
        EXPECT_EQ(r.steps_per_chain, work.steps_per_chain);
        EXPECT_EQ(r.invalid, work.chains);
        EXPECT_EQ(toy.finished.load(), int(work.chains));
        EXPECT_FALSE(r.cancelled);
        EXPECT_FALSE(r.time_limited);
        for (uint64_t s : toy.m_steps) EXPECT_EQ(s, work.steps_per_chain);
        sums.push_back(r.sums);
        // Expected image: 1.125 * steps / pixels per pixel (box filter, unit integral).
        const double pixels = 24 * 20, expect = 1.125 * double(r.steps) / pixels;
        EXPECT_NEAR(r.mean_luminance() / expect, 1.0, 1e-3);
    }
    EXPECT_EQ(sums[0], sums[1]);
    EXPECT_EQ(sums[0], sums[2]);
}

TEST(MarkovDriver, RoundsGiveTheSameImage) {
    // Several rounds of a chain are the same chain: the image does not depend on round_steps.
    auto scene = load(cornell_scene, 3, 16, 16);
    RenderOptions o;
    o.progress = false;
    ToyChains a(*scene, 5, 3), b(*scene, 5, 3);
    const MarkovResult ra = run_markov_chains(*scene, o, {5, 3000, 0}, a);
    const MarkovResult rb = run_markov_chains(*scene, o, {5, 3000, 700}, b);
    EXPECT_EQ(ra.sums, rb.sums);
    EXPECT_EQ(rb.steps, 15000u);
}

TEST(MarkovDriver, Cancellation) {
    auto scene = load(cornell_scene, 3, 16, 16);
    std::atomic<bool> cancel{true};
    RenderOptions o;
    o.progress = false;
    o.cancel = &cancel;
    ToyChains toy(*scene, 8, 1);
    const MarkovResult r = run_markov_chains(*scene, o, {8, 1000, 0}, toy);
    EXPECT_TRUE(r.cancelled);
    EXPECT_EQ(r.steps, 0u);
}

TEST(MarkovDriver, StatsMergeAndAppend) {
    MarkovStats a({"large", "small"}), b({"large", "small"});
    a.chains = 2;
    a[0].proposed = 10;
    a[0].accepted = 4;
    b.chains = 3;
    b.kind("small").proposed = 5;
    b.kind("small").accepted = 5;
    b.kind("extra").invalid = 1;
    a.merge(b);
    EXPECT_EQ(a.chains, 5u);
    EXPECT_EQ(a.kind("large").acceptance(), 0.4);
    EXPECT_EQ(a.kind("small").acceptance(), 1.0);
    EXPECT_EQ(a.kind("extra").invalid, 1u);
    RenderResult r;
    a.append_to(r, "pssmlt");
    std::map<std::string, double> m(r.stats.begin(), r.stats.end());
    EXPECT_EQ(m["pssmlt.chains"], 5);
    EXPECT_EQ(m["pssmlt.large.acceptance"], 0.4);
}

namespace {
double image_mean(const Image &img) {
    double m = 0;
    for (int y = 0; y < img.height(); ++y)
        for (int x = 0; x < img.width(); ++x) m += img.rgb(x, y).average();
    return m / (img.width() * img.height());
}

/// Two estimators' values over K independent runs each: their means and the difference's z.
struct PairedMeans {
    double sa = 0, sa2 = 0, sb = 0, sb2 = 0;
    int k = 0;
    void add(double a, double b) {
        sa += a;
        sa2 += a * a;
        sb += b;
        sb2 += b * b;
        ++k;
    }
    double a() const { return sa / k; }
    double b() const { return sb / k; }
    double se() const {
        return std::sqrt((sa2 - k * a() * a() + sb2 - k * b() * b()) / (k - 1) / k);
    }
    double z() const { return std::abs(a() - b()) / se(); }
};
} // namespace

TEST(MarkovDriver, RenderDirectMatchesPathDepth2) {
    // render_direct is the path tracer at maxDepth 2: its mean equals that of bdpt at maxDepth 2.
    auto scene = load(cornell_scene, 2);
    PairedMeans m;
    for (int k = 0; k < 8; ++k) {
        RenderOptions o;
        o.seed = 10 + k;
        o.spp = 8;
        o.progress = false;
        m.add(image_mean(render_direct(*scene, 8, o)),
              image_mean(scene->integrator()->render(*scene, o).image));
    }
    EXPECT_LT(m.z(), 4.0) << m.a() << " vs " << m.b();
}

TEST(MarkovDriver, RenderDirectChainsAreTheSeedsSpecularChains) {
    // The direct pass's specular chains (DirectChains) estimate what the seed sampler's
    // specular-chain records do (the records exclude_chains leaves out): image means over K
    // renders each, against a 4.5-sigma bound from their spread.
    auto scene = load(light_behind_glass_scene, 8);
    DirectChains chains;
    chains.enabled = true;
    chains.max_depth = 8;
    PathSamplerSettings cfg;
    cfg.max_depth = 8;
    cfg.exclude_direct = true;
    const BidirPathSampler ps(*scene, cfg);
    auto ws = ps.make_workspace();
    IndependentSampler sampler(1);
    std::vector<PathSampleRecord> records;
    PairedMeans m;
    const uint64_t N = 40000;
    for (int k = 0; k < 8; ++k) {
        RenderOptions o;
        o.seed = 20 + k;
        o.progress = false;
        const double d = image_mean(render_direct(*scene, 8, o, 0, nullptr, {}, chains)) -
                         image_mean(render_direct(*scene, 8, o));
        // The seed sampler's specular-chain records, splatted as erpt does (scale pixels / N,
        // a box filter of unit integral): their image mean is their value sum over N.
        double b = 0;
        for (uint64_t i = 0; i < N; ++i) {
            seed_sampler_start(sampler, 900 + k, i);
            ps.sample(sampler, ws, records);
            for (const PathSampleRecord &r : records) {
                if (r.s != 0) continue;
                bool chain = true;
                for (int j = 1; j + 1 < r.t; ++j) chain &= ws.camera[j].delta;
                if (chain) b += r.value.average();
            }
        }
        m.add(d, b / double(N));
    }
    std::printf("specular chains: direct pass %.5f, seed records %.5f (+- %.5f)\n", m.a(), m.b(),
                m.se());
    EXPECT_GT(m.b(), 0.01);
    EXPECT_LT(m.z(), 4.5) << m.a() << " vs " << m.b();
}
