#include "speculum/integrator/path_mcmc.h"
#include "speculum/core/properties.h"
#include "speculum/mutation/chain.h"

namespace speculum {

std::vector<std::string> PathMCMCSettings::mutator_names() const {
    std::vector<std::string> r;
    if (bidirectional_mutation) r.emplace_back("bidirectional");
    if (lens_perturbation) r.emplace_back("lens");
    if (caustic_perturbation) r.emplace_back("caustic");
    if (multi_chain_perturbation) r.emplace_back("multichain");
    if (manifold_perturbation) r.emplace_back("manifold");
    return r;
}

PathSamplerSettings PathMCMCSettings::sampler_settings() const {
    PathSamplerSettings p;
    p.max_depth = max_depth;
    p.rr_depth = rr_depth;
    p.exclude_direct = separate_direct();
    return p;
}

MutatorSettings PathMCMCSettings::mutator_settings() const {
    MutatorSettings m;
    m.max_depth = max_depth;
    m.exclude_direct = separate_direct();
    m.lambda = lambda;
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
    s.luminance_samples = props.get_int("luminanceSamples", d.luminance_samples);
    s.bidirectional_mutation = props.get_bool("bidirectionalMutation", d.bidirectional_mutation);
    s.lens_perturbation = props.get_bool("lensPerturbation", d.lens_perturbation);
    s.caustic_perturbation = props.get_bool("causticPerturbation", d.caustic_perturbation);
    s.multi_chain_perturbation =
        props.get_bool("multiChainPerturbation", d.multi_chain_perturbation);
    s.manifold_perturbation = props.get_bool("manifoldPerturbation", d.manifold_perturbation);
    const char *lambda_name = props.has("probFactor") ? "probFactor" : "lambda";
    s.lambda = props.get_float(lambda_name, d.lambda);

    if (s.max_depth < -1 || s.max_depth == 0) props.raise("maxDepth", "must be -1 or positive");
    if (s.rr_depth <= 0) props.raise("rrDepth", "must be positive");
    if (s.direct_samples < -1) props.raise("directSamples", "must be -1 or >= 0");
    if (s.luminance_samples <= 0) props.raise("luminanceSamples", "must be positive");
    if (!(s.lambda > 0)) props.raise(lambda_name, "must be positive");
    if (s.mutator_names().empty())
        props.raise(props.has("lensPerturbation") ? "lensPerturbation" : "bidirectionalMutation",
                    "at least one mutation must be enabled");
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

} // namespace speculum
