#pragma once
// Mitsuba 0.6's `checkerboard`: a procedural checkerboard of two colours with cells of half a
// unit in (transformed) uv.

#include "speculum/texture/texture.h"
#include "speculum/texture/texture2d.h"

namespace speculum {

class CheckerboardTexture final : public Texture {
public:
    CheckerboardTexture(const Spectrum &color0, const Spectrum &color1, const UVTransform &uv)
        : m_color0(color0), m_color1(color1), m_uv(uv) {}
    Spectrum eval(const SurfaceInteraction &si) const override { return lookup(m_uv.apply(si.uv)); }
    /// The colour at transformed coordinates `uv`: color0 where the cells (int(2u), int(2v))
    /// have equal parity, color1 elsewhere. Like Mitsuba, int() truncates towards zero, so the
    /// cells on either side of u = 0 (or v = 0) have the same colour.
    Spectrum lookup(const Vec2 &uv) const;
    /// (color0 + color1) / 2, as Mitsuba's getAverage.
    Spectrum mean() const override { return (m_color0 + m_color1) * 0.5; }
    std::string to_string() const override;

private:
    Spectrum m_color0, m_color1;
    UVTransform m_uv;
};

} // namespace speculum
