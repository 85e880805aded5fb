#pragma once
// A full path as the state of a path-space Markov chain (Veach's MLT, ERPT, manifold
// exploration) [Veach97, Ch. 11; after the role of Mitsuba 0.6's bidir/path.h].
//
// Measure. A path x_0 .. x_{n-1} (light to camera) with delta (specular) vertices has no
// area-measure contribution; its state includes which vertices scatter through a delta lobe
// (PathVertex::delta, and the sampled component). Each bidirectional strategy k (k light
// vertices) defines a measure mu_k: area measure on every vertex, except that a vertex found
// through a delta lobe carries that lobe's Dirac factor in the direction strategy k samples it
// (from the light side for vertices before the connection, from the camera side after it).
// In mu_k the contribution is
//     f_k(x) = C_k(x) p_k(x),
// C_k the unweighted contribution of strategy k (the BDPT estimator f / p_k) and p_k its density
// with the Dirac factors dropped (discrete probabilities in their place), as the MIS weights
// treat them [Veach97, Sec. 10.3.5]. Across a mirror mu_k does not depend on k; across a
// refraction the light-side and camera-side Dirac factors differ by a Jacobian (eta^2 and
// cosines), so f_j / f_k is a geometric (colourless) factor. Ratios f / T of a contribution and
// a proposal density expressed in the same mu_k do not depend on k: every mutation forms its
// Q = T / luminance(f) in the measure of the strategy its retracing corresponds to. Without
// delta vertices all f_k equal path_contribution().
#include "speculum/pathspace/bidir.h"

#include <vector>

namespace speculum {

class Scene;

/// A full path x_0 (emitter endpoint, possibly at infinity) .. x_{n-1} (sensor endpoint), light
/// to camera: the state of path-space Markov chains. Caches per-vertex densities (from both
/// sides), the reference contribution and the film position, so mutations can form
/// f(y) / T ratios in which delta (specular) factors cancel.
class Path {
public:
    std::vector<PathVertex> x;
    int n = 0;

    /// Copies the vertices (as connect(..., full_path) or BidirPathSampler::rebuild produce
    /// them) and recomputes all caches. An emitting surface at x_0 becomes an Emitter endpoint.
    /// Interior vertices are Surface or Medium vertices. In a scene with media the media are
    /// propagated from the sensor (PathVertex::medium of surface vertices: the medium they are
    /// reached in from the camera side); a Medium vertex must lie in the medium the path reaches
    /// it in, and every edge's transmittance enters the contribution.
    /// Returns false if the path is not a valid path (no valid strategy, zero or non-finite
    /// contribution, or off the film). Does not test visibility.
    bool assign(const Scene &scene, const PathVertex *v, int count);
    /// Recomputes the caches after x[0..n) were edited in place; false as assign().
    bool update(const Scene &scene);

    int edges() const { return n - 1; }
    /// Depth in Mitsuba 0.6's sense: edges plus the index-matched boundaries they cross
    /// (Connection::depth); edges() without media.
    int depth() const { return m_depth; }
    /// Film position (full-film pixel coordinates) of the sensor endpoint, from its edge.
    Vec2 film_pos() const { return m_film_pos; }
    /// The path's colour: f(x) / luminance(f(x)) (scale-free; f in any measure). MLT splats
    /// b * relative_weight().
    Spectrum relative_weight() const { return m_f / m_f.luminance(); }
    /// Whether vertex i scatters through a delta lobe (specular), as the mutations classify it.
    bool is_specular(int i) const { return x[i].delta; }
    /// Whether vertex i can end a deterministic connection (a smooth BSDF part, or an endpoint).
    bool is_connectible(int i) const { return !x[i].delta && x[i].connectible(); }
    /// Whether the path has a medium vertex or an edge through a participating medium. The
    /// bidirectional mutation samples media (distances, index-matched crossings); the lens,
    /// caustic and multi-chain perturbations retrace such paths keeping each medium vertex's
    /// distance, the distance perturbation moves medium vertices, and the manifold perturbation
    /// takes medium vertices as non-specular chain ends (mutation/manifold.h).
    bool touches_media() const { return m_touches_media; }
    /// Transmittance of edge x_i - x_{i+1} (media and index-matched boundaries; 1 in vacuum).
    const Spectrum &edge_transmittance(int i) const { return m_edges[i].transmittance; }
    /// Edge x_i - x_{i+1} as path_densities evaluated it (its densities pdf_fwd / pdf_rev are
    /// factors of densities()[i + 1].pdf_light / densities()[i].pdf_camera; 1 in vacuum).
    const EdgeTransport &edge(int i) const { return m_edges[i]; }

    /// Contribution f_k0 in the measure of the reference strategy k0 (see the header comment);
    /// spectral. Its colour (relative_weight) does not depend on the measure.
    const Spectrum &contribution() const { return m_f; }
    Float luminance() const { return m_f.luminance(); }
    /// Densities of every vertex from the light and the camera side (path_densities with
    /// Path::strategy_options()).
    const MisVertex *densities() const { return m_mis.data(); }
    /// Whether strategy k (k light vertices) can generate this path / its density p_k.
    bool strategy_valid(int k) const;
    double strategy_density(int k) const;
    /// C_k = f_k / p_k: the unweighted contribution of strategy k, recomputed from the geometry
    /// (BSDFs, emission, importance and the cached densities) [Veach97, Eq. 10.7].
    Spectrum strategy_contribution(const Scene &scene, int k) const;
    /// f_k = C_k p_k, the contribution in the measure of strategy k (see the header comment).
    Spectrum contribution_in(const Scene &scene, int k) const {
        return strategy_contribution(scene, k) * strategy_density(k);
    }
    /// The reference strategy k0 of contribution(): the valid one with most light vertices (a
    /// function of the delta configuration only).
    int reference_strategy() const { return m_k0; }

    /// The strategies the path-space code counts: s = 0 (hitting an emitter) and t = 1, no
    /// next-event estimation (vertices are found by walks, so pdf_direct is not used).
    static const StrategyOptions &strategy_options();

private:
    std::vector<MisVertex> m_mis;
    std::vector<EdgeTransport> m_edges;
    bool m_touches_media = false;
    int m_depth = 0;
    Spectrum m_f;
    Vec2 m_film_pos;
    int m_k0 = -1;
};

// --- Helpers the mutations share -------------------------------------------------------------

/// Scattering / emission / importance factor of `v` between `prev` (null at endpoints) and
/// `next`, including |cos| at v towards next; a delta vertex gives its discrete weight
/// (Measure::Discrete). Emitters at infinity give their radiance (no cosine).
Spectrum path_vertex_factor(const Scene &scene, const PathVertex &v, const PathVertex *prev,
                            const PathVertex &next, TransportMode mode);
/// Mutual visibility of two path vertices (offset shadow ray; vertices at infinity are
/// directions). In a scene with media: the segment through media and index-matched boundaries
/// is open and its transmittance nonzero.
bool path_visible(const Scene &scene, const PathVertex &a, const PathVertex &b);
/// Whether every interior vertex of `y` is specular (E S+ L, and E L): then no edge joins two
/// connectible vertices and only s = 0, a camera path hitting the emitter through the Dirac
/// chain, samples it. The MCMC integrators' direct pass renders these paths by tracing camera
/// rays through the chain (render_direct, DirectChains) in scenes without media.
bool specular_chain_path(const Path &y);
/// Traces a ray from vertex `from` in unit world direction `d` and fills `out` with the surface
/// vertex it hits (kind, si, p, n; no densities). On a miss, `allow_environment` makes `out` the
/// scene's environment at infinity (if any). Returns false on a miss otherwise.
bool trace_vertex(const Scene &scene, const PathVertex &from, const Vec3 &d, PathVertex &out,
                  bool allow_environment = false);
/// The same along a given ray (no environment).
bool trace_vertex(const Scene &scene, const Ray &ray, PathVertex &out);

} // namespace speculum
