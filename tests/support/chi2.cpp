#include "support/chi2.h"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <numeric>

namespace speculum::test {

namespace {

/// Regularised lower incomplete gamma P(a, x) by its series, upper Q(a, x) by Lentz's continued
/// fraction; each used where it converges fast [Abramowitz & Stegun 6.5.29, 6.5.31].
double gamma_p_series(double a, double x) {
    double sum = 1 / a, term = sum;
    for (int n = 1; n < 10000; ++n) {
        term *= x / (a + n);
        sum += term;
        if (std::abs(term) < std::abs(sum) * 1e-15) break;
    }
    return sum * std::exp(-x + a * std::log(x) - std::lgamma(a));
}

double gamma_q_fraction(double a, double x) {
    const double tiny = 1e-300;
    double b = x + 1 - a, c = 1 / tiny, d = 1 / b, h = d;
    for (int i = 1; i < 10000; ++i) {
        const double an = -i * (i - a);
        b += 2;
        d = an * d + b;
        if (std::abs(d) < tiny) d = tiny;
        c = b + an / c;
        if (std::abs(c) < tiny) c = tiny;
        d = 1 / d;
        const double delta = d * c;
        h *= delta;
        if (std::abs(delta - 1) < 1e-15) break;
    }
    return std::exp(-x + a * std::log(x) - std::lgamma(a)) * h;
}

struct Cell {
    double observed = 0, expected = 0;
    std::string name;
};

/// Pools cells with expected count < 5 (sorted by expectation) and computes Pearson's statistic.
Chi2Result evaluate(std::vector<Cell> cells, const Chi2Options &opts) {
    Chi2Result r;
    std::sort(cells.begin(), cells.end(), [](const Cell &a, const Cell &b) { return a.expected < b.expected; });
    double pooled_obs = 0, pooled_exp = 0;
    int pooled = 0;
    std::vector<Cell> used;
    for (const Cell &c : cells) {
        if (c.expected < 5) {
            pooled_obs += c.observed;
            pooled_exp += c.expected;
            ++pooled;
            // An observation in a cell the density says is impossible is a failure by itself.
            if (c.expected == 0 && c.observed > 0) {
                r.passed = false;
                r.message = fmt::format("{} samples fell in cell {} whose expected count is 0",
                                        c.observed, c.name);
                return r;
            }
        } else {
            used.push_back(c);
        }
    }
    if (pooled_exp > 0) used.push_back({pooled_obs, pooled_exp, fmt::format("pooled({})", pooled)});
    else if (pooled_obs > 0) used.push_back({pooled_obs, 1e-12, "pooled"});
    double stat = 0;
    std::vector<std::pair<double, std::string>> worst;
    for (const Cell &c : used) {
        const double t = (c.observed - c.expected) * (c.observed - c.expected) / c.expected;
        stat += t;
        worst.push_back({t, fmt::format("{}: observed {}, expected {:.1f}", c.name, c.observed, c.expected)});
    }
    std::sort(worst.rbegin(), worst.rend());
    r.statistic = stat;
    r.dof = int(used.size()) - 1;
    r.p_value = r.dof > 0 ? chi2_survival(stat, r.dof) : 1;
    r.alpha = 1 - std::pow(1 - opts.alpha, 1.0 / opts.test_count);
    // A single populated cell (e.g. total internal reflection: all mass in one delta lobe)
    // leaves no degrees of freedom; then its count must simply match.
    r.passed = r.dof > 0 ? r.p_value > r.alpha
                         : used.size() == 1 && std::abs(used[0].observed - used[0].expected) <=
                                                   5 * std::sqrt(used[0].expected) + 1e-9;
    r.message = fmt::format("chi2 = {:.2f}, dof = {}, p = {:.3g} (alpha {:.3g}); worst cells:", stat,
                            r.dof, r.p_value, r.alpha);
    for (size_t i = 0; i < std::min<size_t>(5, worst.size()); ++i) r.message += "\n  " + worst[i].second;
    if (r.dof <= 0 && !r.passed) r.message += "\n  too few cells with enough expected samples";
    return r;
}

} // namespace

double chi2_survival(double x, int dof) {
    if (x <= 0) return 1;
    const double a = 0.5 * dof, h = 0.5 * x;
    return h < a + 1 ? 1 - gamma_p_series(a, h) : gamma_q_fraction(a, h);
}

Chi2Result chi2_directions(const std::function<std::optional<DirectionSample>(PCG32 &)> &sample,
                           const std::function<double(const Vec3 &)> &pdf,
                           const std::vector<double> &discrete_masses, const Chi2Options &opts) {
    // Cells are uniform in z = cos(theta) in [-1, 1] and phi in [0, 2 pi): equal solid angles.
    const int nx = opts.res_x, ny = opts.res_y;
    std::vector<Cell> cells(size_t(nx) * ny + discrete_masses.size() + 1);
    for (int i = 0; i < nx; ++i)
        for (int j = 0; j < ny; ++j) cells[size_t(i) * ny + j].name = fmt::format("(z {}, phi {})", i, j);
    const size_t discrete0 = size_t(nx) * ny, failed = cells.size() - 1;
    for (size_t k = 0; k < discrete_masses.size(); ++k) cells[discrete0 + k].name = fmt::format("delta {}", k);
    cells[failed].name = "no sample";

    // --- Observed counts ------------------------------------------------------------------
    PCG32 rng(opts.seed, 0x5eed);
    for (int s = 0; s < opts.samples; ++s) {
        const auto ds = sample(rng);
        if (!ds) {
            cells[failed].observed += 1;
            continue;
        }
        if (ds->discrete >= 0) {
            cells[discrete0 + std::min<size_t>(ds->discrete, discrete_masses.size() - 1)].observed += 1;
            continue;
        }
        const Vec3 d = ds->d;
        const double z = std::clamp(d.z, -1.0, 1.0);
        double phi = std::atan2(d.y, d.x);
        if (phi < 0) phi += 2 * Pi;
        const int i = std::min(nx - 1, int((z + 1) * 0.5 * nx));
        const int j = std::min(ny - 1, int(phi / (2 * Pi) * ny));
        cells[size_t(i) * ny + j].observed += 1;
    }

    // --- Expected counts: integrate the density over each cell (midpoint rule) ------------
    const int m = opts.integration_res;
    double total = 0;
    for (int i = 0; i < nx; ++i)
        for (int j = 0; j < ny; ++j) {
            double sum = 0;
            for (int a = 0; a < m; ++a)
                for (int b = 0; b < m; ++b) {
                    const double z = -1 + 2.0 * (i + (a + 0.5) / m) / nx;
                    const double phi = 2 * Pi * (j + (b + 0.5) / m) / ny;
                    const double r = std::sqrt(std::max(0.0, 1 - z * z));
                    sum += pdf(Vec3(r * std::cos(phi), r * std::sin(phi), z));
                }
            const double cell_area = (2.0 / nx) * (2 * Pi / ny);
            const double mass = sum / (m * m) * cell_area;
            cells[size_t(i) * ny + j].expected = mass * opts.samples;
            total += mass;
        }
    for (size_t k = 0; k < discrete_masses.size(); ++k) {
        cells[discrete0 + k].expected = discrete_masses[k] * opts.samples;
        total += discrete_masses[k];
    }
    cells[failed].expected = std::max(0.0, 1 - total) * opts.samples;
    Chi2Result r = evaluate(cells, opts);
    if (total > 1 + 1e-3) {
        r.passed = false;
        r.message = fmt::format("the density integrates to {} > 1; ", total) + r.message;
    }
    return r;
}

Chi2Result chi2_square(const std::function<std::optional<Vec2>(PCG32 &)> &sample,
                       const std::function<double(const Vec2 &)> &pdf, const Chi2Options &opts) {
    const int nx = opts.res_x, ny = opts.res_y;
    std::vector<Cell> cells(size_t(nx) * ny + 1);
    for (int i = 0; i < nx; ++i)
        for (int j = 0; j < ny; ++j) cells[size_t(i) * ny + j].name = fmt::format("(x {}, y {})", i, j);
    const size_t failed = cells.size() - 1;
    cells[failed].name = "no sample";
    PCG32 rng(opts.seed, 0x5eed);
    for (int s = 0; s < opts.samples; ++s) {
        const auto p = sample(rng);
        if (!p || !(p->x >= 0 && p->x <= 1 && p->y >= 0 && p->y <= 1)) {
            cells[failed].observed += 1;
            continue;
        }
        const int i = std::min(nx - 1, int(p->x * nx)), j = std::min(ny - 1, int(p->y * ny));
        cells[size_t(i) * ny + j].observed += 1;
    }
    const int m = opts.integration_res;
    double total = 0;
    for (int i = 0; i < nx; ++i)
        for (int j = 0; j < ny; ++j) {
            double sum = 0;
            for (int a = 0; a < m; ++a)
                for (int b = 0; b < m; ++b)
                    sum += pdf(Vec2((i + (a + 0.5) / m) / nx, (j + (b + 0.5) / m) / ny));
            const double mass = sum / (m * m) / (nx * ny);
            cells[size_t(i) * ny + j].expected = mass * opts.samples;
            total += mass;
        }
    cells[failed].expected = std::max(0.0, 1 - total) * opts.samples;
    Chi2Result r = evaluate(cells, opts);
    if (total > 1 + 1e-3) {
        r.passed = false;
        r.message = fmt::format("the density integrates to {} > 1; ", total) + r.message;
    }
    return r;
}

PooledChi2 pearson_pooled(const std::vector<double> &observed,
                          const std::vector<double> &expected) {
    PooledChi2 r;
    for (size_t c = 0; c < observed.size() && c < expected.size(); ++c) {
        if (expected[c] < 5) {
            r.pool_observed += observed[c];
            r.pool_expected += expected[c];
            continue;
        }
        r.chi2 += (observed[c] - expected[c]) * (observed[c] - expected[c]) / expected[c];
        ++r.dof;
    }
    if (r.pool_expected >= 5) {
        const double d = r.pool_observed - r.pool_expected;
        r.chi2 += d * d / r.pool_expected;
        ++r.dof;
        r.pool_counted = true;
    }
    return r;
}

} // namespace speculum::test
