#pragma once
// Veach's multi-chain perturbation [Veach97, Sec. 11.4.2.4]: for paths whose camera end is
// E S* D (S+ D)+ with a non-specular x_{e-1} before the last D, a lens perturbation to the first
// D, then at each D of the following D S+ D chains a perturbation of the outgoing direction
// (the old direction carried over in the vertex's shading frame, then perturbed by an angle with
// the caustic perturbation's density and a uniform azimuth), retracing each specular chain with
// the same components, and a connection from the last D to the kept x_{e-1}. Angles: Veach's
// 0.0001 to 0.1 degrees (Mitsuba 0.6's values).
//
// Media (issue 7): any D may be a medium vertex (its old direction is carried in world space,
// having no shading frame) and keeps its distance from its predecessor in the trace; retraced
// edges cross index-matched boundaries as in lens.h (retrace_vertex).
//
// Deviation: Veach applies the camera ray's angular change to the later chains; we sample an
// independent angular perturbation per chain (a symmetric proposal, so T stays a product of
// known densities).

#include "speculum/mutation/mutation.h"

namespace speculum {

class MultiChainPerturbation final : public Mutator {
public:
    explicit MultiChainPerturbation(const PerturbationSizes &s) : m_sizes(s) {}
    const char *name() const override { return "multichain"; }
    Float suitability(const Path &x) const override;
    bool sample(const Scene &scene, Sampler &rng, const Path &x, Path &y,
                MutationRecord &rec) override;
    /// T = film density (as the lens perturbation) times, per perturbed D vertex, the
    /// solid-angle density of its new direction converted to area at the next vertex.
    Float Q(const Scene &scene, const Path &source, const Path &proposal,
            const MutationRecord &rec) const override;
    /// The D vertices whose outgoing direction is perturbed (descending indices, the first is
    /// the lens chain's c) and the final D vertex e that connects to x_{e-1}; false if x does
    /// not have the form.
    bool structure(const Path &x, std::vector<int> &chain, int &e) const;

private:
    PerturbationSizes m_sizes;
    std::vector<PathVertex> m_scratch;
    mutable std::vector<int> m_chain, m_chain2;
};

} // namespace speculum
