// 8-bit PNG writing with libpng: exposure, then the sRGB (or a gamma) curve, clamp, round.

#include "speculum/image/image.h"

#include "speculum/core/error.h"

#include <png.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <csetjmp>
#include <cstdio>
#include <cstring>
#include <vector>

namespace speculum {

uint8_t encode_ldr_8bit(float value, double gamma) {
    double v = value;
    if (!std::isfinite(v) || v <= 0) return 0;
    v = gamma > 0 ? std::pow(v, 1.0 / gamma) : linear_to_srgb(v);
    v = std::min(std::max(v, 0.0), 1.0);
    return uint8_t(std::lround(v * 255.0));
}

namespace {

/// libpng reports errors through this callback; it records the message and jumps back to the
/// setjmp in write_png_rows.
struct PngErrorState {
    std::jmp_buf jump;
    char message[256];
};

void png_error_callback(png_structp png, png_const_charp msg) {
    auto *state = static_cast<PngErrorState *>(png_get_error_ptr(png));
    std::snprintf(state->message, sizeof(state->message), "%s", msg);
    std::longjmp(state->jump, 1);
}

void png_warning_callback(png_structp, png_const_charp) {}

/// Writes already-encoded rows. Kept free of objects with destructors, because libpng's errors
/// longjmp back into it. Returns false with `state.message` set on failure.
bool write_png_rows(std::FILE *f, int width, int height, int color_type, int channels,
                    const uint8_t *pixels, double gamma, PngErrorState &state) {
    png_structp png = png_create_write_struct(PNG_LIBPNG_VER_STRING, &state, png_error_callback,
                                              png_warning_callback);
    if (!png) {
        std::snprintf(state.message, sizeof(state.message), "out of memory");
        return false;
    }
    png_infop info = png_create_info_struct(png);
    if (!info) {
        png_destroy_write_struct(&png, nullptr);
        std::snprintf(state.message, sizeof(state.message), "out of memory");
        return false;
    }
    if (setjmp(state.jump)) {
        png_destroy_write_struct(&png, &info);
        return false;
    }
    png_init_io(png, f);
    png_set_IHDR(png, info, png_uint_32(width), png_uint_32(height), 8, color_type,
                 PNG_INTERLACE_NONE, PNG_COMPRESSION_TYPE_DEFAULT, PNG_FILTER_TYPE_DEFAULT);
    // Tell viewers which curve the values are encoded with.
    if (gamma > 0)
        png_set_gAMA(png, info, 1.0 / gamma);
    else
        png_set_sRGB_gAMA_and_cHRM(png, info, PNG_sRGB_INTENT_PERCEPTUAL);
    png_write_info(png, info);
    const size_t row_bytes = size_t(width) * size_t(channels);
    for (int y = 0; y < height; ++y)
        png_write_row(png, const_cast<png_bytep>(pixels + row_bytes * size_t(y)));
    png_write_end(png, info);
    png_destroy_write_struct(&png, &info);
    return true;
}

} // namespace

void write_png(const Image &image, const std::string &path, const WriteOptions &opts) {
    if (image.empty())
        throw_scene_error({}, "{}: cannot write an empty ({}x{}) image", path, image.width(),
                          image.height());

    // Encode: colour through exposure and the curve; alpha linearly.
    const int nc = image.channels();
    const int color_type = nc == 1   ? PNG_COLOR_TYPE_GRAY
                           : nc == 3 ? PNG_COLOR_TYPE_RGB
                                     : PNG_COLOR_TYPE_RGB_ALPHA;
    const float scale = float(std::exp2(opts.exposure));
    std::vector<uint8_t> pixels(image.size());
    const float *src = image.data();
    for (size_t i = 0; i < pixels.size(); ++i) {
        if (nc == 4 && i % 4 == 3) {
            const float a = src[i];
            pixels[i] =
                std::isfinite(a) ? uint8_t(std::lround(std::clamp(a, 0.0f, 1.0f) * 255)) : 0;
        } else {
            pixels[i] = encode_ldr_8bit(src[i] * scale, opts.gamma);
        }
    }

    // Write.
    std::FILE *f = std::fopen(path.c_str(), "wb");
    if (!f) throw_scene_error({}, "{}: cannot open for writing: {}", path, std::strerror(errno));
    PngErrorState state{};
    const bool ok = write_png_rows(f, image.width(), image.height(), color_type, nc, pixels.data(),
                                   opts.gamma, state);
    const bool write_failed = std::ferror(f) != 0;
    const bool close_failed = std::fclose(f) != 0;
    const int close_errno = errno;
    if (!ok) throw_scene_error({}, "{}: cannot write PNG file: {}", path, state.message);
    if (write_failed || close_failed)
        throw_scene_error({}, "{}: cannot write PNG file: {}", path,
                          close_failed ? std::strerror(close_errno) : "write error");
}

} // namespace speculum
