#pragma once
// Specular chains and their per-vertex constraints [Jakob12, Sec. 4.1-4.2]. A chain
// x_0..x_n has a fixed first vertex (pinned position or pinned direction), specular interior
// vertices (reflection, refraction, index-matched transmission) and a movable last vertex that
// slides in a plane. This library holds no MLT state: the same chain, Jacobian, solver and walk
// serve the manifold perturbation and manifold next-event estimation.
//
// Decisions (MANIFOLD.md Sec. 6), stated once here:
// - Half vector: unit length, h = (wi + eta wo) / |wi + eta wo| (ME 2012 / Mitsuba 0.6, SMS), not
//   the slope form H / (H.n). Constraint, offsets and Jacobian all use it. Index-matched
//   transmission (refraction with eta = 1) uses the unnormalised H = wi + wo and demands H = 0,
//   since normalising is singular there.
// - eta is the BSDF's interior/exterior ratio and is inverted when wi lies on the inside,
//   wi . n_g < 0; reflection/refraction is classified with the geometric normal,
//   (n_g . wi)(n_g . wo) < 0 means refraction (Mitsuba `SpecularManifold::init`).
// - The tangent coordinates are Mitsuba's: dp/du, dp/dv orthonormalised by Gram-Schmidt (dp/du
//   normalised first) with the same linear map applied to dn/du, dn/dv; the constraint is
//   c_i = (s . h, t . h) - o_i with the *unnormalised* shading tangents
//   s = dp/du - (dp/du . n) n, t = dp/dv - (dp/dv . n) n (n the shading normal). Second
//   derivatives of p are neglected [Jakob12, App. A].
// - Offsets o_i (glossy vertices treated as specular, Sec. 1.7): o_i is the vertex's current
//   value, frozen when the chain is built (`store_offsets`), held constant in the (s, t)
//   coordinates for the Jacobian, and enforced by `project` through the stored microfacet
//   normal m written in the orthonormal shading frame (s^, n x s^, n), as Mitsuba. For Dirac
//   vertices o_i ~ 0 and m ~ (0, 0, 1). With shading normals that differ from n_g on a glossy
//   vertex these two readings of the offset agree only to first order (as in Mitsuba).
// - Normal and bump maps are ignored: the constraint uses the shape's interpolated shading
//   normal and its derivatives, as the reference does; on bump-mapped specular surfaces the
//   manifold is then that of the un-bumped surface (inconsistent with the BSDF, a known gap).
// - The offset frame is built from dp/du (as Mitsuba); a UV-free continuous frame is a gap.
// - The probability of treating a glossy vertex as specular (and with it the Beckmann-quantile
//   question of MANIFOLD.md Sec. 1.7) belongs to the manifold perturbation, not to this library:
//   here a vertex is Dirac or "glossy treated as specular" through `degenerate` only.
// - Tangent frames of the endpoint planes (movable, pinned direction) come from
//   `coordinate_system(n)`; every result that leaves the library (G, det, positions) is
//   independent of that choice.
// - Medium vertices (MANIFOLD.md Sec. 1.2 "Medium vertex", Sec. 1.8; [Jakob12, Sec. 6];
//   Mitsuba 0.6 `SpecularManifold`, type EMedium): a direction-space offset constraint
//   c_i = (s(wi) . wo, t(wi) . wo) - o_i with wi = unit(x_{i-1} - x_i), wo = unit(x_{i+1} - x_i)
//   and (s, t) = `medium_frame(wi)`, Mitsuba's branch construction of `coordinateSystem`
//   (t = (wi.z, 0, -wi.x)/|.| if |wi.x| > |wi.y| else (0, wi.z, -wi.y)/|.|, s = t x wi). The
//   local coordinates of a medium vertex are (dp/du, dp/dv) = medium_frame(wi) at the time the
//   vertex is built (2 of its 3 degrees of freedom; the distance along the ray is perturbed
//   separately), with dn/du = s/d_i, dn/dv = t/d_i stored as Mitsuba does (the blocks do not use
//   them). A, B contain the exact derivatives of the frame (s, t) through wi; the medium vertex
//   is always "glossy treated as specular" (degenerate = false). The offset is stored as
//   m = (s . wo, t . wo, wi . wo) and `offset_scatter` rebuilds wo = s m_0 + t m_1 + wi m_2 in
//   the new frame (the scattering angle is preserved rigidly). The frame is discontinuous where
//   |wi.x| = |wi.y| (the branch switches): Mitsuba ignores this; here a projection whose medium
//   vertex changes branch is rejected (`ManifoldVertex::frame_branch`), so a walk stays on one
//   smooth piece of the manifold (a deviation, recorded in WalkStats::proj_frame_branch).
// - Medium distance coupling (a deviation from Mitsuba 0.6, which is inconsistent here): the
//   projection keeps a medium vertex at its distance from its predecessor, so to first order it
//   moves by S q (frame coordinates) plus w (w . dx_{i-1}) along its incoming direction w.
//   Mitsuba's tridiagonal tangent map ignores the along-ray part, which is wrong whenever the
//   predecessor moves (G off by up to 10% on surface -> medium -> surface chains, and the walk's
//   predictor only first-order right). `compute_tangents` includes the coupling for such chains
//   (dense solve) and is unchanged (block Thomas) for all others; the blocks A, B, C remain the
//   plain partial derivatives of Mitsuba. The offset Jacobian of chains with medium vertices
//   (geometric.h `offset_determinant_fixed_ends`) includes it through the distance rows.

#include "speculum/geometry/interaction.h"
#include "speculum/manifold/solver.h"

#include <vector>

namespace speculum {
class Shape;
class BSDF;
} // namespace speculum

namespace speculum::manifold {

enum class VertexType {
    /// Fixed position (the usual first vertex); block row [0 I 0].
    PinnedPosition,
    /// Fixed direction x_0 -> x_1 (directional emitter, orthographic sensor); x_0 slides in the
    /// plane perpendicular to `n` (= the fixed direction).
    PinnedDirection,
    /// Last vertex: moves in the plane through `p` with normal `n`; no constraint row.
    Movable,
    /// Specular reflection, eta = 1.
    Reflection,
    /// Specular refraction with eta != 1.
    Refraction,
    /// Refraction through an index-matched interface (eta = 1): constraint H = wi + wo = 0.
    IndexMatched,
    /// Medium scattering vertex: direction-space constraint (s(wi) . wo, t(wi) . wo) - o.
    Medium,
};

const char *to_string(VertexType t);

/// One vertex of a specular chain, in Mitsuba's `SimpleVertex` form.
struct ManifoldVertex {
    VertexType type = VertexType::PinnedPosition;
    /// Position (world space).
    Vec3 p;
    /// Unit geometric normal (surface vertices); zero otherwise.
    Vec3 n_g;
    /// Unit shading normal (surface vertices), plane normal (movable), fixed direction (pinned
    /// direction), or the surface normal of a pinned position on a surface (zero for a point).
    Vec3 n;
    /// Orthonormal tangent frame of the local (u, v) coordinates (Gram-Schmidt of the shape's
    /// dp/du, dp/dv; `coordinate_system(n)` for movable and pinned-direction vertices).
    Vec3 dpdu, dpdv;
    /// Derivatives of the unit shading normal in the same orthonormal coordinates (1/length).
    Vec3 dndu, dndv;
    /// The BSDF's interior/exterior index of refraction (refraction); 1 otherwise.
    Float eta = 1;
    /// Offset microfacet normal in the orthonormal local shading frame, oriented towards n_g.
    Vec3 m{0, 0, 1};
    /// Offset in the constraint coordinates: c_i = (s . h, t . h) - o.
    Vec2 o;
    /// Shape the vertex lies on; projection requires the same shape (surface vertices).
    const Shape *shape = nullptr;
    const BSDF *bsdf = nullptr;
    /// True for a Dirac vertex, false for a glossy vertex treated as specular (offset manifold).
    bool degenerate = true;
    /// Ray-origin offset along n_g (SurfaceInteraction::offset_eps); 0 for points.
    Float offset_eps = 0;
    /// Medium vertices: the branch of `medium_frame` used by the local frame (0: |wi.x| > |wi.y|).
    int frame_branch = 0;

    /// World displacement of the vertex for local coordinates (du, dv).
    Vec3 map(const Vec2 &d) const { return dpdu * d.x + dpdv * d.y; }
    bool is_surface() const {
        return type == VertexType::Reflection || type == VertexType::Refraction ||
               type == VertexType::IndexMatched;
    }
};

using ManifoldChain = std::vector<ManifoldVertex>;

/// Orthonormalises dp/du, dp/dv by Gram-Schmidt (dp/du first) and applies the same map to
/// dn/du, dn/dv. False if dp/du or the orthogonalised dp/dv has zero length.
bool orthonormalize(ManifoldVertex &v);

/// Surface vertex from a hit (type Reflection until `classify`): position, normals, orthonormal
/// derivatives, eta from the BSDF, shape, BSDF. False on degenerate derivatives.
bool surface_vertex(const SurfaceInteraction &si, ManifoldVertex &v);
/// Pinned position; `n` is the surface normal there (zero for a point light / pinhole) and
/// `offset_eps` the ray-origin offset along it.
ManifoldVertex pinned_position(const Vec3 &p, const Vec3 &n = {}, Float offset_eps = 0);
/// Pinned direction: x_0 at `p`, fixed unit direction `d` towards x_1.
ManifoldVertex pinned_direction(const Vec3 &p, const Vec3 &d);
/// Movable endpoint in the plane through p with unit normal n.
ManifoldVertex movable(const Vec3 &p, const Vec3 &n);

/// Mitsuba 0.6's `coordinateSystem` frame of a unit direction w (branch construction):
/// t = (w.z, 0, -w.x)/sqrt(w.x^2 + w.z^2) if |w.x| > |w.y| (branch 0), else
/// (0, w.z, -w.y)/sqrt(w.y^2 + w.z^2) (branch 1); s = t x w. Returns the branch.
int medium_frame(const Vec3 &w, Vec3 &s, Vec3 &t);
/// Directional derivative (ds, dt) of `medium_frame` at unit w along a tangent change dw
/// (dw . w = 0), within w's branch.
void medium_frame_derivative(const Vec3 &w, const Vec3 &dw, Vec3 &ds, Vec3 &dt);

/// Medium vertex at p whose predecessor in the chain is at `pred`: local frame
/// (dp/du, dp/dv) = medium_frame(unit(pred - p)), dn/du = dp/du / d, dn/dv = dp/dv / d (Mitsuba),
/// n = n_g = 0, eta = 1, degenerate = false. False if pred coincides with p.
bool medium_vertex(const Vec3 &p, const Vec3 &pred, ManifoldVertex &v);

/// Sets Reflection / Refraction / IndexMatched for every interior surface vertex from the
/// positions of its neighbours and its geometric normal. False if two neighbours coincide.
bool classify(ManifoldChain &chain);

/// Relative eta of a surface vertex for incident direction wi (unit, pointing away from the
/// vertex): 1 for reflection and index-matched, eta if wi . n_g > 0, else 1/eta.
Float relative_eta(const ManifoldVertex &v, const Vec3 &wi);

/// Half vector of vertex i of the chain from its neighbours' positions: unit
/// (wi + eta_rel wo)/|.|, or the unnormalised wi + wo for index-matched transmission.
Vec3 half_vector(const ManifoldChain &chain, size_t i);

/// Raw constraint (s . h, t . h) of interior vertex i (no offset), (s(wi) . wo, t(wi) . wo) for
/// a medium vertex, or, for a pinned-direction vertex 0, the fixed-direction residual
/// (dpdu . w, dpdv . w) with w = unit(x_1 - x_0).
Vec2 constraint_raw(const ManifoldChain &chain, size_t i);
/// Constraint value c_i = constraint_raw - o_i (zero on the manifold).
Vec2 constraint(const ManifoldChain &chain, size_t i);

/// Stores the current offsets of every interior surface vertex: o = constraint_raw and the
/// microfacet normal m (Dirac vertices keep whatever tiny offset the path has); for a medium
/// vertex o = constraint_raw and m = (s . wo, t . wo, wi . wo).
void store_offsets(ManifoldChain &chain);

/// The 2x2 blocks of row i: A = dc_i/d(u,v)_{i-1}, B = dc_i/d(u,v)_i (including the rotation
/// of the tangent frame through dn/du, dn/dv), C = dc_i/d(u,v)_{i+1} [Jakob12, App. A].
/// Row 0 (pinned position: [0 I 0]; pinned direction: derivatives of the unit direction
/// x_0 -> x_1 projected on x_0's frame). False for coincident neighbours or a medium vertex.
bool constraint_blocks(const ManifoldChain &chain, size_t i, BlockRow &row);

/// All rows 0..n-1 of a chain of n+1 vertices.
bool assemble_rows(const ManifoldChain &chain, std::vector<BlockRow> &rows);

/// Tangent map of the chain (block Thomas solve of all rows); Tp[i] maps an endpoint
/// displacement (du, dv) in the endpoint's frame to vertex i's local displacement (for a medium
/// vertex: the part in its frame perpendicular to its incoming ray). Chains with a medium vertex
/// after a moving vertex are solved densely with the distance coupling (see above).
bool compute_tangents(const ManifoldChain &chain, std::vector<Mat2> &Tp);

/// Outcome of `offset_scatter`.
enum class ScatterResult { Ok, TotalInternalReflection, TypeChanged };

/// Scatters the unit incident direction wi (pointing away from v) at the interior surface
/// vertex v about its stored offset microfacet normal v.m, read in v's current orthonormal
/// shading frame (n, dp/du): reflection, refraction with relative_eta(v, wi), or straight on
/// for index-matched transmission. At a medium vertex, wo = s m_0 + t m_1 + wi m_2 with
/// (s, t) = medium_frame(wi) (always Ok). The type must be preserved (geometric-normal test). This
/// is the scattering step of `ManifoldWalk::project` and of the manifold perturbation's
/// propagation through glossy vertices treated as specular [Jakob12, Sec. 5; Mitsuba
/// `SpecularManifold::project`, `ManifoldPerturbation::sampleMutation`].
ScatterResult offset_scatter(const ManifoldVertex &v, const Vec3 &wi, Vec3 &wo);

/// Mirror reflection of unit wi about unit m.
inline Vec3 reflect(const Vec3 &wi, const Vec3 &m) {
    return m * (2 * dot(wi, m)) - wi;
}
/// Refraction of unit wi (pointing away from the surface) about unit m with relative index
/// eta_rel (wo side over wi side). Returns false on total internal reflection. m may have either
/// orientation; wo lies on the other side of m than wi.
bool refract(const Vec3 &wi, Vec3 m, Float eta_rel, Vec3 &wo);

} // namespace speculum::manifold
