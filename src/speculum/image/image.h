#pragma once
// A float RGB(A) image in linear colour, row-major with (0, 0) at the top-left pixel, and the
// readers and writers for the formats the renderer exchanges: OpenEXR, PNG, PFM, JPEG, HDR.

#include "speculum/core/spectrum.h"

#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

namespace speculum {

class Image {
public:
    Image() = default;
    /// A black image with `channels` float channels per pixel (1, 3 or 4).
    Image(int width, int height, int channels = 3);

    int width() const { return m_width; }
    int height() const { return m_height; }
    int channels() const { return m_channels; }
    bool empty() const { return m_width == 0 || m_height == 0; }

    float *data() { return m_data.data(); }
    const float *data() const { return m_data.data(); }
    float &at(int x, int y, int c) { return m_data[(size_t(y) * m_width + x) * m_channels + c]; }
    float at(int x, int y, int c) const {
        return m_data[(size_t(y) * m_width + x) * m_channels + c];
    }
    /// Number of float values (width * height * channels).
    size_t size() const { return m_data.size(); }

    /// The pixel as RGB (a one-channel image is grey; alpha is ignored).
    Spectrum rgb(int x, int y) const;
    /// Sets the colour channels: a one-channel image stores the luminance of `v`; a
    /// four-channel image keeps its alpha.
    void set_rgb(int x, int y, const Spectrum &v);

    /// Mean RGB over all pixels (accumulated in double; black for an empty image). Non-finite
    /// values propagate.
    Spectrum mean() const;
    /// Number of channel values that are NaN or infinite.
    size_t count_nonfinite() const;

private:
    int m_width = 0, m_height = 0, m_channels = 0;
    std::vector<float> m_data;
};

enum class ImageFormat { EXR, PNG, PFM, JPEG, HDR, BMP, TGA, Unknown };

/// Format from a filename's extension (case-insensitive): .exr, .png, .pfm, .jpg/.jpeg, .hdr,
/// .bmp, .tga; anything else is Unknown.
ImageFormat image_format_from_path(const std::string &path);

/// Largest accepted side and pixel count of an image read from a file.
inline constexpr long long k_max_image_side = 1LL << 15;
inline constexpr long long k_max_image_pixels = 1LL << 28;
/// Throws SceneError naming `path` unless 0 < width, height <= k_max_image_side and
/// width * height <= k_max_image_pixels. Used by every reader before allocating.
void check_image_dimensions(const std::string &path, long long width, long long height);

/// Reads an image, choosing the reader from the file's magic bytes (EXR, PFM, PNG, JPEG, BMP,
/// Radiance HDR), else from its extension (TGA has no magic). LDR formats (PNG, JPEG, BMP, TGA)
/// are converted to linear values with the sRGB curve unless `srgb` is false; float formats
/// (EXR, PFM, HDR) are returned as stored. Throws SceneError naming the file on failure.
Image read_image(const std::string &path, bool srgb = true);

struct WriteOptions {
    /// Multiplies values by 2^exposure before conversion to 8 bits (LDR formats only).
    double exposure = 0;
    /// If > 0, a gamma curve is used instead of the sRGB curve (LDR formats only).
    double gamma = 0;
};

/// Writes an image, choosing the format from the extension (.exr, .png, .pfm; anything else is a
/// SceneError listing these). A missing parent directory is created. The file is written to
/// "<path>.tmp-<pid>" and renamed, so a failed write never leaves a partial file at `path` (the
/// temporary is removed on failure). Throws SceneError.
void write_image(const Image &image, const std::string &path, const WriteOptions &opts = {});

// Format-specific entry points (used by read_image / write_image and tests). The writers write
// `path` in place (no temporary, no directory creation): prefer write_image.

/// Any scanline or tiled OpenEXR file (first part) with channels R,G,B (A optional) -> 3 or 4
/// channels, Y (A optional) -> 1 channel (4 with alpha, grey replicated), or luminance/chroma
/// (Y,RY,BY). Half, float and uint channels are converted to float. The image covers the data
/// window.
Image read_exr(const std::string &path);
/// Float32 channels, ZIP compression: R,G,B (+A for a 4-channel image) or Y for one channel.
void write_exr(const Image &image, const std::string &path);

struct ExrWriteOptions {
    /// Store half floats instead of float32 (values beyond half's range become Inf).
    bool half = false;
    /// Where the image (the data window) lies in the display window, and the display window's
    /// size (0: the image's own), as for a crop render.
    int data_x = 0, data_y = 0;
    int display_width = 0, display_height = 0;
};
void write_exr(const Image &image, const std::string &path, const ExrWriteOptions &exr);
/// "PF" (RGB) or "Pf" (grey), either byte order; values are multiplied by |scale| if it is not 1.
Image read_pfm(const std::string &path);
/// Little-endian "PF" (3 or 4 channels; alpha is dropped) or "Pf" (1 channel), scale -1.
void write_pfm(const Image &image, const std::string &path);
/// PNG (8 and 16 bit), JPEG, BMP, TGA and Radiance HDR through stb_image. Grey -> 1 channel,
/// grey+alpha -> 4, RGB -> 3, RGBA -> 4. 8/16-bit colour is linearised with the sRGB curve if
/// `srgb`, else divided by 255 / 65535; alpha is always divided; HDR is returned as stored.
Image read_ldr(const std::string &path, bool srgb);
/// 8-bit PNG: grey (1 channel), RGB (3) or RGBA (4, alpha stored linearly). Colour is
/// v * 2^exposure, then the sRGB curve (or v^(1/gamma) if gamma > 0), clamped to [0, 1] and
/// rounded; non-finite values become 0.
void write_png(const Image &image, const std::string &path, const WriteOptions &opts);
/// The 8-bit code write_png stores for a linear value (exposure already applied).
uint8_t encode_ldr_8bit(float v, double gamma);

} // namespace speculum
