#pragma once
// The geometric core of specular manifold sampling [Zeltner, Georgiev, Jakob 2020, "Specular
// Manifold Sampling for Rendering High-Frequency Caustics and Glints", Sec. 4]: from a fixed
// non-specular point x and an initial direction, build the specular chain x -> S -> endpoint
// by tracing and scattering, then solve the specular constraints for a chain that ends exactly
// at a given emitter point y. The solve is the manifold walk of walk.h (first-order steps with
// the tangent map, projection by ray tracing), i.e. Newton's method on the endpoint map as in
// manifold next-event estimation [Hanika, Droske, Fascione 2015]; the converged chain satisfies
// the constraints to ray-tracing precision and its endpoint lies within
// ManifoldWalk::tolerance(y) of y.
//
// Decisions:
// - k Dirac vertices (k = 1 or 2 in use). The last one's type is chosen from the initial
//   point's geometry: refraction if its predecessor and y lie on opposite sides of its tangent
//   plane (geometric normal), reflection otherwise; the earlier ones' at random (Fresnel); the
//   walk keeps the types (walk.h), so every solution found from an initial point has the types
//   that point implies.
// - Only "SMS-specular" BSDFs: every lobe Dirac (no smooth part, no Null pass-through), and a
//   transmitting one must bend light (eta != 1: a thin dielectric is no refractor). Dielectric
//   and conductor interfaces qualify.
// - Dirac vertices carry zero offsets (m = n, o = 0): the solution is the exact specular path.
// - Two solutions are the same if they lie on the same shape with the same type and their
//   specular vertices are closer than `same_tolerance` (the Bernoulli estimator's test).

#include "speculum/manifold/walk.h"

namespace speculum {
class BSDF;
class PCG32;
}

namespace speculum::manifold {

/// Whether `bsdf` is a Dirac interface SMS chains may contain: every lobe DeltaReflection or
/// DeltaTransmission, no Null lobe, and eta != 1 if it transmits. False for null.
bool sms_specular(const BSDF *bsdf);

/// Fixed start of an SMS solve: the position x, its geometric normal (zero for a point) and the
/// ray-origin offset along it.
struct SmsStart {
    Vec3 p, n;
    Float offset_eps = 0;
};

/// Target of an SMS solve: the emitter point y and its unit normal (the endpoint's plane).
struct SmsTarget {
    Vec3 p, n;
};

/// Builds the initial chain [x, S_1 .. S_k, endpoint] for the unit direction `d` from x: each
/// S_i is the next surface hit (it must be sms_specular); the last one's type comes from the
/// sides of its predecessor and y, the others' from `rng` (refraction through a dielectric
/// with the Fresnel transmittance's probability, so every type sequence is reachable); the
/// endpoint is the intersection of the last scattered ray with y's plane. False (chain
/// undefined) on a miss, a non-specular hit, total internal reflection or a plane behind the
/// scattered ray. k > 1 needs `rng`.
bool sms_initial_chain(const Scene &scene, const SmsStart &x, const Vec3 &d, const SmsTarget &y,
                       ManifoldChain &chain, int k = 1, PCG32 *rng = nullptr);

/// sms_initial_chain followed by the walk to y. Success: `chain` holds the converged chain
/// (its endpoint within walk.tolerance(y.p) of y). Unsupported when no initial chain exists.
WalkStatus sms_solve(ManifoldWalk &walk, const Scene &scene, const SmsStart &x, const Vec3 &d,
                     const SmsTarget &y, ManifoldChain &chain, int k = 1, PCG32 *rng = nullptr);

/// Whether two converged chains are the same solution: same length, and every interior vertex on
/// the same shape, of the same type, closer than `tol` (world units).
bool same_solution(const ManifoldChain &a, const ManifoldChain &b, Float tol);

} // namespace speculum::manifold
