#pragma once
// Veach's caustic perturbation [Veach97, Sec. 11.4.2.3]: for paths (L|D) S+ D E, perturb the
// direction leaving the last non-specular light-side vertex x_b by an angle with density
// proportional to 1/theta on [theta1, theta2] (the lens range converted with the angle of a
// pixel, scaled by |x_{n-1} - x_{n-2}| / (length of x_b .. x_{n-2}) as Veach and Mitsuba 0.6)
// and a uniform azimuth, retrace through the same specular components to x_{n-2}, and connect
// it to the kept lens point of the camera (pinhole or thin lens).
//
// Media (issue 7): x_b and x_{n-2} may be medium vertices (a volumetric caustic: L S+ M E); the
// retraced edges cross index-matched boundaries and x_{n-2} keeps its distance from x_{n-3}
// (lens.h: retrace_vertex). The kept distance's Dirac factor is the same both ways; in the
// light-side measure a medium vertex after a delta vertex is measured along its ray, so T
// stays the direction density at x_b converted to area at y_{b+1}.

#include "speculum/mutation/mutation.h"

namespace speculum {

class CausticPerturbation final : public Mutator {
public:
    explicit CausticPerturbation(const PerturbationSizes &s) : m_sizes(s) {}
    const char *name() const override { return "caustic"; }
    Float suitability(const Path &x) const override { return chain_start(x) >= 0 ? 1 : 0; }
    bool sample(const Scene &scene, Sampler &rng, const Path &x, Path &y,
                MutationRecord &rec) override;
    /// T = pdf_sphere(theta) |cos at y_{b+1}| / d^2 (the direction density at x_b in area
    /// measure at y_{b+1}), over luminance(f_{n-1}(y)) (the light-side measure of the retraced
    /// chain).
    Float Q(const Scene &scene, const Path &source, const Path &proposal,
            const MutationRecord &rec) const override;
    /// Index b of the vertex whose direction is perturbed, or -1 if x is not (L|D) S+ D E.
    int chain_start(const Path &x) const;
    /// The angle range (radians) for perturbing x at x_b.
    LogRadius angle_range(const Path &x, int b) const;

private:
    PerturbationSizes m_sizes;
    std::vector<PathVertex> m_scratch;
};

} // namespace speculum
