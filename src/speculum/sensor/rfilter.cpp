#include "speculum/sensor/rfilter.h"

#include <cmath>

namespace speculum {

namespace {

class BoxFilter final : public ReconstructionFilter {
public:
    explicit BoxFilter(Float r) { m_radius = r; }
    Float eval(Float x) const override { return std::abs(x) <= m_radius ? 1 : 0; }
    std::string to_string() const override { return "box"; }
};

class TentFilter final : public ReconstructionFilter {
public:
    explicit TentFilter(Float r) { m_radius = r; }
    Float eval(Float x) const override { return std::max(Float(0), 1 - std::abs(x) / m_radius); }
    std::string to_string() const override { return "tent"; }
};

class GaussianFilter final : public ReconstructionFilter {
public:
    explicit GaussianFilter(Float stddev) : m_alpha(-1 / (2 * stddev * stddev)) {
        m_radius = 4 * stddev;
        m_offset = std::exp(m_alpha * m_radius * m_radius);
    }
    Float eval(Float x) const override {
        return std::max(Float(0), std::exp(m_alpha * x * x) - m_offset);
    }
    std::string to_string() const override { return "gaussian"; }

private:
    Float m_alpha, m_offset;
};

// [Mitchell & Netravali 1988, "Reconstruction Filters in Computer Graphics"], scaled to radius 2.
class MitchellFilter final : public ReconstructionFilter {
public:
    MitchellFilter(Float B, Float C, std::string name) : m_B(B), m_C(C), m_name(std::move(name)) {
        m_radius = 2;
    }
    Float eval(Float x) const override {
        x = std::abs(x);
        const Float x2 = x * x, x3 = x2 * x, B = m_B, C = m_C;
        if (x < 1)
            return ((12 - 9 * B - 6 * C) * x3 + (-18 + 12 * B + 6 * C) * x2 + (6 - 2 * B)) / 6;
        if (x < 2)
            return ((-B - 6 * C) * x3 + (6 * B + 30 * C) * x2 + (-12 * B - 48 * C) * x +
                    (8 * B + 24 * C)) /
                   6;
        return 0;
    }
    std::string to_string() const override { return m_name; }

private:
    Float m_B, m_C;
    std::string m_name;
};

class LanczosFilter final : public ReconstructionFilter {
public:
    explicit LanczosFilter(int lobes) { m_radius = lobes; }
    Float eval(Float x) const override {
        x = std::abs(x);
        if (x < 1e-6) return 1;
        if (x > m_radius) return 0;
        const Float a = Pi * x, b = Pi * x / m_radius;
        return (std::sin(a) / a) * (std::sin(b) / b);
    }
    std::string to_string() const override { return "lanczos"; }
};

} // namespace

RFilterPtr make_box_filter(Float radius) { return std::make_shared<BoxFilter>(radius); }
RFilterPtr make_tent_filter(Float radius) { return std::make_shared<TentFilter>(radius); }
RFilterPtr make_gaussian_filter(Float stddev) { return std::make_shared<GaussianFilter>(stddev); }
RFilterPtr make_mitchell_filter(Float B, Float C, const std::string &name) {
    return std::make_shared<MitchellFilter>(B, C, name);
}
RFilterPtr make_lanczos_filter(int lobes) { return std::make_shared<LanczosFilter>(lobes); }

namespace {
constexpr int FilterIntegralSteps = 4096;
} // namespace

double filter_integral(const ReconstructionFilter &f) {
    const Float r = f.radius(), h = 2 * r / FilterIntegralSteps;
    double sum = 0;
    for (int i = 0; i < FilterIntegralSteps; ++i) sum += f.eval(-r + (i + 0.5) * h) * h;
    return sum;
}

std::vector<double> splat_edge_gain(const ReconstructionFilter &f, int first, int count,
                                    int extent) {
    std::vector<double> gain(size_t(std::max(count, 0)), 1.0);
    const double r = f.radius();
    // The midpoint rule of filter_integral, here per step.
    const double h = 2 * r / FilterIntegralSteps;
    const double total = filter_integral(f);
    if (!(total > 0)) return gain;
    std::vector<double> w(FilterIntegralSteps);
    for (int k = 0; k < FilterIntegralSteps; ++k) w[k] = f.eval(Float(-r + (k + 0.5) * h)) * h;
    const double n = extent;
    for (int i = 0; i < count; ++i) {
        const double c = first + i + 0.5;
        if (c - r >= 0 && c + r <= n) continue; // the footprint is inside the row
        double inside = 0;
        for (int k = 0; k < FilterIntegralSteps; ++k) {
            const double x = c - r + (k + 0.5) * h;
            if (x >= 0 && x <= n) inside += w[k];
        }
        if (inside > 0) gain[size_t(i)] = total / inside;
    }
    return gain;
}

} // namespace speculum
