#pragma once
// Veach's lens perturbation [Veach97, Sec. 11.4.2.2]: for paths whose camera end is E S* D,
// offset the film position (density proportional to 1/r on [r1, r2] pixels, uniform angle),
// retrace the camera ray from the same lens point through the same specular components, and
// reconnect the first non-specular vertex x_c to the kept light part x_0 .. x_{c-1}.
//
// Media (issue 7): D may be a medium vertex; the retraced edges cross index-matched boundaries
// as the bidirectional core does and a medium vertex keeps its distance along its edge [Mitsuba
// 0.6 mut_lens / PathEdge::perturbDirection]. That distance is the same in x and y, so its Dirac
// factor is symmetric and drops out of T (the density on the sphere of the kept radius is the
// direction density over t^2: vertex_pdf's volume conversion). The film density is converted
// with the camera's area density without the edge's medium density (PathEdge::pdf_rev: the
// perturbation samples no distance).

#include "speculum/mutation/mutation.h"

namespace speculum {

/// Index c of the first non-delta vertex from the camera end (x_{n-2}, x_{n-3}, ...), or -1 if
/// every interior vertex is delta.
int first_diffuse_from_camera(const Path &x);

/// Area (volume at a medium vertex) density of the camera sampling y_{n-2} from y_{n-1}: the
/// cached densities()[n - 2].pdf_camera without the edge's medium density; 0 if that is 0.
double camera_area_density(const Path &y);

/// Traces the camera side of `x` through film position `film`: a ray from x_{n-1}'s lens point
/// (a pinhole, or a thin lens' point aimed at the film position's in-focus point), through
/// delta vertices with the components of x_{n-2} .. x_{c+1}, to a vertex
/// with a smooth part at index c. Writes out[c .. n-1] (out[n-1]: the sensor with the new film
/// position). False if the ray leaves the film, misses, or the vertex types change.
bool trace_camera_chain(const Scene &scene, const Path &x, const Vec2 &film, int c,
                        PathVertex *out);

/// The shared retracing step: from out[start] along unit direction `d`, visits indices
/// start + step, start + 2 step, ... (step = +1 towards the camera, -1 towards the light) through
/// delta vertices with the components of x's vertices at the same indices, until a vertex with
/// a smooth part (or a medium vertex) at index `stop`. Each edge is retraced by retrace_vertex
/// with x's edge length (medium vertices keep their distance from their predecessor in the
/// trace [as Mitsuba 0.6's PathEdge::perturbDirection]). `mode` is the transport mode of a walk in
/// that direction. False on a miss or a change of vertex type.
bool trace_specular_chain(const Scene &scene, const Path &x, PathVertex *out, int start, int step,
                          int stop, Vec3 d, TransportMode mode);
/// The same from an already traced vertex out[first] (reached along `d`).
bool trace_specular_chain_from(const Scene &scene, const Path &x, PathVertex *out, int first,
                               int step, int stop, Vec3 d, TransportMode mode);

/// Retraces one edge (media scenes; without media: trace_vertex). From `ray` (origin `origin`,
/// unit direction ray.d, starting in `medium`) to a vertex of the kind of `like` (the source
/// path's vertex at that index): index-matched boundaries whose BSDF is purely Null are crossed
/// without a vertex (as edge_transport crosses them); a Medium `like` becomes a Medium vertex at
/// distance `dist` from `origin` (the source edge's length kept), in the medium reached there,
/// if no other surface comes first; a Surface `like` becomes the first other surface hit, with
/// PathVertex::medium the medium it is reached in. PathVertex::beta is set to 1: the
/// bidirectional mutation continues walks from kept vertices with their beta as the running
/// throughput, and a media walk ends when that is black (continue_subpath), so a retraced vertex
/// must not carry the zero default. False on a miss, a blocked medium vertex, a
/// medium vertex in vacuum or more than 64 crossings.
bool retrace_vertex(const Scene &scene, Ray ray, const Medium *medium, const Vec3 &origin,
                    const PathVertex &like, Float dist, PathVertex &out);
/// The same leaving vertex `from` in unit direction `d` (its offset ray and medium).
bool retrace_vertex(const Scene &scene, const PathVertex &from, const Vec3 &d,
                    const PathVertex &like, Float dist, PathVertex &out);
/// Whether edges lo .. hi - 1 of `p` (edge i: x_i - x_{i+1}) cross no boundary retrace_vertex
/// would stop at (PathEdge crossings of a mask-like BSDF with other lobes besides Null): the
/// edges a perturbation retraced must satisfy this in both directions of a move.
bool retraceable_edges(const Path &p, int lo, int hi);

/// Whether path `y` has a depth (Path::depth(), index-matched crossings counted) that the
/// chains may hold: at most `max_depth` (-1: unbounded), and above 2 with `exclude_direct`; with
/// `exclude_chains` also not a specular chain (specular_chain_path), which the direct pass
/// renders then.
bool depth_allowed(const Path &y, int max_depth, bool exclude_direct, bool exclude_chains);

/// Continues a retraced chain through a Dirac vertex `v` (hit along unit direction `d`) with
/// the same delta component as before (v.component; -1 = any): sets v.si.wi, v.delta and
/// v.sampled_flags and replaces `d` by the deterministic outgoing direction (world space). False
/// if `bsdf` (v's) has no such discrete lobe there.
bool follow_delta_component(PathVertex &v, const BSDF &bsdf, TransportMode mode, Vec3 &d);

class LensPerturbation final : public Mutator {
public:
    explicit LensPerturbation(const PerturbationSizes &s) : m_sizes(s) {}
    const char *name() const override { return "lens"; }
    Float suitability(const Path &x) const override;
    bool sample(const Scene &scene, Sampler &rng, const Path &x, Path &y,
                MutationRecord &rec) override;
    /// T = g(|film_y - film_x|) film_area pdf_camera(y_{n-2}) (the film density converted to
    /// area measure at y_{n-2}; specular steps are deterministic), over luminance(f_c(y)) (the
    /// camera-side measure of the retraced chain).
    Float Q(const Scene &scene, const Path &source, const Path &proposal,
            const MutationRecord &rec) const override;
    const PerturbationSizes &sizes() const { return m_sizes; }

private:
    PerturbationSizes m_sizes;
    std::vector<PathVertex> m_scratch;
};

} // namespace speculum
