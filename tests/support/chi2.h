#pragma once
// Chi-square goodness-of-fit tests for sampling routines (after Mitsuba 0.6's
// src/libcore/chisquare.cpp and Mitsuba 3's chi2.py, written anew): draw many samples, histogram
// them over a grid of cells, integrate the claimed density over each cell for the expected
// counts, pool cells whose expected count is below 5, and compare with Pearson's statistic.
// Delta outcomes (specular lobes) are extra cells with their probability masses, and failed
// samples are one more cell whose expected mass is whatever the density and masses leave.

#include "speculum/core/rng.h"
#include "speculum/core/vector.h"

#include <functional>
#include <optional>
#include <string>
#include <vector>

namespace speculum::test {

struct Chi2Result {
    bool passed = false;
    double statistic = 0;
    int dof = 0;
    double p_value = 0;
    /// Threshold the p-value was compared with (after the Sidak correction).
    double alpha = 0;
    /// A human-readable account: statistic, dof, p-value, the worst cells.
    std::string message;
};

/// One sample of a direction: `discrete` >= 0 names a delta outcome (an index into the
/// discrete masses); -1 is a sample from the smooth density.
struct DirectionSample {
    Vec3 d;
    int discrete = -1;
};

struct Chi2Options {
    int samples = 1000000;
    /// Cells in cos(theta) and phi (directions) or in x and y (the unit square).
    int res_x = 10, res_y = 20;
    /// Subdivisions per cell axis for integrating the density.
    int integration_res = 24;
    /// Family-wise significance level; divided over `test_count` tests (Sidak).
    double alpha = 0.01;
    int test_count = 1;
    uint64_t seed = 1;
};

/// Tests a sampler of unit directions against `pdf` (solid-angle density of the smooth part)
/// and `discrete_masses` (probability of each delta outcome). `sample` returns nullopt when it
/// fails (absorption).
Chi2Result chi2_directions(const std::function<std::optional<DirectionSample>(PCG32 &)> &sample,
                           const std::function<double(const Vec3 &)> &pdf,
                           const std::vector<double> &discrete_masses,
                           const Chi2Options &opts = {});

/// Tests a sampler of points in the unit square against its density (for 2D distributions,
/// environment maps in (u, v), and position sampling mapped to a square).
Chi2Result chi2_square(const std::function<std::optional<Vec2>(PCG32 &)> &sample,
                       const std::function<double(const Vec2 &)> &pdf,
                       const Chi2Options &opts = {});

/// Pearson's statistic of `observed` against `expected` counts over the cells whose expected
/// count is >= 5, the others pooled into one cell that counts if its expected count is >= 5;
/// dof = counted cells - 1.
struct PooledChi2 {
    double chi2 = 0;
    int dof = -1;
    /// The pool of the small cells and whether it was counted.
    double pool_observed = 0, pool_expected = 0;
    bool pool_counted = false;
};
PooledChi2 pearson_pooled(const std::vector<double> &observed, const std::vector<double> &expected);

/// P(X >= x) for X ~ chi-square with `dof` degrees of freedom.
double chi2_survival(double x, int dof);

} // namespace speculum::test
