#pragma once
// ERPT's path-space split (erpt chainPaths = "specular"): path space is cut into "hard" paths,
// which the Markov chains explore, and "easy" paths, which stay plain BDPT. With H the hard set,
//     I = I_easy + I_hard,  I_easy = int f (1 - 1_H),  I_hard = int f 1_H;
// a seed record (one MIS-weighted strategy of a BDPT sample) of an easy path is splatted as it
// is: the MIS weights of one path's strategies sum to 1, so these splats are BDPT restricted to
// the easy paths (unbiased for I_easy). Records of hard paths start chains whose target is f 1_H
// (MutationChain::set_region): their starting points are distributed as f 1_H and the chains
// keep that distribution, so ERPT's energy redistribution stays unbiased for I_hard
// [Cline05, Sec. 4].
//
// A path x_0 .. x_{n-1} is hard if
//   - some interior connectible (non-Dirac) vertex x_i (0 < i < n - 1) has an interior
//     Dirac-specular neighbour x_{i-1} or x_{i+1} (L S* S D ... paths: caustics and what is
//     seen through or in specular surfaces), and x_1 is not connectible: a path whose emitter
//     lights a connectible x_1 directly (E S S D L, a wall seen through a window and lit by the
//     light) is sampled well by next-event estimation at x_1 whatever its camera side, the
//     Dirac chain to the camera being traced. On caustic-through-glass calling those paths
//     hard left the chains a third of the error (bench/README.md, "Paths lit directly"), or
//   - with `near_specular` (erpt with the manifold perturbation), some interior vertex is one
//     the manifold perturbation may treat as specular, P_ns(x_i) < 1 (ManifoldPerturbation::
//     nonspecular_prob: a glossy surface or, with specular media, an anisotropic medium vertex),
//     some interior vertex is smooth (connectible, not Dirac, P_ns = 1), and no edge joins two
//     smooth vertices, the endpoints counting as smooth. A path with such an edge is sampled
//     well by the connection across it (BSDF sampling handles the glossy vertices on both
//     sides): E G G D L, a diffuse floor lit directly and seen through a rough window, or
//     E D G L, a glossy caustic seen directly (light tracing). What only glossy evaluations
//     can join stays hard: E G G D G L, that caustic seen through the window. On the glossy-chain
//     bench scene the chains with every glossy path hard left an MCMC floor over the window's
//     whole image (bench/README.md). For theta_diff > 0 P_ns < 1 is a property of the material
//     alone (any smooth lobe with finite roughness that is not diffuse), not of the learned
//     theta_diff.
// Endpoints never count: E S ... S L (an emitter seen in glass) is easy, bdpt gets it by hitting
// the light. The test uses only the vertices' materials and Dirac flags, so it depends on the
// path, never on the strategy that sampled it (the Dirac flag of a vertex is almost surely
// determined by the geometry; connection vertices are never Dirac).

#include "speculum/mutation/chain.h"
#include "speculum/pathspace/path_sampler.h"

#include <memory>

namespace speculum {

class ManifoldPerturbation;
class Scene;
struct MutatorSettings;

class HardPathRule final : public PathRegion {
public:
    /// `near_specular`: also count vertices the manifold perturbation (built from `ms`, as the
    /// chains build theirs) may treat as specular.
    HardPathRule(const Scene &scene, const MutatorSettings &ms, bool near_specular);
    ~HardPathRule() override;

    /// Easy, hard by the Dirac rule (or an SMS record), or hard by the glossy rule alone.
    enum class Class : char { Easy, Specular, Glossy };

    /// Whether the path x is hard.
    bool contains(const Path &x) const override;
    /// Whether the full path of record `rec` of the sample whose subpaths `ws` holds (right
    /// after BidirPathSampler::sample) is hard, without rebuilding it; SMS records are hard
    /// (emitter, one Dirac vertex, a non-specular surface: sms.h).
    bool record_hard(const BidirPathSampler::Workspace &ws, const PathSampleRecord &rec) const;
    /// The class of that path.
    Class record_class(const BidirPathSampler::Workspace &ws, const PathSampleRecord &rec) const;
    /// The same for a full path of n vertices (e.g. BidirPathSampler::rebuild's ws.full).
    bool vertices_hard(const PathVertex *v, int n) const;

private:
    /// The rule on vertices 0 .. n-1 given by vertex(i) and dirac(i) (interior vertices only).
    template <typename VertexAt, typename DiracAt>
    Class hard(int n, VertexAt &&vertex, DiracAt &&dirac) const;

    std::unique_ptr<ManifoldPerturbation> m_manifold;
};

} // namespace speculum
