// Reader for Mitsuba's `.serialized` meshes (format versions 3 and 4, little-endian). A file is a
// sequence of shapes, each a 4-byte uncompressed header followed by a zlib stream, and ends with
// a dictionary of shape offsets and the shape count. The requested shape is located through the
// dictionary and inflated incrementally, so memory grows only with data actually present.

#include "speculum/core/error.h"
#include "speculum/core/log.h"
#include "speculum/geometry/mesh_io.h"

#include <zlib.h>

#include <algorithm>
#include <bit>
#include <cfloat>
#include <climits>
#include <cmath>
#include <cstring>
#include <fstream>
#include <limits>
#include <optional>

namespace fs = std::filesystem;

namespace speculum {

namespace {

static_assert(std::endian::native == std::endian::little,
              "the serialized reader assumes a little-endian host");

constexpr uint16_t FormatId = 0x041C;
constexpr uint16_t FormatIdSwapped = 0x1C04;

// Bits of the per-shape flags word.
constexpr uint32_t HasNormals = 0x0001;
constexpr uint32_t HasTexcoords = 0x0002;
constexpr uint32_t HasColors = 0x0008;
constexpr uint32_t UseFaceNormals = 0x0010;
constexpr uint32_t SinglePrecision = 0x1000;
constexpr uint32_t DoublePrecision = 0x2000;

/// Upper bound of deflate's compression ratio (about 1032:1), with some slack.
constexpr double MaxDeflateRatio = 1100.0;

SourceLocation at(const fs::path &path) {
    return SourceLocation{path.string()};
}

/// An open `.serialized` file: its size, version and end-of-file dictionary.
class SerializedFile {
public:
    explicit SerializedFile(const fs::path &path) : m_path(path) {
        std::error_code ec;
        if (!fs::exists(path, ec))
            throw_scene_error(at(path), "cannot read mesh file: file not found");
        if (!fs::is_regular_file(path, ec))
            throw_scene_error(at(path), "cannot read mesh file: not a regular file");
        m_in.open(path, std::ios::binary);
        if (!m_in) throw_scene_error(at(path), "cannot open mesh file for reading");
        m_in.seekg(0, std::ios::end);
        const std::streamoff size = m_in.tellg();
        if (size < 0) throw_scene_error(at(path), "cannot determine the size of the mesh file");
        m_size = uint64_t(size);
        if (m_size < 4)
            throw_scene_error(at(path),
                              "truncated file: {} bytes are too few for a serialized "
                              "mesh header",
                              m_size);
        m_version = read_header(0);
    }

    const fs::path &path() const { return m_path; }
    uint64_t size() const { return m_size; }
    std::ifstream &stream() { return m_in; }

    /// Reads `n` bytes at `offset`, or throws a truncation error naming `what`.
    void read_at(uint64_t offset, void *dst, size_t n, const char *what) {
        if (offset > m_size || n > m_size - offset)
            throw_scene_error(at(m_path),
                              "truncated file: {} at byte {} lies beyond the end of the "
                              "file ({} bytes)",
                              what, offset, m_size);
        m_in.clear();
        m_in.seekg(std::streamoff(offset));
        m_in.read(static_cast<char *>(dst), std::streamsize(n));
        if (size_t(m_in.gcount()) != n)
            throw_scene_error(at(m_path), "read error at byte {} while reading {}", offset, what);
    }

    /// Validates the shape header at `offset` and returns its version.
    uint16_t read_header(uint64_t offset) {
        uint16_t h[2];
        read_at(offset, h, sizeof(h), "the shape header");
        if (h[0] == FormatIdSwapped)
            throw_scene_error(at(m_path),
                              "bad header at byte {}: this serialized file was written "
                              "by an old Mitsuba version (format id 0x1C04)",
                              offset);
        if (h[0] != FormatId)
            throw_scene_error(at(m_path),
                              "bad header at byte {}: format id 0x{:04X} is not the "
                              "serialized mesh id 0x041C",
                              offset, h[0]);
        if (h[1] != 3 && h[1] != 4)
            throw_scene_error(at(m_path),
                              "bad header at byte {}: unsupported serialized format "
                              "version {} (3 and 4 are supported)",
                              offset, h[1]);
        return h[1];
    }

    uint16_t version() const { return m_version; }

    /// The shape offsets of the end-of-file dictionary, or an explanation of why it is invalid.
    std::optional<std::vector<uint64_t>> dictionary(std::string &why) {
        const size_t entry = m_version == 4 ? 8 : 4;
        uint32_t count = 0;
        read_at(m_size - 4, &count, 4, "the shape count");
        // Each shape takes at least its offset, its 4-byte header and a minimal zlib stream.
        const uint64_t min_per_shape = entry + 4 + 8;
        if (count == 0 || count > (m_size - 4) / min_per_shape) {
            why =
                fmt::format("the shape count {} at its end does not fit the file size of {} bytes",
                            count, m_size);
            return std::nullopt;
        }
        const uint64_t dict_start = m_size - 4 - uint64_t(count) * entry;
        std::vector<uint64_t> offsets(count);
        if (entry == 8) {
            read_at(dict_start, offsets.data(), count * entry, "the shape dictionary");
        } else {
            std::vector<uint32_t> o32(count);
            read_at(dict_start, o32.data(), count * entry, "the shape dictionary");
            std::copy(o32.begin(), o32.end(), offsets.begin());
        }
        for (uint32_t i = 0; i < count; ++i) {
            const bool ordered = i == 0 ? offsets[0] == 0 : offsets[i] > offsets[i - 1];
            if (!ordered || offsets[i] + 4 > dict_start) {
                why = fmt::format("the offset {} of shape {} is invalid", offsets[i], i);
                return std::nullopt;
            }
        }
        m_dict_start = dict_start;
        return offsets;
    }

    /// Where the dictionary starts (valid after a successful `dictionary()`).
    uint64_t dictionary_start() const { return m_dict_start; }

private:
    fs::path m_path;
    std::ifstream m_in;
    uint64_t m_size = 0;
    uint64_t m_dict_start = 0;
    uint16_t m_version = 0;
};

/// Incremental zlib decompression of the byte range [begin, end) of the file.
class Inflater {
public:
    Inflater(SerializedFile &file, uint64_t begin, uint64_t end, int shape)
        : m_file(file), m_pos(begin), m_end(end), m_shape(shape), m_buf(1 << 16) {
        if (inflateInit(&m_zs) != Z_OK)
            throw_scene_error(at(file.path()), "cannot initialise zlib decompression");
    }
    ~Inflater() { inflateEnd(&m_zs); }
    Inflater(const Inflater &) = delete;
    Inflater &operator=(const Inflater &) = delete;

    /// Compressed bytes not yet consumed.
    uint64_t compressed_remaining() const { return (m_end - m_pos) + m_zs.avail_in; }

    /// Decompresses exactly `n` bytes into `dst`, or throws a truncation error naming `what`.
    void read(void *dst, size_t n, const char *what) {
        auto *out = static_cast<unsigned char *>(dst);
        while (n > 0) {
            const uInt chunk = uInt(std::min<size_t>(n, UINT_MAX));
            m_zs.next_out = out;
            m_zs.avail_out = chunk;
            while (m_zs.avail_out > 0) {
                if (m_finished)
                    throw_scene_error(at(m_file.path()),
                                      "truncated data: the compressed stream of "
                                      "shape {} ends while reading {}",
                                      m_shape, what);
                if (m_zs.avail_in == 0) {
                    if (m_pos >= m_end)
                        throw_scene_error(at(m_file.path()),
                                          "truncated file: the file ends in the "
                                          "compressed data of shape {} while "
                                          "reading {}",
                                          m_shape, what);
                    const size_t k = size_t(std::min<uint64_t>(m_buf.size(), m_end - m_pos));
                    m_file.read_at(m_pos, m_buf.data(), k, "compressed data");
                    m_pos += k;
                    m_zs.next_in = m_buf.data();
                    m_zs.avail_in = uInt(k);
                }
                const int r = inflate(&m_zs, Z_NO_FLUSH);
                if (r == Z_STREAM_END) {
                    m_finished = true;
                } else if (r != Z_OK && !(r == Z_BUF_ERROR && m_zs.avail_in == 0)) {
                    throw_scene_error(at(m_file.path()),
                                      "corrupt compressed data in shape {} "
                                      "while reading {}: {}",
                                      m_shape, what, m_zs.msg ? m_zs.msg : zError(r));
                }
            }
            out += chunk;
            n -= chunk;
        }
    }

    template <typename T>
    T read_value(const char *what) {
        T v;
        read(&v, sizeof(T), what);
        return v;
    }

private:
    SerializedFile &m_file;
    uint64_t m_pos, m_end;
    int m_shape;
    std::vector<unsigned char> m_buf;
    z_stream m_zs{};
    bool m_finished = false;
};

/// double -> float without undefined behaviour: out-of-range values become infinities.
float narrow(double d) {
    if (std::isnan(d) || std::abs(d) <= double(FLT_MAX)) return float(d);
    return d > 0 ? std::numeric_limits<float>::infinity() : -std::numeric_limits<float>::infinity();
}

/// Reads `count` Dim-component vectors stored as float or double, appending them to `out`.
/// Memory is reserved only as far as the remaining compressed data can plausibly fill it.
template <int Dim, typename Vec>
void read_vectors(Inflater &z, uint64_t count, bool dbl, std::vector<Vec> &out, const char *what) {
    const uint64_t plausible = z.compressed_remaining() * 8 / sizeof(Vec) + 1024;
    out.reserve(size_t(std::min(count, plausible)));
    constexpr size_t chunk = 16384;
    std::vector<double> dbuf;
    std::vector<float> fbuf;
    for (uint64_t done = 0; done < count;) {
        const size_t k = size_t(std::min<uint64_t>(chunk, count - done));
        if (dbl) {
            dbuf.resize(k * Dim);
            z.read(dbuf.data(), dbuf.size() * sizeof(double), what);
        } else {
            fbuf.resize(k * Dim);
            z.read(fbuf.data(), fbuf.size() * sizeof(float), what);
        }
        for (size_t i = 0; i < k; ++i) {
            Vec v;
            for (int d = 0; d < Dim; ++d)
                v[d] = dbl ? narrow(dbuf[i * Dim + d]) : fbuf[i * Dim + d];
            out.push_back(v);
        }
        done += k;
    }
}

void skip_bytes(Inflater &z, uint64_t n, const char *what) {
    std::vector<unsigned char> buf(size_t(std::min<uint64_t>(n, 1 << 16)));
    while (n > 0) {
        const size_t k = size_t(std::min<uint64_t>(n, buf.size()));
        z.read(buf.data(), k, what);
        n -= k;
    }
}

MeshData read_shape(SerializedFile &file, uint64_t offset, uint64_t end, int shape_index) {
    const fs::path &path = file.path();
    const uint16_t version = file.read_header(offset);
    Inflater z(file, offset + 4, end, shape_index);

    const uint32_t flags = z.read_value<uint32_t>("the flags");
    if ((flags & SinglePrecision) && (flags & DoublePrecision))
        throw_scene_error(at(path),
                          "bad header in shape {}: flags 0x{:04X} ask for both single "
                          "and double precision",
                          shape_index, flags);
    const bool dbl = (flags & DoublePrecision) != 0;

    MeshData mesh;
    if (version == 4) {
        std::string name;
        while (true) {
            const char c = z.read_value<char>("the shape name");
            if (c == '\0') break;
            if (name.size() >= 65536)
                throw_scene_error(at(path),
                                  "bad header in shape {}: the shape name is not "
                                  "terminated",
                                  shape_index);
            name += c;
        }
        mesh.name = name;
    }
    if (mesh.name.empty()) mesh.name = path.stem().string();

    const uint64_t vertex_count = z.read_value<uint64_t>("the vertex count");
    const uint64_t triangle_count = z.read_value<uint64_t>("the triangle count");
    const bool normals = flags & HasNormals, uvs = flags & HasTexcoords, colors = flags & HasColors;
    const double real = dbl ? 8.0 : 4.0;
    const double per_vertex = real * (3 + (normals ? 3 : 0) + (uvs ? 2 : 0) + (colors ? 3 : 0));
    const double index_size = vertex_count > 0xFFFFFFFFull ? 8.0 : 4.0;
    const double needed =
        double(vertex_count) * per_vertex + double(triangle_count) * 3 * index_size;
    const uint64_t available = z.compressed_remaining();
    if (needed > double(available) * MaxDeflateRatio + 1024.0)
        throw_scene_error(at(path),
                          "shape {} declares {} vertices and {} triangles ({:.0f} bytes), "
                          "more than the remaining {} bytes of compressed data can hold",
                          shape_index, vertex_count, triangle_count, needed, available);
    if (vertex_count > 0xFFFFFFFFull)
        throw_scene_error(at(path),
                          "shape {} has {} vertices, more than 32-bit indices can address",
                          shape_index, vertex_count);
    if (flags & UseFaceNormals)
        log_warn("{}: shape {} asks for face normals, which mesh data cannot express; its vertex "
                 "data is used as stored",
                 path.string(), shape_index);

    read_vectors<3>(z, vertex_count, dbl, mesh.positions, "the vertex positions");
    for (size_t i = 0; i < mesh.positions.size(); ++i)
        if (!is_finite(mesh.positions[i]))
            throw_scene_error(
                at(path), "vertex {} of shape {} has a non-finite position ({}, {}, {})", i,
                shape_index, mesh.positions[i].x, mesh.positions[i].y, mesh.positions[i].z);
    if (normals) read_vectors<3>(z, vertex_count, dbl, mesh.normals, "the vertex normals");
    if (uvs) read_vectors<2>(z, vertex_count, dbl, mesh.uvs, "the texture coordinates");
    if (colors) skip_bytes(z, vertex_count * 3 * uint64_t(real), "the vertex colours");

    const uint64_t plausible = z.compressed_remaining() * 8 / sizeof(uint32_t) + 1024;
    mesh.indices.reserve(size_t(std::min(triangle_count * 3, plausible)));
    constexpr size_t chunk = 3 * 16384;
    std::vector<uint32_t> buf;
    for (uint64_t done = 0; done < triangle_count * 3;) {
        const size_t k = size_t(std::min<uint64_t>(chunk, triangle_count * 3 - done));
        buf.resize(k);
        z.read(buf.data(), k * sizeof(uint32_t), "the triangle indices");
        for (size_t i = 0; i < k; ++i) {
            if (buf[i] >= vertex_count)
                throw_scene_error(at(path),
                                  "triangle {} of shape {} refers to vertex {}, but the "
                                  "shape has {} vertices",
                                  (done + i) / 3, shape_index, buf[i], vertex_count);
        }
        mesh.indices.insert(mesh.indices.end(), buf.begin(), buf.end());
        done += k;
    }
    return mesh;
}

} // namespace

int serialized_shape_count(const fs::path &path) {
    SerializedFile file(path);
    std::string why;
    const auto offsets = file.dictionary(why);
    if (!offsets) throw_scene_error(at(path), "bad end-of-file shape dictionary: {}", why);
    return int(offsets->size());
}

MeshData read_serialized(const fs::path &path, int shape_index) {
    SerializedFile file(path);
    std::string why;
    const auto offsets = file.dictionary(why);
    if (!offsets) {
        // Mitsuba reads the first shape without consulting the dictionary; so do we.
        if (shape_index == 0) {
            log_debug("{}: no valid shape dictionary ({}); reading the first shape", path.string(),
                      why);
            return read_shape(file, 0, file.size(), 0);
        }
        throw_scene_error(at(path), "cannot locate shape {}: bad end-of-file shape dictionary: {}",
                          shape_index, why);
    }
    const int count = int(offsets->size());
    if (shape_index < 0 || shape_index >= count)
        throw_scene_error(at(path),
                          "shape index {} is out of range: the file has {} shape{} "
                          "(valid indices 0 to {})",
                          shape_index, count, count == 1 ? "" : "s", count - 1);
    const size_t i = size_t(shape_index);
    const uint64_t end = i + 1 < offsets->size() ? (*offsets)[i + 1] : file.dictionary_start();
    return read_shape(file, (*offsets)[i], end, shape_index);
}

} // namespace speculum
