// False-colour error maps (see colormap.h).

#include "speculum/image/colormap.h"

#include "speculum/core/error.h"

#include <algorithm>
#include <array>
#include <cmath>

namespace speculum {

namespace {

// viridis at t = 0, 1/8, ..., 1 (sRGB-encoded values read off matplotlib's published map,
// rounded to three digits).
constexpr std::array<std::array<float, 3>, 9> k_viridis = {{
    {0.267f, 0.005f, 0.329f},
    {0.283f, 0.141f, 0.458f},
    {0.254f, 0.265f, 0.530f},
    {0.207f, 0.372f, 0.553f},
    {0.164f, 0.471f, 0.558f},
    {0.128f, 0.567f, 0.551f},
    {0.135f, 0.659f, 0.518f},
    {0.267f, 0.749f, 0.441f},
    {0.993f, 0.906f, 0.144f},
}};

} // namespace

Spectrum viridis(double t) {
    if (!(t > 0)) t = 0; // NaN -> 0
    if (t > 1) t = 1;
    const double s = t * double(k_viridis.size() - 1);
    const size_t i = std::min(size_t(s), k_viridis.size() - 2);
    const float f = float(s - double(i));
    const auto &a = k_viridis[i], &b = k_viridis[i + 1];
    return Spectrum(a[0] + f * (b[0] - a[0]), a[1] + f * (b[1] - a[1]), a[2] + f * (b[2] - a[2]));
}

Image false_colour_log_error(const Image &error, const ErrorMapRange &range) {
    if (!(range.log10_max > range.log10_min))
        throw_scene_error({}, "error map range [{}, {}] is empty", range.log10_min,
                          range.log10_max);
    Image out(error.width(), error.height(), 3);
    for (int y = 0; y < error.height(); ++y)
        for (int x = 0; x < error.width(); ++x) {
            const double e = error.at(x, y, 0);
            if (!std::isfinite(e)) {
                out.set_rgb(x, y, error_map_nonfinite_colour());
                continue;
            }
            const double t =
                e > 0 ? (std::log10(e) - range.log10_min) / (range.log10_max - range.log10_min)
                      : 0.0;
            out.set_rgb(x, y, viridis(t));
        }
    return out;
}

void write_error_map_png(const Image &error, const std::string &path, const ErrorMapRange &range) {
    // The map holds display (sRGB) values; the PNG writer applies the sRGB curve (and tags the
    // file as sRGB), so undo the curve first: the stored 8-bit codes are the map's colours.
    Image linear = false_colour_log_error(error, range);
    for (size_t i = 0; i < linear.size(); ++i)
        linear.data()[i] = float(srgb_to_linear(linear.data()[i]));
    write_image(linear, path);
}

Image crop_image(const Image &image, int x0, int y0, int w, int h) {
    x0 = std::clamp(x0, 0, image.width());
    y0 = std::clamp(y0, 0, image.height());
    w = std::clamp(w, 0, image.width() - x0);
    h = std::clamp(h, 0, image.height() - y0);
    Image out(w, h, image.channels());
    for (int y = 0; y < h; ++y)
        for (int x = 0; x < w; ++x)
            for (int c = 0; c < image.channels(); ++c)
                out.at(x, y, c) = image.at(x0 + x, y0 + y, c);
    return out;
}

} // namespace speculum
