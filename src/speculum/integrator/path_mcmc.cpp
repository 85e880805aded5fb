#include "speculum/integrator/path_mcmc.h"
#include "speculum/core/log.h"
#include "speculum/core/rng.h"
#include "speculum/core/properties.h"
#include "speculum/mutation/chain.h"
#include "speculum/mutation/manifold.h"
#include "speculum/mutation/scratch_pool.h"
#include "speculum/pathspace/sms.h"

#include <fmt/format.h>

namespace speculum {

ChainPaths chain_paths_from(const Properties &props, bool manifold_perturbation) {
    const std::string paths =
        props.get_string("chainPaths", manifold_perturbation ? "specular" : "all");
    if (paths == "all") return ChainPaths::All;
    if (paths != "specular") props.raise("chainPaths", "must be \"all\" or \"specular\"");
    return ChainPaths::Specular;
}

const char *chain_paths_name(ChainPaths p) { return p == ChainPaths::All ? "all" : "specular"; }

std::vector<std::string> PathMCMCSettings::mutator_names() const {
    std::vector<std::string> r;
    if (bidirectional_mutation) r.emplace_back("bidirectional");
    if (lens_perturbation) r.emplace_back("lens");
    if (caustic_perturbation) r.emplace_back("caustic");
    if (multi_chain_perturbation) r.emplace_back("multichain");
    if (distance_perturbation) r.emplace_back("distance");
    if (manifold_perturbation) r.emplace_back("manifold");
    return r;
}

PathSamplerSettings PathMCMCSettings::sampler_settings() const {
    PathSamplerSettings p;
    p.max_depth = max_depth;
    p.rr_depth = rr_depth;
    p.exclude_direct = separate_direct();
    p.exclude_chains = direct_chains && separate_direct();
    p.sms = sms;
    p.sms_max_trials = sms_max_trials;
    p.sms_probability = sms_probability;
    p.sms_max_depth = sms_max_depth;
    p.sms_interior = sms_interior;
    p.sms_max_specular = sms_max_specular;
    p.sms_hit_ratio = sms_hit_ratio;
    return p;
}

MutatorSettings PathMCMCSettings::mutator_settings() const {
    MutatorSettings m;
    m.max_depth = max_depth;
    m.exclude_direct = separate_direct();
    m.exclude_chains = direct_chains && separate_direct();
    m.lambda = lambda;
    m.avg_angle_change_surface = avg_angle_change_surface;
    m.avg_angle_change_medium = avg_angle_change_medium;
    m.specular_media = specular_media;
    return m;
}

std::string PathMCMCSettings::mutator_list() const {
    std::string m;
    for (const std::string &n : mutator_names()) m += (m.empty() ? "" : ", ") + n;
    return m;
}

PathMCMCSettings PathMCMCSettings::from_properties(const Properties &props,
                                                   const PathMCMCSettings &d) {
    PathMCMCSettings s;
    s.max_depth = int(props.get_int("maxDepth", d.max_depth));
    s.rr_depth = int(props.get_int("rrDepth", d.rr_depth));
    s.direct_samples = int(props.get_int("directSamples", d.direct_samples));
    s.direct_time_fraction = props.get_float("directTimeFraction", Float(d.direct_time_fraction));
    s.direct_chains = props.get_bool("directSpecularChains", d.direct_chains);
    s.luminance_samples = props.get_int("luminanceSamples", d.luminance_samples);
    s.bidirectional_mutation = props.get_bool("bidirectionalMutation", d.bidirectional_mutation);
    s.lens_perturbation = props.get_bool("lensPerturbation", d.lens_perturbation);
    s.caustic_perturbation = props.get_bool("causticPerturbation", d.caustic_perturbation);
    s.multi_chain_perturbation =
        props.get_bool("multiChainPerturbation", d.multi_chain_perturbation);
    s.distance_perturbation = props.get_bool("distancePerturbation", d.distance_perturbation);
    s.manifold_perturbation = props.get_bool("manifoldPerturbation", d.manifold_perturbation);
    const char *lambda_name = props.has("probFactor") ? "probFactor" : "lambda";
    s.lambda = props.get_float(lambda_name, d.lambda);
    s.avg_angle_change_surface =
        props.get_float("avgAngleChangeSurface", d.avg_angle_change_surface);
    s.avg_angle_change_medium =
        props.get_float("avgAngleChangeMedium", d.avg_angle_change_medium);
    s.specular_media = props.get_bool("enableSpecularMedia", d.specular_media);
    s.sms = props.get_bool("sms", d.sms);
    s.sms_max_trials = int(props.get_int("smsMaxTrials", d.sms_max_trials));
    s.sms_probability = props.get_float("smsProbability", d.sms_probability);
    s.sms_max_depth = int(props.get_int("smsMaxDepth", d.sms_max_depth));
    s.sms_interior = props.get_bool("smsInterior", d.sms_interior);
    s.sms_max_specular = int(props.get_int("smsMaxSpecular", d.sms_max_specular));
    s.sms_hit_ratio = props.get_float("smsHitRatio", d.sms_hit_ratio);

    if (s.max_depth < -1 || s.max_depth == 0) props.raise("maxDepth", "must be -1 or positive");
    if (s.rr_depth <= 0) props.raise("rrDepth", "must be positive");
    if (s.direct_samples < -1) props.raise("directSamples", "must be -1 or >= 0");
    if (!(s.direct_time_fraction >= 0 && s.direct_time_fraction < 1))
        props.raise("directTimeFraction", "must be in [0, 1)");
    if (s.luminance_samples <= 0) props.raise("luminanceSamples", "must be positive");
    if (s.sms_max_trials < 1) props.raise("smsMaxTrials", "must be positive");
    if (!(s.sms_probability > 0 && s.sms_probability <= 1))
        props.raise("smsProbability", "must be in (0, 1]");
    if (s.sms_max_depth < -1) props.raise("smsMaxDepth", "must be -1 or >= 0");
    if (s.sms_max_specular < 1 || s.sms_max_specular > SmsMaxSpecular)
        props.raise("smsMaxSpecular", fmt::format("must be in [1, {}]", SmsMaxSpecular));
    if (!(s.sms_hit_ratio >= 0) || !std::isfinite(s.sms_hit_ratio))
        props.raise("smsHitRatio", "must be >= 0 (0: SMS keeps every light-end path)");
    if (!(s.lambda > 0)) props.raise(lambda_name, "must be positive");
    if (!(s.avg_angle_change_surface >= 0) || !(s.avg_angle_change_surface < 180))
        props.raise("avgAngleChangeSurface", "must be in [0, 180) degrees");
    if (!(s.avg_angle_change_medium >= 0) || !(s.avg_angle_change_medium < 180))
        props.raise("avgAngleChangeMedium", "must be in [0, 180) degrees");
    // The distance perturbation alone never changes a path without medium vertices.
    if (s.mutator_names().empty() || (s.distance_perturbation && s.mutator_names().size() == 1))
        props.raise(props.has("lensPerturbation") ? "lensPerturbation" : "bidirectionalMutation",
                    "at least one mutation besides distancePerturbation must be enabled");
    return s;
}

uint64_t add_chain_counters(const MutationChain &chain, MarkovStats &stats, bool count_chain) {
    if (count_chain) ++stats.chains;
    const auto &cs = chain.counters();
    for (size_t i = 0; i < cs.size() && i < stats.kinds.size(); ++i) {
        stats[i].proposed += cs[i].proposed;
        stats[i].accepted += cs[i].accepted;
        stats[i].invalid += cs[i].invalid;
    }
    return chain.stuck_steps();
}

void add_manifold_stats(ChainScratchPool &pool, RenderResult &result, const std::string &prefix) {
    ManifoldPerturbationStats ms;
    manifold::WalkStats ws;
    bool found = false;
    pool.for_each([&](ChainScratch &s) {
        for (const auto &m : s.set.mutators)
            if (const auto *mp = dynamic_cast<const ManifoldPerturbation *>(m.get())) {
                found = true;
                ms.merge(mp->stats());
                ws.merge(mp->walk_stats());
            }
    });
    if (!found) return;
    auto ratio = [](uint64_t a, uint64_t b) { return b ? double(a) / double(b) : 0.0; };
    const uint64_t walked = ms.walks - ms.walk_failed;
    const double success = ratio(walked, ms.walks), non_rev = ratio(ms.non_reversible, walked);
    const double gen = ratio(ms.generated, ms.proposals);
    log_info("{}: manifold perturbation: {} proposals, {:.1f}% generated; {} walks, {:.1f}% "
             "converged, {:.2f} iterations per walk, {:.2f}% non-reversible; failures: "
             "propagation {}, walk {} (cap {}, stalled {}, non-manifold {}), reconnection {}, "
             "no record {}",
             prefix, ms.proposals, 100 * gen, ms.walks, 100 * success, ws.mean_iterations(),
             100 * non_rev, ms.propagate_failed, ms.walk_failed, ws.max_iterations, ws.stalled,
             ws.non_manifold, ms.reconnect_failed, ms.no_record);
    const std::string p = prefix + ".manifold.";
    auto &st = result.stats;
    st.emplace_back(p + "walks", double(ms.walks));
    st.emplace_back(p + "walk_success", success);
    st.emplace_back(p + "walk_iterations", double(ws.mean_iterations()));
    st.emplace_back(p + "walk_max_iterations", double(ws.max_iterations));
    st.emplace_back(p + "walk_stalled", double(ws.stalled));
    st.emplace_back(p + "walk_non_manifold", double(ws.non_manifold));
    st.emplace_back(p + "non_reversible", non_rev);
    st.emplace_back(p + "propagate_failed", double(ms.propagate_failed));
    st.emplace_back(p + "reconnect_failed", double(ms.reconnect_failed));
    st.emplace_back(p + "no_record", double(ms.no_record));
    st.emplace_back(p + "generated", double(ms.generated));
    st.emplace_back(p + "generated_media", double(ms.generated_media));
    st.emplace_back(p + "depth_rejected", double(ms.depth_rejected));
    st.emplace_back(p + "generation_rate", gen);
    st.emplace_back(p + "generated_infinite_end", double(ms.generated_infinite_end));
    st.emplace_back(p + "generated_supernode_glossy", double(ms.generated_supernode_glossy));
    st.emplace_back(p + "generated_specular_media", double(ms.generated_specular_media));
}

MutatorSettings pilot_mutator_settings(const Scene &scene, const BidirPathSampler &ps,
                                       const PathMCMCSettings &cfg, uint64_t seed,
                                       RenderResult &result, const std::string &prefix) {
    MutatorSettings ms = cfg.mutator_settings();
    if (!cfg.manifold_perturbation) return ms;
    const bool learn_surface = !(ms.avg_angle_change_surface > 0);
    const bool learn_medium = !(ms.avg_angle_change_medium > 0);
    if (learn_surface || learn_medium) {
        const uint64_t samples = uint64_t(std::min<int64_t>(cfg.luminance_samples, 20000));
        const AngleChangePilot pilot =
            learn_avg_angle_change(scene, ps, ms, mix_bits(seed ^ 0x7468657461ULL), samples);
        ms.avg_angle_change_surface = pilot.degrees;
        ms.avg_angle_change_medium = pilot.medium_degrees;
        if (pilot.needed)
            log_info("{}: manifold perturbation: avgAngleChangeSurface {:.4g} degrees learned "
                     "from {} pilot proposals ({} seed samples)",
                     prefix, pilot.degrees, pilot.measured, pilot.samples);
        if (pilot.medium_needed)
            log_info("{}: manifold perturbation: avgAngleChangeMedium {:.4g} degrees learned "
                     "from {} pilot proposals ({} seed samples)",
                     prefix, pilot.medium_degrees, pilot.medium_measured, pilot.samples);
        if (learn_surface)
            result.stats.emplace_back(prefix + ".manifold.pilot_proposals",
                                      double(pilot.measured));
        if (learn_medium)
            result.stats.emplace_back(prefix + ".manifold.pilot_medium_proposals",
                                      double(pilot.medium_measured));
    }
    result.stats.emplace_back(prefix + ".manifold.avg_angle_change_surface",
                              ms.avg_angle_change_surface);
    result.stats.emplace_back(prefix + ".manifold.avg_angle_change_medium",
                              ms.avg_angle_change_medium);
    return ms;
}

} // namespace speculum
