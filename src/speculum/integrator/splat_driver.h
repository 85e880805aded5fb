#pragma once
// The block/pass driver of the integrators that also splat (light tracing, BDPT): like
// SamplingIntegrator, every (pixel, sample index) restarts the sampler, and work is split into
// passes over 32x32 blocks. Each block collects its camera samples in an ImageBlock and its
// splats in a list; both are merged in block order after each pass, so a fixed seed gives the
// same image bit for bit for any thread count (splats included: they are never added
// concurrently). Splats go through the film's reconstruction filter, normalised to unit
// integral, into a buffer scaled by (pixels / samples) = 1 / (samples per pixel) at the end.

#include "speculum/integrator/integrator.h"
#include "speculum/sensor/film.h"

#include <memory>
#include <vector>

namespace speculum {

/// Where one pixel sample's estimates go.
class SampleSink {
public:
    SampleSink(ImageBlock &block, std::vector<std::pair<Vec2, Spectrum>> &splats)
        : m_block(block), m_splats(splats) {}
    /// Adds a camera-path estimate at film position `pos` (once per sample).
    void put(const Vec2 &pos, Spectrum L) {
        if (!valid(L)) L = Spectrum();
        m_block.put(pos, L);
    }
    /// Adds a light-image contribution at film position `pos`.
    void splat(const Vec2 &pos, const Spectrum &v) {
        if (!valid(v)) return;
        if (!v.is_black()) m_splats.emplace_back(pos, v);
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
    uint64_t m_invalid = 0;
};

/// Per-block working memory of a tracer (subpath storage), made once per block and pass.
struct TracerState {
    virtual ~TracerState() = default;
};

class SplattingIntegrator : public Integrator {
public:
    RenderResult render(const Scene &scene, const RenderOptions &opts) override;

protected:
    virtual std::unique_ptr<TracerState> make_state(const Scene &scene) const = 0;
    /// One pixel sample: `film_pos` is the jittered position in pixel `pixel`; the sampler is
    /// positioned and film_pos already drawn from it.
    virtual void sample(const Scene &scene, Sampler &sampler, const Vec2 &film_pos,
                        TracerState &state, SampleSink &sink) const = 0;
    /// Whether camera samples are averaged into the image (false: splats only, ptracer).
    virtual bool uses_camera_samples() const { return true; }
};

} // namespace speculum
