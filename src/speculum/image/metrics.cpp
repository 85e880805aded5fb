// Image error metrics (see metrics.h for the definitions).

#include "speculum/image/metrics.h"

#include "speculum/core/error.h"

#include <algorithm>
#include <cmath>
#include <vector>

namespace speculum {

namespace {

/// Sums f(x, ref) over every pixel and RGB channel, with per-row partial sums, and returns the
/// mean.
template <typename F>
double mean_over_values(const Image &x, const Image &ref, F f) {
    check_same_size(x, ref);
    if (x.empty()) return 0;
    double total = 0;
    for (int py = 0; py < x.height(); ++py) {
        double row = 0;
        for (int px = 0; px < x.width(); ++px) {
            const Spectrum a = x.rgb(px, py), b = ref.rgb(px, py);
            for (int c = 0; c < 3; ++c) row += f(a[c], b[c]);
        }
        total += row;
    }
    return total / (3.0 * double(x.width()) * double(x.height()));
}

} // namespace

void check_same_size(const Image &a, const Image &b) {
    if (a.width() != b.width() || a.height() != b.height())
        throw_scene_error({}, "cannot compare images of different sizes ({}x{} and {}x{})",
                          a.width(), a.height(), b.width(), b.height());
}

double mse(const Image &x, const Image &ref) {
    return mean_over_values(x, ref, [](double a, double b) { return (a - b) * (a - b); });
}

double mae(const Image &x, const Image &ref) {
    return mean_over_values(x, ref, [](double a, double b) { return std::abs(a - b); });
}

double relative_mse(const Image &x, const Image &ref, double eps) {
    return mean_over_values(
        x, ref, [eps](double a, double b) { return (a - b) * (a - b) / (b * b + eps); });
}

double relative_mse_trimmed(const Image &x, const Image &ref, double trim_fraction, double eps) {
    check_same_size(x, ref);
    if (!(trim_fraction >= 0 && trim_fraction < 1))
        throw_scene_error({}, "relative_mse_trimmed: trim fraction {} is not in [0, 1)",
                          trim_fraction);
    if (x.empty()) return 0;
    std::vector<double> terms;
    terms.reserve(size_t(x.width()) * size_t(x.height()) * 3);
    for (int py = 0; py < x.height(); ++py)
        for (int px = 0; px < x.width(); ++px) {
            const Spectrum a = x.rgb(px, py), b = ref.rgb(px, py);
            for (int c = 0; c < 3; ++c)
                terms.push_back((a[c] - b[c]) * (a[c] - b[c]) / (b[c] * b[c] + eps));
        }
    // Keep the smallest terms; NaN counts as largest so it is trimmed first.
    const size_t keep = terms.size() - size_t(std::floor(trim_fraction * double(terms.size())));
    auto less = [](double a, double b) { return std::isnan(b) ? !std::isnan(a) : a < b; };
    std::nth_element(terms.begin(), terms.begin() + (keep - 1), terms.end(), less);
    double total = 0;
    for (size_t i = 0; i < keep; ++i) total += terms[i];
    return total / double(keep);
}

double relative_mse_excluding(const Image &x, const Image &ref,
                              const std::vector<PixelRect> &excluded, size_t *kept, double eps) {
    check_same_size(x, ref);
    const int w = x.width(), h = x.height();
    std::vector<char> out(size_t(w) * size_t(h), 0);
    for (const PixelRect &r : excluded) {
        if (r.w <= 0 || r.h <= 0 || r.x < 0 || r.y < 0 || r.x + r.w > w || r.y + r.h > h)
            throw_scene_error({}, "excluded rectangle {},{},{},{} is not inside the {}x{} image",
                              r.x, r.y, r.w, r.h, w, h);
        for (int py = r.y; py < r.y + r.h; ++py)
            for (int px = r.x; px < r.x + r.w; ++px) out[size_t(py) * size_t(w) + size_t(px)] = 1;
    }
    double total = 0;
    size_t n = 0;
    for (int py = 0; py < h; ++py)
        for (int px = 0; px < w; ++px) {
            if (out[size_t(py) * size_t(w) + size_t(px)]) continue;
            ++n;
            const Spectrum a = x.rgb(px, py), b = ref.rgb(px, py);
            for (int c = 0; c < 3; ++c) total += (a[c] - b[c]) * (a[c] - b[c]) / (b[c] * b[c] + eps);
        }
    if (kept) *kept = n;
    return n > 0 ? total / (3.0 * double(n)) : 0;
}

double mean_luminance_ratio(const Image &x, const Image &ref) {
    check_same_size(x, ref);
    return x.mean().luminance() / ref.mean().luminance();
}

size_t count_nonfinite(const Image &image) {
    return image.count_nonfinite();
}

Image relative_error_image(const Image &x, const Image &ref, double eps) {
    check_same_size(x, ref);
    Image out(x.width(), x.height(), 1);
    for (int py = 0; py < x.height(); ++py)
        for (int px = 0; px < x.width(); ++px) {
            const Spectrum a = x.rgb(px, py), b = ref.rgb(px, py);
            double e = 0;
            for (int c = 0; c < 3; ++c) e += (a[c] - b[c]) * (a[c] - b[c]) / (b[c] * b[c] + eps);
            out.at(px, py, 0) = float(e / 3.0);
        }
    return out;
}

ImageDifference compare_images(const Image &x, const Image &ref, double eps) {
    check_same_size(x, ref);
    ImageDifference d;
    d.mean_x = x.mean();
    d.mean_ref = ref.mean();
    d.mean_luminance_ratio = d.mean_x.luminance() / d.mean_ref.luminance();
    d.nonfinite_x = x.count_nonfinite();
    d.nonfinite_ref = ref.count_nonfinite();
    if (x.empty()) return d;
    double se = 0, ae = 0, rel = 0;
    for (int py = 0; py < x.height(); ++py) {
        double row_se = 0, row_ae = 0, row_rel = 0;
        for (int px = 0; px < x.width(); ++px) {
            const Spectrum a = x.rgb(px, py), b = ref.rgb(px, py);
            for (int c = 0; c < 3; ++c) {
                const double diff = a[c] - b[c];
                row_se += diff * diff;
                row_ae += std::abs(diff);
                row_rel += diff * diff / (b[c] * b[c] + eps);
            }
        }
        se += row_se;
        ae += row_ae;
        rel += row_rel;
    }
    const double n = 3.0 * double(x.width()) * double(x.height());
    d.mse = se / n;
    d.mae = ae / n;
    d.rel_mse = rel / n;
    return d;
}

} // namespace speculum
