#include "speculum/sampler/pss_sampler.h"

#include <cmath>

namespace speculum {

namespace {
/// The largest double below 1.
constexpr Float OneMinusEpsilon = 0x1.fffffffffffffp-1;
} // namespace

PSSSampler::PSSSampler(PCG32 *rng, double s1, double s2)
    : m_rng(rng), m_s2(s2), m_log_ratio(-std::log(s2 / s1)) {
    m_sample_count = 1;
}

std::unique_ptr<Sampler> PSSSampler::clone() const {
    return std::make_unique<PSSSampler>(*this);
}

void PSSSampler::start(uint64_t, Vec2i, uint32_t) {
    reset();
}

void PSSSampler::reset() {
    m_u.clear();
    m_backup.clear();
    m_time = m_large_step_time = 0;
    m_index = 0;
    m_large_step = false;
}

Float PSSSampler::fresh() {
    if (m_replay && m_time == 0) return m_replay->next_1d();
    return m_rng->next_double();
}

Float PSSSampler::mutate(Float v) {
    // [Kelemen02, Sec. 4.2]: size s2 * (s1 / s2)^U, symmetric direction, wrapped.
    Float u = m_rng->next_double();
    const bool add = u < 0.5;
    u = add ? 2 * u : 2 * (u - 0.5);
    const Float dv = m_s2 * std::exp(u * m_log_ratio);
    if (add) {
        v += dv;
        if (v >= 1) v -= 1;
    } else {
        v -= dv;
        if (v < 0) v += 1;
    }
    return std::min(std::max(v, Float(0)), OneMinusEpsilon);
}

Float PSSSampler::primary(size_t i) {
    while (i >= m_u.size()) m_u.push_back({fresh(), 0});
    Coordinate &c = m_u[i];
    if (c.modified < m_time) {
        if (m_large_step) {
            m_backup.emplace_back(i, c);
            c.modified = m_time;
            c.value = fresh();
        } else {
            // Not read since the last accepted large step: independent of the past.
            if (c.modified < m_large_step_time) {
                c.modified = m_large_step_time;
                c.value = fresh();
            }
            // The small steps it missed, then this iteration's.
            while (c.modified + 1 < m_time) {
                c.value = mutate(c.value);
                ++c.modified;
            }
            m_backup.emplace_back(i, c);
            c.value = mutate(c.value);
            ++c.modified;
        }
    }
    return c.value;
}

Float PSSSampler::next_1d() {
    return primary(m_index++);
}

Vec2 PSSSampler::next_2d() {
    const Float a = primary(m_index++);
    return {a, primary(m_index++)};
}

void PSSSampler::accept() {
    if (m_large_step) m_large_step_time = m_time;
    ++m_time;
    m_backup.clear();
    m_index = 0;
}

void PSSSampler::reject() {
    for (auto it = m_backup.rbegin(); it != m_backup.rend(); ++it) m_u[it->first] = it->second;
    m_backup.clear();
    m_index = 0;
}

} // namespace speculum
