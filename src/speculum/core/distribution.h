#pragma once
// A discrete distribution over n entries built from non-negative weights: sampling by binary
// search of the cumulative sum, with the sample reused (Mitsuba's DiscreteDistribution).

#include "speculum/core/vector.h"

#include <algorithm>
#include <vector>

namespace speculum {

class DiscreteDistribution {
public:
    DiscreteDistribution() = default;
    explicit DiscreteDistribution(const std::vector<Float> &weights) {
        m_cdf.resize(weights.size() + 1);
        m_cdf[0] = 0;
        for (size_t i = 0; i < weights.size(); ++i)
            m_cdf[i + 1] = m_cdf[i] + std::max(Float(0), weights[i]);
        m_sum = m_cdf.back();
        if (m_sum > 0)
            for (auto &c : m_cdf) c /= m_sum;
    }
    size_t size() const { return m_cdf.empty() ? 0 : m_cdf.size() - 1; }
    /// Sum of the weights before normalisation.
    Float sum() const { return m_sum; }
    Float pmf(size_t i) const { return m_cdf[i + 1] - m_cdf[i]; }

    /// Picks an index with probability proportional to its weight; `u` in [0, 1) is rescaled in
    /// place to a fresh uniform variate for reuse.
    size_t sample_reuse(Float &u) const {
        const auto it = std::upper_bound(m_cdf.begin() + 1, m_cdf.end(), u);
        size_t i = std::min(size_t(it - m_cdf.begin()) - 1, size() - 1);
        while (i > 0 && pmf(i) == 0) --i; // never return a zero-weight entry
        const Float p = pmf(i);
        u = p > 0 ? std::clamp((u - m_cdf[i]) / p, Float(0), Float(1) - 1e-16) : 0;
        return i;
    }
    size_t sample(Float u) const { return sample_reuse(u); }

private:
    std::vector<Float> m_cdf;
    Float m_sum = 0;
};

} // namespace speculum
