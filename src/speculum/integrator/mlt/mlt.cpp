#include "speculum/integrator/mlt/mlt.h"
#include "speculum/core/log.h"
#include "speculum/core/properties.h"
#include "speculum/core/rng.h"
#include "speculum/integrator/markov_driver.h"
#include "speculum/integrator/path_split.h"
#include "speculum/mutation/scratch_pool.h"
#include "speculum/pathspace/path_sampler.h"
#include "speculum/sampler/sampler.h"
#include "speculum/scene/scene.h"
#include "speculum/sensor/sensor.h"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <memory>

namespace speculum {

MLTSettings MLTSettings::from_properties(const Properties &props) {
    MLTSettings s;
    s.common = PathMCMCSettings::from_properties(props, PathMCMCSettings{});
    s.work_units = props.get_int("workUnits", 0);
    if (s.work_units < 0) props.raise("workUnits", "must be >= 0");
    // Accepted for compatibility; Mitsuba's equal-time runs use it, ours use --time.
    if (const Float t = props.get_float("timeout", 0); t != 0)
        log_warn("{}: mlt ignores timeout={} (use --time)", props.location_of("timeout").str(),
                 t);
    if (props.get_bool("twoStage", false))
        props.raise("twoStage", "two-stage MLT is not implemented (use twoStage=false)");
    props.get_int("firstStageSizeReduction", 16);
    s.chain_paths = chain_paths_from(props, s.common.manifold_perturbation);
    // The easy paths' BDPT pass takes a third of the time left after the direct pass and the
    // bootstrap, as erpt's seeds take about a third of its seed loop (erpt.cpp, SeedTimeShare).
    s.easy_time_fraction = props.get_float("easyTimeFraction", s.easy_time_fraction);
    if (!(s.easy_time_fraction > 0 && s.easy_time_fraction < 1))
        props.raise("easyTimeFraction", "must be in (0, 1)");
    return s;
}

std::string MLTIntegrator::to_string() const {
    const PathMCMCSettings &c = m_settings.common;
    return fmt::format("mlt (maxDepth {}, directSamples {}, luminanceSamples {}, chainPaths {}{}, "
                       "mutations: {})",
                       c.max_depth, c.direct_samples, c.luminance_samples,
                       chain_paths_name(m_settings.chain_paths),
                       m_settings.chain_paths == ChainPaths::Specular
                           ? fmt::format(", easyTimeFraction {}", m_settings.easy_time_fraction)
                           : "",
                       c.mutator_list());
}

namespace {

/// The easy paths' pass of chainPaths = specular: stream c draws BDPT samples c, c + streams,
/// c + 2 streams, ... at pixel-stratified film positions (stratified_film_position, as erpt's
/// seeds) and splats the records of easy paths as they are; their MIS weights sum to one over
/// each path's strategies, so this is BDPT restricted to the easy paths (path_split.h).
class EasyStreams final : public MarkovChains {
public:
    EasyStreams(const Scene &scene, const BidirPathSampler &ps, const HardPathRule &hard,
                ChainScratchPool &pool, uint64_t streams, uint64_t seed)
        : m_ps(ps), m_hard(hard), m_pool(pool), m_streams(streams),
          m_sample_seed(mix_bits(seed ^ 0x65617379ULL)), m_pixel_seed(mix_bits(seed ^ 0x706978ULL)),
          m_crop_offset(scene.sensor().film().crop_offset()),
          m_crop_size(scene.sensor().film().crop_size()), m_states(streams) {}

    void advance(uint64_t c, uint64_t steps, ChainSplatter &out) override {
        State &st = m_states[c];
        ChainScratchPool::Lease scratch(m_pool);
        Sampler &replay = scratch->replay;
        for (uint64_t k = 0; k < steps; ++k, ++st.done) {
            const uint64_t i = c + m_streams * st.done;
            seed_sampler_start(replay, m_sample_seed, i);
            const Vec2 film_pos = stratified_film_position(i, m_crop_offset, m_crop_size,
                                                           m_pixel_seed, replay.next_2d());
            m_ps.sample_at(replay, film_pos, scratch->ws, st.records);
            for (const PathSampleRecord &rec : st.records) {
                if (!(rec.value.luminance() > 0)) continue;
                if (m_hard.record_class(scratch->ws, rec) != HardPathRule::Class::Easy) continue;
                ++st.easy;
                out.splat(rec.film_pos, rec.value);
            }
        }
    }

    void finish(uint64_t c, ChainSplatter &) override { m_states[c].records = {}; }

    /// Records splatted.
    uint64_t easy_records() const {
        uint64_t n = 0;
        for (const State &st : m_states) n += st.easy;
        return n;
    }

private:
    struct State {
        std::vector<PathSampleRecord> records;
        uint64_t done = 0, easy = 0;
    };
    const BidirPathSampler &m_ps;
    const HardPathRule &m_hard;
    ChainScratchPool &m_pool;
    uint64_t m_streams, m_sample_seed, m_pixel_seed;
    Vec2i m_crop_offset, m_crop_size;
    std::vector<State> m_states;
};

class MLTChains final : public MarkovChains {
public:
    /// `hard` (chainPaths = specular): the chains' target is f restricted to the hard paths.
    MLTChains(const Scene &scene, const BidirPathSampler &ps, ChainScratchPool &pool,
              std::vector<PathSeed> seeds, uint64_t boot_seed, uint64_t chain_seed,
              const HardPathRule *hard)
        : m_scene(scene), m_ps(ps), m_pool(pool), m_seeds(std::move(seeds)),
          m_boot_seed(boot_seed), m_chain_seed(chain_seed), m_states(m_seeds.size()) {
        for (State &st : m_states) st.chain.set_region(hard);
    }

    void advance(uint64_t c, uint64_t steps, ChainSplatter &out) override {
        State &st = m_states[c];
        ChainScratchPool::Lease scratch(m_pool);
        if (!st.initialised) {
            st.initialised = true;
            st.rng.start(m_chain_seed, Vec2i(int(c & 0x7fffffff), int(c >> 31)), 0);
            const PathSeed &seed = m_seeds[c];
            replay_seed_start(scratch->replay, m_boot_seed, seed.index);
            const int n = m_ps.rebuild(scratch->replay, scratch->ws, seed.s, seed.t);
            if (n == 0 || !st.chain.start(m_scene, scratch->ws.full.data(), n)) st.failed = true;
        }
        if (!st.failed) {
            auto splat = [&](const Path &p, Float w) {
                out.splat(p.film_pos(), p.relative_weight() * w);
            };
            for (uint64_t i = 0; i < steps; ++i) st.chain.step(m_scene, st.rng, scratch->set, splat);
        }
    }

    void finish(uint64_t c, ChainSplatter &out) override {
        State &st = m_states[c];
        st.chain.flush([&](const Path &p, Float w) {
            out.splat(p.film_pos(), p.relative_weight() * w);
        });
        st.chain.release();
    }

    /// Proposals rejected as easy (chainPaths = specular).
    uint64_t outside_region() const {
        uint64_t n = 0;
        for (const State &st : m_states) n += st.chain.outside_region();
        return n;
    }

    /// Counters of all chains, per mutator.
    MarkovStats stats(const std::vector<std::string> &names, uint64_t *failed,
                      uint64_t *stuck) const {
        MarkovStats s(names);
        *failed = *stuck = 0;
        for (const State &st : m_states) {
            if (!st.initialised) continue;
            *failed += st.failed;
            *stuck += add_chain_counters(st.chain, s, true);
        }
        return s;
    }

private:
    struct State {
        MutationChain chain;
        IndependentSampler rng{1};
        bool initialised = false, failed = false;
    };
    const Scene &m_scene;
    const BidirPathSampler &m_ps;
    ChainScratchPool &m_pool;
    std::vector<PathSeed> m_seeds;
    uint64_t m_boot_seed, m_chain_seed;
    std::vector<State> m_states;
};

} // namespace

RenderResult MLTIntegrator::render(const Scene &scene, const RenderOptions &opts) {
    RenderResult result;
    const auto t0 = std::chrono::steady_clock::now();
    const Sensor &sensor = scene.sensor();
    const Film &film = sensor.film();
    const Vec2i size = film.crop_size();
    // A copy: whether the direct pass took the specular chains is known after it.
    PathMCMCSettings cfg = m_settings.common;

    // --- Direct illumination, rendered separately ----------------------------------------
    Image direct;
    double direct_spp = 0, chains_spp = 0;
    if (cfg.direct_samples > 0)
        direct = render_direct(scene, cfg.direct_samples, opts, cfg.direct_time_fraction,
                               &direct_spp, cfg.direct_sms(), cfg.direct_specular_chains(),
                               &chains_spp);
    cfg.direct_chains = chains_spp > 0;

    // --- Bootstrap: normalisation and start paths ------------------------------------------
    const BidirPathSampler ps(scene, cfg.sampler_settings());
    const std::vector<std::string> names = cfg.mutator_names();
    const MutatorSettings ms = pilot_mutator_settings(scene, ps, cfg, opts.seed, result, "mlt");
    // chainPaths = specular (path_split.h): the chains' target is f on the hard paths, so b and
    // the start paths come from the hard records alone; the easy paths are BDPT's below.
    std::unique_ptr<HardPathRule> hard;
    RecordFilter keep;
    if (m_settings.chain_paths == ChainPaths::Specular) {
        hard = std::make_unique<HardPathRule>(scene, ms, cfg.manifold_perturbation);
        keep = [&rule = *hard](const BidirPathSampler::Workspace &ws,
                               const PathSampleRecord &rec) { return rule.record_hard(ws, rec); };
    }
    const uint64_t boot_seed = mix_bits(opts.seed ^ 0x6d6c74ULL);
    const Bootstrap boot = bootstrap_over_ranks(ps, uint64_t(cfg.luminance_samples), boot_seed,
                                                true, opts.threads, keep);
    const double b = boot.mean_luminance;
    const bool run_chains = b > 0 && !boot.candidates.empty();
    log_info("mlt: normalisation b = {:.6g} from {} samples ({} candidate paths)", b,
             boot.samples, boot.candidates.size());
    if (hard)
        log_info("mlt: chainPaths specular: the easy paths hold {:.3g} of the sample luminance",
                 boot.excluded_luminance / std::max(1e-300, boot.excluded_luminance + b));

    const double area = ps.crop_area();
    const uint64_t spp = opts.spp ? opts.spp : opts.time_limit > 0 ? 0 : sensor.sampler().sample_count();
    const uint64_t total = uint64_t(double(spp) * area);
    ChainScratchPool pool(scene, ps, names, ms);
    // The time budget covers the direct pass and the bootstrap too.
    auto time_left = [&](double share) {
        RenderOptions o = opts;
        if (o.time_limit > 0)
            o.time_limit = std::max(1e-3, (o.time_limit - seconds_since(t0)) * share);
        return o;
    };

    // --- Easy paths (chainPaths = specular): BDPT, spp samples per pixel or a share of the time
    MarkovResult easy;
    uint64_t easy_records = 0;
    if (hard) {
        const uint64_t streams = total > 0 ? std::clamp<uint64_t>(total / 256, 1, 1024) : 256;
        MarkovWork ew;
        ew.chains = streams;
        ew.steps_per_chain = total > 0 ? (total + streams - 1) / streams : 0;
        if (opts.on_partial)
            ew.develop = [&](const MarkovResult &m) {
                Image img = m.image(area / double(m.steps));
                if (cfg.direct_samples > 0) add_image(img, direct);
                return img;
            };
        EasyStreams impl(scene, ps, *hard, pool, streams, opts.seed);
        // Without hard paths to explore the easy pass takes all the time.
        easy = run_markov_chains(scene, time_left(run_chains ? m_settings.easy_time_fraction : 1),
                                 ew, impl);
        easy_records = impl.easy_records();
        // (The easy pass's hard records are not pooled into b: the chains start from the
        // bootstrap's records in proportion to their luminance, and only b from those same
        // samples makes b times the chains' share of a part of path space that they do not
        // leave an unbiased estimate of it [Veach97, Sec. 11.3.1]. A b pooled with 4 M more
        // samples read caustic-through-glass's mean right (1.000 against 0.979), but a part
        // the chains rarely reach would then read low in expectation: bench/README.md.)
        log_info("mlt: {} easy samples, {} easy records", easy.steps, easy_records);
    }
    Image easy_image;
    if (easy.steps > 0) easy_image = easy.image(area / double(easy.steps));

    // --- Chains ----------------------------------------------------------------------------
    uint64_t chains = m_settings.work_units > 0 ? uint64_t(m_settings.work_units)
                      : total > 0        ? std::clamp<uint64_t>(total / 1024, 16, 1024)
                                         : 128;
    if (total > 0) chains = std::min(chains, total);
    MarkovWork work;
    work.chains = chains;
    work.steps_per_chain = total > 0 ? (total + chains - 1) / chains : 0;
    if (opts.on_partial)
        work.develop = [&](const MarkovResult &m) {
            Image img = m.image(b * area / double(m.steps));
            if (cfg.direct_samples > 0) add_image(img, direct);
            if (easy_image.width() > 0) add_image(img, easy_image);
            return img;
        };

    MarkovResult mr;
    uint64_t failed = 0, stuck = 0, outside = 0;
    MarkovStats stats(names);
    if (run_chains && !easy.cancelled) {
        MLTChains impl(scene, ps, pool, select_seeds(boot, chains, mix_bits(boot_seed + 1)),
                       boot_seed, mix_bits(opts.seed ^ 0x63686169ULL), hard.get());
        mr = run_markov_chains(scene, time_left(1), work, impl);
        stats = impl.stats(names, &failed, &stuck);
        outside = impl.outside_region();
    }

    result.image = mr.steps > 0 ? mr.image(b * area / double(mr.steps)) : Image(size.x, size.y);
    if (cfg.direct_samples > 0) add_image(result.image, direct);
    if (easy_image.width() > 0) add_image(result.image, easy_image);
    result.samples = mr.steps;
    result.invalid_samples = mr.invalid + easy.invalid + boot.invalid;
    result.seconds = seconds_since(t0);
    result.cancelled = mr.cancelled || easy.cancelled;
    result.time_limited = mr.time_limited || easy.time_limited;

    stats.log("mlt");
    if (failed) log_warn("mlt: {} chains could not rebuild their start path", failed);
    if (stuck) log_warn("mlt: {} steps on paths no mutation applies to", stuck);
    stats.append_to(result, "mlt");
    add_manifold_stats(pool, result, "mlt");
    result.stats.emplace_back("mlt.normalisation", b);
    result.stats.emplace_back("mlt.stuck_steps", double(stuck));
    result.stats.emplace_back("mlt.direct_spp", direct_spp);
    result.stats.emplace_back("mlt.direct_chains_spp", chains_spp);
    result.stats.emplace_back("mlt.failed_chains", double(failed));
    if (hard) {
        log_info("mlt: chainPaths specular: {} proposals rejected as easy", outside);
        result.stats.emplace_back("mlt.easy_samples", double(easy.steps));
        result.stats.emplace_back("mlt.easy_records", double(easy_records));
        result.stats.emplace_back("mlt.easy_proposals", double(outside));
        result.stats.emplace_back("mlt.easy_luminance", boot.excluded_luminance);
    }
    return result;
}

} // namespace speculum
