#pragma once
// The distance perturbation of medium vertices (issue 7) [after the propagation perturbation of
// Pauly, Kollig & Keller 2000, "Metropolis light transport for participating media", Sec. 4,
// reduced to its distance part]: pick a medium vertex x_i uniformly among the movable ones and
// a pivot neighbour x_p (p = i - 1 or i + 1, uniformly among the valid ones), keep x_p and the
// direction w from x_p to x_i, and move x_i to x_p + t' w with t' = t exp(+-r), t = |x_i - x_p|,
// r with density proportional to 1/r on [r1, r2] (PerturbationSizes::distance) and a uniform
// sign; the other neighbour x_o is reconnected (it must be connectible). Every other vertex is
// kept, so y has x's vertex types, components and delta configuration.
//
// Transition density. The move lives on the line through x_p along w; its density per unit
// length of t' is p(t' | t) = pdf_r(|ln(t' / t)|) / (2 t'). In the measure of strategy k
// (x_i sampled from the pivot's side: k = i + 1 for p = i - 1, k = i for p = i + 1) x_i has
// volume measure t'^2 dw dt' when x_p is not a delta vertex, and length measure dt' along the
// delta direction when it is; the Dirac factor of the kept direction is the same both ways. So
//     T(x -> y) = p(t' | t) / (N S) * (x_p delta ? 1 : 1 / t'^2),
// N the number of movable medium vertices and S the valid pivots of x_i (the same in x and y).

#include "speculum/mutation/mutation.h"

#include <vector>

namespace speculum {

class DistancePerturbation final : public Mutator {
public:
    explicit DistancePerturbation(const PerturbationSizes &s) : m_sizes(s) {}
    const char *name() const override { return "distance"; }
    /// 1 if some medium vertex has a valid pivot, else 0.
    Float suitability(const Path &x) const override { return movable(x) > 0 ? 1 : 0; }
    bool sample(const Scene &scene, Sampler &rng, const Path &x, Path &y,
                MutationRecord &rec) override;
    /// T (see the header comment) over luminance(f_k(y)); rec.l + 1 is the moved vertex and
    /// rec.pivot the kept neighbour.
    Float Q(const Scene &scene, const Path &source, const Path &proposal,
            const MutationRecord &rec) const override;
    /// Valid pivots of vertex i of x: bit 0 for x_{i-1}, bit 1 for x_{i+1}; 0 unless x_i is a
    /// medium vertex. A pivot is valid if neither it nor the other neighbour is at infinity, the
    /// other neighbour is connectible and strategy k (header comment) can sample x.
    static int pivots(const Path &x, int i);
    /// Number of medium vertices of x with a valid pivot.
    static int movable(const Path &x);
    /// The strategy whose measure the move with pivot p of vertex i is expressed in.
    static int strategy(int i, int p) { return p < i ? i + 1 : i; }

private:
    PerturbationSizes m_sizes;
    std::vector<PathVertex> m_scratch;
};

} // namespace speculum
