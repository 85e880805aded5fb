#pragma once
// What the path-space Markov chain integrators (mlt, erpt) share: their common Mitsuba 0.6
// parameters (path length, direct illumination, normalisation samples, the mutation switches),
// and the merging of their chains' counters.

#include "speculum/core/vector.h"
#include "speculum/integrator/markov_driver.h"
#include "speculum/mutation/mutation.h"
#include "speculum/pathspace/path_sampler.h"

#include <chrono>
#include <cstdint>
#include <string>
#include <vector>

namespace speculum {

class MutationChain;
class Properties;

/// Which paths the Markov chains of mlt and erpt explore (`chainPaths`, path_split.h).
enum class ChainPaths {
    All,      ///< "all": all of path space (Mitsuba).
    Specular, ///< "specular": hard paths only; easy ones are plain BDPT (path_split.h).
};

/// Reads `chainPaths` ("all" or "specular"; the default `specular` with the manifold
/// perturbation, `all`, Mitsuba's behaviour, without); raises SceneError on other values.
ChainPaths chain_paths_from(const Properties &props, bool manifold_perturbation);
/// "all" or "specular".
const char *chain_paths_name(ChainPaths p);

struct PathMCMCSettings {
    /// Longest path in edges (-1 = unbounded); roulette depth of the seed sampler.
    int max_depth = -1;
    int rr_depth = 5;
    /// Direct illumination samples per pixel, rendered by the path tracer (-1: the chains
    /// render direct illumination too).
    int direct_samples = 16;
    /// With a time budget, the direct pass's share of it (`directTimeFraction`, 0 = exactly
    /// directSamples spp, as Mitsuba; render_direct).
    double direct_time_fraction = 0.1;
    /// `directSpecularChains`: with the direct pass, it also renders the specular chains (paths
    /// whose every interior vertex is specular, E S+ L; DirectChains in markov_driver.h), and the
    /// chains leave them out. No Mitsuba 0.6 counterpart (its direct pass stops at 2 edges).
    bool direct_chains = true;
    int64_t luminance_samples = 100000;
    bool bidirectional_mutation = true;
    bool lens_perturbation = true;
    bool caustic_perturbation = true;
    bool multi_chain_perturbation = true;
    /// The medium-vertex distance perturbation (mutation/distance.h; no Mitsuba 0.6 counterpart,
    /// `distancePerturbation`). Never suitable in scenes without media.
    bool distance_perturbation = true;
    /// The manifold perturbation [Jakob12] and its jump size (Mitsuba's lambda / probFactor).
    bool manifold_perturbation = false;
    Float lambda = 50;
    /// theta_diff of the manifold perturbation's P_ns, degrees (`avgAngleChangeSurface`). 0:
    /// learned, as Mitsuba, but in a pilot run before the chains start (learn_avg_angle_change,
    /// mutation/manifold.h), so the render's kernel stays fixed.
    Float avg_angle_change_surface = 0;
    /// The same for medium vertices (`avgAngleChangeMedium`, degrees, 0: learned) and whether
    /// anisotropic medium vertices may be treated as specular (`enableSpecularMedia`).
    Float avg_angle_change_medium = 0;
    bool specular_media = true;
    /// Seed paths from the bidirectional sampler with its specular-manifold-sampling strategy
    /// (`sms`, pathspace/sms.h) and the cap of its Bernoulli trials (`smsMaxTrials`).
    bool sms = false;
    int sms_max_trials = 1000;
    /// `smsProbability`: SMS at a camera vertex with this probability (weight 1 / q).
    Float sms_probability = 1;
    /// `smsMaxDepth`: the longest path (edges) SMS seeds (-1: unbounded).
    int sms_max_depth = -1;
    /// `smsInterior`: with sms, the interior strategy too (SmsSettings::interior).
    bool sms_interior = true;
    /// `smsMaxSpecular`: the most specular vertices of SMS's light-end chains.
    int sms_max_specular = 2;
    /// SmsSettings::hit_ratio (`smsHitRatio`).
    Float sms_hit_ratio = DefaultSmsHitRatio;

    /// The mutator names in the order the chains pick from.
    std::vector<std::string> mutator_names() const;
    /// Whether paths of <= 2 edges are left to the direct pass (directSamples >= 0).
    bool separate_direct() const { return direct_samples >= 0; }
    /// The seed path sampler's and the mutators' settings (path length, direct paths).
    PathSamplerSettings sampler_settings() const;
    /// The direct pass's SMS: on when the seeds use it (render_direct).
    DirectSms direct_sms() const { return {sms, sms_max_trials, sms_probability, sms_hit_ratio}; }
    /// The direct pass's specular chains (direct_chains).
    DirectChains direct_specular_chains() const {
        DirectChains c;
        c.enabled = direct_chains && separate_direct();
        c.max_depth = max_depth;
        c.rr_depth = rr_depth;
        return c;
    }
    MutatorSettings mutator_settings() const;
    /// "a, b, c" of mutator_names().
    std::string mutator_list() const;
    /// Reads the shared parameters; `defaults` carries the integrator's own defaults (mlt and
    /// erpt differ in luminanceSamples and bidirectionalMutation). Raises SceneError on bad
    /// values, naming the parameter.
    static PathMCMCSettings from_properties(const Properties &props,
                                            const PathMCMCSettings &defaults);
};

/// Adds one chain's counters (per mutator index, in `stats`' order) to `stats`; counts the
/// chain if `count_chain`. Returns its steps on paths no mutation applies to.
uint64_t add_chain_counters(const MutationChain &chain, MarkovStats &stats, bool count_chain);

class ChainScratchPool;

/// Merges the manifold perturbation's counters over the pool's mutator sets (nothing if no set
/// holds one), logs them and appends to the result's stats [Jakob12; Mitsuba's "Manifold
/// perturbation" and "Specular manifold" statistics]:
///   <prefix>.manifold.walks               proposals that needed a walk b -> c,
///   <prefix>.manifold.walk_success        fraction of those whose forward walk converged,
///   <prefix>.manifold.walk_iterations     mean iterations per walk (forward and back walks),
///   <prefix>.manifold.walk_max_iterations walks (both directions) that hit the iteration cap,
///   <prefix>.manifold.walk_stalled        walks that gave up earlier, their step size halved
///                                         below the perturbation's minimum 0.05,
///   <prefix>.manifold.walk_non_manifold   walks that met a singular block,
///   <prefix>.manifold.non_reversible      fraction of converged forward walks whose walk back
///                                         did not return to the source chain,
///   <prefix>.manifold.propagate_failed, .reconnect_failed, .no_record, .generated (counts),
///   <prefix>.manifold.generation_rate     generated / proposals.
/// (The acceptance is <prefix>.manifold.acceptance from MarkovStats::append_to.)
void add_manifold_stats(ChainScratchPool &pool, RenderResult &result, const std::string &prefix);

/// mutator_settings() of `cfg` with theta_diff learned by the pilot when the manifold
/// perturbation is on and avgAngleChangeSurface or avgAngleChangeMedium is 0 (seed samples:
/// luminanceSamples, at most 20000; at most 10000 proposals per angle; random numbers from
/// mix_bits(seed ^ "theta"), used by nothing else; the surface angle is not learned without
/// glossy BSDFs, the medium one not without anisotropic media or with enableSpecularMedia
/// off); logs them and adds <prefix>.manifold.avg_angle_change_surface / _medium (degrees
/// used) and, for an angle given as 0, <prefix>.manifold.pilot_proposals /
/// pilot_medium_proposals to the result.
MutatorSettings pilot_mutator_settings(const Scene &scene, const BidirPathSampler &ps,
                                       const PathMCMCSettings &cfg, uint64_t seed,
                                       RenderResult &result, const std::string &prefix);

/// Seconds of wall time since `t0`.
inline double seconds_since(std::chrono::steady_clock::time_point t0) {
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

} // namespace speculum
