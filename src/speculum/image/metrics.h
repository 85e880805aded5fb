#pragma once
// Error metrics between an image and a reference, as used by `speculum diff/compare` and by the
// tests that compare renders with the Mitsuba references in ../shared/refs. Every metric runs
// over the three RGB values of each pixel (a one-channel image counts as grey, alpha is
// ignored) and requires equal widths and heights (SceneError otherwise). Values are
// accumulated in double; a NaN or Inf in either image propagates into the result (count them
// with count_nonfinite / ImageDifference).

#include "speculum/image/image.h"

#include <cstddef>
#include <vector>

namespace speculum {

/// The eps of the relative MSE used throughout ../shared/refs/README.md.
inline constexpr double k_rel_mse_eps = 0.01;

/// Throws SceneError unless `a` and `b` have the same width and height.
void check_same_size(const Image &a, const Image &b);

/// Mean over pixels and RGB channels of (x - ref)^2.
double mse(const Image &x, const Image &ref);
/// Mean over pixels and RGB channels of |x - ref|.
double mae(const Image &x, const Image &ref);
/// Relative MSE: mean over pixels and RGB channels of (x - ref)^2 / (ref^2 + eps).
double relative_mse(const Image &x, const Image &ref, double eps = k_rel_mse_eps);
/// Relative MSE without the largest `trim_fraction` of the per-value terms (robust to a few
/// fireflies); trim_fraction in [0, 1), 0 gives relative_mse.
double relative_mse_trimmed(const Image &x, const Image &ref, double trim_fraction = 0.001,
                            double eps = k_rel_mse_eps);
/// A pixel rectangle: x, y of the top-left pixel, width and height.
struct PixelRect {
    int x = 0, y = 0, w = 0, h = 0;
};
/// Relative MSE over the pixels outside every rectangle of `excluded` (for a reference known to
/// be wrong in a few pixels); the rectangles must lie inside the image (SceneError otherwise).
/// `kept`, if given, receives the number of pixels left. 0 when none is.
double relative_mse_excluding(const Image &x, const Image &ref,
                              const std::vector<PixelRect> &excluded, size_t *kept = nullptr,
                              double eps = k_rel_mse_eps);
/// luminance(mean RGB of x) / luminance(mean RGB of ref) (Inf or NaN if ref's is zero).
double mean_luminance_ratio(const Image &x, const Image &ref);
/// Number of NaN / Inf values in the image (all channels).
size_t count_nonfinite(const Image &image);

/// Per-pixel relative squared error averaged over RGB: a one-channel error map for display.
Image relative_error_image(const Image &x, const Image &ref, double eps = k_rel_mse_eps);

/// All of the above in one pass.
struct ImageDifference {
    double mse = 0, mae = 0, rel_mse = 0;
    Spectrum mean_x, mean_ref;
    /// luminance(mean_x) / luminance(mean_ref).
    double mean_luminance_ratio = 0;
    size_t nonfinite_x = 0, nonfinite_ref = 0;
};
ImageDifference compare_images(const Image &x, const Image &ref, double eps = k_rel_mse_eps);

} // namespace speculum
