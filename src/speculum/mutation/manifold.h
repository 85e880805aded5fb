#pragma once
// The manifold perturbation [Jakob12, Sec. 5; the role of Mitsuba 0.6's
// bidir/mut_manifold.h, MANIFOLD.md Sec. 1.6]: a Metropolis-Hastings proposal that perturbs the
// direction leaving a non-specular vertex x_a, propagates it deterministically through the
// specular vertices that follow (in direction `step`) to the next non-specular vertex x_b, and
// re-solves the specular chain between x_b and the next non-specular vertex x_c (kept fixed)
// with a manifold walk, so that the path keeps its configuration (length, which vertices are
// specular). Vertices x_{a+step} .. x_{c-step} change; x_a and x_c stay.
//
// Choice of (a, step) (Mitsuba): with probability 1/4 (if the sensor vertex is connectible) a
// is the sensor vertex and step = -1 (this subsumes the lens perturbation); otherwise step = +-1
// with probability 1/2 and a is uniform over the vertices, redrawn (up to 1000 tries) until it
// is non-specular and b, c exist. The choice depends only on the configuration, which the move
// preserves, so it is the same in both directions and cancels.
//
// Direction perturbation: a von Mises-Fisher lobe centred on the old direction with peak
// density lambda^2 max(1/(4 pi), p_w), p_w the solid-angle sampling density of the old
// direction at x_a (BSDF, emitter direction or sensor direction density) [Jakob12, Sec. 5.2].
//
// Measure. The proposal density and the contribution are both taken in the measure mu_M of
// Mitsuba's manifold code: area measure on the non-specular vertices, the specular vertices
// integrated out (their effect is the generalized geometric term [Jakob12, Eq. 9]):
//     T(x -> y) = p_vMF(w'_a | w_a) dw(x_a) / dA(x'_b),
//     f_M(y)    = f_k(y) prod_chains dA(first specular vertex in sampling order of k)/dA(end),
// f_k = Path::contribution_in(k) for the reference strategy k (path.h): f_k dmu_k = f_M dmu_M,
// so the acceptance ratio f(y) T(y->x) / (f(x) T(x->y)) is the same in either measure.
// Q = T / luminance(f_M) with the luminance of the whole path (Mitsuba uses the changed part
// only; the whole path is the exact target luminance).
//
// Glossy vertices (MANIFOLD.md Sec. 1.7): a vertex with glossy lobes is treated as specular
// with probability 1 - P_ns, P_ns = (1 - cos theta_dom) / (1 - cos(theta_dom + theta_diff)),
// theta_dom = atan(-ln(1 - 0.9) alpha^2) (Mitsuba's formula), averaged over the smooth lobes
// (diffuse lobes: 1), Dirac vertices 0. The vertices strictly between a and b and between b and
// c are the ones treated as specular in this proposal (the record fixes them). Propagation
// a -> b and the walk b -> c keep the microfacet normals (offsets) of the glossy ones in their
// local frames (offset manifolds); the proposal is then a density over (x_b, offsets), so f is
// taken with the offset Jacobian |d x_glossy / d(o, x_b)| (manifold::offset_determinant,
// Mitsuba `det`), and T includes the probability of the specular/non-specular choices.
// theta_diff is a constant during a render (avgAngleChangeSurface > 0, or learned before the
// render by learn_avg_angle_change when it is 0): Mitsuba learns it during the first 50000
// proposals, which makes the proposal adaptive (and thread dependent); a value fixed before the
// chains start keeps detailed balance exact.
//
// Endpoints: a = -1 stands for the emitter "supernode" (Mitsuba's vertex 0): x_b = x_0 on an
// area emitter moves by a 2D Gaussian in its tangent plane with sigma = 1 / sqrt(2 pi lambda^2
// p_A) (p_A its position density), projected back onto the emitter along -n (Mitsuba
// perturbPosition), then the chain x_0 .. x_c is re-solved or reconnected; the record has
// l = -1. a = n stands for the sensor supernode (Mitsuba's vertex k) on a finite-aperture
// (thinlens) sensor: x_b = x_{n-1} moves on the lens by the same Gaussian, sigma =
// 1 / sqrt(2 pi lambda^2 p_A) with p_A = 1 / (pi r^2), in the lens plane (the lens is flat,
// the projection is the identity; outside the aperture the move fails), step = -1, then the
// chain x_{n-1} .. x_c is re-solved or reconnected; the record has m = n. (Mitsuba 0.6 would
// re-project the Gaussian point by intersecting a sensor *shape*; its thinlens has none, so
// there this move always fails and only shaped sensors use it.) Supernode moves followed by
// glossy vertices treated as specular between x_b and x_c walk on the offset manifold like the
// interior moves; their offset Jacobian |d x_glossy / d(o, x_b)| has x_b's row replaced by the
// identity with x_b the chain's first vertex (supernode_chain_start, manifold_endpoints.cpp). A
// direction perturbation at the emitter or sensor vertex is chosen as before.
//
// Emitters at infinity (directional, constant, envmap; x_0 with PathVertex::infinite, a
// direction: MANIFOLD.md Sec. 1.2 EPinnedDirection) are chain ends x_c: the walk b -> c starts
// at a pinned direction (the light's direction; a proxy point outside the scene slides in the
// plane perpendicular to it) and re-traces from there. The measure at that end is the one
// pathspace gives the light end: the direction (discrete for a directional light, solid angle
// for an environment), the next vertex in area; so a light-side specular run x_0 .. x_w converts
// dA(x_1) -> dA(x_w) at fixed direction (the generalized G of a pinned-direction start is
// |cos_1| times it), and a camera-side one (an environment reached by a camera path) converts
// dA(x_{w-1}) -> d omega(x_0) (infinite_camera_factor). x_a is never an emitter at infinity and
// the emitter supernode is refused there: a directional light is degenerate in direction, and
// for an environment the direction is the vertex itself (Mitsuba: the supernode only where the
// endpoint is not degenerate). Point lights are pinned positions (their supernode is refused:
// degenerate in position). An orthographic sensor (sensor/orthographic.h, a Dirac direction per
// film point: PathVertex::delta and degenerate on x_{n-1}) is refused rather than supported as a
// pinned-direction end: it is never x_a (not connectible), never x_c (chain_end treats it as
// specular and finds no end), and its supernode move is refused (degenerate); the lens and
// multi-chain perturbations move its film point instead.
//
// A BSDF/shape change along the propagated chain fails the move (Mitsuba: "perhaps a bit
// drastic").
//
// Media (issue 7; MANIFOLD.md Sec. 1.2, 1.6, 1.8). x_a, x_b and x_c may be medium vertices
// (isotropic, HG or any phase function). Edges cross index-matched
// (purely Null) boundaries without a vertex, as the core's edge transport does: the propagation
// and the re-trace of the walked chain use lens.h's retrace_vertex, the walk's projection
// crosses them too (manifold/walk.h). Homogeneous and heterogeneous media.
//   - f: f_k of Path (contribution_in: sigma_s * phase at medium vertices, no cosine there,
//     transmittance on every edge, volume measure at medium vertices), each specular run
//     converted to the area of its end vertex; a medium end vertex moves in the plane
//     perpendicular to its incoming edge (dA_perp; Mitsuba G(): the edge direction as the
//     "normal"): f_k's dA(first specular) dl becomes dV = dA_perp dl.
//   - Direction at a medium x_a: the vMF peak lambda^2 max(1/(4 pi), p_phase(w_a)).
//   - Medium x_b: the propagation keeps the direction and the last segment gets a new length
//     l' = l + dl, dl with the symmetric two-sided exponential density (sigma / 2)
//     exp(-sigma |dl|), sigma = lambda * mean(sigma_t(x_b)) (Mitsuba perturbMediumDistance /
//     pdfMediumPerturbation, monochromatic); l' <= 0, or a surface before l', fails the move.
//     With l' kept the direction maps to dA_perp(x_b), so
//         T = p_vMF(w'_a) * dw/dA_perp(x'_b) * (sigma(x_b) / 2) exp(-sigma |l' - l|)
//     per unit volume at x'_b (dV = dA_perp dl'); dw/dA_perp = 1 / l'^2 for a direct edge.
//     The walk b -> c moves x_b in the plane through x_b and x'_b whose normal is the sum of
//     the old and new incident directions (from x_{b-step}), projected perpendicular to
//     x'_b - x_b (the same plane in the reverse move).
//   - A medium x_c is a pinned chain end (no normal).
//   - Medium vertices treated as specular (Sec. 1.7, Mitsuba nonspecularProbMedium; switch
//     `enableSpecularMedia`): an anisotropic medium vertex is non-specular with probability
//     P_ns = (1 - cos theta_dom) / (1 - cos min(pi, theta_dom + theta_diff_medium)), theta_dom
//     the angle holding half of the HG lobe of g = the phase function's mean cosine (0.5
//     quantile), theta_diff_medium the mean change of the scattering angle at a medium x_b
//     (`avgAngleChangeMedium`, learned by the pilot when 0); P_ns = 1 for g = 0 (isotropic,
//     Rayleigh). A medium vertex treated as specular keeps its direction-space offset
//     m = (s . wo, t . wo, wi . wo) in the frame of its incident direction (constraint.h) and
//     its distance from its predecessor: the predecessor on the x_a side in the propagation
//     a -> b (the scattered direction rebuilt in the new frame), on the x_c side in the walk
//     b -> c (the walk's projection does the same). The proposal is then a density over
//     (x_b, offsets, distances); f is taken with |d x_nonDirac / d(x_b, o, l)|, the product of
//     the fixed-end Jacobians of the parts a .. b and b .. c (offset_jacobian_media,
//     manifold::offset_determinant_fixed_ends), and T includes the treatment probabilities and,
//     for dw -> dA(x_b) through the a -> b chain, the tangent map with the distance coupling
//     (compute_tangents). Mitsuba's random azimuth jitter at such a vertex in the propagation
//     is not done (the kept offset is a deterministic, reversible parametrisation); a frame on
//     the other branch of medium_frame fails the move, as in the walk. Refused: such a vertex
//     next to an emitter at infinity that ends the walked chain (its segment would start at
//     the light's proxy point).
//   - Refused (suitability 0): paths with an edge crossing a mask-like boundary (a Null lobe
//     besides others: PathEdge::partial_crossings), which the retracing cannot follow; Q is 0
//     when a proposal's changed edges have one.
//
// Record. MutationRecord has no extra slots: l = min(a, c), m = max(a, c), added_light = b,
// added_camera = step (+1: towards the camera, importance transport; -1: towards the light).
// The reverse record is the same.

#include "speculum/manifold/walk.h"
#include "speculum/mutation/mutation.h"

#include <cstdint>
#include <vector>

namespace speculum {

class BidirPathSampler;

/// Counters of the manifold perturbation (Mitsuba's statistics, MANIFOLD.md Sec. 5 item 15).
struct ManifoldPerturbationStats {
    uint64_t proposals = 0;
    /// No (a, b, c) found in 1000 tries.
    uint64_t no_record = 0;
    /// Propagation a -> b failed (miss, changed shape or component, total internal reflection).
    uint64_t propagate_failed = 0;
    /// Proposals that needed a walk (|b - c| > 1) and the walks that failed.
    uint64_t walks = 0, walk_failed = 0;
    /// Walk back from the proposal did not return to the source chain.
    uint64_t non_reversible = 0;
    /// Re-tracing the walked chain, visibility, or an invalid proposal path.
    uint64_t reconnect_failed = 0;
    /// Proposals whose depth (index-matched crossings counted, Path::depth) leaves the chains'
    /// range (set_depth_limits): a moved edge gained or lost a crossing.
    uint64_t depth_rejected = 0;
    /// Proposals returned as valid.
    uint64_t generated = 0;
    /// Proposals per transport direction (step +1 = importance, -1 = radiance).
    uint64_t generated_importance = 0, generated_radiance = 0;
    /// Proposals with a medium vertex among x_a .. x_c.
    uint64_t generated_media = 0;
    /// Generated proposals whose fixed end x_c is an emitter at infinity (pinned direction),
    /// and supernode proposals with glossy vertices treated as specular between x_b and x_c.
    uint64_t generated_infinite_end = 0, generated_supernode_glossy = 0;
    /// Generated proposals with a medium vertex treated as specular (strictly between x_a and
    /// x_c, not x_b).
    uint64_t generated_specular_media = 0;
    void merge(const ManifoldPerturbationStats &o);
};

/// von Mises-Fisher distribution on the sphere around +z [Jakob12, Sec. 5.2; Mitsuba vmf.h].
struct VonMisesFisher {
    Float kappa = 0;
    /// kappa whose peak density kappa / (2 pi (1 - exp(-2 kappa))) equals `peak` (1/sr); 0 for
    /// peak <= 1 / (4 pi) (the uniform sphere).
    static VonMisesFisher for_peak(Float peak);
    /// Density (solid angle) of a direction with cos(theta) = `cos_theta` from the axis.
    Float eval(Float cos_theta) const;
    /// Direction around +z.
    Vec3 sample(const Vec2 &u) const;
};

class ManifoldPerturbation final : public Mutator {
public:
    /// `lambda`: Mitsuba's `lambda` / `probFactor` (default 50); larger is a smaller step.
    /// `avg_angle_change_deg`: theta_diff of P_ns in degrees (Mitsuba's initial guess 1);
    /// `avg_angle_change_medium_deg` the same for medium vertices; `specular_media`: whether
    /// anisotropic medium vertices may be treated as specular (Mitsuba enableSpecularMedia).
    ManifoldPerturbation(const Scene &scene, Float lambda = 50, Float avg_angle_change_deg = 1,
                         Float avg_angle_change_medium_deg = 1, bool specular_media = true);
    const char *name() const override { return "manifold"; }
    /// The chains' depth range (MutatorSettings::max_depth, exclude_direct): in media a moved
    /// edge can gain or lose index-matched crossings, which count in Path::depth(); and
    /// whether specular chains are left to the direct pass (exclude_chains).
    void set_depth_limits(int max_depth, bool exclude_direct, bool exclude_chains = false) {
        m_max_depth = max_depth;
        m_exclude_direct = exclude_direct;
        m_exclude_chains = exclude_chains;
    }
    /// 1 for paths of >= 3 vertices (Mitsuba: length >= 4 edges counting its supernodes),
    /// with or without media, except paths with an edge that crosses a mask-like boundary
    /// (a BSDF with a Null lobe besides others: PathEdge::partial_crossings), which the
    /// retracing cannot follow (lens.h retraceable_edges).
    Float suitability(const Path &x) const override;
    bool sample(const Scene &scene, Sampler &rng, const Path &x, Path &y,
                MutationRecord &rec) override;
    /// T / luminance(f_M(proposal)) in the measure mu_M (see the header comment).
    Float Q(const Scene &scene, const Path &source, const Path &proposal,
            const MutationRecord &rec) const override;

    /// Proposal with a given (a, step): the part of `sample` after the choice of a (b and c are
    /// drawn with P_ns). False if b or c does not exist or the move fails. Used by tests.
    bool sample_from(const Scene &scene, Sampler &rng, const Path &x, int a, int step, Path &y,
                     MutationRecord &rec);
    /// b and c for (a, step) when Dirac vertices are specular and every other vertex is not:
    /// next non-specular vertices; false if they do not exist, a is specular or at infinity,
    /// or b is not an interior surface vertex (c may be an emitter at infinity).
    static bool chain_ends(const Path &x, int a, int step, int &b, int &c);
    /// b and c for (a, step) with glossy vertices treated as specular with probability
    /// 1 - P_ns (random numbers from `rng` only for 0 < P_ns < 1).
    bool choose_chain(const Path &x, int a, int step, Sampler &rng, int &b, int &c) const;
    /// P_ns of a surface with microfacet roughness alpha (0: Dirac, infinity: diffuse) for the
    /// mean half-vector change theta_diff (radians).
    static Float nonspecular_prob_surface(Float alpha, Float theta_diff);
    /// P_ns of a medium vertex whose phase function has mean cosine g for the mean change
    /// theta_diff (radians) of the scattering angle: 1 for g = 0.
    static Float nonspecular_prob_medium(Float g, Float theta_diff);
    /// Angle (radians) around the lobe direction that holds half of the mass of a
    /// Henyey-Greenstein phase function with parameter g (MTS_MANIFOLD_QUANTILE_MEDIUM 0.5).
    static Float medium_lobe_angle(Float g);
    /// P_ns of vertex i of x: 0 for Dirac / non-connectible vertices, 1 for endpoints and purely
    /// diffuse BSDFs, the mean over the smooth lobes for other surfaces, and
    /// nonspecular_prob_medium for medium vertices (1 without specular media).
    Float nonspecular_prob(const Path &x, int i) const;
    /// nonspecular_prob of a connectible vertex v (PathVertex::connectible, not delta);
    /// `interior`: v is neither endpoint of its path.
    Float nonspecular_prob_connectible(const PathVertex &v, bool interior) const;
    /// Probability that choose_chain treats the vertices of x strictly between a and b and
    /// between b and c as specular and b, c as non-specular (a, b, c in path order from a).
    Float treatment_prob(const Path &x, int a, int b, int c) const;
    /// Whether x_0 of x can be moved by the position perturbation (an area emitter; Mitsuba:
    /// the emitter supernode is usable only where the endpoint is not degenerate).
    static bool position_perturbable(const Path &x);
    /// Area density (on the emitter) of the position perturbation proposing proposal.x[0]
    /// from source.x[0]: a 2D Gaussian in source's tangent plane with sigma =
    /// 1 / sqrt(2 pi lambda^2 p_A), p_A the emitter's position density, projected along -n.
    Float position_density(const Scene &scene, const Path &source, const Path &proposal) const;
    /// Whether x_{n-1} of x can be moved by the lens position perturbation (a sensor vertex
    /// of a finite-aperture sensor; Mitsuba: the sensor supernode is usable only where the
    /// sensor is not degenerate in position).
    static bool lens_perturbable(const Scene &scene, const Path &x);
    /// Area density (on the lens) of the lens position perturbation proposing
    /// proposal.x[n-1] from source.x[n-1]: a 2D Gaussian in the lens plane with sigma =
    /// 1 / sqrt(2 pi lambda^2 p_A), p_A = sensor.pdf_position; 0 outside the aperture.
    Float lens_density(const Scene &scene, const Path &source, const Path &proposal) const;
    /// sigma of the lens position perturbation (world units); 0 if not applicable.
    Float lens_sigma(const Scene &scene, const Path &x) const;
    /// The offset Jacobian |d x_glossy / d(o, x_b)| of the chain a .. c of y (1 if x_b is the
    /// only non-Dirac vertex strictly between a and c); 0 on a singular configuration. For a
    /// supernode a (-1 or n) the chain is x_b .. x_c with x_b free; for x_c at infinity its
    /// far proxy (fixed_end_vertex).
    static Float offset_jacobian(const Path &y, int a, int b, int c);
    /// offset_jacobian when a medium vertex other than x_b lies strictly between a and c:
    /// |d x_nonDirac / d(x_b, o, l)| = J(a .. b) J(b .. c) with the medium vertices' distances
    /// from their a-side (a .. b) or c-side (b .. c) neighbours (see the header comment).
    static Float offset_jacobian_media(const Path &y, int a, int b, int c);
    /// Vertex i of y as a chain vertex whose chain predecessor is at `pred`: a medium vertex
    /// (frame from its direction to pred, degenerate = false) or a surface vertex (degenerate
    /// if Dirac); false for other kinds or degenerate derivatives.
    static bool chain_vertex(const Path &y, int i, const Vec3 &pred, manifold::ManifoldVertex &v);

    /// Rate sigma = lambda * mean(sigma_t(x_b)) (1/length) of the distance perturbation of a
    /// medium vertex x_b (MANIFOLD.md Sec. 1.8, Mitsuba pdfMediumPerturbation); 0 if x_b is
    /// not a medium vertex or sigma_t is 0 there.
    Float medium_distance_rate(const Path &x, int b) const;
    /// A length change with density (rate / 2) exp(-rate |d|) from u in [0, 1).
    static Float sample_laplace(Float rate, Float u);
    /// Its density (1/length); 0 for rate <= 0.
    static Float laplace_pdf(Float rate, Float d);
    /// Solid-angle density p_w of the old direction x_a -> x_{a+step} (BSDF, emitter, sensor).
    static Float direction_pdf(const Scene &scene, const Path &x, int a, int step);
    /// Transition density T(source -> proposal) in area measure at proposal.x[b] (1/area).
    Float transition_density(const Scene &scene, const Path &source, const Path &proposal,
                             const MutationRecord &rec) const;
    /// The contribution in mu_M (area measure on non-specular vertices) computed from
    /// strategy k's contribution (k = -1: the reference strategy). Spectral. Only the specular
    /// runs between non-specular vertices inside [lo, hi] (hi = -1: the whole path) are
    /// converted; the others stay in strategy k's measure (Q uses the changed range [l, m]).
    /// A run from an emitter at infinity is converted to the light-side measure (the direction
    /// at x_0; see the header comment).
    static Spectrum manifold_contribution(const Scene &scene, const Path &y, int k = -1, int lo = 0,
                                          int hi = -1);
    /// dw(x_a) / dA(x_b) through the specular vertices between a and b of `y` (the generalized
    /// geometric term without the cosine at x_a); n_b the geometric normal at x_b.
    static Float direction_to_area(const Path &y, int a, int b);

    // --- Chain ends (manifold_endpoints.cpp) ----------------------------------------------------
    /// World position of the fixed end x_c of a chain that continues to x_next: x_c.p, or for
    /// an emitter at infinity a proxy point `far` (world units) before x_next against the
    /// light's direction (x_next.p - far n_c).
    static Vec3 endpoint_position(const Path &y, int c, int next, Float far);
    /// The chain start for the emitter at infinity x_c whose chain continues to x_next: a
    /// pinned direction (the light's direction x_c.n) at endpoint_position(y, c, next, far);
    /// `far` must put it outside the scene if the chain is walked (far_distance).
    static manifold::ManifoldVertex direction_endpoint(const Path &y, int c, int next, Float far);
    /// Twice the scene's bounding-box diagonal plus 1: a proxy at this distance before any
    /// scene point lies outside the scene.
    static Float far_distance(const Scene &scene);
    /// The fixed last vertex x_c of an offset-Jacobian chain ending after x_prev: movable in
    /// the plane of x_c's normal (its direction to x_prev for a normal-less point); for an
    /// emitter at infinity a proxy point 1e6 (1 + |x_prev|) before x_prev against the light's
    /// direction, movable in the plane perpendicular to it (the constraint at x_prev then sees
    /// the fixed direction to relative 1e-6).
    static manifold::ManifoldVertex fixed_end_vertex(const Path &y, int c, int prev);
    /// Camera-side conversion at an emitter at infinity u (= 0) ending the specular run u .. w:
    /// f_k of a camera-side strategy is in dA(x_{w-1}) (x_u discrete), f_M in d omega(x_u) (the
    /// light-side measure of a direction at infinity). With the pinned-direction chain u .. w
    /// (x_w moving in the plane of its normal), by reciprocity of the generalized geometric
    /// term [Jakob12, Eq. 9] in the limit of a far x_u,
    ///     dA(x_{w-1}) / d omega(x_u) = (dA_perp(x_u) / dA(x_w)) / G(x_w <-> x_{w-1})
    ///                                = dA(x_{u+1}) / dA(x_w) |cos_{u+1}| / G(x_w <-> x_{w-1}),
    /// and the first ratio is chain_area_ratio(u, w) (manifold.cpp), so this returns
    /// |n_u . n_{u+1}| d^2 / (|cos_w| |cos_{w-1}|) (geometric normals; 0 if degenerate).
    static Float infinite_camera_factor(const Path &y, int u, int w);
    /// First two vertices of the offset-Jacobian chain of an emitter or sensor supernode move
    /// whose free vertex x_b (on the area emitter / the lens) starts the chain: a dummy pinned
    /// point (its row is never used) and x_b as a surface-type vertex in the tangent plane of
    /// x_b.n (emitter normal / camera axis), degenerate = false. offset_determinant(chain, 1)
    /// then replaces b's row by the identity: |d x_glossy / d(o, x_b)| with x_c fixed, as in
    /// the interior case. False if x_b has no normal.
    static bool supernode_chain_start(const Path &y, int b, manifold::ManifoldChain &chain);
    /// Whether (a, b, c) is a supernode move (a = -1 or n) with a non-Dirac vertex of x
    /// strictly between b and c (a glossy vertex treated as specular).
    static bool supernode_with_offsets(const Path &x, int a, int b, int c);

    // --- theta_diff pilot (manifold_pilot.cpp) ----------------------------------------------
    /// Angle (radians) between the generalized half vectors of x_b in x and in y, both in x_b's
    /// local shading frame (Mitsuba's statistic of the half-vector change at x_b); -1 if x_b is
    /// not an interior surface vertex of both or a half vector is undefined.
    static Float half_vector_change(const Path &x, const Path &y, int b);
    /// |angle(x_{b-1} - x_b, x_{b+1} - x_b) in x - the same in y| (radians) at a medium vertex
    /// x_b of both (Mitsuba's statistic for theta_diff of media); -1 otherwise.
    static Float scattering_angle_change(const Path &x, const Path &y, int b);
    /// theta_diff of P_ns in degrees.
    Float avg_angle_change_deg() const { return m_theta_diff * 180 / Pi; }
    /// Sets theta_diff (degrees, > 0). Only the pilot calls it, between proposals: a render's
    /// mutators keep the value they were built with (detailed balance).
    void set_avg_angle_change_deg(Float deg) { m_theta_diff = deg * Pi / 180; }
    /// theta_diff of the medium P_ns in degrees, and its setter (the pilot only).
    Float avg_angle_change_medium_deg() const { return m_theta_diff_medium * 180 / Pi; }
    void set_avg_angle_change_medium_deg(Float deg) { m_theta_diff_medium = deg * Pi / 180; }
    bool specular_media() const { return m_specular_media; }

    Float lambda() const { return m_lambda; }
    const ManifoldPerturbationStats &stats() const { return m_stats; }
    const manifold::WalkStats &walk_stats() const { return m_walk.stats(); }

private:
    bool sample_chain(const Scene &scene, Sampler &rng, const Path &x, int a, int b, int c,
                      int step, Path &y, MutationRecord &rec);
    /// Traces m_scratch[a + step .. b] from m_scratch[a] in direction d through x's specular
    /// and glossy-treated-as-specular vertices; false on a miss or a changed shape/BSDF.
    bool propagate(const Scene &scene, const Path &x, int a, int b, int step, Vec3 d,
                   TransportMode mode, Float dist_b = 0);
    Float position_sigma(const Path &x) const;
    bool perturb_position(const Scene &scene, Sampler &rng, const Path &x, PathVertex &out) const;
    bool perturb_lens(const Scene &scene, Sampler &rng, const Path &x, PathVertex &out) const;
    /// The new direction `d` (in: the incident ray's direction) leaving the medium vertex v =
    /// m_scratch[i] treated as specular: x_i's offset, frame from x_{i-step}, rebuilt in v's
    /// frame from m_scratch[i - step]; false on a frame-branch change.
    bool scatter_medium(const Path &x, int i, int step, const PathVertex &v, Vec3 &d) const;
    bool walk_chain(const Scene &scene, const Path &x, int b, int c, int step, const Vec3 &pb_new,
                    const Vec3 &nb_new, PathVertex *out);

    Float m_lambda;
    /// theta_diff of P_ns (radians), of surfaces and of media.
    Float m_theta_diff;
    Float m_theta_diff_medium;
    bool m_specular_media = true;
    manifold::ManifoldWalk m_walk;
    ManifoldPerturbationStats m_stats;
    std::vector<PathVertex> m_scratch;
    /// The sensor has a finite aperture (the sensor supernode can be chosen).
    bool m_lens_ok = false;
    int m_max_depth = -1;
    bool m_exclude_direct = false;
    bool m_exclude_chains = false;
};

/// The outcome of learn_avg_angle_change.
struct AngleChangePilot {
    /// The learned theta_diff of surfaces and of media (degrees); the given value if it was
    /// not 0, else 1 if nothing was measured.
    Float degrees = 1, medium_degrees = 1;
    /// Seed samples drawn and manifold proposals measured (surface x_b; medium x_b).
    uint64_t samples = 0, measured = 0, medium_measured = 0;
    /// Whether the surface angle was learned: false if it was given or no BSDF of the scene
    /// has a glossy lobe (theta_diff is then never used).
    bool needed = false;
    /// Whether the medium angle was learned: false if it was given, specular media are off,
    /// or no medium of the scene is anisotropic.
    bool medium_needed = false;
};

/// Learns the manifold perturbation's theta_diff (`avgAngleChangeSurface` = 0, and the medium
/// one, `avgAngleChangeMedium` = 0, from the change of the scattering angle at a medium x_b,
/// scattering_angle_change, in the same proposals) in a pilot run
/// whose samples are discarded [Mitsuba learns it online during the first 50000 proposals of
/// the render, which makes the proposal adaptive and breaks detailed balance]. Seed paths from
/// `ps` (seed_sampler_start(seed, i), i < max_samples) are each perturbed once by a manifold
/// perturbation with `ms`' lambda, and theta_diff is the running mean of half_vector_change at
/// x_b over the generated proposals, starting from Mitsuba's guess 1 degree with 50
/// pseudo-samples; the pilot's mutator uses the running mean, updated every 1000 proposals,
/// and stops after max_measured proposals. Single-threaded and deterministic for a fixed seed.
/// Scenes without glossy lobes return at once (needed = false, 1 degree).
/// Unbiasedness: the value depends only on the pilot's random numbers, which the render does
/// not use (the caller passes a seed of its own), and is fixed before the render starts, so
/// conditional on it the render is a Metropolis-Hastings sampler with a fixed kernel that
/// satisfies detailed balance: E[image] = E_theta[E[image | theta]] = the image.
AngleChangePilot learn_avg_angle_change(const Scene &scene, const BidirPathSampler &ps,
                                        const MutatorSettings &ms, uint64_t seed,
                                        uint64_t max_samples = 20000,
                                        uint64_t max_measured = 10000);

} // namespace speculum
