// PNG (8/16-bit), JPEG, BMP, TGA and Radiance HDR reading through stb_image (Debian's libstb
// holds the implementation, so STB_IMAGE_IMPLEMENTATION is not defined here).

#include "speculum/image/image.h"

#include "speculum/core/error.h"

#include <stb_image.h>

#include <array>
#include <cerrno>
#include <climits>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <memory>
#include <string>
#include <vector>

namespace speculum {

namespace {

struct StbiFree {
    void operator()(void *p) const { stbi_image_free(p); }
};

/// 8-bit code -> linear value through the sRGB curve.
const std::array<float, 256> &srgb_8bit_table() {
    static const std::array<float, 256> table = [] {
        std::array<float, 256> t{};
        for (int i = 0; i < 256; ++i) t[size_t(i)] = float(srgb_to_linear(i / 255.0));
        return t;
    }();
    return table;
}

std::vector<unsigned char> read_file_bytes(const std::string &path) {
    std::ifstream in(path, std::ios::binary);
    if (!in) throw_scene_error({}, "{}: cannot open image file: {}", path, std::strerror(errno));
    in.seekg(0, std::ios::end);
    const long long size = (long long)in.tellg();
    in.seekg(0, std::ios::beg);
    if (size <= 0) throw_scene_error({}, "{}: image file is empty", path);
    if (size > INT_MAX) throw_scene_error({}, "{}: image file is too large ({} bytes)", path, size);
    std::vector<unsigned char> bytes(static_cast<size_t>(size));
    in.read(reinterpret_cast<char *>(bytes.data()), std::streamsize(size));
    if (in.gcount() != size) throw_scene_error({}, "{}: read error", path);
    return bytes;
}

/// stb_image's failure reason, which is a short code ("outofdata", or the first bytes of an
/// unknown chunk's name), explained where the code is known.
std::string stb_reason() {
    const char *r = stbi_failure_reason();
    const std::string code = r && *r ? r : "";
    if (code == "outofdata") return "truncated file";
    if (code == "too large") return "image too large";
    if (code == "unknown image type") return "unknown image type";
    return code.empty() ? "corrupt or truncated data"
                        : "corrupt or truncated data (stb_image: '" + code + "')";
}

/// Width and height from a PNG's IHDR chunk, if the bytes start with one (stbi_info reports a
/// too-large PNG as "unknown image type", so the header is checked here first).
bool png_header_size(const std::vector<unsigned char> &b, long long &w, long long &h) {
    static const unsigned char sig[8] = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1a, '\n'};
    if (b.size() < 24 || std::memcmp(b.data(), sig, 8) != 0 || std::memcmp(&b[12], "IHDR", 4))
        return false;
    auto be32 = [&](size_t i) {
        return (long long)b[i] << 24 | (long long)b[i + 1] << 16 | (long long)b[i + 2] << 8 | b[i + 3];
    };
    w = be32(16);
    h = be32(20);
    return true;
}

} // namespace

Image read_ldr(const std::string &path, bool srgb) {
    const std::vector<unsigned char> bytes = read_file_bytes(path);
    const unsigned char *buf = bytes.data();
    const int len = int(bytes.size());

    // Header first, so that absurd dimensions are rejected before decoding.
    long long png_w = 0, png_h = 0;
    if (png_header_size(bytes, png_w, png_h)) check_image_dimensions(path, png_w, png_h);
    int width = 0, height = 0, comp = 0;
    if (!stbi_info_from_memory(buf, len, &width, &height, &comp))
        throw_scene_error({}, "{}: cannot read image: corrupt or unsupported file ({})", path,
                          stb_reason());
    check_image_dimensions(path, width, height);
    if (comp < 1 || comp > 4)
        throw_scene_error({}, "{}: unsupported channel layout ({} channels)", path, comp);
    // Grey+alpha becomes RGBA (stb replicates the grey).
    const int nc = comp == 2 ? 4 : comp;
    const bool has_alpha = nc == 4;

    stbi_set_flip_vertically_on_load_thread(0);
    Image image;
    int w = 0, h = 0, file_comp = 0;
    if (stbi_is_hdr_from_memory(buf, len)) {
        // Radiance HDR: linear floats, no curve.
        std::unique_ptr<float, StbiFree> data(
            stbi_loadf_from_memory(buf, len, &w, &h, &file_comp, nc));
        if (!data) throw_scene_error({}, "{}: cannot decode image: {}", path, stb_reason());
        image = Image(w, h, nc);
        std::memcpy(image.data(), data.get(), image.size() * sizeof(float));
    } else if (stbi_is_16_bit_from_memory(buf, len)) {
        std::unique_ptr<stbi_us, StbiFree> data(
            stbi_load_16_from_memory(buf, len, &w, &h, &file_comp, nc));
        if (!data) throw_scene_error({}, "{}: cannot decode image: {}", path, stb_reason());
        image = Image(w, h, nc);
        for (size_t i = 0; i < image.size(); ++i) {
            const double v = data.get()[i] / 65535.0;
            const bool alpha = has_alpha && i % 4 == 3;
            image.data()[i] = float(srgb && !alpha ? srgb_to_linear(v) : v);
        }
    } else {
        std::unique_ptr<stbi_uc, StbiFree> data(
            stbi_load_from_memory(buf, len, &w, &h, &file_comp, nc));
        if (!data) throw_scene_error({}, "{}: cannot decode image: {}", path, stb_reason());
        image = Image(w, h, nc);
        const std::array<float, 256> &table = srgb_8bit_table();
        for (size_t i = 0; i < image.size(); ++i) {
            const unsigned char v = data.get()[i];
            const bool alpha = has_alpha && i % 4 == 3;
            image.data()[i] = srgb && !alpha ? table[v] : float(v / 255.0);
        }
    }
    if (w != width || h != height)
        throw_scene_error({}, "{}: decoded size {}x{} differs from the header's {}x{}", path, w, h,
                          width, height);
    return image;
}

} // namespace speculum
