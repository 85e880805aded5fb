#pragma once
// The BDPT path sampler of the Markov chain integrators: it turns a stream of random numbers
// into the MIS-weighted contributions of all (s, t) strategies of one bidirectional sample
// (exactly what bdpt adds to the image for that sample), and can replay a sample to rebuild the
// full path of one strategy. PSSMLT runs on it directly (its samplers are primary-sample-space
// samplers) [Kelemen02]; MLT and ERPT draw their seed paths from its bootstrap pass
// [Veach97, Sec. 11.3.1; Jakob12]. After Mitsuba 0.6's libbidir PathSampler (written anew).
//
// Estimator: with film position u uniform over the crop window (area A_crop in pixels), the
// image of pixel j is I_j = A_crop * E[ sum_k h_j(p_k) v_k ] where v_k are the records' values
// and p_k their film positions, h_j the pixel's reconstruction filter normalised to unit
// integral. The normalisation constant of MLT is b = E[ sum_k lum(v_k) ] (per sample).

#include "speculum/core/rng.h"
#include "speculum/core/spectrum.h"
#include "speculum/core/vector.h"
#include "speculum/pathspace/vertex.h"

#include <cstdint>
#include <functional>
#include <memory>
#include <utility>
#include <vector>

namespace speculum {

class Scene;
class Sampler;
struct MisVertex;
class SpecularManifoldSampler;

/// Strategy label (PathSampleRecord::s, rebuild) of the specular-manifold-sampling strategy
/// (pathspace/sms.h): the path y, S, z_{t-1}, ..., z_0 of t + 2 vertices.
constexpr int SmsStrategy = -2;
/// smsHitRatio's default (SmsSettings::hit_ratio, sms_light_end_takes).
constexpr Float DefaultSmsHitRatio = 0.1;
/// Labels of the light-end SMS strategy with k specular vertices (1 <= k <= SmsMaxSpecular = 4;
/// k = 1 is SmsStrategy): the path y, S_k .. S_1, z_{t-1} .. z_0 of t + k + 1 vertices.
constexpr int sms_light_end_label(int k) { return -1 - k; }
constexpr bool is_sms_light_end_label(int label) { return label <= -2 && label >= -5; }
constexpr int sms_light_end_specular(int label) { return -1 - label; }
/// Labels of the interior SMS strategy (SpecularManifoldSampler::connect_interior) with s light
/// vertices (s >= 3): the path y_0 .. y_{s-1}, S, z_{t-1} .. z_0 of s + t + 1 vertices.
constexpr int sms_interior_label(int s) { return -3 - s; }
constexpr bool is_sms_interior_label(int label) { return label <= -6; }
constexpr int sms_interior_light_vertices(int label) { return -3 - label; }

struct PathSamplerSettings {
    /// Longest path in edges (-1 = unbounded).
    int max_depth = -1;
    /// Path depth at which Russian roulette starts (WalkSettings::rr_depth).
    int rr_depth = 5;
    /// s = 1 and t = 1 strategies sample fresh endpoints (Mitsuba's sampleDirect).
    bool sample_direct = true;
    /// Use the t = 1 (light image) strategies.
    bool light_image = true;
    /// Skip paths with <= 2 edges (direct illumination and directly seen emitters), which the
    /// MCMC integrators render separately (Mitsuba's directSamples).
    bool exclude_direct = false;
    /// Skip the specular chains of >= 3 edges (specular_chain_path in path.h: every interior
    /// vertex specular, sampled by s = 0 alone), which the direct pass then renders
    /// (render_direct, DirectChains). Ignored in scenes with media.
    bool exclude_chains = false;
    /// Skip the paths L S E (two edges through a Dirac vertex: s = 0 through a Dirac z_1, and
    /// SMS's sensor end is not solved), which erpt's directSeeds leaves to the direct pass
    /// (BDPTSettings::specular_direct_layer). Ignored in scenes with media.
    bool exclude_specular_direct = false;
    /// A unidirectional path tracer instead of BDPT (Mitsuba's pssmlt bidirectional = false):
    /// only the strategies s = 0 (the camera path hits an emitter) and s = 1 with t >= 2
    /// (next-event estimation), weighted against each other by the power heuristic.
    bool unidirectional = false;
    /// Specular manifold sampling for paths area emitter -> one Dirac vertex -> non-specular
    /// surface (sms.h; records with s = SmsStrategy), which the (s, t) strategies then leave to
    /// it; and the cap of its Bernoulli trials. Ignored with `unidirectional` and in media.
    bool sms = false;
    int sms_max_trials = 1000;
    /// Probability of running SMS at a camera vertex (SmsSettings::probability).
    Float sms_probability = 1;
    /// Longest path SMS owns (SmsSettings::max_depth; -1: unbounded).
    int sms_max_depth = -1;
    /// With sms, the interior strategy too (SmsSettings::interior).
    bool sms_interior = true;
    /// Most specular vertices of the light-end chains (SmsSettings::max_specular).
    int sms_max_specular = 2;
    /// SmsSettings::hit_ratio (`smsHitRatio`).
    Float sms_hit_ratio = DefaultSmsHitRatio;
};

struct PathSampleRecord {
    /// Film position (full-film pixel coordinates) the contribution belongs to.
    Vec2 film_pos;
    /// MIS-weighted contribution of one (s, t) strategy: weight * f / p (radiance units, the
    /// estimate of one uniformly placed film sample).
    Spectrum value;
    /// Strategy: s light vertices (or SmsStrategy), t camera vertices.
    int s = 0, t = 0;
};

class BidirPathSampler {
public:
    BidirPathSampler(const Scene &scene, const PathSamplerSettings &s);

    /// Scratch (subpaths) for one thread.
    struct Workspace {
        Subpath light, camera;
        std::vector<PathVertex> full;
        std::vector<MisVertex> mis;
        /// Records dropped because their value was NaN, infinite or negative.
        uint64_t invalid = 0;
    };
    Workspace make_workspace() const;

    /// One BDPT sample: film position uniform over the film's crop window from the sampler's
    /// first 2D sample, then all (s, t) strategies (as bdpt.cpp: t outer, s inner); appends each
    /// nonzero valid MIS-weighted contribution to `out` (cleared first); returns the sum of
    /// their luminances.
    Float sample(Sampler &sampler, Workspace &ws, std::vector<PathSampleRecord> &out) const;
    /// The same with three random number streams (Mitsuba's pssmlt uses one primary-sample
    /// sampler each): `camera` gives the film position and the camera subpath, `light` the
    /// light subpath, `connection` the fresh endpoints of the s = 1 / t = 1 connections.
    Float sample(Sampler &camera, Sampler &light, Sampler &connection, Workspace &ws,
                 std::vector<PathSampleRecord> &out) const;

    /// One BDPT sample through a given film position (full-film pixel coordinates; no 2D sample
    /// is drawn for it), e.g. per-pixel seeds (ERPT). Records as sample().
    Float sample_at(Sampler &sampler, const Vec2 &film_pos, Workspace &ws,
                    std::vector<PathSampleRecord> &out) const;
    /// rebuild() of a sample_at() sample.
    int rebuild_at(Sampler &sampler, const Vec2 &film_pos, Workspace &ws, int s, int t,
                   Spectrum *value = nullptr) const;

    /// Replays the sample that `sampler` (positioned exactly as for the original call)
    /// produces and returns the full path x_0 (emitter) .. x_{n-1} (sensor) of strategy (s, t)
    /// — the vertices connect() writes into full_path, with the strategy's fresh endpoints —
    /// in ws.full; returns n = s + t (0 if that strategy gave nothing). `value` (optional)
    /// receives its unweighted f / p.
    int rebuild(Sampler &sampler, Workspace &ws, int s, int t, Spectrum *value = nullptr) const;
    /// rebuild() with three streams (as the three-stream sample()).
    int rebuild(Sampler &camera, Sampler &light, Sampler &connection, Workspace &ws, int s, int t,
                Spectrum *value = nullptr) const;

    const PathSamplerSettings &settings() const { return m_settings; }
    const Scene &scene() const { return m_scene; }
    /// Area of the film's crop window in pixels (the estimator's film-position density is its
    /// inverse).
    double crop_area() const;

private:
    /// The shared body of sample() and rebuild(): runs the strategies in order; with
    /// `stop_s >= 0` stops at (stop_s, stop_t) and writes that path into ws.full. `film_pos`
    /// null: drawn from the camera stream.
    Float run(Sampler &camera, Sampler &light, Sampler &connection, Workspace &ws,
              std::vector<PathSampleRecord> *out, int stop_s, int stop_t, int *n_out,
              Spectrum *value_out, const Vec2 *film_pos = nullptr) const;

    const Scene &m_scene;
    PathSamplerSettings m_settings;
    /// The SMS strategy (null when settings.sms is off).
    std::shared_ptr<const SpecularManifoldSampler> m_sms;
};

/// A candidate start state of a Markov chain: bootstrap sample `index`, its luminance, and for
/// per-strategy candidates the strategy (s, t) (-1 = the whole sample).
struct PathSeed {
    uint64_t index = 0;
    Float luminance = 0;
    int s = -1, t = -1;
};

/// The result of the bootstrap pass.
struct Bootstrap {
    /// The MLT normalisation constant b = E[sum of luminances of a sample's records].
    double mean_luminance = 0;
    uint64_t samples = 0;
    /// Candidates with luminance > 0, in sample order.
    std::vector<PathSeed> candidates;
    /// Records dropped as NaN / infinite / negative.
    uint64_t invalid = 0;
    /// With a record filter: the mean per sample of the luminances of the records it left out.
    double excluded_luminance = 0;
};

/// Which records of a sample the bootstrap keeps (a region of path space, e.g. erpt's and
/// mlt's hard paths, path_split.h); called right after the sample, while the workspace holds
/// its subpaths.
using RecordFilter =
    std::function<bool(const BidirPathSampler::Workspace &, const PathSampleRecord &)>;

/// The bootstrap pass: `count` BDPT samples; sample i uses an IndependentSampler started at
/// seed_sampler_start(seed, i). Records the mean luminance and the candidate seeds: per sample
/// (s = t = -1) or, with per_strategy, one per (s, t) record. Parallel over `threads`
/// (0 = all) and deterministic for a fixed seed regardless of thread count. With `keep` (and
/// per_strategy) only the records it keeps count, in the mean luminance and as candidates:
/// b is then that of the target f restricted to them.
Bootstrap bootstrap(const BidirPathSampler &ps, uint64_t count, uint64_t seed, bool per_strategy,
                    int threads = 0, const RecordFilter &keep = {});

/// Draws k start states from the candidates with probability proportional to luminance
/// (resampling: no start-up bias [Veach97, Sec. 11.3.1]), deterministic for rng_seed.
std::vector<PathSeed> select_seeds(const Bootstrap &b, size_t k, uint64_t rng_seed);

/// k start states drawn with replacement, in proportion to luminance, from a stream of
/// candidates too long to keep: k independent one-item weighted reservoirs [Chao82]. After
/// any prefix of the stream, slot j holds candidate r with probability lum_r / W (W the
/// prefix's total luminance), independently of the other slots. A slot taken at running total
/// W_r is next taken by the first candidate whose running total reaches W_r / u, u uniform in
/// (0, 1]: the chance that none of the candidates up to total W does is W_r / W, the product of
/// their (1 - lum / running total) [Efraimidis06's exponential jumps, one item]. So a candidate
/// costs O(1) unless it takes slots, and a slot is taken about ln(stream length) times.
/// Deterministic for a seed and a stream order.
class SeedReservoir {
public:
    SeedReservoir(size_t k, uint64_t seed);
    /// Offers candidate c (c.luminance > 0; others are ignored).
    void add(const PathSeed &c);
    /// The luminance offered so far.
    double total() const { return m_total; }
    /// The k slots (empty until a candidate was offered).
    const std::vector<PathSeed> &slots() const { return m_slots; }

private:
    size_t m_k;
    std::vector<PathSeed> m_slots;
    /// (threshold, slot), a min-heap on the threshold.
    std::vector<std::pair<double, uint32_t>> m_next;
    double m_total = 0;
    PCG32 m_rng;
};

/// k draws with replacement in proportion to luminance over the union of several candidate
/// sets, each given by its total luminance and m >= 1 draws from it alone (select_seeds or a
/// SeedReservoir's slots): draw j takes part p's draw j mod m with probability total_p / sum of
/// the totals. With m >= k the k draws are independent; with fewer, two draws of one part can
/// share its draw (the same candidate), and each draw is still in proportion to luminance,
/// which is all that the start-up resampling's coupling needs [Veach97, Sec. 11.3.1]. Returns
/// (part, candidate) pairs; deterministic for rng_seed.
struct SeedDraws {
    double total = 0;
    std::vector<PathSeed> draws;
};
std::vector<std::pair<uint32_t, PathSeed>> merge_seed_draws(const std::vector<SeedDraws> &parts,
                                                            size_t k, uint64_t rng_seed);

/// Starts `sampler` where bootstrap sample `index` of render seed `seed` started (replay).
void seed_sampler_start(Sampler &sampler, uint64_t seed, uint64_t index);

/// The film position of sample `index` of a pixel-stratified sequence over the crop window at
/// `offset` of `size` pixels: passes of P = size.x * size.y samples, pass q = index / P putting
/// the sample in pixel pi_q(index mod P), pi_q a pseudo-random permutation of the window's
/// pixels chosen by `key` and q (permute_index), at `u` in [0, 1)^2 within it. Each position
/// is uniform over the window (over the keys), and a whole pass holds one sample per pixel.
Vec2 stratified_film_position(uint64_t index, const Vec2i &offset, const Vec2i &size,
                              uint64_t key, const Vec2 &u);

} // namespace speculum
