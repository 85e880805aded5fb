#include "speculum/texture/checkerboard.h"

#include <fmt/format.h>

#include <cmath>

namespace speculum {

namespace {
/// Parity of the cell index int(2 x) (truncated, as Mitsuba's `(int) (x * 2)`), as +-1.
int cell_sign(Float x) {
    const Float c = std::trunc(x * 2);
    // Far outside the int range the pattern is meaningless; keep the arithmetic defined.
    const long long i = std::isfinite(c) && std::abs(c) < 9e18 ? (long long)c : 0;
    const long long m = ((i % 2) + 2) % 2;
    return int(2 * m - 1);
}
} // namespace

Spectrum CheckerboardTexture::lookup(const Vec2 &uv) const {
    return cell_sign(uv.x) * cell_sign(uv.y) == 1 ? m_color0 : m_color1;
}

std::string CheckerboardTexture::to_string() const {
    return fmt::format("checkerboard (color0 [{}, {}, {}], color1 [{}, {}, {}])", m_color0.r,
                       m_color0.g, m_color0.b, m_color1.r, m_color1.g, m_color1.b);
}

} // namespace speculum
