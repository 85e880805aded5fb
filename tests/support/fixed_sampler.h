#pragma once
// A sampler that replays given numbers (the start state of a toy chain, the random numbers of
// one mutation).

#include "speculum/sampler/sampler.h"

#include <memory>
#include <string>
#include <vector>

namespace speculum::test {

/// Hands out fixed values in [0, 1), cyclically; start() rewinds.
class FixedSampler final : public Sampler {
public:
    explicit FixedSampler(std::vector<Float> v) : m_v(std::move(v)) {}
    std::unique_ptr<Sampler> clone() const override {
        return std::make_unique<FixedSampler>(*this);
    }
    void start(uint64_t, Vec2i, uint32_t) override { m_i = 0; }
    Float next_1d() override { return m_v[m_i++ % m_v.size()]; }
    Vec2 next_2d() override {
        const Float a = next_1d();
        return {a, next_1d()};
    }
    std::string to_string() const override { return "fixed"; }

private:
    std::vector<Float> m_v;
    size_t m_i = 0;
};

} // namespace speculum::test
