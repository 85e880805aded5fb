#pragma once
// Mitsuba's `mlt`: path-space Metropolis light transport [Veach & Guibas 1997; Veach97, Ch. 11].
//
// 1. Paths of <= 2 edges are rendered separately by the path tracer at `directSamples` samples
//    per pixel (Mitsuba's default; -1 leaves them to the chains).
// 2. A bootstrap pass of `luminanceSamples` BDPT samples estimates the normalisation
//    b = E[sum of the sample's strategy luminances] and provides the candidate start paths, one
//    per MIS-weighted (s, t) record; the chains' start paths are resampled from them in
//    proportion to luminance, so the chains start in the stationary distribution (no start-up
//    bias) [Veach97, Sec. 11.3.1].
// 3. Each chain runs the Metropolis-Hastings step of mutation/chain.h with the enabled
//    mutators (bidirectional, lens, caustic, multi-chain) and expected-value splatting of the
//    colour f / lum(f); the image is b * A_crop / (steps) times the splats.
// chainPaths = "specular" (the default with the manifold perturbation, MEMLT) splits path
// space as erpt's does (integrator/path_split.h): the chains' target is f restricted to the
// hard paths (a proposal of an easy path is rejected), and the easy paths are rendered by a
// BDPT pass of their own, which splats each sample's records of easy paths as they are (their
// MIS weights sum to one over each path's strategies): I = I_easy + I_hard, both unbiased. The
// pass's hard records join the bootstrap's hard records: b sums them all, and the start paths
// are drawn in proportion to luminance from them all (weighted reservoirs, SeedReservoir), so
// the start-up resampling stays coupled to b. Without a time budget the pass
// takes spp samples per pixel; with one, easyTimeFraction (default 1/3) of the time left after
// the direct pass and the bootstrap. If the bootstrap finds no hard path, no chain runs and the
// pass is plain BDPT (every record splatted) over all the time. Mitsuba's
// mlt has no split: on the unseen bench scenes its chains carried the easy paths too, where
// MEMLT read 2-9 times mept's error (bench/README.md, "MEMLT's split").
// The number of mutations is sampleCount (or --spp) per pixel, Mitsuba's convention; with
// --time the chains run until the budget ends. The image is the same for a fixed seed for any
// thread count (markov_driver.h).

#include "speculum/integrator/integrator.h"
#include "speculum/integrator/path_mcmc.h"

#include <string>

namespace speculum {

class Properties;

struct MLTSettings {
    /// Path length, direct illumination, luminanceSamples, mutation switches (defaults:
    /// luminanceSamples 100000, bidirectional mutation on).
    PathMCMCSettings common;
    /// Chains (Mitsuba's workUnits); 0 = automatic (from the film size, never the threads).
    int64_t work_units = 0;
    /// chainPaths: "all" (the default without the manifold perturbation, Mitsuba's mlt) or
    /// "specular" (the default with it, MEMLT): see the file comment.
    ChainPaths chain_paths = ChainPaths::All;
    /// easyTimeFraction: with chainPaths specular and a time budget, the easy paths' pass's
    /// share of the time the direct pass and the bootstrap leave.
    double easy_time_fraction = 1.0 / 3.0;

    static MLTSettings from_properties(const Properties &props);
};

class MLTIntegrator final : public Integrator {
public:
    explicit MLTIntegrator(const MLTSettings &s) : m_settings(s) {}
    RenderResult render(const Scene &scene, const RenderOptions &opts) override;
    std::string to_string() const override;
    const MLTSettings &settings() const { return m_settings; }

private:
    MLTSettings m_settings;
};

} // namespace speculum
