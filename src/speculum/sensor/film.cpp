#include "speculum/sensor/film.h"
#include "speculum/core/error.h"

#include <fmt/format.h>

#include <atomic>
#include <cmath>

namespace speculum {

// --- ImageBlock -----------------------------------------------------------------------------

ImageBlock::ImageBlock(Vec2i offset, Vec2i size, const ReconstructionFilter *filter)
    : m_offset(offset), m_size(size), m_filter(filter) {
    m_border = int(std::ceil(filter->radius() - 0.5));
    m_pixels.resize(size_t(stride()) * (size.y + 2 * m_border));
}

void ImageBlock::clear() { std::fill(m_pixels.begin(), m_pixels.end(), Pixel{}); }

void ImageBlock::put(const Vec2 &pos, const Spectrum &value) {
    // Pixel (x, y) has its centre at (x + 0.5, y + 0.5); loop over the filter's footprint.
    const Float r = m_filter->radius();
    const Float px = pos.x - 0.5 - (m_offset.x - m_border);
    const Float py = pos.y - 0.5 - (m_offset.y - m_border);
    const int x0 = std::max(0, int(std::ceil(px - r))), x1 = std::min(stride() - 1, int(std::floor(px + r)));
    const int h = m_size.y + 2 * m_border;
    const int y0 = std::max(0, int(std::ceil(py - r))), y1 = std::min(h - 1, int(std::floor(py + r)));
    Float wx[32];
    const int nx = std::min(32, x1 - x0 + 1);
    for (int i = 0; i < nx; ++i) wx[i] = m_filter->eval(x0 + i - px);
    for (int y = y0; y <= y1; ++y) {
        const Float wy = m_filter->eval(y - py);
        if (wy == 0) continue;
        Pixel *row = &m_pixels[size_t(y) * stride()];
        for (int i = 0; i < nx; ++i) {
            const Float w = wx[i] * wy;
            if (w == 0) continue;
            row[x0 + i].sum += value * w;
            row[x0 + i].weight += w;
        }
    }
}

// --- Film -----------------------------------------------------------------------------------

Film::Film(Type type, int width, int height, RFilterPtr filter)
    : m_type(type), m_size(width, height), m_crop_offset(0, 0), m_crop_size(width, height),
      m_filter(std::move(filter)) {
    if (width <= 0 || height <= 0 || width > (1 << 15) || height > (1 << 15))
        throw SceneError(fmt::format("film: invalid resolution {}x{}", width, height));
}

std::string Film::to_string() const {
    return fmt::format("{} {}x{} ({} filter)", m_type == Type::HDR ? "hdrfilm" : "ldrfilm",
                       m_size.x, m_size.y, m_filter->to_string());
}

void Film::set_crop(Vec2i offset, Vec2i size) {
    if (offset.x < 0 || offset.y < 0 || size.x <= 0 || size.y <= 0 ||
        offset.x + size.x > m_size.x || offset.y + size.y > m_size.y)
        throw SceneError(fmt::format("film: crop window offset ({}, {}) size {}x{} lies outside "
                                     "the {}x{} film",
                                     offset.x, offset.y, size.x, size.y, m_size.x, m_size.y));
    m_crop_offset = offset;
    m_crop_size = size;
}

void Film::set_size(Vec2i size) {
    if (size.x <= 0 || size.y <= 0 || size.x > (1 << 15) || size.y > (1 << 15))
        throw SceneError(fmt::format("film: invalid resolution {}x{}", size.x, size.y));
    const Vec2 s(Float(size.x) / m_size.x, Float(size.y) / m_size.y);
    Vec2i off(int(m_crop_offset.x * s.x), int(m_crop_offset.y * s.y));
    Vec2i cs(std::max(1, int(std::lround(m_crop_size.x * s.x))),
             std::max(1, int(std::lround(m_crop_size.y * s.y))));
    cs.x = std::min(cs.x, size.x - off.x);
    cs.y = std::min(cs.y, size.y - off.y);
    m_size = size;
    m_crop_offset = off;
    m_crop_size = cs;
}

void Film::clear() {
    m_pixels.assign(size_t(m_crop_size.x) * m_crop_size.y, ImageBlock::Pixel{});
    m_splats.assign(size_t(m_crop_size.x) * m_crop_size.y * 3, 0.0);
}

void Film::put_block(const ImageBlock &block) {
    const int b = block.border(), stride = block.stride();
    const int h = block.size().y + 2 * b;
    const auto &src = block.pixels();
    for (int y = 0; y < h; ++y) {
        const int fy = block.offset().y - b + y - m_crop_offset.y;
        if (fy < 0 || fy >= m_crop_size.y) continue;
        for (int x = 0; x < stride; ++x) {
            const int fx = block.offset().x - b + x - m_crop_offset.x;
            if (fx < 0 || fx >= m_crop_size.x) continue;
            const auto &p = src[size_t(y) * stride + x];
            auto &d = m_pixels[size_t(fy) * m_crop_size.x + fx];
            d.sum += p.sum;
            d.weight += p.weight;
        }
    }
}

void Film::add_splat(const Vec2 &pos, const Spectrum &value) {
    const int x = int(std::floor(pos.x)) - m_crop_offset.x;
    const int y = int(std::floor(pos.y)) - m_crop_offset.y;
    if (x < 0 || y < 0 || x >= m_crop_size.x || y >= m_crop_size.y) return;
    double *p = &m_splats[(size_t(y) * m_crop_size.x + x) * 3];
    for (int c = 0; c < 3; ++c) std::atomic_ref<double>(p[c]).fetch_add(value[c]);
}

void Film::set_pixel_sums(std::vector<ImageBlock::Pixel> pixels) {
    if (pixels.size() != size_t(m_crop_size.x) * m_crop_size.y)
        throw SceneError(fmt::format("film: {} saved pixels do not fit the {}x{} crop window",
                                     pixels.size(), m_crop_size.x, m_crop_size.y));
    m_pixels = std::move(pixels);
    m_splats.assign(size_t(m_crop_size.x) * m_crop_size.y * 3, 0.0);
}

Image Film::develop(double splat_scale) const {
    Image img(m_crop_size.x, m_crop_size.y, 3);
    for (int y = 0; y < m_crop_size.y; ++y)
        for (int x = 0; x < m_crop_size.x; ++x) {
            const size_t i = size_t(y) * m_crop_size.x + x;
            Spectrum v;
            if (i < m_pixels.size() && m_pixels[i].weight != 0)
                v = m_pixels[i].sum / m_pixels[i].weight;
            if (i * 3 + 2 < m_splats.size())
                v += Spectrum(m_splats[3 * i], m_splats[3 * i + 1], m_splats[3 * i + 2]) * splat_scale;
            img.set_rgb(x, y, v);
        }
    return img;
}

} // namespace speculum
