#pragma once
// Mitsuba's `pssmlt`: primary sample space Metropolis light transport [Kelemen02] on top of the
// BDPT path sampler (or, bidirectional = false, a unidirectional path tracer built from the same
// strategies s = 0 and s = 1). The chain state is the vector of random numbers the path sampler
// consumes (three streams: camera subpath, light subpath, connections — PSSSampler); the target
// function is the luminance of the sum of one sample's MIS-weighted contributions.
//
// Pipeline: a bootstrap of luminanceSamples samples estimates b = E[luminance] and provides
// candidate seeds; chains start from seeds resampled proportionally to luminance (no start-up
// bias) by replaying their random numbers; each step proposes a large step (probability pLarge:
// all numbers fresh) or a small step (every number perturbed), accepts with
// a = min(1, I(y) / I(x)), and splats both states' normalised contributions (value / I) with
// Kelemen's weights (kelemenStyleWeights, default as Mitsuba) or Veach's expected values
// (1 - a, a). The image is scaled to mean luminance b (Mitsuba's develop()), and the direct
// component (<= 2 edges) is rendered separately at directSamples spp unless directSamples = -1.
//
// multiplexed = true (our extension; [Hachisuka14] as in pbrt-v4's MLTIntegrator): each chain
// keeps a path depth d (edges), the connection stream's first number picks one strategy s of
// the d + 1 uniformly, and the target is lum((d + 1) * w_s f / p_s). The bootstrap runs
// luminanceSamples samples per depth; seeds over all depths proportional to luminance give each
// depth chains in proportion to its b_d. Expected-value weights; maxDepth = -1 caps depths at
// MultiplexedMaxDepth edges.
//
// twoStage (Mitsuba): a first pssmlt pass (total / firstStageSizeReduction mutations) gives the
// luminance per block of firstStageSizeReduction^2 pixels; the second stage's target weights
// each record's luminance by the inverse of its block's (clamped at 1/100 of the mean), so that
// chains spend their time more uniformly over the image. The splats v / I(x) estimate the
// image for any such target. (Mitsuba renders the first stage on a reduced film and upsamples
// its luminance with a Gaussian; ours averages blocks of a full-resolution first stage.)
//
// Deviations from Mitsuba: more chains for small renders (above); the lens/film position of a
// sample is uniform over the crop window from the camera stream's first two numbers; a
// non-independent scene sampler is a warning, not an error (only its sampleCount is used).
//
// Sample counts: the total number of mutations is spp * pixels (Mitsuba's sampleCount: "average
// number of mutations per pixel"), over `workUnits` chains (-1: Mitsuba's
// ceil(pixels * spp / 200000), at least min(64, pixels * spp / 1000) so that small renders
// still run in parallel). With a time limit and no spp the chains run until the budget ends.

#include "speculum/integrator/integrator.h"

namespace speculum {

class Properties;

struct PSSMLTSettings {
    int max_depth = -1;
    int rr_depth = 5;
    /// BDPT path sampler (true) or the unidirectional path tracer (false).
    bool bidirectional = true;
    uint64_t luminance_samples = 100000;
    bool two_stage = false;
    int first_stage_size_reduction = 16;
    double p_large = 0.3;
    /// Samples per pixel of the separately rendered direct component; -1 = MCMC renders it
    /// too; 0 = the direct component is left out (Mitsuba: "hidden").
    int direct_samples = 16;
    /// With a time budget, the direct pass's share of it (directTimeFraction; render_direct).
    double direct_time_fraction = 0.1;
    bool light_image = true;
    /// s = 1 / t = 1 strategies sample fresh endpoints (Mitsuba's directSampling /
    /// bdpt's sampleDirect).
    bool sample_direct = true;
    bool kelemen_style_weights = true;
    double mutation_size_low = 1.0 / 1024, mutation_size_high = 1.0 / 64;
    int work_units = -1;
    /// Mitsuba's `timeout` (seconds, 0 = none): a time budget when the command line gives none.
    double timeout = 0;
    bool multiplexed = false;
    static constexpr int MultiplexedMaxDepth = 16;

    static PSSMLTSettings from_properties(const Properties &props);
};

/// Splat weights of one Metropolis step from state x (target I_x) to the proposal y (target
/// I_y), accepted with probability a: Kelemen's weights [Kelemen02, Sec. 5] combine the chain
/// (density I / b) with the large steps as uniform samples (probability p_large) by the balance
/// heuristic — current (1 - a) I_x / (I_x / b + p_large), proposal (a + [large]) I_y /
/// (I_y / b + p_large); a = 0 gives the current I_x / (I_x / b + p_large) and the proposal 0.
/// Otherwise Veach's expected values 1 - a and a [Veach97, Sec. 11.5]. Splats are
/// value / I * weight.
struct StepWeights {
    double current = 0, proposed = 0;
};
StepWeights pssmlt_step_weights(double a, double I_x, double I_y, double b, double p_large,
                                bool large, bool kelemen);

class PSSMLTIntegrator final : public Integrator {
public:
    explicit PSSMLTIntegrator(const PSSMLTSettings &s) : m_settings(s) {}
    RenderResult render(const Scene &scene, const RenderOptions &opts) override;
    std::string to_string() const override;
    const PSSMLTSettings &settings() const { return m_settings; }

private:
    PSSMLTSettings m_settings;
};

} // namespace speculum
