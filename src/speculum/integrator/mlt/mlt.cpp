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
#include <chrono>

namespace speculum {

std::vector<std::string> MLTSettings::mutator_names() const {
    std::vector<std::string> r;
    if (bidirectional_mutation) r.emplace_back("bidirectional");
    if (lens_perturbation) r.emplace_back("lens");
    if (caustic_perturbation) r.emplace_back("caustic");
    if (multi_chain_perturbation) r.emplace_back("multichain");
    return r;
}

MLTSettings MLTSettings::from_properties(const Properties &props) {
    MLTSettings s;
    s.max_depth = int(props.get_int("maxDepth", -1));
    s.rr_depth = int(props.get_int("rrDepth", 5));
    s.direct_samples = int(props.get_int("directSamples", 16));
    s.luminance_samples = props.get_int("luminanceSamples", 100000);
    s.bidirectional_mutation = props.get_bool("bidirectionalMutation", true);
    s.lens_perturbation = props.get_bool("lensPerturbation", true);
    s.caustic_perturbation = props.get_bool("causticPerturbation", true);
    s.multi_chain_perturbation = props.get_bool("multiChainPerturbation", true);
    s.manifold_perturbation = props.get_bool("manifoldPerturbation", false);
    s.lambda = props.has("probFactor") ? props.get_float("probFactor")
                                       : props.get_float("lambda", 50);
    s.work_units = props.get_int("workUnits", 0);
    // Accepted for compatibility; Mitsuba's equal-time runs use it, ours use --time.
    if (const Float t = props.get_float("timeout", 0); t != 0)
        log_warn("{}: mlt ignores timeout={} (use --time)", props.location_of("timeout").str(),
                 t);
    if (props.get_bool("twoStage", false))
        props.raise("twoStage", "two-stage MLT is not implemented (use twoStage=false)");
    props.get_int("firstStageSizeReduction", 16);

    if (s.max_depth < -1 || s.max_depth == 0) props.raise("maxDepth", "must be -1 or positive");
    if (s.rr_depth <= 0) props.raise("rrDepth", "must be positive");
    if (s.direct_samples < -1) props.raise("directSamples", "must be -1 or >= 0");
    if (s.luminance_samples <= 0) props.raise("luminanceSamples", "must be positive");
    if (s.work_units < 0) props.raise("workUnits", "must be >= 0");
    if (!(s.lambda > 0)) props.raise(props.has("probFactor") ? "probFactor" : "lambda",
                                     "must be positive");
    if (s.manifold_perturbation)
        props.raise("manifoldPerturbation",
                    "the manifold perturbation is not implemented yet (issue 6)");
    if (s.mutator_names().empty())
        props.raise("bidirectionalMutation", "at least one mutation must be enabled");
    return s;
}

std::string MLTIntegrator::to_string() const {
    std::string m;
    for (const std::string &n : m_settings.mutator_names()) m += (m.empty() ? "" : ", ") + n;
    return fmt::format("mlt (maxDepth {}, directSamples {}, luminanceSamples {}, mutations: {})",
                       m_settings.max_depth, m_settings.direct_samples,
                       m_settings.luminance_samples, m);
}

namespace {

double seconds_since(std::chrono::steady_clock::time_point t0) {
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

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
            seed_sampler_start(scratch->replay, m_boot_seed, seed.index);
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
            ++s.chains;
            *failed += st.failed;
            *stuck += st.chain.stuck_steps();
            const auto &cs = st.chain.counters();
            for (size_t i = 0; i < cs.size() && i < names.size(); ++i) {
                s[i].proposed += cs[i].proposed;
                s[i].accepted += cs[i].accepted;
                s[i].invalid += cs[i].invalid;
            }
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
    const MLTSettings &cfg = m_settings;

    // --- Direct illumination, rendered separately ----------------------------------------
    const bool separate_direct = cfg.direct_samples >= 0;
    Image direct;
    if (cfg.direct_samples > 0) direct = render_direct(scene, cfg.direct_samples, opts);

    // --- Bootstrap: normalisation and start paths ------------------------------------------
    PathSamplerSettings pss;
    pss.max_depth = cfg.max_depth;
    pss.rr_depth = cfg.rr_depth;
    pss.exclude_direct = separate_direct;
    const BidirPathSampler ps(scene, pss);
    const uint64_t boot_seed = mix_bits(opts.seed ^ 0x6d6c74ULL);
    const Bootstrap boot = bootstrap(ps, uint64_t(cfg.luminance_samples), boot_seed, true,
                                     opts.threads);
    const double b = boot.mean_luminance;
    log_info("mlt: normalisation b = {:.6g} from {} samples ({} candidate paths)", b,
             boot.samples, boot.candidates.size());

    // --- Chains ----------------------------------------------------------------------------
    const double area = ps.crop_area();
    const uint64_t spp = opts.spp ? opts.spp : opts.time_limit > 0 ? 0 : sensor.sampler().sample_count();
    const uint64_t total = uint64_t(double(spp) * area);
    uint64_t chains = cfg.work_units > 0 ? uint64_t(cfg.work_units)
                      : total > 0        ? std::clamp<uint64_t>(total / 1024, 16, 1024)
                                         : 128;
    if (total > 0) chains = std::min(chains, total);
    MarkovWork work;
    work.chains = chains;
    work.steps_per_chain = total > 0 ? (total + chains - 1) / chains : 0;

    MutatorSettings ms;
    ms.max_depth = cfg.max_depth;
    ms.exclude_direct = separate_direct;
    const std::vector<std::string> names = cfg.mutator_names();
    ChainScratchPool pool(scene, ps, names, ms);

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
    result.stats.emplace_back("mlt.normalisation", b);
    result.stats.emplace_back("mlt.stuck_steps", double(stuck));
    result.stats.emplace_back("mlt.failed_chains", double(failed));
    return result;
}

} // namespace speculum
