#include "speculum/integrator/mlt/mlt.h"
#include "speculum/core/distributed.h"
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
#include <cstring>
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
/// each path's strategies, so this is BDPT restricted to the easy paths (path_split.h). The
/// hard records are the chains': each stream offers them to weighted reservoirs (one per
/// chain, at most 2^20 over all streams), so that the chains' b and their start paths come from these samples too, coupled
/// as Veach's start-up resampling needs [Veach97, Sec. 11.3.1]. Without a rule (`hard` null:
/// the bootstrap found no hard path, so no chain runs) it splats every record: plain BDPT.
class EasyStreams final : public MarkovChains {
public:
    EasyStreams(const Scene &scene, const BidirPathSampler &ps, const HardPathRule *hard,
                ChainScratchPool &pool, uint64_t streams, size_t k, uint64_t seed)
        : m_ps(ps), m_hard(hard), m_pool(pool), m_streams(streams),
          m_sample_seed(mix_bits(seed ^ 0x65617379ULL)), m_pixel_seed(mix_bits(seed ^ 0x706978ULL)),
          m_crop_offset(scene.sensor().film().crop_offset()),
          m_crop_size(scene.sensor().film().crop_size()) {
        m_states.reserve(streams);
        const uint64_t reservoir_seed = mix_bits(seed ^ 0x686172ULL);
        // At most 2^20 slots over all streams (40 MB), whatever workUnits asks: a stream with
        // fewer slots than chains lends a slot to several (merge_seed_draws).
        const size_t slots = std::min<size_t>(k, std::max<uint64_t>(16, (uint64_t(1) << 20) / streams));
        for (uint64_t c = 0; c < streams; ++c) m_states.emplace_back(slots, reservoir_seed + c);
    }

    void advance(uint64_t c, uint64_t steps, ChainSplatter &out) override {
        State &st = m_states[c];
        ChainScratchPool::Lease scratch(m_pool);
        Sampler &replay = scratch->replay;
        for (uint64_t k = 0; k < steps; ++k, ++st.done) {
            const uint64_t i = c + m_streams * st.done;
            const Vec2 film_pos = start(replay, i);
            m_ps.sample_at(replay, film_pos, scratch->ws, st.records);
            for (const PathSampleRecord &rec : st.records) {
                const Float lum = rec.value.luminance();
                if (!(lum > 0)) continue;
                if (m_hard &&
                    m_hard->record_class(scratch->ws, rec) != HardPathRule::Class::Easy) {
                    ++st.hard;
                    st.reservoir.add({i, lum, rec.s, rec.t});
                    continue;
                }
                ++st.easy;
                out.splat(rec.film_pos, rec.value);
            }
        }
    }

    void finish(uint64_t c, ChainSplatter &) override { m_states[c].records = {}; }

    /// Rebuilds strategy (s, t) of sample seed.index into ws.full (BidirPathSampler::rebuild).
    int rebuild(Sampler &replay, BidirPathSampler::Workspace &ws, const PathSeed &seed) const {
        const Vec2 film_pos = start(replay, seed.index);
        return m_ps.rebuild_at(replay, film_pos, ws, seed.s, seed.t);
    }

    /// Records splatted, and hard records offered to the reservoirs (this process's streams).
    uint64_t easy_records() const {
        uint64_t n = 0;
        for (const State &st : m_states) n += st.easy;
        return n;
    }
    uint64_t hard_records() const {
        uint64_t n = 0;
        for (const State &st : m_states) n += st.hard;
        return n;
    }

    /// The reservoirs of the streams that found a hard record, in stream order, gathered over
    /// the ranks (stream c runs on one rank only: markov_driver.h).
    std::vector<SeedDraws> hard_draws() const {
        struct Part {
            uint64_t stream;
            SeedDraws d;
        };
        std::vector<Part> parts;
        for (uint64_t c = 0; c < m_states.size(); ++c)
            if (m_states[c].reservoir.total() > 0)
                parts.push_back({c, {m_states[c].reservoir.total(), m_states[c].reservoir.slots()}});
        if (dist::distributed()) {
            std::vector<uint8_t> bytes;
            auto put = [&](const void *p, size_t n) {
                const auto *b = static_cast<const uint8_t *>(p);
                bytes.insert(bytes.end(), b, b + n);
            };
            for (const Part &p : parts) {
                const uint64_t n = p.d.draws.size();
                put(&p.stream, sizeof p.stream);
                put(&p.d.total, sizeof p.d.total);
                put(&n, sizeof n);
                put(p.d.draws.data(), n * sizeof(PathSeed));
            }
            parts.clear();
            for (const std::vector<uint8_t> &from : dist::allgather(bytes)) {
                size_t at = 0;
                auto get = [&](void *p, size_t n) {
                    std::memcpy(p, from.data() + at, n);
                    at += n;
                };
                while (at < from.size()) {
                    Part p;
                    uint64_t n = 0;
                    get(&p.stream, sizeof p.stream);
                    get(&p.d.total, sizeof p.d.total);
                    get(&n, sizeof n);
                    p.d.draws.resize(n);
                    get(p.d.draws.data(), n * sizeof(PathSeed));
                    parts.push_back(std::move(p));
                }
            }
            std::sort(parts.begin(), parts.end(),
                      [](const Part &a, const Part &b) { return a.stream < b.stream; });
        }
        std::vector<SeedDraws> out;
        out.reserve(parts.size());
        for (Part &p : parts) out.push_back(std::move(p.d));
        return out;
    }

private:
    /// Starts `replay` for sample i and returns its film position.
    Vec2 start(Sampler &replay, uint64_t i) const {
        seed_sampler_start(replay, m_sample_seed, i);
        return stratified_film_position(i, m_crop_offset, m_crop_size, m_pixel_seed,
                                        replay.next_2d());
    }

    struct State {
        State(size_t k, uint64_t seed) : reservoir(k, seed) {}
        std::vector<PathSampleRecord> records;
        SeedReservoir reservoir;
        uint64_t done = 0, easy = 0, hard = 0;
    };
    const BidirPathSampler &m_ps;
    const HardPathRule *m_hard;
    ChainScratchPool &m_pool;
    uint64_t m_streams, m_sample_seed, m_pixel_seed;
    Vec2i m_crop_offset, m_crop_size;
    std::vector<State> m_states;
};

class MLTChains final : public MarkovChains {
public:
    /// `hard` (chainPaths = specular): the chains' target is f restricted to the hard paths.
    /// `seeds`: (part, candidate) pairs, part 0 the bootstrap's candidates, any other part the
    /// easy pass's (`easy`, rebuilt by it).
    MLTChains(const Scene &scene, const BidirPathSampler &ps, ChainScratchPool &pool,
              std::vector<std::pair<uint32_t, PathSeed>> seeds, uint64_t boot_seed,
              uint64_t chain_seed, const HardPathRule *hard, const EasyStreams *easy)
        : m_scene(scene), m_ps(ps), m_pool(pool), m_seeds(std::move(seeds)), m_easy(easy),
          m_boot_seed(boot_seed), m_chain_seed(chain_seed), m_states(m_seeds.size()) {
        for (State &st : m_states) st.chain.set_region(hard);
    }

    void advance(uint64_t c, uint64_t steps, ChainSplatter &out) override {
        State &st = m_states[c];
        ChainScratchPool::Lease scratch(m_pool);
        if (!st.initialised) {
            st.initialised = true;
            st.rng.start(m_chain_seed, Vec2i(int(c & 0x7fffffff), int(c >> 31)), 0);
            const auto &[part, seed] = m_seeds[c];
            int n = 0;
            if (part == 0) {
                replay_seed_start(scratch->replay, m_boot_seed, seed.index);
                n = m_ps.rebuild(scratch->replay, scratch->ws, seed.s, seed.t);
            } else if (m_easy) {
                n = m_easy->rebuild(scratch->replay, scratch->ws, seed);
            }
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
    std::vector<std::pair<uint32_t, PathSeed>> m_seeds;
    const EasyStreams *m_easy;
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
    const bool boot_found = boot.mean_luminance > 0 && !boot.candidates.empty();
    log_info("mlt: bootstrap b = {:.6g} from {} samples ({} candidate paths)",
             boot.mean_luminance, boot.samples, boot.candidates.size());
    if (hard)
        log_info("mlt: chainPaths specular: the easy paths hold {:.3g} of the sample luminance",
                 boot.excluded_luminance /
                     std::max(1e-300, boot.excluded_luminance + boot.mean_luminance));

    const double area = ps.crop_area();
    const uint64_t spp = opts.spp ? opts.spp : opts.time_limit > 0 ? 0 : sensor.sampler().sample_count();
    const uint64_t total = uint64_t(double(spp) * area);
    uint64_t chains = m_settings.work_units > 0 ? uint64_t(m_settings.work_units)
                      : total > 0        ? std::clamp<uint64_t>(total / 1024, 16, 1024)
                                         : 128;
    if (total > 0) chains = std::min(chains, total);
    ChainScratchPool pool(scene, ps, names, ms);
    // The time budget covers the direct pass and the bootstrap too.
    auto time_left = [&](double share) {
        RenderOptions o = opts;
        if (o.time_limit > 0)
            o.time_limit = std::max(1e-3, (o.time_limit - seconds_since(t0)) * share);
        return o;
    };

    // The chains' start paths: `chains` draws in proportion to luminance from the bootstrap's
    // candidates, and with chainPaths = specular also from the easy pass's hard records.
    std::vector<SeedDraws> parts(1);
    if (boot_found) {
        parts[0].total = boot.mean_luminance * double(boot.samples);
        parts[0].draws = select_seeds(boot, chains, mix_bits(boot_seed + 1));
    }
    uint64_t b_samples = boot.samples;

    // --- Easy paths (chainPaths = specular): BDPT, spp samples per pixel or a share of the time
    // Its hard records join the bootstrap's: b and the start paths come from all these samples,
    // the start paths drawn in proportion to luminance from the same records that b sums, so
    // b times the chains' share of any part of path space estimates that part without bias
    // [Veach97, Sec. 11.3.1]. If the bootstrap found no hard path, no chain runs and the pass
    // is plain BDPT over all the time.
    MarkovResult easy;
    uint64_t easy_records = 0, easy_hard = 0;
    std::unique_ptr<EasyStreams> easy_streams;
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
        easy_streams = std::make_unique<EasyStreams>(scene, ps, boot_found ? hard.get() : nullptr,
                                                     pool, streams, chains, opts.seed);
        easy = run_markov_chains(scene, time_left(boot_found ? m_settings.easy_time_fraction : 1),
                                 ew, *easy_streams);
        easy_records = uint64_t(dist::sum(easy_streams->easy_records()));
        easy_hard = uint64_t(dist::sum(easy_streams->hard_records()));
        for (SeedDraws &d : easy_streams->hard_draws()) parts.push_back(std::move(d));
        b_samples += easy.steps;
        log_info("mlt: {} easy samples, {} easy records, {} hard records", easy.steps,
                 easy_records, easy_hard);
    }
    Image easy_image;
    if (easy.steps > 0) easy_image = easy.image(area / double(easy.steps));
    double hard_sum = 0;
    for (const SeedDraws &d : parts) hard_sum += d.total;
    const double b = boot_found && b_samples > 0 ? hard_sum / double(b_samples) : 0;
    if (hard && boot_found) log_info("mlt: chains' b = {:.6g} from {} samples", b, b_samples);

    // --- Chains ----------------------------------------------------------------------------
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
    uint64_t failed = 0, stuck = 0, outside = 0, easy_starts = 0;
    MarkovStats stats(names);
    if (b > 0 && !easy.cancelled) {
        auto starts = merge_seed_draws(parts, chains, mix_bits(boot_seed + 2));
        for (const auto &st : starts) easy_starts += st.first != 0;
        MLTChains impl(scene, ps, pool, std::move(starts), boot_seed,
                       mix_bits(opts.seed ^ 0x63686169ULL), hard.get(), easy_streams.get());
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
        result.stats.emplace_back("mlt.bootstrap_normalisation", boot.mean_luminance);
        result.stats.emplace_back("mlt.easy_hard_records", double(easy_hard));
        result.stats.emplace_back("mlt.easy_start_paths", double(easy_starts));
    }
    return result;
}

} // namespace speculum
