#pragma once
// One Markov chain over full paths: the Metropolis-Hastings step shared by mlt and erpt
// [Veach97, Sec. 11.2-11.4; Veach & Guibas 1997; the step of Mitsuba 0.6's mlt_proc / erpt_proc].
//
// Each step picks a mutator with probability proportional to its suitability in the current
// state x, proposes y, and accepts with
//     a = min(1, P(y) Q(y -> x | rev) / (P(x) Q(x -> y | rec)))
// (mutation.h). Expected-value splatting [Veach97, Sec. 11.5]: every step hands out a total
// weight of 1, a to the proposal and 1 - a to the current state. The weight of the current
// state is accumulated and splatted only when the chain leaves it (or at flush()), so a chain
// that stays long on one path splats it once.
//
// Invalid proposals (no path, Q not positive and finite) and states no mutator is suitable for
// count as rejections with a = 0 (the whole step's weight stays on x).
//
// A chain may restrict its target to a region R of path space (set_region): the target is then
// f * 1_R, and a proposal outside R has target 0, i.e. a = 0 (counted as invalid and in
// outside_region()). The chain must start inside R.

#include "speculum/mutation/mutation.h"

#include <memory>
#include <string>
#include <vector>

namespace speculum {

class Sampler;
class Scene;

/// Per-mutator counters of a chain (index = mutator index).
struct ChainCounters {
    uint64_t proposed = 0, accepted = 0, invalid = 0;
};

/// A subset R of path space; a chain with a region samples f * 1_R (see the header comment).
class PathRegion {
public:
    virtual ~PathRegion() = default;
    /// Whether the (valid) path x lies in R; must depend on the path only.
    virtual bool contains(const Path &x) const = 0;
};

/// The mutators of one thread (they keep scratch subpaths); shared by the chains that thread
/// advances, one at a time. They hold no state between steps.
struct MutatorSet {
    std::vector<std::unique_ptr<Mutator>> mutators;
    std::vector<std::string> names() const;
};

class MutationChain {
public:
    /// Sets the current state; false if `v` is not a valid path (the chain is then empty).
    bool start(const Scene &scene, const PathVertex *v, int n);
    bool started() const { return m_started; }
    const Path &current() const { return m_paths[m_cur]; }
    /// Weight accumulated on the current state since it was last splatted.
    Float pending() const { return m_pending; }

    /// One Metropolis step with the mutators of `set` (the same list, in the same order, for
    /// every step of the chain); `splat(path, weight)` receives the expected-value splats.
    template <typename SplatFn>
    void step(const Scene &scene, Sampler &rng, MutatorSet &set, SplatFn &&splat);
    /// Splats the weight pending on the current state.
    template <typename SplatFn> void flush(SplatFn &&splat) {
        if (m_started && m_pending > 0) splat(current(), m_pending);
        m_pending = 0;
    }

    /// Restricts the target to `region` (null: all of path space); not owned, must outlive the
    /// chain's steps.
    void set_region(const PathRegion *region) { m_region = region; }
    /// Proposals rejected because they lie outside the region.
    uint64_t outside_region() const { return m_outside; }

    /// Counters per mutator index, and steps on which no mutator was suitable.
    const std::vector<ChainCounters> &counters() const { return m_counters; }
    uint64_t stuck_steps() const { return m_stuck; }
    /// Frees the paths' memory (the chain must be start()ed again before stepping).
    void release();

private:
    struct Decision {
        bool valid = false;
        Float a = 0;
        bool accept = false;
    };
    /// Proposes into the spare path and decides; the proposal is m_paths[1 - m_cur].
    Decision propose(const Scene &scene, Sampler &rng, MutatorSet &set);

    Path m_paths[2];
    int m_cur = 0;
    bool m_started = false;
    Float m_pending = 0;
    std::vector<ChainCounters> m_counters;
    std::vector<Float> m_suit;
    uint64_t m_stuck = 0;
    const PathRegion *m_region = nullptr;
    uint64_t m_outside = 0;
};

template <typename SplatFn>
void MutationChain::step(const Scene &scene, Sampler &rng, MutatorSet &set, SplatFn &&splat) {
    const Decision d = propose(scene, rng, set);
    if (!d.valid) {
        m_pending += 1;
        return;
    }
    const Path &proposal = m_paths[1 - m_cur];
    if (d.accept) {
        // Leave x: it takes its accumulated weight plus 1 - a; the proposal starts with a.
        const Float w = m_pending + (1 - d.a);
        if (w > 0) splat(current(), w);
        m_cur = 1 - m_cur;
        m_pending = d.a;
    } else {
        if (d.a > 0) splat(proposal, d.a);
        m_pending += 1 - d.a;
    }
}

} // namespace speculum
