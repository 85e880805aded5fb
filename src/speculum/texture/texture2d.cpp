#include "speculum/texture/texture2d.h"

#include <fmt/format.h>

#include <cmath>

namespace speculum {

UVTransform UVTransform::from_properties(const Properties &props) {
    UVTransform t;
    const char *names[4] = {"uoffset", "voffset", "uscale", "vscale"};
    Float values[4] = {props.get_float("uoffset", 0), props.get_float("voffset", 0),
                       props.get_float("uscale", 1), props.get_float("vscale", 1)};
    for (int i = 0; i < 4; ++i)
        if (!std::isfinite(values[i]))
            props.raise(names[i], fmt::format("must be finite, got {}", values[i]));
    t.offset = Vec2(values[0], values[1]);
    t.scale = Vec2(values[2], values[3]);
    return t;
}

} // namespace speculum
