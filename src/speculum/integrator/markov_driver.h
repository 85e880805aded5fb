#pragma once
// The Markov chain driver shared by pssmlt, mlt and erpt: many independent chains run in
// parallel, reproducibly, within a time budget, with cancellation, progress and splatting.
//
// Structure. Chains 0..N-1 are grouped into a fixed number of work units (consecutive chains;
// the count depends on the chain count and the film size only, never on threads). Work proceeds
// in rounds: in each round every unit runs all its chains, in order, for `round_steps` steps
// each (MarkovChains::advance), splatting into the unit's own double buffer (ChainSplatter);
// after the last round every chain is finished (MarkovChains::finish, e.g. the last pending
// splat of its current state) and the unit buffers are summed in unit order. So for a fixed seed
// the image is the same bit for bit for ANY thread count. With a time limit, a new round starts
// only while the budget lasts (rounds are short then), so every chain has done the same number
// of steps; cancellation stops between chains. The result reports the steps actually done, for
// the caller's scale (e.g. b * pixels / steps).
//
// Also: render_direct (Mitsuba's directSamples: paths of <= 2 edges rendered by the path
// tracer) and MarkovStats (health counters printed after the render).
//
// Distributed renders (core/distributed.h): work unit u runs on rank u mod N and the unit sums,
// step and invalid counts are summed over the ranks at the end, so every rank returns the
// result of all chains (with a fixed number of steps: the chains of one process, whatever N).
// bootstrap_over_ranks spreads the bootstrap over the ranks: each draws its share of the
// samples from its own stream; the luminance sums give b from all the samples, the candidates
// are gathered in rank order (every rank then selects the same seeds) and replay_seed_start
// replays a candidate from its rank's stream. One rank: exactly the single-process bootstrap.

#include "speculum/core/spectrum.h"
#include "speculum/core/vector.h"
#include "speculum/image/image.h"
#include "speculum/integrator/integrator.h"
#include "speculum/pathspace/path_sampler.h"

#include <cstdint>
#include <functional>
#include <string>
#include <utility>
#include <vector>

namespace speculum {

class Film;
class ReconstructionFilter;
class Sampler;
class Scene;

/// Splats of the chains of one work unit, through the film's reconstruction filter
/// (normalised to unit integral, as splat_driver's light image) into a double buffer over the
/// film's crop window. Not thread-safe (one unit = one thread at a time).
class ChainSplatter {
public:
    explicit ChainSplatter(const Film &film);
    /// Adds `v` at film position `film_pos` (full-film pixel coordinates); drops and counts
    /// NaN / infinite / negative values.
    void splat(const Vec2 &film_pos, const Spectrum &v);
    uint64_t invalid() const { return m_invalid; }
    /// r, g, b per crop pixel, row-major.
    const std::vector<double> &data() const { return m_data; }
    std::vector<double> &data() { return m_data; }
    void clear();

private:
    const ReconstructionFilter *m_filter;
    Vec2i m_off, m_size;
    std::vector<double> m_data;
    double m_norm = 1;
    uint64_t m_invalid = 0;
};

struct MarkovResult;

/// How much work: `chains` chains of `steps_per_chain` steps (0 with a time limit: until the
/// budget ends).
struct MarkovWork {
    uint64_t chains = 0;
    uint64_t steps_per_chain = 0;
    /// Steps per chain and round; 0 = all at once without a time limit, else a default that
    /// keeps rounds short (a few thousand steps).
    uint64_t round_steps = 0;
    /// The image of a partial result (sums and steps so far, this process's chains only), for
    /// RenderOptions::on_partial; empty: no partial images.
    std::function<Image(const MarkovResult &)> develop;
};

/// The chains a driver runs. advance() is called for a chain from one thread at a time, rounds
/// in order; chains of different units run concurrently, so per-chain state must live in the
/// implementation (indexed by chain) and shared state must be read-only.
class MarkovChains {
public:
    virtual ~MarkovChains() = default;
    /// Advances chain `chain` by `steps` steps (the first call for a chain also initialises it,
    /// e.g. from its seed), splatting into `out`.
    virtual void advance(uint64_t chain, uint64_t steps, ChainSplatter &out) = 0;
    /// Called once per chain after its last round: splat what it still holds (e.g. the
    /// accumulated weight of its current state) and release its memory.
    virtual void finish(uint64_t chain, ChainSplatter &out) {}
};

struct MarkovResult {
    /// Summed splats, r, g, b per crop pixel, row-major (un-normalised).
    std::vector<double> sums;
    Vec2i size;
    /// The film filter's splat_edge_gain over the crop window's columns and rows (sensor/
    /// rfilter.h), applied by image(); empty: 1.
    std::vector<double> gain_x, gain_y;
    /// Steps done over all chains, and per chain.
    uint64_t steps = 0;
    uint64_t steps_per_chain = 0;
    uint64_t invalid = 0;
    bool cancelled = false;
    bool time_limited = false;
    double seconds = 0;

    /// The image sums * scale * edge gains (crop size).
    Image image(double scale) const;
    /// Mean luminance of the sums over the crop pixels.
    double mean_luminance() const;
};

/// Runs the chains (see the file comment); threads, cancellation, time limit and progress come
/// from `opts`.
MarkovResult run_markov_chains(const Scene &scene, const RenderOptions &opts,
                               const MarkovWork &work, MarkovChains &chains);

/// The bootstrap pass over the ranks (see the file comment): bootstrap(ps, count, seed,
/// per_strategy, threads, keep) with one rank.
Bootstrap bootstrap_over_ranks(const BidirPathSampler &ps, uint64_t count, uint64_t seed,
                               bool per_strategy, int threads, const RecordFilter &keep = {});
/// The same for any bootstrap: `local(n, seed)` draws n samples from the stream of `seed`.
Bootstrap bootstrap_over_ranks(uint64_t count, uint64_t seed,
                               const std::function<Bootstrap(uint64_t, uint64_t)> &local);
/// seed_sampler_start for a candidate of bootstrap_over_ranks (its index carries its rank).
void replay_seed_start(Sampler &sampler, uint64_t seed, uint64_t index);

/// Mitsuba's directSamples: the paths of <= 2 edges (emitters seen directly and direct
/// illumination) rendered by the path tracer (maxDepth 2) at `spp` samples per pixel, with
/// `opts`' seed (salted), threads and cancellation (no progress bar).
/// With a time budget in `opts` and `time_fraction` > 0 (directTimeFraction) the pass renders
/// instead as many samples as time_fraction x the budget allows (its first pass of up to 4 spp
/// always completes): a fixed 16 spp would leave the direct part, e.g. an emitter's reflection
/// in glass (E S L, found by BSDF sampling only), at a fixed error however long the render.
/// `spp_out`, if given, receives the samples per pixel rendered.
/// With `sms` (the chains' seeds use specular manifold sampling), no media and something for SMS
/// to solve (an SMS-specular shape and an area emitter), the pass is BDPT at maxDepth 2 with
/// SMS, whose sensor end finds L S E (an emitter seen in a mirror, glass or water) by a
/// manifold solve from the lens instead of by chance (pathspace/sms.h). Measured on
/// water-caustic (256x256, 10 s, 2 threads, against a 150-s BDPT+SMS depth-2 render): path
/// tracing 459 spp, relMSE 3.9e-4 (7.7e-5 without the 50 pixels around the light and its
/// mirror image); BDPT 152 spp, 2.9e-4 (9.1e-5); BDPT+SMS 83 spp, 1.0e-4 (4.2e-5).
struct DirectSms {
    bool enabled = false;
    int max_trials = 1000;
    Float probability = 1;
    /// smsHitRatio: the light images camera rays cover well stay with them (sms_light_end_takes).
    Float hit_ratio = DefaultSmsHitRatio;
};
///
/// With `chains` enabled and no media, the pass also renders the specular chains: the paths of
/// 3 edges or more whose every interior vertex is specular (E S+ L: emitters seen in and
/// through mirrors and glass, specular_chain_path in pathspace/path.h), which the seed sampler
/// and the mutators then leave out (PathSamplerSettings / MutatorSettings::exclude_chains).
/// Only s = 0 samples them (no edge joins two connectible vertices), so the pass traces camera
/// rays through specular vertices alone, a few rays per sample. A pilot of `pilot_spp` samples
/// per pixel finds the pixels where chains reach an emitter; those and their neighbours get
/// most of the samples (the others one per step each, so every film position keeps a positive
/// density and the pass stays unbiased; SpecularChainPass). The pass gets `time_share` of the
/// direct pass's time (or `spp` steps per pixel). When the pilot finds none the pass is not
/// rendered and `chains_spp_out` is 0: the caller then leaves the chains to the seeds
/// (PathMCMCSettings::direct_chains false). The choice depends on the pilot alone, so either
/// way the render is unbiased. With `short_out` the paths of <= 2 edges go there and the result
/// holds the chains alone (zero without them): erpt weights the former against its seeds'
/// estimate of the same paths. With `specular_out` too, and when the pass uses SMS (a BDPT
/// pass), the part of `short_out` that the paths L S E hold (a light seen through one Dirac
/// vertex; BDPTSettings::specular_direct_layer) also goes there, which erpt keeps at weight 1
/// (its seeds skip those paths and SMS's sensor end); otherwise it is left empty.
struct DirectChains {
    bool enabled = false;
    int max_depth = -1;
    int rr_depth = 5;
    double time_share = 0.25;
    int pilot_spp = 1;
};
Image render_direct(const Scene &scene, int spp, const RenderOptions &opts,
                    double time_fraction = 0, double *spp_out = nullptr,
                    const DirectSms &sms = {}, const DirectChains &chains = {},
                    double *chains_spp_out = nullptr, Image *short_out = nullptr,
                    Image *specular_out = nullptr);

/// Adds `b` times `scale` to `a` pixel by pixel (same size).
void add_image(Image &a, const Image &b, Float scale = 1);

/// Counters of one mutation (or step) kind.
struct MutationCounters {
    uint64_t proposed = 0;
    uint64_t accepted = 0;
    /// Proposals that produced no valid path (rejected before the acceptance test).
    uint64_t invalid = 0;
    double acceptance() const { return proposed ? double(accepted) / double(proposed) : 0; }
};

/// Health counters of a Markov chain render: chains started and, per named mutation kind
/// (e.g. "large", "small" for pssmlt; "bidirectional", "lens", "caustic", "multichain",
/// "manifold" for mlt), proposals, acceptances and invalid proposals. Each chain (or unit)
/// keeps its own and they are merged after the render.
struct MarkovStats {
    uint64_t chains = 0;
    std::vector<std::pair<std::string, MutationCounters>> kinds;

    MarkovStats() = default;
    explicit MarkovStats(const std::vector<std::string> &names);
    /// The counters of `name` (added if missing; prefer keeping the index of a fixed list).
    MutationCounters &kind(const std::string &name);
    MutationCounters &operator[](size_t i) { return kinds[i].second; }
    void merge(const MarkovStats &o);
    /// Prints the counters (log_info), one line per kind, prefixed by `integrator`. In
    /// distributed renders it first sums the counters over the ranks (every rank calls it).
    void log(const std::string &integrator);
    /// Appends "<prefix>.chains", "<prefix>.<kind>.proposed/.accepted/.acceptance/.invalid" to
    /// the result's stats.
    void append_to(RenderResult &r, const std::string &prefix) const;
};

} // namespace speculum
