#pragma once
// Sample generators. Integrators draw all randomness through this interface; a sampler is
// restarted for every (pixel, sample index) so a fixed seed gives the same image regardless of
// how work is split over threads.

#include "speculum/core/object.h"
#include "speculum/core/rng.h"
#include "speculum/core/vector.h"

#include <cstdint>
#include <memory>

namespace speculum {

class Sampler : public Object {
public:
    ObjectKind kind() const override { return ObjectKind::Sampler; }
    /// Samples per pixel requested by the scene (Mitsuba's sampleCount).
    uint32_t sample_count() const { return m_sample_count; }
    void set_sample_count(uint32_t n) { m_sample_count = n; }

    /// An independent copy for one thread.
    virtual std::unique_ptr<Sampler> clone() const = 0;
    /// Positions the sampler at sample `index` of pixel `pixel` for the render seed `seed`.
    virtual void start(uint64_t seed, Vec2i pixel, uint32_t index) = 0;
    /// Uniform in [0, 1).
    virtual Float next_1d() = 0;
    virtual Vec2 next_2d() = 0;

protected:
    uint32_t m_sample_count = 4;
};

using SamplerPtr = std::shared_ptr<Sampler>;

/// Mitsuba's `independent`: PCG32 with one stream per pixel and sample.
class IndependentSampler final : public Sampler {
public:
    explicit IndependentSampler(uint32_t spp) { m_sample_count = spp; }
    std::unique_ptr<Sampler> clone() const override {
        return std::make_unique<IndependentSampler>(*this);
    }
    void start(uint64_t seed, Vec2i pixel, uint32_t index) override;
    Float next_1d() override { return m_rng.next_double(); }
    Vec2 next_2d() override {
        const Float a = m_rng.next_double();
        return {a, m_rng.next_double()};
    }
    std::string to_string() const override { return "independent"; }

private:
    PCG32 m_rng;
};

/// Mitsuba's `sobol` (and stand-in for `ldsampler`, `halton`, `hammersley`, `stratified`): a
/// padded, Owen-scrambled Sobol (0,2)-sequence, one shuffled 2D pattern per dimension pair
/// [Burley 2020, "Practical Hash-based Owen Scrambling"]. Well stratified for every prefix of
/// samples; best at power-of-two counts.
class SobolSampler final : public Sampler {
public:
    SobolSampler(uint32_t spp, std::string name) : m_name(std::move(name)) { m_sample_count = spp; }
    std::unique_ptr<Sampler> clone() const override { return std::make_unique<SobolSampler>(*this); }
    void start(uint64_t seed, Vec2i pixel, uint32_t index) override;
    Float next_1d() override;
    Vec2 next_2d() override;
    std::string to_string() const override { return m_name; }

private:
    uint32_t m_index = 0;
    uint64_t m_pixel_seed = 0;
    uint32_t m_dim = 0;
    std::string m_name;
};

} // namespace speculum
