#pragma once
// The primary-sample-space sampler of PSSMLT [Kelemen02]: the state of a Markov chain is the
// vector u in [0, 1)^inf of "random numbers" a path sampler consumes; this sampler hands them
// out in order, extended lazily, and mutates them between iterations. After the scheme of
// Mitsuba 0.6's PSSMLTSampler (written anew):
//
// - Large step (probability pLarge, decided by the caller for all streams of a chain): every
//   coordinate is replaced by a fresh uniform number.
// - Small step: every coordinate is perturbed by the symmetric exponential-size mutation of
//   [Kelemen02, Sec. 4.2]: dv = s2 * exp(-log(s2 / s1) * U), U uniform, added or subtracted
//   with probability 1/2 each, wrapped around [0, 1). Sizes range over [s1, s2] (Mitsuba's
//   mutationSizeLow = 1/1024 and mutationSizeHigh = 1/64). The transition density is symmetric:
//   T(x -> y) = T(y -> x), so the acceptance is min(1, f(y) / f(x)).
// - Lazy update with time stamps: coordinates are touched only when read. Each remembers the
//   iteration it was last brought up to date; a coordinate not read since the last accepted
//   large step is first reset to a fresh uniform value (it is independent of the past), then
//   the small steps it missed are applied, then this iteration's mutation.
// - accept() commits, reject() restores the exact previous values from the backups.
//
// A chain may use several instances (one per random stream: camera subpath, light subpath,
// connections — as Mitsuba's pssmlt, and the multiplexed variant [Hachisuka14]) sharing one
// random number generator and one large-step decision.

#include "speculum/core/rng.h"
#include "speculum/sampler/sampler.h"

#include <utility>
#include <vector>

namespace speculum {

class PSSSampler final : public Sampler {
public:
    /// `rng` supplies fresh values and mutation sizes (shared by the streams of one chain; not
    /// owned). Mutation sizes: 0 < s1 < s2 < 1.
    PSSSampler(PCG32 *rng, double s1 = 1.0 / 1024, double s2 = 1.0 / 64);

    std::unique_ptr<Sampler> clone() const override;
    /// Resets the state (as reset()); the seed and pixel are not used: a chain's randomness
    /// comes from its rng.
    void start(uint64_t seed, Vec2i pixel, uint32_t index) override;
    Float next_1d() override;
    Vec2 next_2d() override;
    std::string to_string() const override { return "pss"; }

    /// Forgets the state: iteration 0, no coordinates.
    void reset();
    /// While set, coordinates created (read for the first time) at iteration 0 come from
    /// `source` instead of the rng: a path sampler run on this sampler then reproduces the
    /// sample `source` would have produced (seed replay). Set null after the first iteration.
    void set_replay(Sampler *source) { m_replay = source; }
    /// The next iteration is a large step (all coordinates fresh) or a small one.
    void set_large_step(bool large) { m_large_step = large; }
    bool large_step() const { return m_large_step; }
    /// Keeps the values of this iteration and starts the next one.
    void accept();
    /// Restores the values before this iteration and starts the next one.
    void reject();

    /// Coordinates created so far and their current values.
    size_t size() const { return m_u.size(); }
    Float value(size_t i) const { return m_u[i].value; }
    /// Iteration counter (accepted iterations; rejected ones repeat their time stamp).
    uint64_t time() const { return m_time; }
    /// The mutation of one coordinate (exposed for tests).
    Float mutate(Float v);

private:
    struct Coordinate {
        Float value = 0;
        /// Iteration up to which `value` is current.
        uint64_t modified = 0;
    };
    Float primary(size_t i);
    Float fresh();

    PCG32 *m_rng;
    Sampler *m_replay = nullptr;
    double m_s2, m_log_ratio;
    std::vector<Coordinate> m_u;
    std::vector<std::pair<size_t, Coordinate>> m_backup;
    uint64_t m_time = 0, m_large_step_time = 0;
    size_t m_index = 0;
    bool m_large_step = false;
};

} // namespace speculum
