#pragma once
// Mitsuba 0.6's `bitmap` texture: an image looked up at (transformed) uv with Mitsuba's MIP map
// conventions (render/mipmap.h): uv (0, 0) is the top-left corner of the image (row 0 is the
// first row of the file; the OBJ reader flips v by default, as Mitsuba), and pixel (x, y) has
// its centre at ((x + 0.5) / width, (y + 0.5) / height). Lookups outside [0, 1]^2 follow the
// wrap mode per axis.
//
// Filtering: `nearest` reads one texel (Mitsuba's evalBox); every other filter type is a
// bilinear lookup of the full-resolution image. Mitsuba's `ewa` and `trilinear` filter with ray
// differentials over a MIP pyramid; this renderer has no ray differentials, and Mitsuba itself
// falls back to bilinear lookups when a ray carries none.

#include "speculum/image/image.h"
#include "speculum/texture/texture.h"
#include "speculum/texture/texture2d.h"

#include <optional>
#include <string>

namespace speculum {

/// Behaviour outside [0, 1] (Mitsuba's ReconstructionFilter::EBoundaryCondition).
enum class WrapMode { Repeat, Mirror, Clamp, Zero, One };
enum class TextureFilter { Nearest, Bilinear };

/// Parses a Mitsuba wrap mode name: repeat, mirror, clamp, zero (or black), one (or white).
std::optional<WrapMode> parse_wrap_mode(const std::string &name);

class BitmapTexture final : public Texture {
public:
    /// `image` holds linear values (1, 3 or 4 channels; alpha is ignored).
    BitmapTexture(Image image, WrapMode wrap_u, WrapMode wrap_v, TextureFilter filter,
                  const UVTransform &uv, std::string name = {});

    Spectrum eval(const SurfaceInteraction &si) const override { return lookup(m_uv.apply(si.uv)); }
    /// The filtered value at texture coordinates `uv` (after the uv transform); black for a
    /// non-finite uv.
    Spectrum lookup(const Vec2 &uv) const;
    /// Texel (x, y) with the wrap modes applied to out-of-range indices.
    Spectrum texel(int x, int y) const;
    /// Mean over all pixels (Mitsuba's getAverage of the full-resolution level).
    Spectrum mean() const override { return m_mean; }
    const Image &image() const { return m_image; }
    std::string to_string() const override;

private:
    Image m_image;
    WrapMode m_wrap_u, m_wrap_v;
    TextureFilter m_filter;
    UVTransform m_uv;
    std::string m_name;
    Spectrum m_mean;
};

/// Reads an image file as linear values with Mitsuba's `gamma` override semantics: without a
/// gamma (`gamma` == 0) 8/16-bit formats are decoded with the sRGB curve and float formats are
/// taken as stored; gamma == -1 forces the sRGB curve; any other gamma decodes v^gamma (1 means
/// linear). The curve applies to colour channels only, never to alpha. Throws SceneError naming
/// the file.
Image read_linear_image(const std::string &path, Float gamma);

} // namespace speculum
