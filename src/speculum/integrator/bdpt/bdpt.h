#pragma once
// Mitsuba's `bdpt`: bidirectional path tracing with every (s, t) strategy combined by the power
// heuristic [Veach97, Ch. 10]. One camera and one light subpath per pixel sample; t = 1
// strategies splat into the light image. Reproducibility: for a fixed seed the image is the
// same bit for bit for any thread count, splats included (they are merged in block order by the
// driver, never added concurrently).

#include "speculum/integrator/splat_driver.h"

namespace speculum {

class Properties;

struct BDPTSettings {
    /// Longest path in edges (-1 = unbounded).
    int max_depth = -1;
    /// Path depth at which Russian roulette starts.
    int rr_depth = 5;
    /// Use the t = 1 strategies (light paths connected to the camera, splatted).
    bool light_image = true;
    /// s = 1 and t = 1 strategies sample a fresh emitter / lens point (next-event estimation)
    /// instead of reusing the subpaths' endpoints.
    bool sample_direct = true;
    /// Also produce one image per (s, t) strategy, weighted by its MIS weight, so that the
    /// strategy images sum to the main image (pbrt-v4's visualizeStrategies; not a Mitsuba 0.6
    /// parameter). Strategies of paths up to StrategyImageMaxDepth edges (or maxDepth if
    /// smaller) get images; the command line writes them beside the output as
    /// "<output stem>_s<S>_t<T>.exr" (S light vertices, T camera vertices, path depth S+T-1).
    bool visualize_strategies = false;
    /// Specular manifold sampling (`sms`, pathspace/sms.h): paths area emitter -> one Dirac
    /// specular vertex -> non-specular surface come from it alone (its image goes to strategy
    /// (2, t), which is invalid for them); `smsMaxTrials` caps its Bernoulli trials.
    bool sms = false;
    int sms_max_trials = 1000;
    /// `smsProbability`: SMS runs at a camera vertex with this probability (weight 1 / q).
    Float sms_probability = 1;
    /// `smsMaxDepth`: the longest path (edges) SMS produces and owns (-1: unbounded).
    int sms_max_depth = -1;
    /// `smsInterior`: with sms, also the interior strategy (D S D connections for the paths
    /// only s = 0 samples otherwise; SmsSettings::interior).
    bool sms_interior = true;
    /// `smsMaxSpecular`: the most specular vertices of SMS's light-end chains
    /// (SmsSettings::max_specular).
    int sms_max_specular = 2;
    /// `smsHitRatio`: light-end paths whose density ratio exceeds it stay with s = 0
    /// (SmsSettings::hit_ratio; 0: none).
    Float sms_hit_ratio = 0.1; // DefaultSmsHitRatio (path_sampler.h; checked in bdpt.cpp)
    /// Not a scene parameter: one layer image ("specular_direct") holding the estimates of the
    /// paths L S E (two edges, the middle vertex a Dirac one: a light seen in a mirror or
    /// through one glass surface), from s = 0 and from SMS's sensor end. erpt's directSeeds
    /// gives that class to the direct pass alone (render_direct). Ignored with
    /// visualize_strategies.
    bool specular_direct_layer = false;
    static constexpr int StrategyImageMaxDepth = 8;
    /// Depth up to which strategy images are made (0: none).
    int strategy_image_depth() const;
    /// Index of strategy (s, t) among the strategy images, or -1.
    int strategy_image_index(int s, int t) const;

    static BDPTSettings from_properties(const Properties &props);
};

class BDPTIntegrator final : public SplattingIntegrator {
public:
    explicit BDPTIntegrator(const BDPTSettings &s) : m_settings(s) {}
    std::string to_string() const override;
    const BDPTSettings &settings() const { return m_settings; }
    int layer_count() const override;
    std::string layer_name(int layer) const override;

protected:
    std::unique_ptr<TracerState> make_state(const Scene &scene) const override;
    void sample(const Scene &scene, Sampler &sampler, const Vec2 &film_pos, TracerState &state,
                SampleSink &sink) const override;

private:
    bool specular_direct_layer_on() const {
        return m_settings.specular_direct_layer && !m_settings.visualize_strategies;
    }
    BDPTSettings m_settings;
};

} // namespace speculum
