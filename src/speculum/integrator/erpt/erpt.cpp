#include "speculum/integrator/erpt/erpt.h"
#include "speculum/integrator/path_split.h"
#include "speculum/core/log.h"
#include "speculum/core/properties.h"
#include "speculum/core/rng.h"
#include "speculum/integrator/markov_driver.h"
#include "speculum/mutation/scratch_pool.h"
#include "speculum/scene/scene.h"
#include "speculum/sensor/sensor.h"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <memory>

namespace speculum {

ERPTSettings ERPTSettings::from_properties(const Properties &props, bool mept) {
    ERPTSettings s;
    PathMCMCSettings d;
    d.luminance_samples = 15000;
    d.bidirectional_mutation = false;
    // Mitsuba 0.6's ERPT builds its seed (and luminance) path sampler with rrDepth 10, fixed;
    // 5 (the mlt default) puts 1/q roulette weights on depths 5..9 and heavier tails on seeds.
    d.rr_depth = 10;
    if (mept) {
        d.manifold_perturbation = true;
        d.lens_perturbation = d.caustic_perturbation = d.multi_chain_perturbation = false;
        d.distance_perturbation = false;
    }
    s.common = PathMCMCSettings::from_properties(props, d);
    // With the manifold perturbation the seeds include specular manifold sampling of paths of
    // up to 6 edges by default: L S S D S S E, a glass object's caustic seen through glass
    // (bench/README.md, "SMS between two subpaths": glass-of-water relMSE 0.00057 at 6 edges
    // against 0.00134 at 4; caustic-through-glass 0.00062 / 0.00060, unbounded 0.00071;
    // water-caustic 0.062-0.10 against 0.050-0.056 at 4, with less bias under the water).
    if (s.common.manifold_perturbation && !props.has("sms")) {
        s.common.sms = true;
        if (!props.has("smsMaxDepth")) s.common.sms_max_depth = 6;
    }
    s.num_chains = props.get_float("numChains", 1);
    // ERPT is unbiased for any expected chain count m(x) per seed that the seed's path fixes
    // (each chain carries w / (m L) per step, so the expected deposit stays w [Cline05, Sec. 4]);
    // here m depends on the path's class. Chains pay less on glossy paths than on Dirac ones:
    // bdpt's connections through a glossy lobe have finite variance, its s = 0 hits through a
    // Dirac chain almost none. Measured at 60 s (bench/README.md, "Fewer chains on glossy
    // paths"): glossy-chain's ratio to bdpt 0.60-0.72 at 1, 0.38-0.47 at 0.3, 0.37-0.41 at
    // 0.1; caustic-through-glass, a Dirac scene, was 0.46-0.57 at numChains 1 and 0.64-0.68
    // at 0.3 and 1.07-1.16 at 0.1 for every path.
    s.glossy_chains = props.get_float("glossyChains", 0.2);
    // Mitsuba's documentation calls maxChains a Float; its code reads an integer. The cap keeps
    // the image unbiased here (a capped record's chains carry w / (cap * chainLength) each, so
    // its expected deposit stays w, and ERPT's argument holds for any expected chain count per
    // seed [Cline05, Sec. 4]); it bounds the time one seed takes: on water-caustic a camera path
    // hitting the tiny light through glass after three diffuse bounces (L S D S D S D S S E, only
    // s = 0 samples it) weighed 1.7e6 mean sample luminances and would start 94,466 chains
    // (9.4 M steps, 70 s past a 60-s budget). Mitsuba's default is 0 (no cap).
    s.max_chains = props.get_int("maxChains", 1000);
    // Mitsuba's documentation says the default is 1; its code uses 100.
    s.chain_length = props.get_int("chainLength", 100);
    // The split is the default with the manifold perturbation (MEPT), Mitsuba's erpt without.
    // Measured at equal time on the unseen bench scenes (bench/README.md, 60 s, seeds 0-2,
    // ratio of relMSE to bdpt's, specular against all): caustic-through-glass 0.57 0.71 0.54
    // against 0.61 0.76 0.59; glass-of-water 0.57 0.43 0.53 against 0.75 0.45 0.46;
    // glossy-chain 1.53 1.33 1.48 against 1.56 1.40 1.58 (before the glossy rule counted
    // connections, path_split.h, and glossyChains); water-caustic seed 2 the same.
    s.chain_paths = chain_paths_from(props, s.common.manifold_perturbation);
    s.direct_seeds = props.get_bool("directSeeds", s.direct_seeds);
    if (!(s.num_chains > 0) || !std::isfinite(s.num_chains))
        props.raise("numChains", "must be positive");
    if (!(s.glossy_chains > 0) || !std::isfinite(s.glossy_chains))
        props.raise("glossyChains", "must be positive");
    if (s.max_chains < 0) props.raise("maxChains", "must be >= 0");
    if (s.chain_length <= 0) props.raise("chainLength", "must be positive");
    return s;
}

std::string ERPTIntegrator::to_string() const {
    const PathMCMCSettings &c = m_settings.common;
    return fmt::format("erpt (maxDepth {}, numChains {}, glossyChains {}, chainLength {}, "
                       "chainPaths {}, directSamples {}, mutations: {}{})",
                       c.max_depth, m_settings.num_chains, m_settings.glossy_chains,
                       m_settings.chain_length,
                       chain_paths_name(m_settings.chain_paths),
                       c.direct_samples, c.mutator_list(),
                       c.sms ? fmt::format("; sms, smsMaxDepth {}, smsInterior {}, smsHitRatio {}",
                                           c.sms_max_depth, c.sms_interior, c.sms_hit_ratio)
                             : "");
}

namespace {

/// Whether a seed record's path has <= 2 edges (no media): s + t - 1 edges for an (s, t)
/// strategy, 2 for SMS's sensor end (L S E), more for its other strategies.
bool direct_record(const PathSampleRecord &rec) {
    if (is_sms_light_end_label(rec.s)) return rec.t == 1;
    if (is_sms_interior_label(rec.s)) return false;
    return rec.s + rec.t - 1 <= 2;
}

/// The share of the render's seed loop spent sampling seeds (the rest runs their chains), for
/// the expected seed count under a time budget: 0.29-0.35 measured on caustic-through-glass and
/// light_behind_glass_scene (bench/README.md).
constexpr double SeedTimeShare = 1.0 / 3.0;

/// Stream c of the driver processes seed samples c, c + streams, c + 2 streams, ...; one driver
/// step = one seed sample with all the chains it starts.
class ERPTStreams final : public MarkovChains {
public:
    /// `direct_weight` > 0: the seeds' records of paths of <= 2 edges are splatted with that
    /// weight (the direct pass has the rest); 0: the seeds hold none.
    ERPTStreams(const Scene &scene, const BidirPathSampler &ps, ChainScratchPool &pool,
                const ERPTSettings &cfg, const HardPathRule *hard, uint64_t streams,
                double mean_luminance, double spp, uint64_t seed, Float direct_weight)
        : m_scene(scene), m_ps(ps), m_pool(pool), m_cfg(cfg), m_hard(hard), m_streams(streams),
          m_direct_weight(direct_weight),
          m_chain_scale(cfg.num_chains / (mean_luminance * spp)),
          m_seed_seed(mix_bits(seed ^ 0x65727074ULL)), m_rng_seed(mix_bits(seed ^ 0x636861ULL)),
          m_pixel_seed(mix_bits(seed ^ 0x706978ULL)),
          m_crop_offset(scene.sensor().film().crop_offset()),
          m_crop_size(scene.sensor().film().crop_size()), m_states(streams) {
        for (State &st : m_states) st.chain.set_region(hard);
    }

    void advance(uint64_t c, uint64_t steps, ChainSplatter &out) override {
        State &st = m_states[c];
        ChainScratchPool::Lease scratch(m_pool);
        for (uint64_t k = 0; k < steps; ++k, ++st.done)
            seed_sample(c + m_streams * st.done, st, *scratch.operator->(), out);
    }

    void finish(uint64_t c, ChainSplatter &) override {
        State &st = m_states[c];
        st.chain.release();
        st.records = {};
        st.start = {};
    }

    MarkovStats stats(const std::vector<std::string> &names, uint64_t *stuck) const {
        MarkovStats s(names);
        *stuck = 0;
        for (const State &st : m_states) {
            s.chains += st.chains;
            *stuck += add_chain_counters(st.chain, s, false);
        }
        return s;
    }
    uint64_t failed_starts() const {
        uint64_t n = 0;
        for (const State &st : m_states) n += st.failed;
        return n;
    }
    /// chainPaths = specular: records splatted directly (easy paths), proposals rejected as
    /// easy.
    uint64_t easy_records() const {
        uint64_t n = 0;
        for (const State &st : m_states) n += st.easy;
        return n;
    }
    uint64_t outside_region() const {
        uint64_t n = 0;
        for (const State &st : m_states) n += st.chain.outside_region();
        return n;
    }

private:
    struct State {
        MutationChain chain;
        IndependentSampler rng{1};
        std::vector<PathSampleRecord> records;
        std::vector<PathVertex> start;
        std::vector<HardPathRule::Class> hard;
        uint64_t done = 0, chains = 0, failed = 0, easy = 0;
    };

    /// Seed sample i's film position, drawn from `replay` started for it: pixel-stratified
    /// passes over the crop window (stratified_film_position). Every position is still uniform
    /// over the window, so the image and the chains stay unbiased for any sample count, and a
    /// whole pass puts one seed in each pixel: no Poisson noise in the number of seeds per
    /// pixel, in the easy splats or in the chains' starting points (Mitsuba's erpt, like
    /// [Cline05], seeds per pixel too).
    Vec2 film_position(uint64_t i, Sampler &replay) const {
        return stratified_film_position(i, m_crop_offset, m_crop_size, m_pixel_seed,
                                        replay.next_2d());
    }

    void seed_sample(uint64_t i, State &st, ChainScratch &scratch, ChainSplatter &out) {
        seed_sampler_start(scratch.replay, m_seed_seed, i);
        const Vec2 film_pos = film_position(i, scratch.replay);
        m_ps.sample_at(scratch.replay, film_pos, scratch.ws, st.records);
        if (st.records.empty()) return;
        st.rng.start(m_rng_seed, Vec2i(int(i & 0x7fffffff), int(i >> 31)), 0);
        // The split (path_split.h): classify every record while ws holds the sample's subpaths
        // (the rebuilds below overwrite the connection scratch).
        if (m_hard) {
            st.hard.resize(st.records.size());
            for (size_t r = 0; r < st.records.size(); ++r)
                if (!(m_direct_weight > 0 && direct_record(st.records[r])))
                    st.hard[r] = m_hard->record_class(scratch.ws, st.records[r]);
        }
        for (size_t r = 0; r < st.records.size(); ++r) {
            const PathSampleRecord &rec = st.records[r];
            const Float w = rec.value.luminance();
            if (!(w > 0)) continue;
            // A path of <= 2 edges: the seeds' share of the direct estimate.
            if (m_direct_weight > 0 && direct_record(rec)) {
                ++st.easy;
                out.splat(rec.film_pos, rec.value * m_direct_weight);
                continue;
            }
            // An easy path: its BDPT estimate as it is.
            if (m_hard && st.hard[r] == HardPathRule::Class::Easy) {
                ++st.easy;
                out.splat(rec.film_pos, rec.value);
                continue;
            }
            // Chains for this record: floor(xi + n), n = numChains * w / (L * spp) [Cline05],
            // times glossyChains on glossy-only hard paths (from_properties).
            Float mean = m_chain_scale * w;
            if (m_hard && st.hard[r] == HardPathRule::Class::Glossy) mean *= m_cfg.glossy_chains;
            if (m_cfg.max_chains > 0) mean = std::min(mean, Float(m_cfg.max_chains));
            const int64_t count = int64_t(std::floor(st.rng.next_1d() + mean));
            if (count <= 0) continue;
            const Float energy = w / (mean * Float(m_cfg.chain_length));

            // The record's full path (replaying the sample up to this strategy).
            // (The sample's stream again; its first two numbers placed film_pos.)
            seed_sampler_start(scratch.replay, m_seed_seed, i);
            scratch.replay.next_2d();
            const int n = m_ps.rebuild_at(scratch.replay, film_pos, scratch.ws, rec.s, rec.t);
            st.start.assign(scratch.ws.full.begin(), scratch.ws.full.begin() + n);
            auto splat = [&](const Path &p, Float weight) {
                out.splat(p.film_pos(), p.relative_weight() * (weight * energy));
            };
            for (int64_t j = 0; j < count; ++j) {
                ++st.chains;
                if (n == 0 || !st.chain.start(m_scene, st.start.data(), n)) {
                    // Keep the energy: deposit it at the seed itself.
                    ++st.failed;
                    out.splat(rec.film_pos, rec.value / mean);
                    continue;
                }
                for (int64_t k = 0; k < m_cfg.chain_length; ++k)
                    st.chain.step(m_scene, st.rng, scratch.set, splat);
                st.chain.flush(splat);
            }
        }
    }

    const Scene &m_scene;
    const BidirPathSampler &m_ps;
    ChainScratchPool &m_pool;
    const ERPTSettings &m_cfg;
    const HardPathRule *m_hard;
    uint64_t m_streams;
    Float m_direct_weight;
    double m_chain_scale;
    uint64_t m_seed_seed, m_rng_seed, m_pixel_seed;
    Vec2i m_crop_offset, m_crop_size;
    std::vector<State> m_states;
};

} // namespace

RenderResult ERPTIntegrator::render(const Scene &scene, const RenderOptions &opts) {
    RenderResult result;
    const auto t0 = std::chrono::steady_clock::now();
    const Sensor &sensor = scene.sensor();
    const Vec2i size = sensor.film().crop_size();
    // A copy: whether the direct pass took the specular chains is known after it.
    PathMCMCSettings cfg = m_settings.common;

    // The seeds' estimate of the paths of <= 2 edges, beside the direct pass's (directSeeds)
    const bool direct_seeds = m_settings.direct_seeds && cfg.direct_samples > 0 &&
                              m_settings.chain_paths == ChainPaths::Specular &&
                              !scene.has_media();
    Image direct, direct_short, direct_specular;
    double direct_spp = 0, chains_spp = 0;
    if (cfg.direct_samples > 0)
        direct = render_direct(scene, cfg.direct_samples, opts, cfg.direct_time_fraction,
                               &direct_spp, cfg.direct_sms(), cfg.direct_specular_chains(),
                               &chains_spp, direct_seeds ? &direct_short : nullptr,
                               direct_seeds ? &direct_specular : nullptr);
    cfg.direct_chains = chains_spp > 0;
    // With SMS in the pass, the paths L S E are the pass's alone (weight 1): its sensor end
    // solves them far better than the seeds' hits, and the seeds then skip that solve.
    const bool specular_to_pass = direct_seeds && direct_specular.width() > 0;

    // The bootstrap (the chain count's luminance L) and the mutators' pilot without those
    // paths, as the chains: the seeds' direct records never start chains.
    const PathSamplerSettings chain_settings = cfg.sampler_settings();
    PathSamplerSettings seed_settings = chain_settings;
    if (direct_seeds) seed_settings.exclude_direct = false;
    if (specular_to_pass) seed_settings.exclude_specular_direct = true;
    const BidirPathSampler ps(scene, seed_settings), chain_ps(scene, chain_settings);
    const auto t_boot = std::chrono::steady_clock::now();
    const Bootstrap boot = bootstrap_over_ranks(chain_ps, uint64_t(cfg.luminance_samples),
                                                mix_bits(opts.seed ^ 0x6c756dULL), false,
                                                opts.threads);
    const double boot_seconds = seconds_since(t_boot);
    const double L = boot.mean_luminance;

    const double area = ps.crop_area();
    const uint64_t nominal_spp = opts.spp ? opts.spp : sensor.sampler().sample_count();
    const bool timed = !opts.spp && opts.time_limit > 0;
    const uint64_t total = timed ? 0 : uint64_t(double(nominal_spp) * area);

    // Two unbiased estimates of the paths of <= 2 edges, weighted alpha (the pass) and
    // 1 - alpha (the seeds) with alpha = n_pass / (n_pass + n_seeds) from their samples per
    // pixel, fixed before the seeds run (so the weights do not depend on what they find; any
    // fixed alpha is unbiased, this one is the inverse-variance weight for equal per-sample
    // variances). Under a time budget n_seeds is expected from the bootstrap's sampling rate,
    // the time left and SeedTimeShare.
    Float seed_direct_weight = 0;
    if (direct_seeds) {
        double n_seeds = double(nominal_spp);
        if (timed) {
            const double rate = boot_seconds > 0 ? double(boot.samples) / boot_seconds : 0;
            const double left = std::max(0.0, opts.time_limit - seconds_since(t0));
            n_seeds = rate * left * SeedTimeShare / area;
        }
        const double alpha = direct_spp + n_seeds > 0 ? direct_spp / (direct_spp + n_seeds) : 1;
        seed_direct_weight = Float(1 - alpha);
        if (!(seed_direct_weight > 0)) seed_direct_weight = 0;
        add_image(direct, direct_short, Float(alpha));
        // The L S E part of the pass at weight 1: alpha from direct_short, 1 - alpha here.
        if (specular_to_pass) add_image(direct, direct_specular, seed_direct_weight);
        if (seed_direct_weight == 0) log_warn("erpt: no seeds expected; the direct pass alone");
        log_info("erpt: the seeds' paths of <= 2 edges weigh {:.3f} (about {:.1f} seed spp "
                 "expected), the direct pass's {:.3f}",
                 seed_direct_weight, n_seeds, alpha);
    }
    // The chain count per seed record is numChains * w / (L * spp) [Cline05]: numChains chains
    // per pixel over the render. With a time budget the render's spp is not known in advance;
    // the count is then that of TimedChainSpp, whatever the scene's sampleCount (which used to
    // stand in for it, so a scene's sampleCount 64 gave a quarter of the chains of its 16).
    // The defaults were measured at 16 (bench/README.md).
    const double chain_spp = timed ? double(TimedChainSpp) : double(nominal_spp);
    const uint64_t streams = total > 0 ? std::clamp<uint64_t>(total / 256, 1, 1024) : 256;
    MarkovWork work;
    work.chains = streams;
    work.steps_per_chain = total > 0 ? (total + streams - 1) / streams : 0;
    // Short rounds: one seed sample can start many chains.
    work.round_steps = opts.time_limit > 0 ? 16 : 0;
    if (opts.on_partial)
        work.develop = [&](const MarkovResult &m) {
            Image img = m.image(area / double(m.steps));
            if (cfg.direct_samples > 0) add_image(img, direct);
            return img;
        };

    const std::vector<std::string> names = cfg.mutator_names();
    const MutatorSettings ms =
        pilot_mutator_settings(scene, chain_ps, cfg, opts.seed, result, "erpt");
    ChainScratchPool pool(scene, ps, names, ms);
    std::unique_ptr<HardPathRule> hard;
    if (m_settings.chain_paths == ChainPaths::Specular)
        hard = std::make_unique<HardPathRule>(scene, ms, cfg.manifold_perturbation);

    MarkovResult mr;
    MarkovStats stats(names);
    uint64_t stuck = 0, failed = 0, easy = 0, outside = 0;
    if (L > 0) {
        ERPTStreams impl(scene, ps, pool, m_settings, hard.get(), streams, L, chain_spp,
                         opts.seed, seed_direct_weight);
        RenderOptions o = opts;
        if (o.time_limit > 0) o.time_limit = std::max(1e-3, o.time_limit - seconds_since(t0));
        mr = run_markov_chains(scene, o, work, impl);
        stats = impl.stats(names, &stuck);
        failed = impl.failed_starts();
        easy = impl.easy_records();
        outside = impl.outside_region();
    }
    result.image = mr.steps > 0 ? mr.image(area / double(mr.steps)) : Image(size.x, size.y);
    if (cfg.direct_samples > 0) add_image(result.image, direct);
    result.samples = mr.steps;
    result.invalid_samples = mr.invalid + boot.invalid;
    result.seconds = seconds_since(t0);
    result.cancelled = mr.cancelled;
    result.time_limited = mr.time_limited;

    log_info("erpt: mean sample luminance {:.6g} from {} samples; {} seed samples", L, boot.samples,
             mr.steps);
    stats.log("erpt");
    if (failed) log_warn("erpt: {} chains could not start from their seed path", failed);
    if (stuck) log_warn("erpt: {} steps on paths no mutation applies to", stuck);
    stats.append_to(result, "erpt");
    add_manifold_stats(pool, result, "erpt");
    result.stats.emplace_back("erpt.mean_luminance", L);
    result.stats.emplace_back("erpt.chain_spp", chain_spp);
    result.stats.emplace_back("erpt.stuck_steps", double(stuck));
    result.stats.emplace_back("erpt.direct_spp", direct_spp);
    result.stats.emplace_back("erpt.direct_chains_spp", chains_spp);
    result.stats.emplace_back("erpt.seed_direct_weight", seed_direct_weight);
    result.stats.emplace_back("erpt.direct_specular_to_pass", specular_to_pass ? 1.0 : 0.0);
    result.stats.emplace_back("erpt.failed_starts", double(failed));
    if (hard) {
        log_info("erpt: chainPaths specular: {} easy records splatted, {} proposals rejected as "
                 "easy", easy, outside);
        result.stats.emplace_back("erpt.easy_records", double(easy));
        result.stats.emplace_back("erpt.easy_proposals", double(outside));
    }
    return result;
}

} // namespace speculum
