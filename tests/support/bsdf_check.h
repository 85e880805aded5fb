#pragma once
// The standard battery every BSDF model passes (STYLE.md, "Tests"): for several incident
// directions and both transport modes, a chi-square test of `sample` against `pdf` (delta lobes
// as extra cells), `sample`'s weight equal to eval / pdf at the returned direction, the white
// furnace energy bound, and reciprocity for non-transmissive models. Failures are reported
// through GoogleTest with the model's label.

#include "speculum/bsdf/bsdf.h"

#include <string>
#include <vector>

namespace speculum::test {

struct BSDFCheckOptions {
    /// cos(theta) of the incident directions tested (negative: from below the surface).
    std::vector<double> incident_cos = {0.95, 0.6, 0.2};
    /// Samples per chi-square test.
    int samples = 200000;
    /// Check f(wi, wo) / |cos wo| == f(wo, wi) / |cos wi| (models without transmission).
    bool reciprocal = true;
    /// Check that the albedo is at most 1 (importance mode, flat geometry).
    bool energy_bound = true;
    /// Number of chi-square tests this check is part of (Sidak correction).
    int test_count = 1;
    /// Finer integration for very peaky lobes.
    int integration_res = 24;
    int res_theta = 10, res_phi = 20;
    /// Record GoogleTest failures (false: only return the verdict, for tests of the checker).
    bool report = true;
};

/// A flat surface interaction at the origin: shading frame = geometric frame = identity,
/// uv = (0.5, 0.5).
SurfaceInteraction flat_interaction();

/// Runs the battery; returns false (and records GoogleTest failures) on any failure.
bool check_bsdf(const BSDF &bsdf, const std::string &label, const BSDFCheckOptions &opts = {});

} // namespace speculum::test
