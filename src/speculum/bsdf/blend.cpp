#include "speculum/bsdf/blend.h"
#include "speculum/core/log.h"

#include <fmt/format.h>

namespace speculum {

namespace {

constexpr Float OneMinusEpsilon = 0x1.fffffffffffffp-1;

/// Scratch space for per-point weights: on the stack for the usual few nested BSDFs.
struct WeightBuffer {
    static constexpr size_t Inline = 8;
    Float inline_scale[Inline], inline_prob[Inline];
    std::vector<Float> heap;
    Float *scale, *prob;
    explicit WeightBuffer(size_t n) {
        if (n <= Inline) {
            scale = inline_scale;
            prob = inline_prob;
        } else {
            heap.resize(2 * n);
            scale = heap.data();
            prob = heap.data() + n;
        }
    }
};

} // namespace

// --- WeightedSumBSDF ----------------------------------------------------------------------

WeightedSumBSDF::WeightedSumBSDF(std::vector<BSDFPtr> nested) : m_nested(std::move(nested)) {
    int offset = 0;
    for (size_t i = 0; i < m_nested.size(); ++i) {
        m_offsets.push_back(offset);
        const auto &lobes = m_nested[i]->lobes();
        for (size_t j = 0; j < lobes.size(); ++j) {
            add_lobe(lobes[j].flags, lobes[j].roughness);
            m_indices.emplace_back(int(i), int(j));
        }
        offset += int(lobes.size());
    }
}

Float WeightedSumBSDF::eta() const {
    for (auto &b : m_nested)
        if (b->eta() != 1) return b->eta();
    return 1;
}

Spectrum WeightedSumBSDF::diffuse_reflectance(const SurfaceInteraction &si) const {
    WeightBuffer w(m_nested.size());
    weights(si, w.scale, w.prob);
    Spectrum r;
    for (size_t i = 0; i < m_nested.size(); ++i)
        r += m_nested[i]->diffuse_reflectance(si) * w.scale[i];
    return r;
}

BSDFContext WeightedSumBSDF::local_context(const BSDFContext &ctx, int &bsdf_index) const {
    BSDFContext local = ctx;
    bsdf_index = -1;
    if (ctx.component >= 0 && size_t(ctx.component) < m_indices.size()) {
        bsdf_index = m_indices[size_t(ctx.component)].first;
        local.component = m_indices[size_t(ctx.component)].second;
    }
    return local;
}

Spectrum WeightedSumBSDF::eval_model(const BSDFContext &ctx, const SurfaceInteraction &si,
                                     const Vec3 &wi, const Vec3 &wo, Measure m) const {
    WeightBuffer w(m_nested.size());
    weights(si, w.scale, w.prob);
    if (ctx.component >= 0) {
        // --- One component: that nested BSDF alone, with its weight -----------------------------
        int i;
        const BSDFContext local = local_context(ctx, i);
        if (i < 0 || w.scale[i] == 0) return {};
        return nested_eval(*m_nested[size_t(i)], local, si, wi, wo, m) * w.scale[i];
    }
    Spectrum f;
    for (size_t i = 0; i < m_nested.size(); ++i)
        if (w.scale[i] > 0) f += nested_eval(*m_nested[i], ctx, si, wi, wo, m) * w.scale[i];
    return f;
}

Float WeightedSumBSDF::pdf_model(const BSDFContext &ctx, const SurfaceInteraction &si,
                                 const Vec3 &wi, const Vec3 &wo, Measure m) const {
    WeightBuffer w(m_nested.size());
    weights(si, w.scale, w.prob);
    if (ctx.component >= 0) {
        // One component is sampled from its nested BSDF with probability one.
        int i;
        const BSDFContext local = local_context(ctx, i);
        if (i < 0) return 0;
        return nested_pdf(*m_nested[size_t(i)], local, si, wi, wo, m);
    }
    Float pdf = 0;
    for (size_t i = 0; i < m_nested.size(); ++i)
        if (w.prob[i] > 0) pdf += nested_pdf(*m_nested[i], ctx, si, wi, wo, m) * w.prob[i];
    return pdf;
}

std::optional<BSDFSample> WeightedSumBSDF::sample_model(const BSDFContext &ctx,
                                                        const SurfaceInteraction &si,
                                                        const Vec3 &wi, Float u_lobe,
                                                        const Vec2 &u) const {
    WeightBuffer w(m_nested.size());
    weights(si, w.scale, w.prob);

    // --- One component: sample its nested BSDF, renumber the component ----------------------
    if (ctx.component >= 0) {
        int i;
        const BSDFContext local = local_context(ctx, i);
        if (i < 0 || w.scale[i] == 0) return std::nullopt;
        auto s = nested_sample(*m_nested[size_t(i)], local, si, wi, u_lobe, u);
        if (!s) return s;
        s->weight *= w.scale[i];
        s->sampled_component = ctx.component;
        return s;
    }

    // --- Choose a nested BSDF by probability, reusing u_lobe ----------------------------------
    const size_t n = m_nested.size();
    size_t k = n, last = n;
    Float cdf = 0, cdf_k = 0;
    for (size_t i = 0; i < n; ++i) {
        if (!(w.prob[i] > 0)) continue;
        last = i;
        if (u_lobe < cdf + w.prob[i]) {
            k = i;
            cdf_k = cdf;
            break;
        }
        cdf += w.prob[i];
    }
    if (k == n) { // u_lobe rounded past the total: the last positive weight
        if (last == n) return std::nullopt;
        k = last;
        cdf_k = cdf - w.prob[last];
    }
    const Float u_rest = std::clamp((u_lobe - cdf_k) / w.prob[k], Float(0), OneMinusEpsilon);
    auto s = nested_sample(*m_nested[k], ctx, si, wi, u_rest, u);
    if (!s) return s;

    // --- The whole mixture's value and density at the sampled direction -----------------------
    Spectrum f = s->weight * (s->pdf * w.scale[k]);
    Float pdf = s->pdf * w.prob[k];
    for (size_t i = 0; i < m_nested.size(); ++i) {
        if (i == k) continue;
        if (w.prob[i] > 0)
            pdf += nested_pdf(*m_nested[i], ctx, si, wi, s->wo, s->measure) * w.prob[i];
        if (w.scale[i] > 0)
            f += nested_eval(*m_nested[i], ctx, si, wi, s->wo, s->measure) * w.scale[i];
    }
    if (!(pdf > 0)) return std::nullopt;
    s->weight = f / pdf;
    s->pdf = pdf;
    s->sampled_component += m_offsets[k];
    return s;
}

// --- blendbsdf ----------------------------------------------------------------------------

BlendBSDF::BlendBSDF(TexturePtr weight, BSDFPtr first, BSDFPtr second)
    : WeightedSumBSDF({std::move(first), std::move(second)}), m_weight(std::move(weight)) {}

std::string BlendBSDF::to_string() const {
    return fmt::format("blendbsdf (weight {}, {}, {})", m_weight->to_string(),
                       nested()[0]->to_string(), nested()[1]->to_string());
}

void BlendBSDF::weights(const SurfaceInteraction &si, Float *scale, Float *prob) const {
    const Float w = std::clamp(m_weight->eval(si).average(), Float(0), Float(1));
    scale[0] = prob[0] = 1 - w;
    scale[1] = prob[1] = w;
}

// --- mixturebsdf --------------------------------------------------------------------------

MixtureBSDF::MixtureBSDF(std::vector<Float> weights, std::vector<BSDFPtr> nested,
                         bool ensure_energy_conservation)
    : WeightedSumBSDF(std::move(nested)), m_weights(std::move(weights)) {
    Float total = 0;
    for (Float w : m_weights) total += w;
    if (ensure_energy_conservation && total > 1) {
        log_warn("mixturebsdf: the weights sum to {} (> 1) and are divided by their sum to "
                 "conserve energy (set ensureEnergyConservation=false to prevent this)",
                 total);
        for (Float &w : m_weights) w /= total;
    }
    Float sum = 0;
    for (Float w : m_weights) sum += w;
    for (Float w : m_weights) m_probs.push_back(w / sum);
}

std::string MixtureBSDF::to_string() const {
    std::string s = "mixturebsdf (";
    for (size_t i = 0; i < m_weights.size(); ++i)
        s += fmt::format("{}{} x {}", i ? ", " : "", m_weights[i], nested()[i]->to_string());
    return s + ")";
}

void MixtureBSDF::weights(const SurfaceInteraction &, Float *scale, Float *prob) const {
    for (size_t i = 0; i < m_weights.size(); ++i) {
        scale[i] = m_weights[i];
        prob[i] = m_probs[i];
    }
}

} // namespace speculum
