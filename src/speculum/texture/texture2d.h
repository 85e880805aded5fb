#pragma once
// The uv transform shared by Mitsuba 0.6's 2D textures (its Texture2D base): a lookup at surface
// coordinates uv reads the texture at (u * uscale + uoffset, v * vscale + voffset).

#include "speculum/core/properties.h"
#include "speculum/core/vector.h"

namespace speculum {

struct UVTransform {
    Vec2 offset{0, 0};
    Vec2 scale{1, 1};

    Vec2 apply(const Vec2 &uv) const {
        return Vec2(uv.x * scale.x + offset.x, uv.y * scale.y + offset.y);
    }
    /// Reads `uoffset`, `voffset` (default 0) and `uscale`, `vscale` (default 1); non-finite
    /// values are a SceneError naming the parameter.
    static UVTransform from_properties(const Properties &props);
};

} // namespace speculum
