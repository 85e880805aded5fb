#include "speculum/integrator/mlt/mlt.h"
#include "speculum/core/log.h"
#include "speculum/core/properties.h"
#include "speculum/core/rng.h"
#include "speculum/integrator/markov_driver.h"
#include "speculum/mutation/scratch_pool.h"
#include "speculum/pathspace/path_sampler.h"
#include "speculum/sampler/sampler.h"
#include "speculum/scene/scene.h"
#include "speculum/sensor/sensor.h"

#include <fmt/format.h>

#include <algorithm>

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
    return s;
}

std::string MLTIntegrator::to_string() const {
    const PathMCMCSettings &c = m_settings.common;
    return fmt::format("mlt (maxDepth {}, directSamples {}, luminanceSamples {}, mutations: {})",
                       c.max_depth, c.direct_samples, c.luminance_samples, c.mutator_list());
}

namespace {

class MLTChains final : public MarkovChains {
public:
    MLTChains(const Scene &scene, const BidirPathSampler &ps, ChainScratchPool &pool,
              std::vector<PathSeed> seeds, uint64_t boot_seed, uint64_t chain_seed)
        : m_scene(scene), m_ps(ps), m_pool(pool), m_seeds(std::move(seeds)),
          m_boot_seed(boot_seed), m_chain_seed(chain_seed), m_states(m_seeds.size()) {}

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
    const uint64_t boot_seed = mix_bits(opts.seed ^ 0x6d6c74ULL);
    const Bootstrap boot =
        bootstrap_over_ranks(ps, uint64_t(cfg.luminance_samples), boot_seed, true, opts.threads);
    const double b = boot.mean_luminance;
    log_info("mlt: normalisation b = {:.6g} from {} samples ({} candidate paths)", b,
             boot.samples, boot.candidates.size());

    // --- Chains ----------------------------------------------------------------------------
    const double area = ps.crop_area();
    const uint64_t spp = opts.spp ? opts.spp : opts.time_limit > 0 ? 0 : sensor.sampler().sample_count();
    const uint64_t total = uint64_t(double(spp) * area);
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
            return img;
        };

    const std::vector<std::string> names = cfg.mutator_names();
    ChainScratchPool pool(scene, ps, names,
                          pilot_mutator_settings(scene, ps, cfg, opts.seed, result, "mlt"));

    MarkovResult mr;
    uint64_t failed = 0, stuck = 0;
    MarkovStats stats(names);
    if (b > 0 && !boot.candidates.empty()) {
        MLTChains impl(scene, ps, pool, select_seeds(boot, chains, mix_bits(boot_seed + 1)),
                       boot_seed, mix_bits(opts.seed ^ 0x63686169ULL));
        // The time budget covers the direct pass and the bootstrap too.
        RenderOptions o = opts;
        if (o.time_limit > 0)
            o.time_limit = std::max(1e-3, o.time_limit - seconds_since(t0));
        mr = run_markov_chains(scene, o, work, impl);
        stats = impl.stats(names, &failed, &stuck);
    }

    result.image = mr.steps > 0 ? mr.image(b * area / double(mr.steps)) : Image(size.x, size.y);
    if (cfg.direct_samples > 0) add_image(result.image, direct);
    result.samples = mr.steps;
    result.invalid_samples = mr.invalid + boot.invalid;
    result.seconds = seconds_since(t0);
    result.cancelled = mr.cancelled;
    result.time_limited = mr.time_limited;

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
    return result;
}

} // namespace speculum
