#pragma once
// Light transport along straight segments through participating media and index-matched
// boundaries: the queries every media-aware integrator shares (volpath's next-event estimation,
// the bidirectional connections, the Markov chain mutations).
//
// An index-matched boundary is a surface whose BSDF has a Null lobe (the `null` BSDF of a shape
// that only separates media, a `mask`'s transparent part): a segment passes it, weighted by the
// lobe's discrete weight. If the shape declares media (SurfaceInteraction::is_medium_transition)
// the segment continues in the medium on the far side, and the medium it arrives in must be the
// one the shape declares on the near side, else the segment is blocked (an inconsistent scene
// description); a shape without media leaves the medium unchanged. Any other surface blocks the
// segment [Mitsuba 0.6 Scene::evalTransmittance].

#include "speculum/core/spectrum.h"
#include "speculum/geometry/ray.h"

namespace speculum {

class Medium;
class Sampler;
class Scene;

/// Transmittance of the segment ray.o + t ray.d, t in [0, ray.tmax] (ray.d unit, distances in
/// scene units), starting in `medium` (null: vacuum). Crossings of index-matched boundaries are
/// followed (at most `max_crossings`, beyond which the segment counts as blocked); any other
/// surface hit returns zero; max_crossings < 0 allows any number up to an internal cap of 1024
/// (round-off loops). `crossings`, if given, receives the number of boundaries passed.
/// Heterogeneous media give an unbiased estimate (ratio tracking), so `sampler` may be used.
Spectrum eval_transmittance(const Scene &scene, const Ray &ray, const Medium *medium,
                            Sampler &sampler, int max_crossings = 64, int *crossings = nullptr);

/// The medium at the far end of the segment of `eval_transmittance` (after its crossings), for
/// callers that need to know which medium a connection ends in. Null when blocked or vacuum.
const Medium *medium_after(const Scene &scene, const Ray &ray, const Medium *medium,
                           int max_crossings = 64);

} // namespace speculum
