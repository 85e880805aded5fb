#pragma once
// Veach's bidirectional mutation [Veach97, Sec. 11.4.1; Veach & Guibas 1997, Sec. 5.3]: delete
// the sub-path strictly between x_l and x_m and regenerate it with s' light-side and t'
// camera-side vertices joined by a deterministic connection.

#include "speculum/mutation/mutation.h"

namespace speculum {

class BidirectionalMutation final : public Mutator {
public:
    explicit BidirectionalMutation(const MutatorSettings &s);
    const char *name() const override { return "bidirectional"; }
    Float suitability(const Path &x) const override { return x.n >= 2 ? 1 : 0; }
    bool sample(const Scene &scene, Sampler &rng, const Path &x, Path &y,
                MutationRecord &rec) override;
    Float Q(const Scene &scene, const Path &source, const Path &proposal,
            const MutationRecord &rec) const override;
    MutationRecord reverse(const Path &source, const Path &proposal,
                           const MutationRecord &rec) const override;

    /// The proposal after the discrete choices (deletion after x_l of kd extended edges,
    /// addition of ka): the split, the walks, the connection.
    bool sample_choice(const Scene &scene, Sampler &rng, const Path &x, Path &y,
                       MutationRecord &rec, int l, int kd, int ka);

    // --- The discrete choices, exposed for the tests ----------------------------------------
    // Indices extend the path by virtual vertices -1 and n: a path of n vertices has n + 1
    // "extended edges". Deleting kd extended edges removes kd - 1 vertices; adding ka adds
    // ka - 1.

    /// Range [lo, hi] of deletion starts l for kd extended edges: l <= n - 2, l + kd >= 1.
    static void deletion_starts(int n, int kd, int &lo, int &hi);
    /// Probability of deleting kd extended edges starting after vertex l (uniform start):
    /// P(kd) proportional to 1/4, 1/2, 2^-kd for kd = 1, 2, >= 3 [Veach97, Sec. 11.4.1].
    Float pdf_deletion(int n, int l, int kd) const;
    /// Probability of adding ka extended edges after deleting kd from a path of n vertices:
    /// two-tailed geometric 2^-|ka - kd| over the lengths max_depth / exclude_direct allow.
    Float pdf_addition(int n, int kd, int ka) const;
    /// Range [lo, hi] of s' (new light vertices) for added vertex count `added`; empty when
    /// lo > hi. A kept emitter x_0 (l = 0) cannot be extended (s' = 0), a kept sensor
    /// (m = n - 1) neither (t' = 0); a replaced sensor (m = n) needs t' >= 1; keeping both
    /// endpoints alone is not a move (its reverse could not add the deleted vertices).
    void split_range(int n, int l, int m, int added, int &lo, int &hi) const;
    /// T(x -> y | l, m) over the area measure of y's new vertices, summed over the splits
    /// [Veach97, Sec. 11.4.1: T = sum_j P(j) p_j]; meaningful for paths without delta vertices
    /// (with them, each split's density is in its own strategy's measure: see Q).
    double transition_density(const Path &x, const Path &y, int l, int m) const;

private:
    int max_vertices() const;
    /// Fewest vertices a proposal may have (exclude_direct, media).
    int min_vertices() const;

    MutatorSettings m_settings;
    Subpath m_light, m_camera;
    std::vector<PathVertex> m_scratch;
};

} // namespace speculum
