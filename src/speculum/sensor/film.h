#pragma once
// The film: weighted sample accumulation through the reconstruction filter, image blocks for
// per-thread accumulation, and a thread-safe splat buffer for light-tracing methods.

#include "speculum/core/object.h"
#include "speculum/core/spectrum.h"
#include "speculum/image/image.h"
#include "speculum/sensor/rfilter.h"

#include <memory>
#include <string>
#include <vector>

namespace speculum {

/// A rectangle of film pixels plus a border wide enough for the filter, accumulating
/// sum(w L) and sum(w). Pixel (x, y) covers [x, x+1) x [y, y+1) in film coordinates.
class ImageBlock {
public:
    ImageBlock() = default;
    ImageBlock(Vec2i offset, Vec2i size, const ReconstructionFilter *filter);

    const Vec2i &offset() const { return m_offset; }
    const Vec2i &size() const { return m_size; }
    int border() const { return m_border; }
    void clear();
    /// Adds a sample at continuous film position `pos` (full-film coordinates).
    void put(const Vec2 &pos, const Spectrum &value);

    /// Accumulated (sum w L, sum w) of a pixel in block coordinates incl. the border.
    struct Pixel {
        Spectrum sum;
        double weight = 0;
    };
    const std::vector<Pixel> &pixels() const { return m_pixels; }
    int stride() const { return m_size.x + 2 * m_border; }

private:
    Vec2i m_offset, m_size;
    int m_border = 0;
    const ReconstructionFilter *m_filter = nullptr;
    std::vector<Pixel> m_pixels;
};

class Film : public Object {
public:
    enum class Type { HDR, LDR };

    Film(Type type, int width, int height, RFilterPtr filter);
    ObjectKind kind() const override { return ObjectKind::Film; }
    std::string to_string() const override;

    Type type() const { return m_type; }
    /// Full film resolution (the camera's projection uses this).
    Vec2i size() const { return m_size; }
    /// The crop window: the pixels this film stores.
    Vec2i crop_offset() const { return m_crop_offset; }
    Vec2i crop_size() const { return m_crop_size; }
    void set_crop(Vec2i offset, Vec2i size);
    /// Changes the resolution (the crop window scales with it).
    void set_size(Vec2i size);
    const ReconstructionFilter &filter() const { return *m_filter; }

    /// Exposure (stops) and gamma for LDR output (ldrfilm's `exposure`, `gamma`; gamma <= 0
    /// means sRGB).
    double exposure = 0;
    double gamma = 0;

    /// Clears all accumulated data (allocates the buffers).
    void clear();
    /// Adds a block's contents (not thread-safe: the caller serialises and orders merges).
    void put_block(const ImageBlock &block);
    /// Adds a splat at film position `pos` (thread-safe; box filtered into one pixel).
    void add_splat(const Vec2 &pos, const Spectrum &value);
    /// The image: weighted average of the samples plus splats times `splat_scale`.
    Image develop(double splat_scale = 1) const;

    /// The accumulated (sum w L, sum w) of each crop pixel, row-major (for checkpoints).
    const std::vector<ImageBlock::Pixel> &pixel_sums() const { return m_pixels; }
    /// Replaces the accumulated sums (crop width * height pixels, else a SceneError) and clears
    /// the splats: continues a render from a checkpoint.
    void set_pixel_sums(std::vector<ImageBlock::Pixel> pixels);

private:
    Type m_type;
    Vec2i m_size, m_crop_offset, m_crop_size;
    RFilterPtr m_filter;
    std::vector<ImageBlock::Pixel> m_pixels;
    std::vector<double> m_splats; // 3 per pixel, updated atomically
};

using FilmPtr = std::shared_ptr<Film>;

} // namespace speculum
