#pragma once
// Mitsuba's `erpt`: energy redistribution path tracing [Cline, Talbot, Egbert 2005], seeded by
// the bidirectional path sampler as Mitsuba does (not by a unidirectional path tracer), without
// the biased post-filters.
//
// Every seed sample is one BDPT sample, its film position stratified by pixel (passes over the
// crop window's pixels in pseudo-random order, stratified_film_position: each position uniform
// over the window, one seed per pixel per pass); each of its MIS-weighted (s, t) records of
// luminance w starts floor(xi + n) Markov chains of `chainLength` steps,
// n = numChains * w / (L * spp) (capped at maxChains, default 1000), L the mean sample luminance
// from `luminanceSamples` samples. Every step deposits e = w / (n * chainLength) with the
// capped n, coloured by the current path's f / lum(f), with expected-value splitting between
// the current and the proposed path; a seed thus deposits w in expectation, and because every
// mutation leaves lum(f) invariant and the records' MIS weights sum to one over strategies, the
// image is unbiased for any chain length [Cline05, Sec. 4]. Paths of <= 2 edges are rendered separately
// (directSamples), as in mlt.
//
// chainPaths = "specular" splits path space (path_split.h): seed records of easy paths are
// splatted as plain BDPT, only records of hard paths start chains, and those chains' target is
// f restricted to the hard paths (a proposal of an easy path is rejected). The chain counts and
// deposits above are unchanged (n from the luminance L of all records), so the hard part is
// unbiased as before and the easy part is BDPT's estimate of it.
//
// With the split, a direct pass and no media, the seeds estimate the paths of <= 2 edges too
// (directSeeds): those records are splatted with weight 1 - alpha and the direct pass's image
// of them gets alpha = n_pass / (n_pass + n_seeds) (samples per pixel; under a time budget
// n_seeds is expected from the bootstrap's sampling rate). A fixed alpha keeps both unbiased.
// The paths L S E (a light seen through one Dirac vertex) are the pass's alone when it uses
// SMS: its image of them (BDPTSettings::specular_direct_layer) keeps weight 1, and the seeds
// skip them and SMS's sensor end (PathSamplerSettings::exclude_specular_direct); a class of
// paths fixed by the path, so the partition stays unbiased. The bootstrap's L and the mutators
// still leave the paths of <= 2 edges out, so the chains are unchanged.
// On light_behind_glass_scene the direct pass had 85 spp in 30 s against bdpt's 527, and the
// walls' error was 4-5 times bdpt's; with directSeeds erpt's error falls by 13-15 % there. The
// seeds' own connections of those paths cost them 3-11 % of their count, so on the unseen
// scenes it is even (glass-of-water, caustic-through-glass) or 15-20 % worse (glossy-chain,
// whose direct pass is the cheap path tracer): opt-in (bench/README.md, "The seeds estimate
// the direct part too").
//
// The seed samples are spp (sampleCount, or --spp) per pixel; with --time they continue until the
// budget ends. For a fixed seed the image is the same for any thread count.

#include "speculum/integrator/integrator.h"
#include "speculum/integrator/path_mcmc.h"

#include <string>

namespace speculum {

class Properties;

/// With a time budget (and no sample count) the chain count per seed is that of a render of
/// this many samples per pixel (erpt.cpp).
constexpr int TimedChainSpp = 16;

struct ERPTSettings {
    /// Path length, direct illumination, luminanceSamples, mutation switches (defaults:
    /// luminanceSamples 15000, bidirectional mutation off, as Mitsuba).
    PathMCMCSettings common;
    /// Average number of chains started per pixel (per TimedChainSpp seed samples per pixel
    /// with a time budget), a cap per seed record (0 = none; unbiased, see above), steps per
    /// chain.
    Float num_chains = 1;
    /// glossyChains: the factor on the chain count of seed records of paths that are hard by
    /// the glossy rule alone (path_split.h; chainPaths specular with the manifold perturbation).
    Float glossy_chains = 0.2;
    int64_t max_chains = 1000;
    int64_t chain_length = 100;
    /// chainPaths: "all" (the default without the manifold perturbation, Mitsuba's erpt) or
    /// "specular" (the default with it, also for mept).
    ChainPaths chain_paths = ChainPaths::All;
    /// directSeeds: with chainPaths specular, a direct pass and no media, the seeds estimate
    /// the paths of <= 2 edges too (easy: splatted, never chains), combined with the direct
    /// pass's estimate by weights from the two sample counts (erpt.cpp). Off by default: it
    /// helps scenes lit mostly directly and costs the seeds' SMS sensor end (bench/README.md).
    bool direct_seeds = false;

    /// `mept`: the paper's MEPT configuration as defaults (manifold perturbation on; lens,
    /// caustic and multi-chain perturbations off) [Jakob12, Sec. 5; MANIFOLD.md Sec. 1.9].
    /// With the manifold perturbation on (mept, or manifoldPerturbation=true), `sms` defaults
    /// to true and `smsMaxDepth` to 6 (seeds with specular manifold sampling, pathspace/sms.h).
    static ERPTSettings from_properties(const Properties &props, bool mept = false);
};

class ERPTIntegrator final : public Integrator {
public:
    explicit ERPTIntegrator(const ERPTSettings &s) : m_settings(s) {}
    RenderResult render(const Scene &scene, const RenderOptions &opts) override;
    std::string to_string() const override;
    const ERPTSettings &settings() const { return m_settings; }

private:
    ERPTSettings m_settings;
};

} // namespace speculum
