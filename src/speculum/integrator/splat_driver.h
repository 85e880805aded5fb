#pragma once
// The block/pass driver of the integrators that also splat (light tracing, BDPT): like
// SamplingIntegrator, every (pixel, sample index) restarts the sampler, and work is split into
// passes over 32x32 blocks. Each block collects its camera samples in an ImageBlock and its
// splats in a list; both are merged in block order after each pass, so a fixed seed gives the
// same image bit for bit for any thread count (splats included: they are never added
// concurrently). Splats go through the film's reconstruction filter, normalised to unit
// integral, into a buffer scaled by (pixels / samples) = 1 / (samples per pixel) at the end.
// Checkpoints and resume work as SamplingIntegrator's (integrator.h), with the splat buffer in
// the state.

#include "speculum/integrator/integrator.h"
#include "speculum/sensor/film.h"

#include <memory>
#include <vector>

namespace speculum {

/// A light-image contribution to one layer.
struct LayerSplat {
    Vec2 pos;
    Spectrum value;
    int layer = 0;
};

/// Where one pixel sample's estimates go. With layers (SplattingIntegrator::layer_count()), each
/// estimate may also be attributed to one layer (an image of its own, developed like the main
/// one: the layers of all estimates sum to the main image).
class SampleSink {
public:
    SampleSink(ImageBlock &block, std::vector<std::pair<Vec2, Spectrum>> &splats,
               std::vector<ImageBlock> *layer_blocks = nullptr,
               std::vector<LayerSplat> *layer_splats = nullptr)
        : m_block(block), m_splats(splats), m_layer_blocks(layer_blocks),
          m_layer_splats(layer_splats) {
        if (m_layer_blocks) m_layer_L.assign(m_layer_blocks->size(), Spectrum());
    }
    /// Part `v` of the current sample's camera-path estimate belongs to `layer` (call before
    /// put(); ignored without layers).
    void add_to_layer(int layer, const Spectrum &v) {
        if (m_layer_blocks && layer >= 0 && layer < int(m_layer_L.size())) m_layer_L[layer] += v;
    }
    /// Adds a camera-path estimate at film position `pos` (once per sample).
    void put(const Vec2 &pos, Spectrum L) {
        const bool ok = valid(L);
        if (!ok) L = Spectrum();
        m_block.put(pos, L);
        if (!m_layer_blocks) return;
        for (size_t i = 0; i < m_layer_L.size(); ++i) {
            (*m_layer_blocks)[i].put(pos, ok ? m_layer_L[i] : Spectrum());
            m_layer_L[i] = Spectrum();
        }
    }
    /// Adds a light-image contribution at film position `pos` (to `layer` too, if >= 0).
    void splat(const Vec2 &pos, const Spectrum &v, int layer = -1) {
        if (!valid(v)) return;
        if (v.is_black()) return;
        m_splats.emplace_back(pos, v);
        if (m_layer_splats && layer >= 0) m_layer_splats->push_back({pos, v, layer});
    }
    uint64_t invalid() const { return m_invalid; }

private:
    bool valid(const Spectrum &v) {
        if (v.is_finite() && !v.has_negative()) return true;
        ++m_invalid;
        return false;
    }
    ImageBlock &m_block;
    std::vector<std::pair<Vec2, Spectrum>> &m_splats;
    std::vector<ImageBlock> *m_layer_blocks;
    std::vector<LayerSplat> *m_layer_splats;
    std::vector<Spectrum> m_layer_L;
    uint64_t m_invalid = 0;
};

/// Per-block working memory of a tracer (subpath storage), made once per block and pass.
struct TracerState {
    virtual ~TracerState() = default;
};

class SplattingIntegrator : public Integrator {
public:
    RenderResult render(const Scene &scene, const RenderOptions &opts) override;
    /// Checkpoints are taken between passes and hold the camera-sample film and the splat
    /// buffer (RenderCheckpoint::splats, unscaled); a resumed render starts at the next pass and
    /// merges blocks and splats in the same order, so it gives the uninterrupted image bit for
    /// bit. Renders with layer images (visualizeStrategies) do not resume.
    bool supports_resume() const override { return layer_count() == 0; }

protected:
    virtual std::unique_ptr<TracerState> make_state(const Scene &scene) const = 0;
    /// One pixel sample: `film_pos` is the jittered position in pixel `pixel`; the sampler is
    /// positioned and film_pos already drawn from it.
    virtual void sample(const Scene &scene, Sampler &sampler, const Vec2 &film_pos,
                        TracerState &state, SampleSink &sink) const = 0;
    /// Whether camera samples are averaged into the image (false: splats only, ptracer).
    virtual bool uses_camera_samples() const { return true; }
    /// Number of layer images (0: none) and their names; render() returns them as
    /// RenderResult::aux_images.
    virtual int layer_count() const { return 0; }
    virtual std::string layer_name(int layer) const { return {}; }
};

} // namespace speculum
