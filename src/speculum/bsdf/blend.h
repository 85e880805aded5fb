#pragma once
// Linear combinations of nested BSDFs: Mitsuba's `blendbsdf` (two BSDFs blended by a weight
// texture) and `mixturebsdf` (N BSDFs with constant weights). The components are the nested
// components concatenated in order; an offset table maps a component index to (BSDF, local
// component), so BSDFContext::component selects one nested component.

#include "speculum/bsdf/bsdf.h"
#include "speculum/texture/texture.h"

#include <utility>
#include <vector>

namespace speculum {

/// f = sum_i s_i f_i, sampled by choosing BSDF i with probability p_i (sum p_i = 1) and
/// combining all densities, pdf = sum_i p_i pdf_i (Mitsuba's mixture sampling).
class WeightedSumBSDF : public CompositeBSDF {
public:
    explicit WeightedSumBSDF(std::vector<BSDFPtr> nested);
    /// The first nested eta different from 1 (the transmitting member), else 1.
    Float eta() const override;
    Spectrum diffuse_reflectance(const SurfaceInteraction &si) const override;
    const std::vector<BSDFPtr> &nested() const { return m_nested; }
    /// (nested BSDF, its component) of component `c`.
    std::pair<int, int> component_source(int c) const { return m_indices[size_t(c)]; }
    /// First component of nested BSDF i.
    int component_offset(int i) const { return m_offsets[size_t(i)]; }

protected:
    /// Weights at a point: `scale[i]` multiplies nested i's value, `prob[i]` is the probability
    /// of sampling it (the p_i sum to one). Both arrays hold nested().size() entries.
    virtual void weights(const SurfaceInteraction &si, Float *scale, Float *prob) const = 0;

    Spectrum eval_model(const BSDFContext &, const SurfaceInteraction &, const Vec3 &, const Vec3 &,
                        Measure) const override;
    Float pdf_model(const BSDFContext &, const SurfaceInteraction &, const Vec3 &, const Vec3 &,
                    Measure) const override;
    std::optional<BSDFSample> sample_model(const BSDFContext &, const SurfaceInteraction &,
                                           const Vec3 &, Float, const Vec2 &) const override;

private:
    /// The query passed to the nested BSDF holding component ctx.component (if one is set).
    BSDFContext local_context(const BSDFContext &ctx, int &bsdf_index) const;

    std::vector<BSDFPtr> m_nested;
    std::vector<int> m_offsets;
    std::vector<std::pair<int, int>> m_indices;
};

/// Mitsuba's `blendbsdf`: (1 - w) f_0 + w f_1 with w the channel average of `weight`, clamped
/// to [0, 1].
class BlendBSDF final : public WeightedSumBSDF {
public:
    BlendBSDF(TexturePtr weight, BSDFPtr first, BSDFPtr second);
    std::string to_string() const override;

protected:
    void weights(const SurfaceInteraction &si, Float *scale, Float *prob) const override;

private:
    TexturePtr m_weight;
};

/// Mitsuba's `mixturebsdf`: sum_i w_i f_i with constant weights. With energy conservation on,
/// weights summing to more than one are divided by their sum; the sampling probabilities are
/// always the normalised weights.
class MixtureBSDF final : public WeightedSumBSDF {
public:
    /// Weights must be non-negative with a positive sum (checked by the plugin).
    MixtureBSDF(std::vector<Float> weights, std::vector<BSDFPtr> nested,
                bool ensure_energy_conservation = true);
    /// The weights applied to the nested values (after the energy-conservation rescaling).
    const std::vector<Float> &mixture_weights() const { return m_weights; }
    /// The sampling probabilities (normalised weights).
    const std::vector<Float> &sampling_probabilities() const { return m_probs; }
    std::string to_string() const override;

protected:
    void weights(const SurfaceInteraction &si, Float *scale, Float *prob) const override;

private:
    std::vector<Float> m_weights, m_probs;
};

} // namespace speculum
