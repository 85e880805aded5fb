#include "speculum/integrator/pssmlt/pssmlt.h"
#include "speculum/core/error.h"
#include "speculum/core/log.h"
#include "speculum/core/parallel.h"
#include "speculum/core/properties.h"
#include "speculum/integrator/markov_driver.h"
#include "speculum/pathspace/bidir.h"
#include "speculum/pathspace/path_sampler.h"
#include "speculum/sampler/pss_sampler.h"
#include "speculum/scene/scene.h"
#include "speculum/sensor/film.h"
#include "speculum/sensor/sensor.h"

#include <fmt/format.h>
#include <tbb/enumerable_thread_specific.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <memory>

namespace speculum {

PSSMLTSettings PSSMLTSettings::from_properties(const Properties &props) {
    PSSMLTSettings s;
    s.max_depth = int(props.get_int("maxDepth", -1));
    s.rr_depth = int(props.get_int("rrDepth", 5));
    s.bidirectional = props.get_bool("bidirectional", true);
    const int64_t lum = props.get_int("luminanceSamples", 100000);
    s.two_stage = props.get_bool("twoStage", false);
    s.first_stage_size_reduction = int(props.get_int("firstStageSizeReduction", 16));
    // Mitsuba's nested first stage flags itself with firstStage; ours runs in-process.
    props.get_bool("firstStage", false);
    s.p_large = props.get_float("pLarge", 0.3);
    s.direct_samples = int(props.get_int("directSamples", 16));
    s.direct_time_fraction = props.get_float("directTimeFraction", 0.1);
    s.light_image = props.get_bool("lightImage", true);
    // Mitsuba's pssmlt calls it directSampling; bdpt's name is accepted too.
    s.sample_direct = props.has("sampleDirect") ? props.get_bool("sampleDirect")
                                                : props.get_bool("directSampling", true);
    s.kelemen_style_weights = props.get_bool("kelemenStyleWeights", true);
    s.mutation_size_low = props.get_float("mutationSizeLow", 1.0 / 1024);
    s.mutation_size_high = props.get_float("mutationSizeHigh", 1.0 / 64);
    s.work_units = int(props.get_int("workUnits", -1));
    s.timeout = double(props.get_int("timeout", 0));
    s.multiplexed = props.get_bool("multiplexed", false);

    if (s.max_depth < -1 || s.max_depth == 0) props.raise("maxDepth", "must be -1 or positive");
    if (s.rr_depth <= 0) props.raise("rrDepth", "must be positive");
    if (lum <= 0) props.raise("luminanceSamples", "must be positive");
    s.luminance_samples = uint64_t(lum);
    if (s.first_stage_size_reduction <= 0)
        props.raise("firstStageSizeReduction", "must be positive");
    if (!(s.p_large >= 0 && s.p_large <= 1)) props.raise("pLarge", "must be in [0, 1]");
    if (s.direct_samples < -1) props.raise("directSamples", "must be -1 (off), 0 or positive");
    if (!(s.direct_time_fraction >= 0 && s.direct_time_fraction < 1))
        props.raise("directTimeFraction", "must be in [0, 1)");
    if (!(s.mutation_size_low > 0 && s.mutation_size_low < 1))
        props.raise("mutationSizeLow", "must be in (0, 1)");
    if (!(s.mutation_size_high > s.mutation_size_low && s.mutation_size_high < 1))
        props.raise("mutationSizeHigh", "must be in (mutationSizeLow, 1)");
    if (s.timeout < 0) props.raise("timeout", "must be >= 0");
    if (s.multiplexed && !s.bidirectional)
        props.raise("multiplexed", "needs the bidirectional path sampler (bidirectional = true)");
    if (s.multiplexed && s.max_depth > 0 && s.direct_samples >= 0 && s.max_depth <= 2)
        log_warn("{}: pssmlt with maxDepth {} and directSamples >= 0 leaves nothing to the "
                 "Markov chains",
                 props.location_of("maxDepth").str(), s.max_depth);
    return s;
}

std::string PSSMLTIntegrator::to_string() const {
    const PSSMLTSettings &s = m_settings;
    return fmt::format("pssmlt (maxDepth {}, rrDepth {}, {}, pLarge {}, luminanceSamples {}, "
                       "directSamples {}{}{})",
                       s.max_depth, s.rr_depth,
                       s.bidirectional ? "bidirectional" : "unidirectional", s.p_large,
                       s.luminance_samples, s.direct_samples, s.multiplexed ? ", multiplexed" : "",
                       s.two_stage ? ", twoStage" : "");
}

StepWeights pssmlt_step_weights(double a, double I_x, double I_y, double b, double p_large,
                                bool large, bool kelemen) {
    StepWeights w;
    if (a > 0) {
        if (kelemen) {
            w.current = (1 - a) * I_x / (I_x / b + p_large);
            w.proposed = (a + (large ? 1 : 0)) * I_y / (I_y / b + p_large);
        } else {
            w.current = 1 - a;
            w.proposed = a;
        }
    } else {
        w.current = kelemen ? I_x / (I_x / b + p_large) : 1;
        w.proposed = 0;
    }
    return w;
}

namespace {

/// Bootstrap samples per parallel work item (fixed, so the result does not depend on threads).
constexpr uint64_t BootstrapChunk = 512;

/// Turns the three random number streams of a chain into the records of one sample: the BDPT
/// (or unidirectional) sample, or the multiplexed one-strategy sample of a fixed depth.
class SampleEvaluator {
public:
    SampleEvaluator(const Scene &scene, const PSSMLTSettings &s, const PathSamplerSettings &ps)
        : m_scene(scene), m_settings(s), m_ps(scene, ps) {}

    const BidirPathSampler &path_sampler() const { return m_ps; }

    /// `depth` (edges) is used by the multiplexed variant only.
    Float eval(Sampler &cam, Sampler &light, Sampler &conn, int depth,
               BidirPathSampler::Workspace &ws, std::vector<PathSampleRecord> &out) const {
        if (!m_settings.multiplexed) return m_ps.sample(cam, light, conn, ws, out);
        return eval_multiplexed(cam, light, conn, depth, ws, out);
    }

    /// [Hachisuka14]: one strategy s of the depth + 1 ones, picked by the connection stream's
    /// first number; its MIS-weighted contribution times the number of strategies.
    Float eval_multiplexed(Sampler &cam, Sampler &light, Sampler &conn, int depth,
                           BidirPathSampler::Workspace &ws,
                           std::vector<PathSampleRecord> &out) const {
        out.clear();
        const int strategies = depth + 1;
        const int s = std::min(int(conn.next_1d() * strategies), strategies - 1);
        const int t = depth + 1 - s;
        const Film &film = m_scene.sensor().film();
        const Vec2i off = film.crop_offset(), size = film.crop_size();
        const Vec2 u = cam.next_2d();
        const Vec2 film_pos(off.x + u.x * size.x, off.y + u.y * size.y);
        if (t == 1 && !m_settings.light_image) return 0;
        WalkSettings cam_cfg, light_cfg;
        cam_cfg.max_vertices = t;
        light_cfg.max_vertices = s;
        cam_cfg.rr_depth = light_cfg.rr_depth = m_settings.rr_depth;
        const int nc = camera_subpath(m_scene, cam, film_pos, cam_cfg, ws.camera);
        if (nc < t) return 0;
        if (s > 0) {
            const int nl = light_subpath(m_scene, light, light_cfg, ws.light);
            if (nl < s && !(s == 1 && m_settings.sample_direct)) return 0;
        }
        StrategyOptions opts;
        opts.light_image = m_settings.light_image;
        opts.sample_direct = m_settings.sample_direct;
        const Connection c =
            connect(m_scene, conn, ws.light, s, ws.camera, t, m_settings.sample_direct, opts);
        if (!c.valid || !(c.weight > 0)) return 0;
        const Spectrum v = c.value * (c.weight * strategies);
        if (v.is_black()) return 0;
        if (!v.is_finite() || v.has_negative()) {
            ++ws.invalid;
            return 0;
        }
        out.push_back({t == 1 ? c.film_pos : film_pos, v, s, t});
        return v.luminance();
    }

private:
    const Scene &m_scene;
    const PSSMLTSettings &m_settings;
    BidirPathSampler m_ps;
};

/// Per-crop-pixel weights of the two-stage target (1 / first-stage luminance), or empty.
struct ImportanceMap {
    std::vector<double> w;
    Vec2i off, size;
    bool empty() const { return w.empty(); }
    double at(const Vec2 &p) const {
        const int x = std::clamp(int(std::floor(p.x)) - off.x, 0, size.x - 1);
        const int y = std::clamp(int(std::floor(p.y)) - off.y, 0, size.y - 1);
        return w[size_t(y) * size.x + x];
    }
};

/// Target function of a sample: the luminance of its records (times the importance map).
Float target(const std::vector<PathSampleRecord> &rec, Float lum, const ImportanceMap &imp) {
    if (imp.empty()) return lum;
    double sum = 0;
    for (const PathSampleRecord &r : rec) sum += r.value.luminance() * imp.at(r.film_pos);
    return Float(sum);
}

/// The chains of one render.
class PSSMLTChains final : public MarkovChains {
public:
    enum Kind { Large = 0, Small = 1 };

    PSSMLTChains(const SampleEvaluator &ev, const PSSMLTSettings &s, std::vector<PathSeed> seeds,
                 uint64_t render_seed, double b, const ImportanceMap &imp)
        : m_ev(ev), m_settings(s), m_seeds(std::move(seeds)), m_render_seed(render_seed), m_b(b),
          m_imp(imp), m_chains(m_seeds.size()), m_chain_stats(m_seeds.size()),
          m_ws([&ev] { return ev.path_sampler().make_workspace(); }) {}

    void advance(uint64_t c, uint64_t steps, ChainSplatter &out) override {
        if (!m_chains[c]) start(c);
        Chain &ch = *m_chains[c];
        BidirPathSampler::Workspace &ws = m_ws.local();
        const double pl = m_settings.p_large;
        // As Mitsuba: Kelemen's weights only without an importance map (and, ours, not for the
        // multiplexed variant, whose chains have per-depth normalisations).
        const bool kelemen =
            m_settings.kelemen_style_weights && !m_settings.multiplexed && m_imp.empty();
        for (uint64_t i = 0; i < steps; ++i) {
            const bool large = ch.rng.next_double() < pl;
            for (PSSSampler *s : {&ch.cam, &ch.light, &ch.conn}) s->set_large_step(large);
            MutationCounters &mc = ch.stats[large ? Large : Small];
            ++mc.proposed;
            const Float lum = m_ev.eval(ch.cam, ch.light, ch.conn, ch.depth, ws, ch.proposed);
            const Float I = target(ch.proposed, lum, m_imp);
            const Float Ic = ch.current_target;
            Float a = Ic > 0 ? std::min<Float>(1, I / Ic) : 1;
            if (!(I > 0) || !std::isfinite(I)) {
                a = 0;
                ++mc.invalid;
            }
            const StepWeights sw = pssmlt_step_weights(a, Ic, I, m_b, pl, large, kelemen);
            const double wc = sw.current, wp = sw.proposed;
            const bool accept = a > 0 && (a == 1 || ch.rng.next_double() < a);
            ch.cumulative += wc;
            if (accept) {
                splat(ch.current, ch.current_target, ch.cumulative, out);
                ch.cumulative = wp;
                std::swap(ch.current, ch.proposed);
                ch.current_target = I;
                for (PSSSampler *s : {&ch.cam, &ch.light, &ch.conn}) s->accept();
                ++mc.accepted;
            } else {
                if (wp > 0) splat(ch.proposed, I, wp, out);
                for (PSSSampler *s : {&ch.cam, &ch.light, &ch.conn}) s->reject();
            }
        }
    }

    void finish(uint64_t c, ChainSplatter &out) override {
        if (!m_chains[c]) return;
        Chain &ch = *m_chains[c];
        splat(ch.current, ch.current_target, ch.cumulative, out);
        ch.cumulative = 0;
        m_chain_stats[c] = ch.stats; // units finish concurrently: merged later, in chain order
        m_chains[c].reset();
    }

    /// Merged counters of the finished chains (call after the driver returned).
    MarkovStats stats() const {
        MarkovStats s({"large", "small"});
        for (const MarkovStats &c : m_chain_stats) s.merge(c);
        return s;
    }
    uint64_t replay_mismatches() const { return m_mismatch; }

private:
    struct Chain {
        explicit Chain(const PSSMLTSettings &s)
            : cam(&rng, s.mutation_size_low, s.mutation_size_high),
              light(&rng, s.mutation_size_low, s.mutation_size_high),
              conn(&rng, s.mutation_size_low, s.mutation_size_high), stats({"large", "small"}) {}
        PCG32 rng;
        PSSSampler cam, light, conn;
        std::vector<PathSampleRecord> current, proposed;
        Float current_target = 0;
        double cumulative = 0;
        int depth = 0;
        MarkovStats stats;
    };

    /// The chain's start state: its seed's random numbers replayed into the three streams.
    void start(uint64_t c) {
        auto ch = std::make_unique<Chain>(m_settings);
        ch->rng.set_sequence(mix_bits(m_render_seed * 0x9e3779b97f4a7c15ULL + c), c);
        const PathSeed &seed = m_seeds[c];
        ch->depth = seed.t;
        IndependentSampler replay(1);
        replay_seed_start(replay, m_render_seed, seed.index);
        for (PSSSampler *s : {&ch->cam, &ch->light, &ch->conn}) s->set_replay(&replay);
        const Float lum =
            m_ev.eval(ch->cam, ch->light, ch->conn, ch->depth, m_ws.local(), ch->current);
        for (PSSSampler *s : {&ch->cam, &ch->light, &ch->conn}) {
            s->set_replay(nullptr);
            s->accept();
        }
        if (std::abs(lum - seed.luminance) > 1e-6 * seed.luminance) {
            // Inconsistent use of random numbers between bootstrap and replay (a bug).
            log_warn("pssmlt: replayed seed {} has luminance {}, the bootstrap found {}",
                     seed.index, lum, seed.luminance);
            ++m_mismatch;
        }
        ch->current_target = target(ch->current, lum, m_imp);
        ch->stats.chains = 1;
        m_chains[c] = std::move(ch);
    }

    void splat(const std::vector<PathSampleRecord> &rec, Float I, double w, ChainSplatter &out) {
        if (!(w > 0) || !(I > 0)) return;
        const double k = w / I;
        for (const PathSampleRecord &r : rec) out.splat(r.film_pos, r.value * k);
    }

    const SampleEvaluator &m_ev;
    const PSSMLTSettings &m_settings;
    std::vector<PathSeed> m_seeds;
    uint64_t m_render_seed;
    double m_b;
    const ImportanceMap &m_imp;
    std::vector<std::unique_ptr<Chain>> m_chains;
    std::vector<MarkovStats> m_chain_stats;
    tbb::enumerable_thread_specific<BidirPathSampler::Workspace> m_ws;
    std::atomic<uint64_t> m_mismatch{0};
};

/// The multiplexed bootstrap: luminance_samples samples per depth; sample i of depth index j
/// replays from index i * depths + j. b is the sum of the depths' means.
Bootstrap bootstrap_multiplexed(const SampleEvaluator &ev, uint64_t count, int min_depth,
                                int max_depth, uint64_t seed, int threads) {
    const uint64_t depths = uint64_t(max_depth - min_depth + 1);
    const uint64_t total = count * depths;
    const uint64_t chunks = (total + BootstrapChunk - 1) / BootstrapChunk;
    struct Chunk {
        double sum = 0;
        uint64_t invalid = 0;
        std::vector<PathSeed> candidates;
    };
    std::vector<Chunk> res(chunks);
    parallel_for(threads, 0, chunks, [&](uint64_t c) {
        IndependentSampler sampler(1);
        auto ws = ev.path_sampler().make_workspace();
        std::vector<PathSampleRecord> rec;
        Chunk &r = res[c];
        for (uint64_t k = c * BootstrapChunk; k < std::min(total, (c + 1) * BootstrapChunk); ++k) {
            const int depth = min_depth + int(k % depths);
            seed_sampler_start(sampler, seed, k);
            const Float lum = ev.eval_multiplexed(sampler, sampler, sampler, depth, ws, rec);
            r.sum += lum;
            if (lum > 0) r.candidates.push_back({k, lum, -1, depth});
        }
        r.invalid = ws.invalid;
    });
    Bootstrap b;
    b.samples = count;
    double sum = 0;
    for (Chunk &r : res) {
        sum += r.sum;
        b.invalid += r.invalid;
        b.candidates.insert(b.candidates.end(), r.candidates.begin(), r.candidates.end());
    }
    b.mean_luminance = sum / double(count);
    return b;
}

struct StageResult {
    MarkovResult mr;
    MarkovStats stats;
    double b = 0;
    uint64_t chains = 0, bootstrap_invalid = 0, mismatches = 0;
    Image image; // normalised MCMC image (no direct component)
};

/// One pssmlt stage: bootstrap, seeds, chains, normalisation to mean luminance b.
StageResult run_stage(const Scene &scene, const PSSMLTSettings &s, const RenderOptions &opts,
                      uint64_t total_mutations, bool exclude_direct, const ImportanceMap &imp) {
    const auto start = std::chrono::steady_clock::now();
    StageResult out;
    PathSamplerSettings pss;
    pss.max_depth = s.max_depth;
    pss.rr_depth = s.rr_depth;
    pss.sample_direct = s.sample_direct;
    pss.light_image = s.light_image;
    pss.exclude_direct = exclude_direct;
    pss.unidirectional = !s.bidirectional;
    SampleEvaluator ev(scene, s, pss);

    const Vec2i size = scene.sensor().film().crop_size();
    const uint64_t seed = opts.seed;
    Bootstrap boot;
    if (s.multiplexed) {
        const int dmin = exclude_direct ? 3 : 1;
        const int dmax = s.max_depth > 0 ? s.max_depth : PSSMLTSettings::MultiplexedMaxDepth;
        if (dmax >= dmin)
            boot = bootstrap_over_ranks(s.luminance_samples, seed, [&](uint64_t n, uint64_t sd) {
                return bootstrap_multiplexed(ev, n, dmin, dmax, sd, opts.threads);
            });
    } else {
        boot = bootstrap_over_ranks(ev.path_sampler(), s.luminance_samples, seed, false,
                                    opts.threads);
    }
    out.b = boot.mean_luminance;
    out.bootstrap_invalid = boot.invalid;
    if (boot.candidates.empty() || !(out.b > 0)) {
        out.image = Image(size.x, size.y);
        return out;
    }

    // Chains: Mitsuba's work-unit count, with enough chains for parallel small renders.
    uint64_t chains;
    if (s.work_units > 0) {
        chains = uint64_t(s.work_units);
    } else {
        chains = uint64_t(std::ceil(double(total_mutations) / 200000.0));
        chains = std::max<uint64_t>(chains, std::min<uint64_t>(64, total_mutations / 1000));
    }
    chains = std::max<uint64_t>(1, std::min(chains, std::max<uint64_t>(1, total_mutations)));
    MarkovWork work;
    work.chains = chains;
    const bool unlimited = opts.time_limit > 0 && opts.spp == 0;
    work.steps_per_chain = unlimited ? 0 : std::max<uint64_t>(1, total_mutations / chains);

    PSSMLTChains mc(ev, s, select_seeds(boot, chains, mix_bits(seed ^ 0x5eedULL)), seed, out.b,
                    imp);
    RenderOptions chain_opts = opts;
    if (opts.time_limit > 0) // the bootstrap's time counts against the budget
        chain_opts.time_limit = std::max(
            1e-3,
            opts.time_limit -
                std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count());
    // Normalisation (Mitsuba's develop()): the image's mean luminance is b. With an importance
    // map the splats v / I(x) already estimate the image (the stationary density is I / b_I
    // whatever I is); Mitsuba splats v * imp / I instead and multiplies by 1 / imp here.
    // (Distributed renders: of the sums of all ranks; partial images: of this rank's.)
    auto develop = [&](const MarkovResult &mr) {
        Image img = mr.image(1.0);
        double mean = 0;
        for (int y = 0; y < size.y; ++y)
            for (int x = 0; x < size.x; ++x) mean += img.rgb(x, y).luminance();
        mean /= double(size.x) * size.y;
        const double scale = mean > 0 ? out.b / mean : 0;
        for (int y = 0; y < size.y; ++y)
            for (int x = 0; x < size.x; ++x) img.set_rgb(x, y, img.rgb(x, y) * scale);
        return img;
    };
    if (opts.on_partial) work.develop = develop;
    out.mr = run_markov_chains(scene, chain_opts, work, mc);
    out.stats = mc.stats();
    out.chains = chains;
    out.mismatches = mc.replay_mismatches();
    out.image = develop(out.mr);
    return out;
}

/// The two-stage importance map [after Mitsuba's mltLuminancePass]: a first stage of
/// total / reduction mutations at full resolution, its luminance averaged over blocks of
/// `reduction` x `reduction` pixels (Mitsuba renders a reduced film and upsamples it with a
/// Gaussian instead), inverted; blocks darker than 1/100 of the mean (or black) are clamped to
/// that. Any positive map leaves the estimate unbiased; it only moves effort.
ImportanceMap first_stage(const Scene &scene, const PSSMLTSettings &s, const RenderOptions &opts,
                          uint64_t total, bool exclude_direct) {
    const Film &film = scene.sensor().film();
    const Vec2i size = film.crop_size();
    const int r = s.first_stage_size_reduction;
    const int bw = (size.x + r - 1) / r, bh = (size.y + r - 1) / r;
    RenderOptions o = opts;
    o.seed = mix_bits(opts.seed ^ 0xf125ULL);
    o.progress = false;
    o.on_partial = nullptr;
    o.time_limit = opts.time_limit > 0 ? opts.time_limit * 0.1 : 0;
    // Mitsuba: sampleCount * reduction mutations per first-stage pixel, i.e. total / reduction.
    const uint64_t first = std::max<uint64_t>(1000, total / uint64_t(r));
    PSSMLTSettings s1 = s;
    s1.two_stage = false;
    const StageResult st = run_stage(scene, s1, o, first, exclude_direct, {});
    std::vector<double> block(size_t(bw) * bh, 0.0), count(size_t(bw) * bh, 0.0);
    double mean = 0;
    for (int y = 0; y < size.y; ++y)
        for (int x = 0; x < size.x; ++x) {
            const size_t i = size_t(y / r) * bw + x / r;
            const double l = st.image.rgb(x, y).luminance();
            block[i] += l;
            count[i] += 1;
            mean += l;
        }
    mean /= double(size.x) * size.y;
    ImportanceMap imp;
    imp.off = film.crop_offset();
    imp.size = size;
    imp.w.resize(size_t(size.x) * size.y);
    const double floor = mean > 0 ? mean / 100 : 1;
    for (int y = 0; y < size.y; ++y)
        for (int x = 0; x < size.x; ++x) {
            const size_t i = size_t(y / r) * bw + x / r;
            imp.w[size_t(y) * size.x + x] = 1 / std::max(block[i] / count[i], floor);
        }
    const auto [lo, hi] = std::minmax_element(imp.w.begin(), imp.w.end());
    log_info("pssmlt: first stage ({} mutations, {}x{} blocks): importance from {:.4g} to {:.4g}",
             first, bw, bh, *lo, *hi);
    return imp;
}

} // namespace

RenderResult PSSMLTIntegrator::render(const Scene &scene, const RenderOptions &opts_in) {
    const auto t0 = std::chrono::steady_clock::now();
    const PSSMLTSettings &s = m_settings;
    RenderOptions opts = opts_in;
    if (opts.time_limit <= 0 && s.timeout > 0) opts.time_limit = s.timeout;
    const Sensor &sensor = scene.sensor();
    const Vec2i size = sensor.film().crop_size();
    const uint64_t pixels = uint64_t(size.x) * size.y;
    const uint64_t spp = opts.spp ? opts.spp : sensor.sampler().sample_count();
    const uint64_t total = spp * pixels;
    const bool separate_direct = s.direct_samples >= 0;
    // A multiplexed chain fixes its strategy's edge count, while maxDepth and the direct
    // component count index-matched crossings in media: not reconciled yet.
    if (s.multiplexed && scene.has_media())
        throw SceneError("pssmlt: 'multiplexed' does not support participating media yet (use "
                         "the default bidirectional sampling)");
    if (sensor.sampler().to_string() != "independent")
        log_warn("pssmlt: Mitsuba requires the independent sampler; the scene's {} sampler "
                 "only sets the mutation count ({} per pixel)",
                 sensor.sampler().to_string(), spp);

    RenderResult result;
    Image direct;
    double direct_spp = 0;
    if (separate_direct && s.direct_samples > 0)
        direct = render_direct(scene, s.direct_samples, opts, s.direct_time_fraction, &direct_spp);

    ImportanceMap imp;
    if (s.two_stage) imp = first_stage(scene, s, opts, total, separate_direct);
    // Partial images (distributed renders) include the direct component.
    if (opts_in.on_partial)
        opts.on_partial = [&](const Image &img, double w) {
            Image i = img;
            if (direct.width() == i.width() && direct.height() == i.height()) add_image(i, direct);
            opts_in.on_partial(i, w);
        };
    if (opts.time_limit > 0) {
        const double used =
            std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
        opts.time_limit = std::max(1e-3, opts.time_limit - used);
    }
    StageResult st = run_stage(scene, s, opts, total, separate_direct, imp);
    result.image = std::move(st.image);
    if (direct.width() == result.image.width() && direct.height() == result.image.height())
        add_image(result.image, direct);
    result.samples = st.mr.steps;
    result.invalid_samples = st.mr.invalid + st.bootstrap_invalid;
    result.cancelled = st.mr.cancelled;
    result.time_limited = st.mr.time_limited;
    result.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();

    st.stats.log("pssmlt");
    log_info("pssmlt: b = {:.6g} (mean luminance, {} bootstrap samples{}), {} mutations per "
             "chain",
             st.b, s.luminance_samples, s.multiplexed ? " per depth" : "", st.mr.steps_per_chain);
    if (st.mismatches > 0)
        log_warn("pssmlt: {} seeds did not replay to their bootstrap luminance", st.mismatches);
    st.stats.append_to(result, "pssmlt");
    result.stats.emplace_back("pssmlt.b", st.b);
    result.stats.emplace_back("pssmlt.direct_spp", direct_spp);
    result.stats.emplace_back("pssmlt.mutations_per_chain", double(st.mr.steps_per_chain));
    result.stats.emplace_back("pssmlt.seed_mismatches", double(st.mismatches));
    return result;
}

} // namespace speculum
