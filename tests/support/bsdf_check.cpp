#include "support/bsdf_check.h"
#include "support/chi2.h"

#include "speculum/core/rng.h"
#include "speculum/core/warp.h"

#include <fmt/format.h>
#include <gtest/gtest.h>

namespace speculum::test {

SurfaceInteraction flat_interaction() {
    SurfaceInteraction si;
    si.n_g = Vec3(0, 0, 1);
    si.uv = Vec2(0.5, 0.5);
    si.dpdu = Vec3(1, 0, 0);
    si.dpdv = Vec3(0, 1, 0);
    si.offset_eps = 1e-6;
    return si;
}

namespace {

bool close(double a, double b, double rel = 1e-4) {
    return std::abs(a - b) <= rel * std::max({std::abs(a), std::abs(b), 1e-8});
}

} // namespace

bool check_bsdf(const BSDF &bsdf, const std::string &label, const BSDFCheckOptions &opts) {
    bool ok = true;
    const SurfaceInteraction si = flat_interaction();
    const int n_tests = opts.test_count * int(opts.incident_cos.size()) * 2;
    for (TransportMode mode : {TransportMode::Radiance, TransportMode::Importance}) {
        const BSDFContext ctx{mode};
        const char *mode_name = mode == TransportMode::Radiance ? "radiance" : "importance";
        for (double c : opts.incident_cos) {
            const double s = std::sqrt(std::max(0.0, 1 - c * c));
            const Vec3 wi(s * std::cos(0.7), s * std::sin(0.7), c); // off-axis: catches anisotropy
            const std::string where = fmt::format("{} ({}, cos(theta_i) = {})", label, mode_name, c);

            // --- Masses of the delta lobes, found by sampling each component alone ----------
            std::vector<double> masses;
            std::vector<int> delta_components;
            for (size_t k = 0; k < bsdf.component_count(); ++k) {
                if (!(bsdf.lobes()[k].flags & BSDFFlags::Delta)) continue;
                BSDFContext only = ctx;
                only.component = int(k);
                const auto s1 = bsdf.sample(only, si, wi, 0.5, {0.5, 0.5});
                masses.push_back(s1 ? bsdf.pdf(ctx, si, wi, s1->wo, Measure::Discrete) : 0.0);
                delta_components.push_back(int(k));
            }

            // --- Chi-square of sample against pdf, with weight checks along the way ----------
            int weight_failures = 0;
            std::string first_weight_failure;
            double albedo[3] = {0, 0, 0}, albedo2[3] = {0, 0, 0};
            auto sample = [&](PCG32 &rng) -> std::optional<DirectionSample> {
                const double ul = rng.next_double();
                const Vec2 u(rng.next_double(), rng.next_double());
                const auto bs = bsdf.sample(ctx, si, wi, ul, u);
                if (!bs) return std::nullopt;
                for (int ch = 0; ch < 3; ++ch) {
                    albedo[ch] += bs->weight[ch];
                    albedo2[ch] += bs->weight[ch] * bs->weight[ch];
                }
                const Spectrum f = bsdf.eval(ctx, si, wi, bs->wo, bs->measure);
                const double pdf = bsdf.pdf(ctx, si, wi, bs->wo, bs->measure);
                const bool pdf_ok = close(pdf, bs->pdf, 1e-3);
                bool w_ok = pdf > 0;
                for (int ch = 0; ch < 3 && w_ok; ++ch) w_ok = close(bs->weight[ch], f[ch] / pdf, 1e-3);
                if (!(pdf_ok && w_ok) && weight_failures++ == 0)
                    first_weight_failure = fmt::format(
                        "wo ({:.4f}, {:.4f}, {:.4f}): weight {} vs eval/pdf {} (pdf {} vs sampled {})",
                        bs->wo.x, bs->wo.y, bs->wo.z, bs->weight.r, pdf > 0 ? f.r / pdf : -1, pdf, bs->pdf);
                DirectionSample ds{bs->wo};
                if (bs->measure == Measure::Discrete) {
                    ds.discrete = 0;
                    for (size_t k = 0; k < delta_components.size(); ++k)
                        if (delta_components[k] == bs->sampled_component) ds.discrete = int(k);
                }
                return ds;
            };
            auto pdf = [&](const Vec3 &wo) { return bsdf.pdf(ctx, si, wi, wo, Measure::SolidAngle); };
            Chi2Options co;
            co.samples = opts.samples;
            co.test_count = n_tests;
            co.integration_res = opts.integration_res;
            co.res_x = opts.res_theta;
            co.res_y = opts.res_phi;
            const Chi2Result r = chi2_directions(sample, pdf, masses, co);
            if (!r.passed && opts.report) ADD_FAILURE() << where << ": " << r.message;
            if (weight_failures && opts.report)
                ADD_FAILURE() << where << ": " << weight_failures
                              << " samples with weight != eval/pdf; first: " << first_weight_failure;
            ok &= r.passed && weight_failures == 0;

            // --- Energy: the mean weight estimates the albedo --------------------------------
            if (opts.energy_bound && mode == TransportMode::Importance) {
                for (int ch = 0; ch < 3; ++ch) {
                    const double n = opts.samples, mean = albedo[ch] / n;
                    const double se = std::sqrt(std::max(0.0, albedo2[ch] / n - mean * mean) / n);
                    if (!(mean <= 1 + 5 * se + 1e-9)) {
                        ok = false;
                        if (opts.report) ADD_FAILURE() << where << ": albedo " << mean << " of channel " << ch;
                    }
                }
            }

            // --- Reciprocity -------------------------------------------------------------------
            if (opts.reciprocal && mode == TransportMode::Radiance && c > 0) {
                PCG32 rng(17, 3);
                for (int i = 0; i < 200; ++i) {
                    const Vec3 wo = warp::square_to_uniform_hemisphere({rng.next_double(), rng.next_double()});
                    const Spectrum a = bsdf.eval(ctx, si, wi, wo) / std::abs(wo.z);
                    const Spectrum b = bsdf.eval(ctx, si, wo, wi) / std::abs(wi.z);
                    for (int ch = 0; ch < 3; ++ch) {
                        const bool rec = close(a[ch], b[ch], 1e-5);
                        if (!rec) {
                            if (opts.report)
                                ADD_FAILURE() << where << ": f(wi, wo) = " << a[ch] << " but f(wo, wi) = " << b[ch];
                            return false;
                        }
                    }
                }
            }
        }
    }
    return ok;
}

} // namespace speculum::test
