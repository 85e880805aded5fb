#pragma once
// Specular manifold sampling as a strategy of the bidirectional sampler [Zeltner, Georgiev,
// Jakob 2020, "Specular Manifold Sampling for Rendering High-Frequency Caustics and Glints"
// (SMS), unbiased variant, Sec. 4.3-4.4]: from a non-specular camera vertex x = z_{t-1} it samples
// an emitter point y, samples an initial specular vertex, solves the specular constraints for a
// chain x -> S -> y (manifold/sms.h) and weights the path by the generalized geometric term
// [Jakob12, Eq. 9] times an unbiased estimate of the reciprocal probability 1/p(S) of finding
// that solution, from Bernoulli trials (repeat the initial sampling and the solve until the
// same solution comes out again; the trial count N has E[N] = 1/p) [SMS, Sec. 4.3, Eq. 12].
//
// Estimator of the radiance leaving x towards z_{t-2} along the chain:
//     beta(x) f_s(x) |cos_s| T(S) Le(y -> S) G(x <-> y) / |cos_g(x)| * N / p_A(y),
// with T(S) the Dirac weight of the specular vertex in radiance transport (Fresnel and the eta^2
// of refraction), G the generalized geometric term d omega_perp(x) / dA(y) through S, p_A(y) the
// light-tracing position density of y (emitter selection included).
//
// Decisions:
// - Partition of path space instead of MIS (SMS gives no density, only an estimate of 1/p):
//   every path x_0 .. x_{n-1} whose x_0 is a point of an area emitter, x_1 .. x_k SMS-specular
//   vertices (manifold::sms_specular; k <= max_specular) and x_{k+1} a non-delta surface vertex
//   with a smooth BSDF part other than the sensor (n >= 4), and none of whose edges joins two
//   vertices an (s, t) strategy could connect (`sms_hit_only`: only s = 0, hitting the light,
//   samples it otherwise), belongs to this strategy alone (`sms_light_end_owns`): every (s, t)
//   strategy gives it weight 0 (StrategyOptions::sms_partition) and SMS weight 1. For all other
//   paths the MIS weights are unchanged. Each such path has one SMS strategy (x_{k+1} = z_{t-1} fixes t),
//   so the estimator is unbiased up to the trial cap. So SMS takes a caustic seen through water
//   (L S D S E) but not one seen directly (L S D E) or lighting a diffuse surface (L S D D E),
//   which light tracing and the (s, t) connections sample well: owning those too, SMS left the
//   ceiling around water-caustic's light (its reflection off the wavy water, L S D E) at 0.72 of
//   the reference, the trial cap's bias, where bdpt gave 1.00.
// - Magnified lights stay with s = 0 (`hit_ratio`, smsHitRatio, default 0.1;
//   sms_light_end_takes): of the light-end paths with a surface x_{k+1} that the pattern gives
//   to SMS, those whose density ratio rho (the hit's density of the emitter point over SMS's,
//   sms_hit_density_ratio) exceeds it keep their s = 0 strategy. Near a caustic's focus the
//   Dirac chain magnifies the light (G large), SMS's estimate there is the bounded hit's times
//   rho N, and its tail is heavy: on glass-of-water (a water cylinder focusing a small light on
//   the table behind it, seen through the water) one SMS record of rho 0.9 and N 9 held 56 % of a
//   60-s erpt render's relMSE; with the split that seed's ratio to bdpt went from 0.57 to 0.18
//   (bench/README.md, "Magnified lights stay with the hits").
// - The sensor end (t = 1): L S E, a small light seen in a mirror or a glass or water surface
//   (x_2 the lens point, unless the sensor's direction is a Dirac delta), belongs to SMS too
//   when the light image is on: the chain is solved from the lens point the camera subpath
//   started at, and its value splats where z_0 -> S lands, as a t = 1 connection's. Otherwise
//   only a camera path that hits the light after the Dirac bounce finds these paths: for a
//   light covering 2 % of a pixel (water-caustic) its mirror images were most of the error.
//   Light images that camera rays cover well stay with s = 0 by the same density ratio
//   (smsHitRatio), here per pixel: a camera ray's density of the emitter point given its pixel
//   over SMS's. For a light image covering a fraction c of a pixel into which a fraction q of
//   the lights' sampling density maps, rho is about c / q. The grazing reflection of a large
//   light at a sphere's rim fills a band of pixels (rho ~ 10 and more) and SMS's trials find it
//   rarely from a uniform point in the pixel: on a glass sphere under a ceiling light
//   (light_behind_glass_scene, 128x128, maxDepth 2, 3 s, 5 seeds) the band's per-pixel
//   standard deviation was 0.3-0.8 with SMS taking it, 0.06-0.15 without SMS, 0.1-0.2 with
//   the split.
// - The interior strategy (`interior`): a light subpath vertex y = y_{s-1} and a camera subpath
//   vertex z = z_{t-1}, both non-specular surfaces, joined through one solved specular vertex:
//   y_0 .. y, S, z .. z_0, the value beta_L(y) f(y) T(S) f(z) beta_E(z) G(z <-> y) /
//   (|cos_g z| |cos_g y|) N. It owns the paths in which no edge joins two vertices any (s, t)
//   strategy could connect (s >= 1 or t = 1), i.e. the paths that only s = 0 samples, by
//   hitting the emitter, and that hold a pattern D S D (sms_interior_index): on water-caustic
//   L S S D S D S E, light -> water -> tank wall -> floor -> water -> wall -> front glass ->
//   camera, one such sample (1 in 10^6) carried most of the relMSE of a 60-s render. The
//   pattern nearest the camera defines the strategy (s, t), so each owned path has exactly one;
//   paths the light-end strategy owns stay its own.
// - Initial sampling (any density works for the Bernoulli estimator; it only has to reach
//   every solution with positive probability): with probability `cone_fraction` a direction
//   uniform in the cone of half angle `cone_angle` around x -> y (the manifold next-event
//   estimation seed [Hanika15], jittered), otherwise a point uniform in area on the
//   SMS-specular shapes (chosen by area) [SMS, Sec. 4.2].
// - Trial cap `max_trials` (M): N = min(trials, M), so E[N] = (1 - (1 - p)^M) / p, a bias of
//   -(1 - p)^M relative: below 1e-4 for any solution with p > 9 / M (p > 0.009 at M = 1000);
//   solutions that the initial sampling finds more rarely are underestimated. On high-frequency
//   surfaces (water-caustic) many solutions have p ~ 1e-3 and the bias is large: mean luminance
//   under the water 0.09 at M = 1000, 0.11-0.13 at M = 3000 (reference 0.129). The expected
//   trial count per estimate is the sum over solutions of 1 - (1 - p)^M (<= the number of
//   solutions reachable, and <= M).
// - The Bernoulli trials draw from a PCG32 seeded by one sample of the connection stream, so
//   the light-end strategy consumes a fixed number (5) of samples per chain length k and
//   replays exactly (rebuild).
// - Defaults: off in bdpt and mlt; on in erpt with the manifold perturbation (mept) with
//   smsMaxDepth 6 (erpt.cpp; it was 4 before the chains of two specular vertices). Measured
//   on water-caustic (256x256, 60 s, 2 shared cores) with k = 1 only: erpt +
//   manifoldPerturbation relMSE 0.117 / 0.119 (seeds 1 / 2; mean luminance of rows 128-255
//   0.066 / 0.065, SPPM reference 0.129); with sms, smsMaxDepth 4: 0.094 / 0.095 (0.108 /
//   0.104); with sms unbounded 0.447 (0.101), smsMaxDepth 5 0.188 (0.103); bdpt 6347
//   (fireflies; 0.289), bdpt + sms 1.65 (0.094; one 4-spp pass of 106 s), smsMaxDepth 4 4.09.
//   SMS brings the underwater caustic's energy into the seeds, but each seed sample costs up to
//   ~10x more (0.9 instead of 8.4 seed samples per pixel unbounded, 3.9-4.5 at depth 4) and the
//   heavy-tailed 1/p estimates of deep paths cost more error than their energy is worth.
//   (Those figures predate the interior strategy and the hit-only ownership; with both,
//   erpt + manifoldPerturbation gives 0.047-0.056 without the glints the reference lacks, at
//   depth 4 and cap 1000, against 0.055-0.064 unbounded: bench/README.md, "SMS between two
//   subpaths".)
// - Not in scenes with media (the strategy turns itself off; `active`).
// - At the light end, chains of k = 1 .. `max_specular` (`smsMaxSpecular`, default 2) specular
//   vertices, one solve per k at each camera vertex: k = 2 takes a glass ball's caustic
//   (L S S D ..., in and out of the ball). The initial chain picks the type of each vertex but
//   the last at random (Fresnel), so every type sequence is reachable; the last one's type
//   follows from the sides of its neighbours (manifold/sms.h). The sensor end and the interior
//   strategy solve one specular vertex.

#include "speculum/core/rng.h"
#include "speculum/manifold/sms.h"
#include "speculum/pathspace/bidir.h"
#include "speculum/pathspace/path_sampler.h"

#include <algorithm>
#include <vector>

namespace speculum {

class Shape;
class Emitter;

struct SmsSettings {
    /// Use the strategy (bdpt's `sms`).
    bool enabled = false;
    /// Cap M of the Bernoulli trials (`smsMaxTrials`).
    int max_trials = 1000;
    /// Probability of the cone initial sampling, and the cone's half angle (radians). Measured
    /// on water-caustic (64x64, 4 spp, mean luminance under the water; reference 0.129, cap
    /// 3000): cone only 0.1 rad 0.062, 0.3 rad 0.129; area only 0.059; 0.9 / 0.3 rad 0.127.
    Float cone_fraction = 0.9;
    Float cone_angle = 0.3;
    /// Probability q of running the strategy at a camera vertex (`smsProbability`); its estimate
    /// is divided by q (Russian roulette on the estimator: unbiased, q times the cost).
    Float probability = 1;
    /// Longest path (edges) the strategy produces and owns (`smsMaxDepth`; -1: unbounded). Longer
    /// paths keep their (s, t) strategies (StrategyOptions::sms_max_depth): a partition by depth.
    int max_depth = -1;
    /// The interior strategy (`smsInterior`, see the header comment): D S D connections of a
    /// light and a camera subpath for the paths only s = 0 samples otherwise.
    bool interior = true;
    /// Most specular vertices k of a light-end chain (`smsMaxSpecular`, 1 to SmsMaxSpecular):
    /// at each camera vertex the strategy solves one chain per k (the sensor end: k = 1).
    int max_specular = 2;
    /// The density ratio above which a light-end path (t >= 2) is left to s = 0
    /// (`smsHitRatio`, sms_light_end_takes; 0: never).
    Float hit_ratio = DefaultSmsHitRatio;
};

/// The largest smsMaxSpecular (the strategy labels of path_sampler.h leave room for it).
constexpr int SmsMaxSpecular = 4;

/// Whether SMS with path-length limit `max_depth` (-1: none) covers paths of n vertices.
inline bool sms_depth_ok(int n, int max_depth) {
    return max_depth < 0 || n - 1 <= max_depth;
}

/// An area emitter SMS chains can end on: a surface, neither at infinity nor a delta position.
bool sms_area_emitter(const Emitter *e);

/// Whether x_i is an SMS-specular Dirac surface vertex (null: one still to be solved). vertex
/// and dirac as for sms_hit_only.
template <class VertexFn, class DiracFn>
bool sms_specular_vertex(int i, VertexFn vertex, DiracFn dirac) {
    const PathVertex *v = vertex(i);
    return !v || (v->kind == VertexKind::Surface && dirac(i) &&
                  manifold::sms_specular(v->si.bsdf()));
}

/// Whether x_i is a non-Dirac surface vertex with a smooth BSDF part, not at infinity: where a
/// specular chain can start or end.
template <class VertexFn, class DiracFn>
bool sms_smooth_vertex(int i, VertexFn vertex, DiracFn dirac) {
    const PathVertex *v = vertex(i);
    return v && !dirac(i) && v->kind == VertexKind::Surface && !v->infinite && v->connectible();
}

/// The light-end pattern of the full path x_0 .. x_{n-1} (light to camera): the number k >= 1
/// of its specular vertices when x_0 is a point of an area emitter, x_1 .. x_k SMS-specular
/// Dirac vertices and x_{k+1} a smooth surface vertex (sms_smooth_vertex), or, for k = 1 and
/// n = 3, the sensor with a non-Dirac direction; 0 otherwise. vertex and dirac as for
/// sms_hit_only (null allowed for specular vertices).
template <class VertexFn, class DiracFn>
int sms_light_end_pattern(int n, VertexFn vertex, DiracFn dirac) {
    const PathVertex *x0 = vertex(0);
    if (n < 3 || !x0 || x0->infinite || !sms_area_emitter(x0->light())) return 0;
    int k = 0;
    while (k + 1 < n - 1 && sms_specular_vertex(k + 1, vertex, dirac)) ++k;
    if (k == 0) return 0;
    if (k + 1 == n - 1) {
        const PathVertex *z = vertex(n - 1);
        return k == 1 && z && z->kind == VertexKind::Sensor && !dirac(n - 1) ? 1 : 0;
    }
    return sms_smooth_vertex(k + 1, vertex, dirac) ? k : 0;
}

/// Whether no edge of the full path x_0 .. x_{n-1} (light to camera) joins two vertices an
/// (s, t) strategy could connect, the endpoints counting as such: then only s = 0, a camera
/// path hitting the emitter, samples it without SMS. `vertex(i)` gives x_i, or null for a
/// specular vertex still to be solved (an SMS-specular Dirac vertex); `dirac(i)` whether x_i is
/// in the discrete component (sampled by a delta lobe; never the vertices a connection joins).
template <class VertexFn, class DiracFn>
bool sms_hit_only(int n, VertexFn vertex, DiracFn dirac) {
    auto conn = [&](int i) {
        if (i == 0 || i == n - 1) return true;
        const PathVertex *v = vertex(i);
        return v && !dirac(i) && v->connectible();
    };
    bool prev = true;
    for (int j = 1; j < n; ++j) {
        const bool c = conn(j);
        if (prev && c) return false;
        prev = c;
    }
    return true;
}

/// The specular vertex count k of the full path when the light-end strategy (`connect`) owns
/// it, else 0: its pattern with 1 <= k <= `max_specular`, at most `max_depth` edges, and
/// sampled by s = 0 alone otherwise (sms_hit_only). vertex and dirac as for sms_hit_only.
template <class VertexFn, class DiracFn>
int sms_light_end_owned_k(int n, VertexFn vertex, DiracFn dirac, int max_depth,
                          int max_specular) {
    const int k = sms_light_end_pattern(n, vertex, dirac);
    return k >= 1 && k <= max_specular && sms_depth_ok(n, max_depth) &&
                   sms_hit_only(n, vertex, dirac)
               ? k
               : 0;
}

/// Whether the light-end strategy owns the full path (sms_light_end_owned_k).
template <class VertexFn, class DiracFn>
bool sms_light_end_owns(int n, VertexFn vertex, DiracFn dirac, int max_depth, int max_specular) {
    return sms_light_end_owned_k(n, vertex, dirac, max_depth, max_specular) > 0;
}

/// The density ratio rho of a light-end path x_0 .. x_{n-1} with k specular vertices and a
/// surface x_{k+1}: the area density at the emitter point x_0 with which
/// s = 0 samples it, a camera walk at x_{k+1} (arrived from x_{k+2}) choosing the direction to
/// x_k by its smooth lobes, then the Dirac chain, i.e. that solid-angle density times
/// d omega(x_{k+1}) / dA(x_0) (the generalized geometric term over |cos| at x_{k+1}), over the
/// light-end strategy's density of x_0, light_origin_pdf. The probability p of finding the
/// solution, whose reciprocal SMS estimates by N, is left out (it is not known), and so are the
/// walk's lobe choices at the Dirac vertices and its roulette. `x[i]` is x_i for
/// i = 0 .. k + 2. At the sensor end (k = 1, x_2 the lens point; x[0 .. 2]) s = 0 is a camera
/// ray given its pixel (connect_sensor's estimate covers one pixel): the sensor's direction
/// density times the film's pixel count times d omega(x_2) / dA(x_0). 0 for a non-manifold
/// configuration.
Float sms_hit_density_ratio(const Scene &scene, const PathVertex *const *x, int k);

/// Whether the light-end strategy samples the full path: it owns it (sms_light_end_owned_k), and
/// either `hit_ratio` is 0 or its density ratio
/// (sms_hit_density_ratio) is at most `hit_ratio`. Above it s = 0 keeps the path (with its MIS
/// weight, 1, as no other (s, t) strategy samples it). A partition by a function of the path,
/// so both stay unbiased. SMS's estimate of such a path is the hit's times rho N (N the trial
/// count, E[N] = 1/p): where the focusing Dirac chain magnifies the light (a large G, near a
/// caustic's focus), it has a heavy tail (rho N up to ~10 on glass-of-water: one record in a
/// 60-s erpt render held 56 % of the relMSE), while the hit's estimate is bounded and its
/// variance below SMS's whenever rho > p / (2 - p). vertex and dirac as for sms_hit_only, every
/// vertex given.
template <class VertexFn, class DiracFn>
bool sms_light_end_takes(const Scene &scene, int n, VertexFn vertex, DiracFn dirac, int max_depth,
                         int max_specular, Float hit_ratio) {
    const int k = sms_light_end_owned_k(n, vertex, dirac, max_depth, max_specular);
    if (k == 0) return false;
    if (!(hit_ratio > 0)) return true;
    const PathVertex *x[SmsMaxSpecular + 3];
    for (int i = 0; i <= std::min(k + 2, n - 1); ++i) x[i] = vertex(i);
    return !(sms_hit_density_ratio(scene, x, k) > hit_ratio);
}

/// The interior SMS strategy's vertex in the full path x_0 .. x_{n-1} (light to camera) of n
/// vertices, or -1 when it does not own the path (see the header comment): the largest i with
/// x_i an SMS-specular Dirac vertex between two smooth surface vertices, in a path that only
/// s = 0 samples otherwise (sms_hit_only), and which the light-end strategy does not own (with
/// its limits `light_end_depth` and `light_end_specular`, 0: off). vertex and dirac as for
/// sms_hit_only (null only at index i).
template <class VertexFn, class DiracFn>
int sms_interior_index(int n, VertexFn vertex, DiracFn dirac, int light_end_depth,
                       int light_end_specular) {
    // x_{i-1} and x_{i+1} connectible and their other neighbours not: 3 <= i <= n - 4.
    if (n < 7 || !sms_hit_only(n, vertex, dirac)) return -1;
    if (sms_light_end_owns(n, vertex, dirac, light_end_depth, light_end_specular)) return -1;
    for (int i = n - 4; i >= 3; --i)
        if (sms_specular_vertex(i, vertex, dirac) && sms_smooth_vertex(i - 1, vertex, dirac) &&
            sms_smooth_vertex(i + 1, vertex, dirac))
            return i;
    return -1;
}

/// The strategy for one scene: the SMS-specular shapes and their area distribution.
class SpecularManifoldSampler {
public:
    SpecularManifoldSampler(const Scene &scene, const SmsSettings &settings);

    /// Enabled, and the scene has SMS-specular shapes, an area emitter and no media.
    bool active() const { return m_active; }
    /// The most specular vertices of the light-end chains (max_specular, clamped).
    int light_end_specular() const {
        return std::clamp(m_settings.max_specular, 1, SmsMaxSpecular);
    }
    const SmsSettings &settings() const { return m_settings; }

    /// The SMS estimate through camera vertex camera[t - 1] (t >= 2) with k specular vertices
    /// (1 <= k <= max_specular): unweighted value (the weight is 1 when valid) with depth
    /// t + k edges; invalid if x is not a non-specular surface vertex, the path would exceed
    /// max_depth, is not one that only s = 0 samples otherwise, no solution was found, or it is
    /// occluded. With t = 1 (k = 1) the chain starts at the lens point z_0 (L S E, 2 edges): the
    /// value splats at `film_pos` like a t = 1 connection; invalid for a sensor whose direction
    /// is a Dirac delta, outside the image or the clip range. Consumes 5 samples of `sampler`
    /// whenever active. `full_path` (optional, capacity t + k + 1) receives y, S_k .. S_1,
    /// z_{t-1}, ..., z_0 (light to camera).
    Connection connect(Sampler &sampler, const Subpath &camera, int t, int k = 1,
                       PathVertex *full_path = nullptr) const;

    /// One initial sample and solve of a chain with k specular vertices; true with the
    /// converged chain in `chain`. With `pixel` (its corner, in film coordinates) x is the lens
    /// point and the initial direction a camera ray's, uniform in that pixel, instead of the
    /// cone or the area sampling.
    bool sample_solution(PCG32 &rng, manifold::ManifoldWalk &walk, const manifold::SmsStart &x,
                         const manifold::SmsTarget &y, manifold::ManifoldChain &chain,
                         const Vec2 *pixel = nullptr, int k = 1) const;
    /// The Bernoulli estimate N of 1/p(solution): trials of sample_solution until one returns
    /// `solution` again, at most max_trials (>= 1).
    int reciprocal_probability(PCG32 &rng, manifold::ManifoldWalk &walk,
                               const manifold::SmsStart &x, const manifold::SmsTarget &y,
                               const manifold::ManifoldChain &solution,
                               const Vec2 *pixel = nullptr) const;

    /// The interior SMS estimate joining light vertex y = light[s - 1] and camera vertex
    /// z = camera[t - 1] through one solved specular vertex S: the path y_0 .. y_{s-1}, S,
    /// z_{t-1} .. z_0 of s + t + 1 vertices, valid (weight 1) only if sms_interior_index gives
    /// it index s. Consumes 2 samples of `sampler` when the subpaths qualify (a function of the
    /// subpaths alone, so rebuilds replay it), none otherwise. `full_path` (optional, capacity
    /// s + t + 1) receives the path.
    Connection connect_interior(Sampler &sampler, const Subpath &light, int s,
                                const Subpath &camera, int t,
                                PathVertex *full_path = nullptr) const;

private:
    /// connect() for t = 1: the chain z_0 -> S -> y from the lens point z.
    Connection connect_sensor(Float u_rr, Float u_sel, const Vec2 &u_pos, Float u_seed,
                              const PathVertex &z, PathVertex *full_path) const;

    const Scene &m_scene;
    SmsSettings m_settings;
    bool m_active = false;
    std::vector<const Shape *> m_shapes;
    /// Cumulative areas of m_shapes (last entry: total).
    std::vector<Float> m_cdf;
};

} // namespace speculum
