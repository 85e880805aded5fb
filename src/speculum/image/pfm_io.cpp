// Portable float maps: "PF" (RGB) or "Pf" (grey), a text header "W H\nSCALE\n" where a negative
// scale means little-endian data, then float32 rows from the bottom of the image to the top.

#include "speculum/image/image.h"

#include "speculum/core/error.h"

#include <algorithm>
#include <bit>
#include <cctype>
#include <cerrno>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <string>
#include <vector>

namespace speculum {

namespace {

/// A cursor over the header bytes, reporting "corrupt header" errors that name the file.
struct HeaderParser {
    const std::string &path;
    const std::vector<char> &bytes;
    size_t pos = 0;

    [[noreturn]] void fail(const char *what) const {
        throw_scene_error({}, "{}: corrupt PFM header ({})", path, what);
    }
    void skip_space() {
        while (pos < bytes.size() && std::isspace((unsigned char)bytes[pos])) ++pos;
    }
    /// The next whitespace-delimited token (empty at end of file).
    std::string token() {
        skip_space();
        size_t start = pos;
        while (pos < bytes.size() && !std::isspace((unsigned char)bytes[pos]) && pos - start < 64)
            ++pos;
        return std::string(bytes.data() + start, pos - start);
    }
    long long integer(const char *what) {
        const std::string t = token();
        long long v = 0;
        auto [end, ec] = std::from_chars(t.data(), t.data() + t.size(), v);
        if (t.empty() || ec != std::errc() || end != t.data() + t.size()) fail(what);
        return v;
    }
    double real(const char *what) {
        const std::string t = token();
        double v = 0;
        auto [end, ec] = std::from_chars(t.data(), t.data() + t.size(), v);
        if (t.empty() || ec != std::errc() || end != t.data() + t.size()) fail(what);
        return v;
    }
};

/// The first `max_bytes` bytes of a file (enough for any sane header).
std::vector<char> read_head(std::ifstream &in, size_t max_bytes) {
    std::vector<char> bytes(max_bytes);
    in.read(bytes.data(), std::streamsize(max_bytes));
    bytes.resize(size_t(in.gcount()));
    return bytes;
}

uint32_t byte_swap(uint32_t v) {
    return (v >> 24) | ((v >> 8) & 0xff00u) | ((v << 8) & 0xff0000u) | (v << 24);
}

} // namespace

Image read_pfm(const std::string &path) {
    std::ifstream in(path, std::ios::binary);
    if (!in) throw_scene_error({}, "{}: cannot open PFM file: {}", path, std::strerror(errno));
    in.seekg(0, std::ios::end);
    const long long file_size = (long long)in.tellg();
    in.seekg(0, std::ios::beg);

    // Header: magic, width, height, scale, then exactly one whitespace byte.
    const std::vector<char> head = read_head(in, 256);
    HeaderParser parser{path, head};
    if (head.size() < 3 || head[0] != 'P' || (head[1] != 'F' && head[1] != 'f') ||
        !std::isspace((unsigned char)head[2]))
        throw_scene_error({}, "{}: not a PFM file (expected \"PF\" or \"Pf\")", path);
    const int nc = head[1] == 'F' ? 3 : 1;
    parser.pos = 2;
    const long long width = parser.integer("width");
    const long long height = parser.integer("height");
    const double scale = parser.real("scale");
    if (scale == 0 || !std::isfinite(scale)) parser.fail("scale must be finite and non-zero");
    if (parser.pos >= head.size() || !std::isspace((unsigned char)head[parser.pos]))
        parser.fail("missing whitespace after the scale");
    size_t data_start = parser.pos + 1;
    check_image_dimensions(path, width, height);

    // Pixel data: the file must hold all of it. Tolerate "\r\n" after the scale.
    const long long data_bytes = width * height * nc * (long long)sizeof(float);
    if (head[parser.pos] == '\r' && data_start < head.size() && head[data_start] == '\n' &&
        file_size - (long long)data_start - 1 == data_bytes)
        ++data_start;
    const long long available = file_size - (long long)data_start;
    if (available < data_bytes)
        throw_scene_error({},
                          "{}: truncated PFM file ({}x{}x{} floats need {} bytes of pixel "
                          "data, the file has {})",
                          path, width, height, nc, data_bytes, std::max(available, 0LL));

    // Rows are stored bottom-to-top; flip to our top-first order while reading.
    Image image(int(width), int(height), nc);
    const size_t row_floats = size_t(width) * size_t(nc);
    in.clear();
    in.seekg(std::streamoff(data_start), std::ios::beg);
    for (long long y = height - 1; y >= 0; --y) {
        float *row = image.data() + size_t(y) * row_floats;
        in.read(reinterpret_cast<char *>(row), std::streamsize(row_floats * sizeof(float)));
        if (!in) throw_scene_error({}, "{}: read error in PFM pixel data", path);
    }

    // Byte order and scale.
    const bool file_little = scale < 0;
    const bool host_little = std::endian::native == std::endian::little;
    if (file_little != host_little) {
        for (size_t i = 0; i < image.size(); ++i)
            image.data()[i] =
                std::bit_cast<float>(byte_swap(std::bit_cast<uint32_t>(image.data()[i])));
    }
    const float magnitude = float(std::abs(scale));
    if (magnitude != 1.0f)
        for (size_t i = 0; i < image.size(); ++i) image.data()[i] *= magnitude;
    return image;
}

void write_pfm(const Image &image, const std::string &path) {
    if (image.empty())
        throw_scene_error({}, "{}: cannot write an empty ({}x{}) image", path, image.width(),
                          image.height());
    std::FILE *f = std::fopen(path.c_str(), "wb");
    if (!f) throw_scene_error({}, "{}: cannot open for writing: {}", path, std::strerror(errno));

    // Header, then rows bottom-to-top in native byte order (the sign of the scale says which).
    const int out_nc = image.channels() == 1 ? 1 : 3;
    const bool little = std::endian::native == std::endian::little;
    std::fprintf(f, "%s\n%d %d\n%s\n", out_nc == 3 ? "PF" : "Pf", image.width(), image.height(),
                 little ? "-1.0" : "1.0");
    std::vector<float> row(size_t(image.width()) * size_t(out_nc));
    for (int y = image.height() - 1; y >= 0; --y) {
        const float *src = image.data() + size_t(y) * image.width() * image.channels();
        for (int x = 0; x < image.width(); ++x)
            for (int c = 0; c < out_nc; ++c)
                row[size_t(x) * out_nc + c] = src[size_t(x) * image.channels() + c];
        std::fwrite(row.data(), sizeof(float), row.size(), f);
    }
    const bool write_failed = std::ferror(f) != 0;
    const bool close_failed = std::fclose(f) != 0;
    const int close_errno = errno;
    if (write_failed || close_failed)
        throw_scene_error({}, "{}: cannot write PFM file: {}", path,
                          close_failed ? std::strerror(close_errno) : "write error");
}

} // namespace speculum
