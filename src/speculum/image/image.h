#pragma once
// A float RGB(A) image in linear colour, row-major with (0, 0) at the top-left pixel, and the
// readers and writers for the formats the renderer exchanges: OpenEXR, PNG, PFM, JPEG, HDR.

#include "speculum/core/spectrum.h"

#include <cstddef>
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
    /// The pixel as RGB (a one-channel image is grey; alpha is ignored).
    Spectrum rgb(int x, int y) const;
    void set_rgb(int x, int y, const Spectrum &v);

    /// Mean RGB over all pixels.
    Spectrum mean() const;
    /// Number of channel values that are NaN or infinite.
    size_t count_nonfinite() const;

private:
    int m_width = 0, m_height = 0, m_channels = 0;
    std::vector<float> m_data;
};

enum class ImageFormat { EXR, PNG, PFM, JPEG, HDR, Unknown };

/// Format from a filename's extension (case-insensitive).
ImageFormat image_format_from_path(const std::string &path);

/// Reads an image; LDR formats (PNG, JPEG) are converted to linear values with the sRGB curve
/// unless `srgb` is false. Throws SceneError naming the file on failure.
Image read_image(const std::string &path, bool srgb = true);

struct WriteOptions {
    /// Multiplies values by 2^exposure before conversion to 8 bits (LDR formats only).
    double exposure = 0;
    /// If > 0, a gamma curve is used instead of the sRGB curve (LDR formats only).
    double gamma = 0;
};

/// Writes an image, choosing the format from the extension. The file is written to a temporary
/// name and renamed, so a failed write never leaves a partial file. Throws SceneError.
void write_image(const Image &image, const std::string &path, const WriteOptions &opts = {});

// Format-specific entry points (used by read_image / write_image and tests).
Image read_exr(const std::string &path);
void write_exr(const Image &image, const std::string &path);
Image read_pfm(const std::string &path);
void write_pfm(const Image &image, const std::string &path);
/// PNG, JPEG, HDR, ... through stb_image.
Image read_ldr(const std::string &path, bool srgb);
void write_png(const Image &image, const std::string &path, const WriteOptions &opts);

} // namespace speculum
