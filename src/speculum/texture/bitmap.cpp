#include "speculum/texture/bitmap.h"

#include <fmt/format.h>

#include <cmath>

namespace speculum {

std::optional<WrapMode> parse_wrap_mode(const std::string &name) {
    if (name == "repeat") return WrapMode::Repeat;
    if (name == "mirror") return WrapMode::Mirror;
    if (name == "clamp") return WrapMode::Clamp;
    if (name == "zero" || name == "black") return WrapMode::Zero;
    if (name == "one" || name == "white") return WrapMode::One;
    return std::nullopt;
}

Image read_linear_image(const std::string &path, Float gamma) {
    if (gamma == 0) return read_image(path, true);
    Image img = read_image(path, false);
    const int colour = img.channels() == 4 ? 3 : img.channels();
    const size_t pixels = size_t(img.width()) * img.height();
    float *d = img.data();
    for (size_t i = 0; i < pixels; ++i)
        for (int c = 0; c < colour; ++c) {
            float &v = d[i * img.channels() + c];
            v = float(gamma == -1 ? srgb_to_linear(v) : std::pow(std::max(0.0f, v), gamma));
        }
    return img;
}

BitmapTexture::BitmapTexture(Image image, WrapMode wrap_u, WrapMode wrap_v, TextureFilter filter,
                             const UVTransform &uv, std::string name)
    : m_image(std::move(image)), m_wrap_u(wrap_u), m_wrap_v(wrap_v), m_filter(filter), m_uv(uv),
      m_name(std::move(name)) {
    m_mean = m_image.mean();
}

namespace {
/// Applies a wrap mode to index i of an axis of n texels; false if the texel is the constant
/// zero/one border (then `border` holds its value).
bool wrap_index(int &i, int n, WrapMode mode, Float &border) {
    if (i >= 0 && i < n) return true;
    switch (mode) {
    case WrapMode::Repeat:
        i = ((i % n) + n) % n;
        return true;
    case WrapMode::Clamp:
        i = std::clamp(i, 0, n - 1);
        return true;
    case WrapMode::Mirror:
        i = ((i % (2 * n)) + 2 * n) % (2 * n);
        if (i >= n) i = 2 * n - i - 1;
        return true;
    case WrapMode::Zero:
        border = 0;
        return false;
    case WrapMode::One:
        border = 1;
        return false;
    }
    return true;
}

/// floor() as an int, saturating far outside the int range.
int floor_to_int(Float x) {
    return int(std::clamp(std::floor(x), Float(-2e9), Float(2e9)));
}
} // namespace

Spectrum BitmapTexture::texel(int x, int y) const {
    Float border = 0;
    if (!wrap_index(x, m_image.width(), m_wrap_u, border)) return Spectrum(border);
    if (!wrap_index(y, m_image.height(), m_wrap_v, border)) return Spectrum(border);
    return m_image.rgb(x, y);
}

Spectrum BitmapTexture::lookup(const Vec2 &uv) const {
    if (!std::isfinite(uv.x) || !std::isfinite(uv.y)) return {};
    const int w = m_image.width(), h = m_image.height();
    if (m_filter == TextureFilter::Nearest)
        return texel(floor_to_int(uv.x * w), floor_to_int(uv.y * h));
    // Bilinear between the four texel centres around uv (Mitsuba's evalBilinear).
    const Float x = uv.x * w - 0.5, y = uv.y * h - 0.5;
    const int x0 = floor_to_int(x), y0 = floor_to_int(y);
    const Float fx = x - x0, fy = y - y0;
    return texel(x0, y0) * ((1 - fx) * (1 - fy)) + texel(x0 + 1, y0) * (fx * (1 - fy)) +
           texel(x0, y0 + 1) * ((1 - fx) * fy) + texel(x0 + 1, y0 + 1) * (fx * fy);
}

std::string BitmapTexture::to_string() const {
    return fmt::format("bitmap ('{}', {}x{}, {})", m_name, m_image.width(), m_image.height(),
                       m_filter == TextureFilter::Nearest ? "nearest" : "bilinear");
}

} // namespace speculum
