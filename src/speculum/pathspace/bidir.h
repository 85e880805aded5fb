#pragma once
// The bidirectional core: random walks from the camera and from the lights, densities of a vertex
// given its neighbours, connections of two subpaths with their contribution, the MIS weight of
// an (s, t) strategy, and verification of cached densities [Veach97, Ch. 10].
//
// Notation: s light vertices y_0..y_{s-1}, t camera vertices z_0..z_{t-1}; the full path is
// x_0..x_{n-1} = y_0..y_{s-1}, z_{t-1}..z_0 (light to camera), n = s + t vertices, n - 1 edges.
// t = 0 (a light path hitting the lens) is not a strategy here (as in pbrt-v4); the weights of
// the other strategies account for that. For light tracing alone, s = 1, t = 1 with an emitter
// at infinity is (StrategyOptions::infinite_light_image): the environment seen by the camera.

#include "speculum/bsdf/bsdf.h"
#include "speculum/pathspace/vertex.h"

#include <optional>

namespace speculum {

class Scene;
class Sensor;
class Sampler;
struct EmitterRaySample;

// --- Densities ------------------------------------------------------------------------------

/// Unit direction from `from` to `to` (vertices at infinity are directions).
Vec3 edge_direction(const PathVertex &from, const PathVertex &to);
/// Squared distance between two vertices; 1 when one is at infinity (its measure is solid
/// angle, so the edge's geometry term has no 1/d^2).
Float edge_dist2(const PathVertex &a, const PathVertex &b);

/// Converts a solid-angle density at `from` towards `to` into area measure at `to`
/// (|cos| at `to` / distance^2; no cosine at point-like vertices). Towards a vertex at infinity
/// the density stays in solid angle; from one, `pdf_w` is the disk's area density and only the
/// |cos| at `to` is applied.
Float convert_to_area(Float pdf_w, const PathVertex &from, const PathVertex &to);

/// Density (area measure at `next`) that vertex `v`, reached from `prev` (null for endpoints),
/// samples `next` through its smooth lobes (BSDF), or its emission / importance direction.
/// `mode` is the transport mode of the walk that would do the sampling.
Float vertex_pdf(const Scene &scene, const PathVertex &v, const PathVertex *prev,
                 const PathVertex &next, TransportMode mode);

/// The scattering / emission / importance factor of `v` between `prev` (null at endpoints) and
/// `next`, including |cos| at v towards next (BSDFs include it; endpoints multiply it here);
/// BSDFs are evaluated in `measure` (Discrete: a delta lobe's discrete weight). Emitters at
/// infinity give their radiance along the direction (the |cos| belongs to the receiver).
Spectrum vertex_factor(const Scene &scene, const PathVertex &v, const PathVertex *prev,
                       const PathVertex &next, TransportMode mode,
                       Measure measure = Measure::SolidAngle);
/// Mutual visibility of two vertices: a shadow ray offset at both ends; towards a vertex at
/// infinity an unbounded ray along its direction.
bool vertices_visible(const Scene &scene, const PathVertex &a, const PathVertex &b);

/// Positional density of the light-tracing walk choosing emitter point `v` (emitter selection
/// included).
Float light_origin_pdf(const Scene &scene, const PathVertex &v);

/// The endpoint at the origin of a ray sampled on the finite emitter `e` (chosen with
/// probability `pmf`): position, normal, uv, ray offset, delta flag, pdf_fwd = rs.pdf_a * pmf
/// (area density, emitter selection included) and beta = 1 / pdf_fwd. Light walks start on it;
/// specular manifold sampling ends on it.
PathVertex emitter_endpoint(const Emitter *e, const EmitterRaySample &rs, Float pmf);

// --- Media ----------------------------------------------------------------------------------
// In a scene with media (Scene::has_media()) a segment between two vertices runs through the
// media and crosses index-matched (Null-lobe) boundaries: those never become path vertices; a
// walk passes them (choosing their Null lobe) and a connection crosses them with the Null
// lobe's weight, so one physical path has one vertex list for every strategy [Mitsuba 0.6
// keeps walk-sampled null interactions and collapses connections through them
// (pathConnectAndCollapse); skipping them in the walks too keeps the MIS densities of all
// strategies over the same vertices]. Without media nothing here is evaluated: segments are
// vacuum, visibility is a shadow ray, and null surfaces stay delta vertices as before.

/// Whether the surface separates media (declares an interior or exterior): only crossing such a
/// surface changes the current medium [Mitsuba 0.6 Intersection::isMediumTransition].
bool is_medium_transition(const SurfaceInteraction &si);
/// The medium a segment leaving `v` in unit direction `d` starts in: a Medium vertex's own, the
/// surface side d points to (or, for a surface that declares no media, the medium the walk
/// arrived in, PathVertex::medium), the sensor's or the emitter's medium (null: vacuum).
const Medium *vertex_medium(const Scene &scene, const PathVertex &v, const Vec3 &d);

/// Transport along the straight segment between two vertices (see "Media" above).
struct EdgeTransport {
    /// No blocking surface between the vertices.
    bool open = false;
    /// Transmittance of the media times the Null-lobe weights of crossed boundaries.
    Spectrum transmittance{0};
    /// Edge densities (PathEdge::pdf_fwd / pdf_rev) of a walk from `a` stopping at `b`, and of
    /// a walk from `b` stopping at `a`.
    Float pdf_fwd = 0, pdf_rev = 0;
    /// The medium the segment ends in at `b` (after its boundary crossings).
    const Medium *end_medium = nullptr;
    /// Some piece of the segment runs through a medium.
    bool through_medium = false;
    /// Index-matched boundaries crossed.
    int crossings = 0;
    /// Of those, boundaries whose BSDF has lobes besides Null (a mask): a walk may also scatter
    /// there, so the perturbations' retracing (mutation/lens.h) never crosses them.
    int partial_crossings = 0;
};

/// Evaluates the segment a-b: in a scene with media by tracing through index-matched
/// boundaries (at most 64) and the media's exact densities (Medium::eval_density, so
/// deterministic also for heterogeneous media); without media a shadow ray (densities 1).
/// `mode` is the transport mode of a walk from `a` to `b` (it weighs the Null lobes' choice).
EdgeTransport edge_transport(const Scene &scene, const PathVertex &a, const PathVertex &b,
                             TransportMode mode = TransportMode::Importance);

// --- Random walks ---------------------------------------------------------------------------

struct WalkSettings {
    /// Most vertices of the subpath, endpoint included; index-matched crossings count as
    /// vertices (PathVertex::depth < max_vertices).
    int max_vertices = 8;
    /// Vertex count at which Russian roulette starts (Mitsuba's rrDepth counts edges).
    int rr_depth = 5;
    /// Whether index-matched crossings count towards max_vertices (Mitsuba's maxDepth); the
    /// bidirectional mutation asks for an exact number of vertices instead.
    bool count_crossings = true;
};

/// A camera subpath through film position `film_pos` (full-film pixel coordinates), radiance
/// transport; returns the vertex count (0 if the camera produced no ray).
int camera_subpath(const Scene &scene, Sampler &sampler, const Vec2 &film_pos,
                   const WalkSettings &cfg, Subpath &path);
/// A light subpath: an emitter chosen by the scene's table, a ray from it, importance transport.
/// Infinite emitters (environment, directional) start with a vertex at infinity.
int light_subpath(const Scene &scene, Sampler &sampler, const WalkSettings &cfg, Subpath &path);

/// Continues a subpath (path.n >= 2, its last vertex a Surface or Medium vertex reached from
/// path[n - 2]) by sampling the last vertex's BSDF or phase function and walking on (media,
/// index-matched boundaries, Russian roulette from cfg.rr_depth) up to cfg.max_vertices; the
/// last vertex's delta / component / sampled_flags are set by the new sample. Returns the
/// vertex count. The bidirectional mutation's extension of kept path ends.
int continue_subpath(const Scene &scene, Sampler &sampler, TransportMode mode,
                     const WalkSettings &cfg, Subpath &path);

// --- Connections and MIS --------------------------------------------------------------------

/// The per-vertex densities of a full path, light to camera, that MIS weights read.
struct MisVertex {
    Float pdf_light = 0;  ///< Density of x_i generated from the light side.
    Float pdf_camera = 0; ///< Density of x_i generated from the camera side.
    bool delta = false;   ///< x_i scatters through a delta lobe.
    bool degenerate = false;
    /// x_0 only: area density of next-event estimation choosing x_0 from x_1 (0: not used).
    /// The s = 1 strategy's density uses it instead of pdf_light when it differs (a sphere
    /// light sampled by its visible cone) [Mitsuba 0.6 bdpt with sampleDirect].
    Float pdf_direct = 0;
    /// x_0 is at infinity (its densities are in solid angle).
    bool infinite = false;
    /// x_0 lies on an index-matched boundary in a scene with media (an area light whose shape
    /// has no BSDF but declares media): camera walks pass such surfaces without a vertex, so
    /// s = 0 is no strategy for it (see emitter_on_null_boundary).
    bool unhittable = false;
};

/// Whether emitter `e` lies on an index-matched (Null-lobe) boundary of a scene with media,
/// which camera walks cross without a vertex (MisVertex::unhittable).
bool emitter_on_null_boundary(const Scene &scene, const Emitter *e);

struct StrategyOptions {
    /// t = 1 strategies (splatting) are used (Mitsuba's lightImage).
    bool light_image = true;
    /// s = 0 strategies (camera paths that hit an emitter) are used.
    bool hit_emitter = true;
    /// Only the t = 1 strategies are used (light tracing, no MIS).
    bool light_tracing_only = false;
    /// The s = 1 strategies sample the emitter point by next-event estimation (their density
    /// is MisVertex::pdf_direct of x_0).
    bool sample_direct = true;
    /// With light_tracing_only: s = 1, t = 1 for a non-delta emitter at infinity, i.e. the lens
    /// sees the environment directly. y_0 is the direction n the light travels (density in solid
    /// angle, light_origin_pdf); the connection takes a lens point z_0 (uniform on the aperture,
    /// a delta for a pinhole) and the ray from z_0 along -n, contribution
    /// Le(n) W(z_0, -n) |cos theta_lens| / p(n). Mitsuba 0.6's ptracer reaches the same paths by
    /// emitting from the scene's bounding sphere and connecting that point to the camera.
    bool infinite_light_image = false;
    /// The specular-manifold-sampling strategy (sms.h) runs beside these: paths it owns
    /// (`sms_owns`: an area emitter point, one Dirac specular vertex, then a non-specular surface
    /// vertex) get weight 0 from every (s, t) strategy, all other weights are unchanged.
    bool sms_partition = false;
    /// With sms_partition: the longest path (edges) SMS owns (-1: unbounded; SmsSettings).
    int sms_max_depth = -1;
    /// With sms_partition: the most specular vertices of SMS's light-end chains
    /// (SmsSettings::max_specular).
    int sms_max_specular = 1;
    /// With sms_partition: light-end paths whose density ratio exceeds this stay with s = 0
    /// (sms_light_end_takes; SmsSettings::hit_ratio; 0: none).
    Float sms_hit_ratio = 0;
    /// The interior SMS strategy runs too: paths it owns (sms_interior_index, paths that only
    /// s = 0 samples otherwise) get weight 0 here.
    bool sms_interior = false;
};

/// Whether strategy k (k light vertices) can sample the full path `x` of n vertices.
bool strategy_valid(const MisVertex *x, int n, int k, const StrategyOptions &opts);
/// Power-heuristic weight [Veach97, Eq. 10.9 with beta = 2] of strategy s for path x, computed
/// from ratios of neighbouring strategies' densities.
Float mis_weight(const MisVertex *x, int n, int s, const StrategyOptions &opts);

/// Result of one (s, t) connection.
struct Connection {
    /// Unweighted contribution f(x) / p_{s,t}(x) (throughputs, connection factors).
    Spectrum value;
    Float weight = 0;
    /// t = 1: the film position to splat to.
    Vec2 film_pos;
    /// The path's depth in Mitsuba 0.6's sense: edges, plus one per index-matched boundary
    /// crossed (s + t - 1 without media). Integrators compare it with maxDepth.
    int depth = 0;
    bool valid = false;
};

/// Connects the first s light vertices with the first t camera vertices; s = 1 and t = 1 sample
/// a fresh endpoint when `sample_direct` (Mitsuba's sampleDirect) and reuse y_0 / z_0
/// otherwise. Tests visibility. `mis_path` (optional, capacity s + t) receives the full path's
/// densities; `full_path` (optional, capacity s + t) receives copies of the path's vertices,
/// light to camera, with the strategy's fresh endpoints.
Connection connect(const Scene &scene, Sampler &sampler, Subpath &light, int s, Subpath &camera,
                   int t, bool sample_direct, const StrategyOptions &opts,
                   MisVertex *mis_path = nullptr, PathVertex *full_path = nullptr);

// --- Full paths -----------------------------------------------------------------------------

/// Measurement contribution f(x) of a full path x_0 (on an emitter) .. x_{n-1} (on the lens)
/// in area measure [Veach97, Eq. 8.7], radiance form with shading normals: Le |cos_g x_0|,
/// each interior vertex's BSDF (radiance mode, with its shading cosine towards the light side)
/// times its geometric cosine towards the camera side, 1 / d^2 per edge, and the sensor's
/// W |cos|. Medium vertices contribute sigma_s times the phase function and no cosine, each
/// edge its transmittance (in volume measure at medium vertices) [Veach97, Sec. 3.6.1;
/// Pauly et al. 2000]. Paths with delta vertices have no strategy-independent area form: zero.
Spectrum path_contribution(const Scene &scene, const PathVertex *x, int n);
/// Recomputes the densities of every vertex of a full path from its geometry (from the light
/// side and from the camera side), as connect() assembles them from cached and updated values.
/// In a scene with media every density includes its edge's density (PathEdge::pdf_fwd/pdf_rev,
/// recomputed by edge_transport); `edges` (optional, n - 1 entries) receives each edge
/// x_i - x_{i+1} (without media: open, transmittance and densities 1, visibility untested).
void path_densities(const Scene &scene, const PathVertex *x, int n, const StrategyOptions &opts,
                    MisVertex *out, EdgeTransport *edges = nullptr);
/// Density of strategy s (s light vertices) sampling path x: the product of the light-side
/// densities of x_0..x_{s-1} and the camera-side densities of x_s..x_{n-1}.
double strategy_density(const MisVertex *x, int n, int s, const StrategyOptions &opts);

// --- Verification ---------------------------------------------------------------------------

/// Recomputes every cached density (pdf_fwd, pdf_rev) and throughput of a subpath from its
/// geometry and compares them with relative tolerance `tol`; returns an empty string when all
/// agree, otherwise a description of the first mismatch [Mitsuba 0.6 libbidir/verification].
std::string verify(const Scene &scene, const Subpath &path, TransportMode mode, double tol = 1e-4);

} // namespace speculum
