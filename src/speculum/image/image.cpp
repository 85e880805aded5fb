// Image storage, format detection and the read_image / write_image dispatchers (the atomic
// temporary-file-and-rename write lives here; the format readers and writers are in *_io.cpp).

#include "speculum/image/image.h"

#include "speculum/core/error.h"

#include <algorithm>
#include <array>
#include <cctype>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <system_error>
#include <unistd.h>

namespace fs = std::filesystem;

namespace speculum {

// ---- Image ----------------------------------------------------------------------------------

Image::Image(int width, int height, int channels)
    : m_width(width), m_height(height), m_channels(channels) {
    SPECULUM_CHECK(width >= 0 && height >= 0);
    SPECULUM_CHECK(channels == 1 || channels == 3 || channels == 4);
    m_data.assign(size_t(width) * size_t(height) * size_t(channels), 0.0f);
}

Spectrum Image::rgb(int x, int y) const {
    const float *p = &m_data[(size_t(y) * m_width + x) * m_channels];
    if (m_channels == 1) return Spectrum(p[0]);
    return {p[0], p[1], p[2]};
}

void Image::set_rgb(int x, int y, const Spectrum &v) {
    float *p = &m_data[(size_t(y) * m_width + x) * m_channels];
    if (m_channels == 1) {
        p[0] = float(v.luminance());
        return;
    }
    p[0] = float(v.r);
    p[1] = float(v.g);
    p[2] = float(v.b);
}

Spectrum Image::mean() const {
    if (empty()) return Spectrum(0.0);
    // Per-row partial sums keep the double accumulation accurate for large images.
    Spectrum total(0.0);
    for (int y = 0; y < m_height; ++y) {
        Spectrum row(0.0);
        for (int x = 0; x < m_width; ++x) row += rgb(x, y);
        total += row;
    }
    return total / (double(m_width) * double(m_height));
}

size_t Image::count_nonfinite() const {
    return size_t(
        std::count_if(m_data.begin(), m_data.end(), [](float v) { return !std::isfinite(v); }));
}

// ---- Formats --------------------------------------------------------------------------------

static std::string lower_extension(const std::string &path) {
    std::string ext = fs::path(path).extension().string();
    std::transform(ext.begin(), ext.end(), ext.begin(),
                   [](unsigned char c) { return char(std::tolower(c)); });
    return ext;
}

ImageFormat image_format_from_path(const std::string &path) {
    const std::string ext = lower_extension(path);
    if (ext == ".exr") return ImageFormat::EXR;
    if (ext == ".png") return ImageFormat::PNG;
    if (ext == ".pfm") return ImageFormat::PFM;
    if (ext == ".jpg" || ext == ".jpeg") return ImageFormat::JPEG;
    if (ext == ".hdr") return ImageFormat::HDR;
    if (ext == ".bmp") return ImageFormat::BMP;
    if (ext == ".tga") return ImageFormat::TGA;
    return ImageFormat::Unknown;
}

void check_image_dimensions(const std::string &path, long long width, long long height) {
    if (width <= 0 || height <= 0)
        throw_scene_error({}, "{}: invalid image dimensions {}x{}", path, width, height);
    if (width > k_max_image_side || height > k_max_image_side ||
        width * height > k_max_image_pixels)
        throw_scene_error({},
                          "{}: image dimensions {}x{} are too large (at most {} per side and "
                          "{} pixels)",
                          path, width, height, k_max_image_side, k_max_image_pixels);
}

/// The format named by the first bytes of the file, or Unknown (TGA has no magic).
static ImageFormat format_from_magic(const std::string &path) {
    std::array<unsigned char, 16> head{};
    size_t n = 0;
    if (FILE *f = std::fopen(path.c_str(), "rb")) {
        n = std::fread(head.data(), 1, head.size(), f);
        std::fclose(f);
    }
    auto starts = [&](std::initializer_list<unsigned char> magic) {
        if (n < magic.size()) return false;
        return std::equal(magic.begin(), magic.end(), head.begin());
    };
    if (starts({0x76, 0x2f, 0x31, 0x01})) return ImageFormat::EXR;
    if (starts({0x89, 'P', 'N', 'G', '\r', '\n', 0x1a, '\n'})) return ImageFormat::PNG;
    if (starts({0xff, 0xd8, 0xff})) return ImageFormat::JPEG;
    if (starts({'#', '?'})) return ImageFormat::HDR;
    if (starts({'B', 'M'})) return ImageFormat::BMP;
    if (n >= 3 && head[0] == 'P' && (head[1] == 'F' || head[1] == 'f') && std::isspace(head[2]))
        return ImageFormat::PFM;
    return ImageFormat::Unknown;
}

Image read_image(const std::string &path, bool srgb) {
    std::error_code ec;
    if (!fs::exists(path, ec)) throw_scene_error({}, "{}: image file not found", path);
    if (fs::is_directory(path, ec)) throw_scene_error({}, "{}: is a directory, not an image", path);

    // Magic bytes win over the extension; a file whose magic is unrecognised goes to the reader
    // its extension names, which reports what is wrong with it.
    ImageFormat format = format_from_magic(path);
    if (format == ImageFormat::Unknown) format = image_format_from_path(path);
    switch (format) {
    case ImageFormat::EXR:
        return read_exr(path);
    case ImageFormat::PFM:
        return read_pfm(path);
    case ImageFormat::PNG:
    case ImageFormat::JPEG:
    case ImageFormat::HDR:
    case ImageFormat::BMP:
    case ImageFormat::TGA:
        return read_ldr(path, srgb);
    case ImageFormat::Unknown:
        break;
    }
    throw_scene_error({},
                      "{}: unrecognised image format (supported: .exr, .pfm, .png, .jpg, "
                      ".jpeg, .hdr, .bmp, .tga)",
                      path);
}

// ---- Writing --------------------------------------------------------------------------------

void write_image(const Image &image, const std::string &path, const WriteOptions &opts) {
    const ImageFormat format = image_format_from_path(path);
    if (format != ImageFormat::EXR && format != ImageFormat::PNG && format != ImageFormat::PFM)
        throw_scene_error({},
                          "{}: cannot write images with extension '{}' (supported: .exr, "
                          ".png, .pfm)",
                          path, fs::path(path).extension().string());
    if (image.empty())
        throw_scene_error({}, "{}: cannot write an empty ({}x{}) image", path, image.width(),
                          image.height());

    // Create the parent directory if it is missing.
    const fs::path parent = fs::path(path).parent_path();
    std::error_code ec;
    if (!parent.empty() && !fs::is_directory(parent, ec)) {
        fs::create_directories(parent, ec);
        if (ec || !fs::is_directory(parent))
            throw_scene_error({}, "{}: cannot create directory '{}': {}", path, parent.string(),
                              ec ? ec.message() : "not a directory");
    }

    // Write to a temporary next to the destination, then rename it into place.
    const std::string tmp = path + ".tmp-" + std::to_string(::getpid());
    try {
        switch (format) {
        case ImageFormat::EXR:
            write_exr(image, tmp);
            break;
        case ImageFormat::PNG:
            write_png(image, tmp, opts);
            break;
        default:
            write_pfm(image, tmp);
            break;
        }
        fs::rename(tmp, path, ec);
        if (ec)
            throw_scene_error({}, "{}: cannot move the written file into place: {}", path,
                              ec.message());
    } catch (const SceneError &e) {
        fs::remove(tmp, ec);
        // The writers name the temporary; the user asked for `path`.
        std::string msg = e.bare_message();
        for (size_t at = msg.find(tmp); at != std::string::npos;
             at = msg.find(tmp, at + path.size()))
            msg.replace(at, tmp.size(), path);
        if (msg.find(path) == std::string::npos) msg = path + ": " + msg;
        throw SceneError(e.location(), msg);
    } catch (...) {
        fs::remove(tmp, ec);
        throw;
    }
}

} // namespace speculum
