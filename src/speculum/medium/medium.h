#pragma once
// Participating media (Mitsuba 0.6's `homogeneous` and `heterogeneous`).
//
// Conventions:
// - A medium is queried along a ray segment: points ray.o + t ray.d for t in [ray.tmin, tmax],
//   ray.d a unit vector, so distances are in scene units (t - ray.tmin). `tmax` may be infinite
//   (an unbounded medium; sample_distance then always scatters if sigma_t > 0).
// - sigma_a, sigma_s, sigma_t = sigma_a + sigma_s are coefficients in 1/length.
// - Transmittance T(t0, t1) = exp(-integral_{t0}^{t1} sigma_t(ray(t)) dt) [Veach97, Sec. 3.6].
// - Distance sampling (Mitsuba 0.6 MediumSamplingRecord): either a medium
//   interaction at t (density pdf_success(t), per unit length) or passing to tmax (probability
//   pdf_failure(tmax)). The returned `weight` is the contribution divided by that density:
//   sigma_s(t) T(tmin, t) / pdf_success(t) for an interaction (the phase function is applied by
//   the caller), T(tmin, tmax) / pdf_failure(tmax) for passing. This is what a path tracer
//   multiplies its throughput by.

#include "speculum/core/object.h"
#include "speculum/core/spectrum.h"
#include "speculum/geometry/ray.h"
#include "speculum/medium/phase.h"
#include "speculum/medium/volume.h"

#include <memory>
#include <optional>
#include <string>
#include <vector>

namespace speculum {

class Sampler;

struct MediumSample {
    /// True: a medium interaction at `t`. False: the segment was passed to tmax.
    bool scattered = false;
    /// Ray parameter of the interaction, or tmax.
    Float t = 0;
    /// Throughput / density, see the file comment.
    Spectrum weight{0};
    /// Coefficients at the interaction (1/length); zero when passed.
    Spectrum sigma_s{0}, sigma_a{0};
};

/// The densities of the distance sampling of one segment [tmin, tmax] (the bidirectional
/// code's edge densities, Mitsuba's pdfSuccess / pdfSuccessRev / pdfFailure).
struct MediumDensity {
    /// Density (1/length) of stopping at tmax when sampling forward from tmin.
    Float pdf_success = 0;
    /// Density (1/length) of stopping at tmin when sampling backward from tmax.
    Float pdf_success_rev = 0;
    /// Probability of passing beyond the far end (either direction; the same for both).
    Float pdf_failure = 1;
    /// T(tmin, tmax).
    Spectrum transmittance{1};
    /// sigma_s at the two ends (1/length) for the forward and reverse scattering vertices.
    Spectrum sigma_s_end{0}, sigma_s_start{0};
};

class Medium : public Object {
public:
    explicit Medium(PhaseFunctionPtr phase) : m_phase(std::move(phase)) {}
    ObjectKind kind() const override { return ObjectKind::Medium; }

    const PhaseFunction &phase() const { return *m_phase; }
    const PhaseFunctionPtr &phase_ptr() const { return m_phase; }

    /// Samples a medium interaction on [ray.tmin, tmax], see the file comment.
    virtual MediumSample sample_distance(const Ray &ray, Float tmax, Sampler &sampler) const = 0;
    /// T(ray.tmin, tmax), exact (homogeneous) or an unbiased estimate (heterogeneous: ratio
    /// tracking); `sampler` may be unused.
    virtual Spectrum eval_transmittance(const Ray &ray, Float tmax, Sampler &sampler) const = 0;
    /// The sampling densities of the segment [ray.tmin, tmax]: exact for both media (the
    /// heterogeneous one integrates its trilinear density exactly).
    virtual MediumDensity eval_density(const Ray &ray, Float tmax) const = 0;
    /// sigma_s and sigma_a (1/length) at a world point.
    virtual void coefficients(const Vec3 &p, Spectrum &sigma_s, Spectrum &sigma_a) const = 0;
    virtual bool is_homogeneous() const = 0;

private:
    PhaseFunctionPtr m_phase;
};

using MediumPtr = std::shared_ptr<const Medium>;

/// Mitsuba's distance sampling strategies of `homogeneous` (`strategy`).
enum class DistanceStrategy {
    /// A channel chosen uniformly per sample; densities averaged over channels (default).
    Balance,
    /// One channel's sigma_t (`channel`, default the smallest sigma_t).
    Single,
    /// A user-given exponential falloff (`samplingDensity`).
    Manual
};

/// A homogeneous medium: constant sigma_a, sigma_s (RGB). Distances are sampled from an
/// exponential (or a mixture over channels) with probability `medium_sampling_weight` (Mitsuba's
/// mediumSamplingWeight, default max albedo, at least 0.5 if nonzero), else the segment is
/// passed.
class HomogeneousMedium final : public Medium {
public:
    struct Params {
        Spectrum sigma_a{0}, sigma_s{0};
        DistanceStrategy strategy = DistanceStrategy::Balance;
        /// For Single and Manual: the exponential's rate (1/length).
        Float sampling_density = 0;
        /// < 0: Mitsuba's default from the albedo.
        Float medium_sampling_weight = -1;
    };
    HomogeneousMedium(const Params &params, PhaseFunctionPtr phase);

    MediumSample sample_distance(const Ray &ray, Float tmax, Sampler &sampler) const override;
    Spectrum eval_transmittance(const Ray &ray, Float tmax, Sampler &sampler) const override;
    MediumDensity eval_density(const Ray &ray, Float tmax) const override;
    void coefficients(const Vec3 &, Spectrum &sigma_s, Spectrum &sigma_a) const override {
        sigma_s = m_sigma_s;
        sigma_a = m_sigma_a;
    }
    bool is_homogeneous() const override { return true; }
    std::string to_string() const override;

    const Spectrum &sigma_a() const { return m_sigma_a; }
    const Spectrum &sigma_s() const { return m_sigma_s; }
    const Spectrum &sigma_t() const { return m_sigma_t; }
    Float medium_sampling_weight() const { return m_weight; }

    /// Transmittance over a distance d.
    Spectrum transmittance(Float d) const;

private:
    /// Forward density of stopping at distance d (1/length, before the sampling weight) and
    /// of passing d (probability).
    void densities(Float d, Float &success, Float &failure) const;

    Spectrum m_sigma_a, m_sigma_s, m_sigma_t;
    DistanceStrategy m_strategy;
    Float m_sampling_density;
    Float m_weight;
};

/// Mitsuba's `method` of `heterogeneous`.
enum class TrackingMethod {
    /// Delta (Woodcock) tracking for distances, ratio tracking for transmittance: stochastic,
    /// a variable count of random numbers per call (Mitsuba's default "woodcock").
    Woodcock,
    /// Deterministic: transmittance exp(-optical depth), distances by inverting the optical
    /// depth for one exponential random number (Mitsuba's "simpson", here exact rather than
    /// a quadrature with `stepSize`).
    Simpson
};

/// A heterogeneous medium (Mitsuba's `heterogeneous`): sigma_t(p) = scale * density(p)
/// (spectrally uniform), sigma_s = sigma_t * albedo(p). With TrackingMethod::Woodcock distances
/// are sampled by delta tracking and transmittance estimated by ratio tracking [Novak et al.
/// 2014, "Residual Ratio Tracking"], both against the majorant scale * max(density grid).
/// The optical depth is integrated exactly (`optical_depth`, used by `eval_density` and the
/// Simpson method): along a ray the trilinear density is a cubic inside each grid cell, so
/// Simpson's rule per cell segment is exact. Both methods sample the same distance density
/// sigma_t(t) T(t) (passing with probability T), which `eval_density` reports.
class HeterogeneousMedium final : public Medium {
public:
    /// `density` must support float lookups; `albedo` spectrum lookups.
    HeterogeneousMedium(VolumeDataPtr density, VolumeDataPtr albedo, Float scale,
                        PhaseFunctionPtr phase, TrackingMethod method = TrackingMethod::Woodcock);

    MediumSample sample_distance(const Ray &ray, Float tmax, Sampler &sampler) const override;
    Spectrum eval_transmittance(const Ray &ray, Float tmax, Sampler &sampler) const override;
    MediumDensity eval_density(const Ray &ray, Float tmax) const override;
    void coefficients(const Vec3 &p, Spectrum &sigma_s, Spectrum &sigma_a) const override;
    bool is_homogeneous() const override { return false; }
    std::string to_string() const override;

    /// sigma_t at a world point (1/length).
    Float sigma_t(const Vec3 &p) const { return m_scale * m_density->lookup_float(p); }
    Float majorant() const { return m_majorant; }
    /// integral_{t0}^{t1} sigma_t(ray(t)) dt, exact for grid and constant densities.
    Float optical_depth(const Ray &ray, Float t0, Float t1) const;
    /// The smallest t in [t0, t1] with optical_depth(t0, t) = tau, or nullopt if the segment's
    /// whole optical depth is smaller.
    std::optional<Float> invert_optical_depth(const Ray &ray, Float t0, Float t1, Float tau) const;
    TrackingMethod method() const { return m_method; }

private:
    /// Clips [t0, t1] to the density's bounds; false if empty.
    bool clip(const Ray &ray, Float &t0, Float &t1) const;
    /// Breakpoints t0 = b_0 < ... < b_n = t1 of a clipped, finite segment between which
    /// sigma_t is a cubic in t (grid cell crossings).
    std::vector<Float> pieces(const Ray &ray, Float t0, Float t1) const;
    /// Exact integral of sigma_t over [a, b] inside one piece.
    Float piece_depth(const Ray &ray, Float a, Float b) const;

    VolumeDataPtr m_density, m_albedo;
    Float m_scale;
    Float m_majorant;
    TrackingMethod m_method;
};

} // namespace speculum
