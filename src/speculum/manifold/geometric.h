#pragma once
// Geometric factors of specular chains: the generalized geometric term [Jakob12, Sec. 4.2, Eq. 9]
// and the offset-manifold Jacobian of glossy vertices treated as specular (Mitsuba 0.6
// `SpecularManifold::G` and `SpecularManifold::det`).

#include "speculum/manifold/constraint.h"

namespace speculum::manifold {

/// Generalized geometric term G(x_0 <-> x_n) = d omega_perp(x_0) / dA(x_n) across the specular
/// chain (units 1/area):
///   pinned position:  |cos theta_0| |cos theta_1| / d_01^2 * |det Tp_1|,
///   pinned direction: |det Tp_0| (area ratio dA_perp(x_0) / dA(x_n)),
/// where Tp is the tangent map with the endpoint moving in the plane of `n_end` (the endpoint's
/// shading normal), so |det Tp_1| = dA(x_1)/dA(x_n) in orthonormal frames. cos theta_0 uses
/// chain[0].n (omitted when it is zero: point lights, pinhole sensors), cos theta_1 the geometric
/// normal of x_1, whose true area Tp_1 measures (or n_end when the chain has no specular vertex:
/// the ordinary G; Mitsuba uses the shading normal of x_1, equal on analytic shapes). A medium x_1
/// contributes no cosine (its Tp row is the perpendicular area); for a medium endpoint pass its
/// incoming edge direction as `n_end` (Mitsuba `G`). Returns 0 for a non-manifold configuration
/// (singular block).
Float generalized_G(const ManifoldChain &chain, const Vec3 &n_end);

/// Offset-manifold Jacobian for a chain a = chain[0] (pinned) .. c = chain.back() (fixed) whose
/// interior holds Dirac vertices (degenerate = true) and glossy vertices treated as specular
/// (degenerate = false), with x_b = chain[b] (1 <= b < n) the free vertex. The constraint matrix
/// over the interior vertices has b's row replaced by the identity; b moves in the tangent plane
/// of its shading normal, or, for a medium vertex, in the plane perpendicular to its incoming
/// edge (its own frame; Mitsuba). Returns
///   1 if b is the only glossy vertex,
///   1 / |det M| if there is no Dirac vertex (block LU determinant recurrence,
///       [Salkuyeh 2006, "Comments on 'A note on a three-term recurrence for a tridiagonal
///       matrix'"]),
///   |det M^{-1}| with the Dirac rows and columns crossed out (replaced by identity) otherwise,
/// i.e. |det dx_glossy / d(h_glossy, x_b)|. 0 on a singular matrix. A medium vertex may be b
/// (held fixed, so its along-ray coordinate does not matter); chains with medium vertices
/// treated as specular need their distance parameters: offset_determinant_fixed_ends.
Float offset_determinant(const ManifoldChain &chain, size_t b);

/// The same quantity by dense elimination in every case (reference for tests).
Float offset_determinant_dense(const ManifoldChain &chain, size_t b);

/// Offset-manifold Jacobian of a chain whose two ends chain[0] and chain.back() are both fixed
/// (positions only are read; chain[0] may be a far proxy of an emitter at infinity), with
/// interior surface vertices (Dirac: degenerate = true, or glossy treated as specular) and
/// medium vertices treated as specular (MANIFOLD.md Sec. 1.7, 1.8). Each interior vertex is a
/// function of parameters that the manifold perturbation keeps fixed: a surface vertex its
/// offset o (constraint_raw), a medium vertex its direction-space offset o (2, in the frame of
/// its incoming direction from chain[i-1]) and its distance l = |x_i - x_{i-1}| from its chain
/// predecessor (the propagation and the walk keep both). Returns
///     |det d x_nonDirac / d p_nonDirac|
/// with the Dirac offsets held, x in area (surface: the orthonormal tangent frame) or volume
/// (medium: its frame plus the incoming direction), p the parameters of those vertices: the
/// determinant of the non-Dirac block of M^{-1}, M = d p / d x over all interior vertices
/// (dense; the distance rows couple a medium vertex to its predecessor's every coordinate).
/// 1 if no interior vertex is non-Dirac; 0 on a singular matrix. With surface vertices only,
/// offset_determinant(a .. c, b) = this(a .. b) this(b .. c) (x_b separates the two parts).
Float offset_determinant_fixed_ends(const ManifoldChain &chain);

} // namespace speculum::manifold
