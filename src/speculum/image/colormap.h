#pragma once
// False-colour images of per-pixel error, for `speculum diff -o` and the `speculum compare`
// report. The colour map is viridis-like: a piecewise-linear curve through nine points sampled
// from matplotlib's perceptually uniform "viridis" map (dark purple -> blue -> green -> yellow).

#include "speculum/image/image.h"

namespace speculum {

/// Display (sRGB-encoded) colour of t in [0, 1] on the viridis-like map; t is clamped.
Spectrum viridis(double t);

/// Range of log10(per-pixel error) that the false-colour map spans.
struct ErrorMapRange {
    /// log10 of the error shown at the dark end (values below are clamped to it) ...
    double log10_min = -4;
    /// ... and at the yellow end (values above are clamped to it).
    double log10_max = 1;
};

/// Colour for a non-finite error (NaN or Inf in either image): magenta, absent from the map.
inline Spectrum error_map_nonfinite_colour() {
    return Spectrum(1.0f, 0.0f, 1.0f);
}

/// Maps a one-channel error image (e.g. relative_error_image: the relative squared error per
/// pixel, averaged over RGB) to a three-channel display image: t = (log10(e) - log10_min) /
/// (log10_max - log10_min), clamped to [0, 1] (e = 0 gives t = 0), coloured with viridis();
/// non-finite errors are magenta. The result holds display (sRGB-encoded) values, not linear
/// radiance: write it with write_error_map_png.
Image false_colour_log_error(const Image &error, const ErrorMapRange &range = {});

/// Writes `false_colour_log_error(error, range)` as an 8-bit sRGB PNG whose codes are the map's
/// display values (round(255 * value)).
void write_error_map_png(const Image &error, const std::string &path,
                         const ErrorMapRange &range = {});

/// Copies the rectangle [x0, x0 + w) x [y0, y0 + h) (clipped to the image) into a new image.
Image crop_image(const Image &image, int x0, int y0, int w, int h);

} // namespace speculum
