#pragma once
// The integrator interface, and the block-parallel driver shared by the integrators that estimate
// each pixel independently (path, later volpath). Work is split into passes of a few samples per
// pixel over 32x32 blocks; blocks of a pass run in parallel (TBB) into their own buffers and are
// merged in block order, so a fixed seed gives the same image bit for bit for any thread count.

#include "speculum/core/object.h"
#include "speculum/core/spectrum.h"
#include "speculum/geometry/ray.h"
#include "speculum/image/image.h"
#include "speculum/integrator/checkpoint.h"

#include <atomic>
#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <utility>
#include <vector>

namespace speculum {

class Film;
class Scene;
class Sampler;

struct RenderOptions {
    uint64_t seed = 0;
    /// Samples per pixel; 0 means the scene sampler's sampleCount (or, with a time limit,
    /// as many as the budget allows).
    uint64_t spp = 0;
    /// Wall-clock budget in seconds (0 = none); the render stops at the budget with a correct
    /// image of what was done.
    double time_limit = 0;
    /// Worker threads (0 = all cores).
    int threads = 0;
    /// Set asynchronously (Ctrl-C) to stop the render early.
    const std::atomic<bool> *cancel = nullptr;
    bool progress = true;
    /// Checkpoints (integrators with supports_resume()): `on_checkpoint` is called between
    /// passes once `checkpoint_interval` seconds (wall clock) have passed since the start or the
    /// last call, and once more at the end of a render that stopped early (cancelled or out of
    /// time), with the state at the last complete pass. 0 = no periodic calls.
    double checkpoint_interval = 0;
    std::function<void(const RenderCheckpoint &)> on_checkpoint;
    /// If set, the render continues from this state (same film crop and samples per pass; its
    /// seed replaces `seed`) instead of starting from an empty film.
    const RenderCheckpoint *resume = nullptr;
    /// Distributed renders (core/distributed.h, fault handling): the Markov chain integrators
    /// call `on_partial` between rounds, at most every `partial_interval` seconds, with the image
    /// of this process's work so far and its weight (the mutations it averages over); the
    /// block-parallel ones report through `on_checkpoint` instead. 0 / empty = never.
    double partial_interval = 0;
    std::function<void(const Image &, double weight)> on_partial;
};

struct RenderResult {
    Image image;
    uint64_t samples = 0;
    /// Samples dropped because they were NaN, infinite or negative.
    uint64_t invalid_samples = 0;
    double seconds = 0;
    bool cancelled = false;
    bool time_limited = false;
    /// Further images an integrator produced (bdpt's visualizeStrategies: one per (s, t)
    /// strategy), each with a name suffix; the command line writes them next to the output as
    /// "<output stem>_<name>.exr".
    std::vector<std::pair<std::string, Image>> aux_images;
    /// Health counters an integrator exposes (name, value), e.g. "mlt.bidirectional.acceptance"
    /// or "erpt.chains"; printed after the render and listed in `speculum compare` reports.
    std::vector<std::pair<std::string, double>> stats;
};

class Integrator : public Object {
public:
    ObjectKind kind() const override { return ObjectKind::Integrator; }
    /// Renders the scene's sensor into an image.
    virtual RenderResult render(const Scene &scene, const RenderOptions &opts) = 0;
    /// Whether render() honours RenderOptions::on_checkpoint and RenderOptions::resume.
    virtual bool supports_resume() const { return false; }
};

using IntegratorPtr = std::shared_ptr<Integrator>;

/// Distributed renders (core/distributed.h): replaces `film`'s pixel sums and the values of
/// `extra` (e.g. counts, splat sums) by their sums over the ranks; a no-op with one rank.
void reduce_over_ranks(Film &film, std::vector<double> &extra);
/// The first pass at or after `first_pass` of this rank, whose passes are p = rank mod N.
uint64_t first_pass_of_rank(uint64_t first_pass);

/// Per-sample statistics gathered by a pixel estimator.
struct SampleStats {
    uint64_t invalid = 0;
};

/// Integrators that estimate radiance along camera rays independently per pixel sample.
class SamplingIntegrator : public Integrator {
public:
    RenderResult render(const Scene &scene, const RenderOptions &opts) override;
    /// Checkpoints are taken between passes: a resumed render starts at the next pass and
    /// adds its blocks in the same order, so resuming from a checkpoint gives the image of the
    /// uninterrupted render bit for bit.
    bool supports_resume() const override { return true; }
    /// Radiance arriving along `ray` (camera ray, unit direction).
    virtual Spectrum Li(const Scene &scene, Sampler &sampler, const Ray &ray) const = 0;
};

} // namespace speculum
