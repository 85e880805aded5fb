#include "speculum/texture/scale.h"

#include <fmt/format.h>

namespace speculum {

std::string ScaleTexture::to_string() const {
    return fmt::format("scale ([{}, {}, {}] x {})", m_scale.r, m_scale.g, m_scale.b,
                       m_nested->to_string());
}

} // namespace speculum
