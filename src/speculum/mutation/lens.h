#pragma once
// Veach's lens perturbation [Veach97, Sec. 11.4.2.2]: for paths whose camera end is E S* D,
// offset the film position (density proportional to 1/r on [r1, r2] pixels, uniform angle),
// retrace the camera ray from the same lens point through the same specular components, and
// reconnect the first non-specular vertex x_c to the kept light part x_0 .. x_{c-1}.

#include "speculum/mutation/mutation.h"

namespace speculum {

/// Index c of the first non-delta vertex from the camera end (x_{n-2}, x_{n-3}, ...), or -1 if
/// every interior vertex is delta.
int first_diffuse_from_camera(const Path &x);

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
/// a smooth part at index `stop`. `mode` is the transport mode of a walk in that direction.
/// False on a miss or a change of vertex type.
bool trace_specular_chain(const Scene &scene, const Path &x, PathVertex *out, int start, int step,
                          int stop, Vec3 d, TransportMode mode);
/// The same from an already traced vertex out[first] (reached along `d`).
bool trace_specular_chain_from(const Scene &scene, const Path &x, PathVertex *out, int first,
                               int step, int stop, Vec3 d, TransportMode mode);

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
    MutationRecord reverse(const Path &, const Path &, const MutationRecord &rec) const override {
        return rec;
    }
    const PerturbationSizes &sizes() const { return m_sizes; }

private:
    PerturbationSizes m_sizes;
    std::vector<PathVertex> m_scratch;
};

} // namespace speculum
