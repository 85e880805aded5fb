// Stanford PLY reader (ascii, binary_little_endian, binary_big_endian). The whole file is read
// into memory; the header is parsed into element / property descriptions, every declared count
// is checked against the bytes that follow before anything is reserved, and the data is then
// read by one loop templated on the encoding.

#include "speculum/core/error.h"
#include "speculum/core/file_io.h"
#include "speculum/core/log.h"
#include "speculum/geometry/mesh_io.h"

#include <bit>
#include <cfloat>
#include <charconv>
#include <cmath>
#include <cstring>
#include <fstream>
#include <limits>
#include <optional>
#include <string_view>
#include <type_traits>

namespace fs = std::filesystem;

namespace speculum {

namespace {

SourceLocation at(const fs::path &path, int line = 0) {
    return SourceLocation{path.string(), line};
}


// ---- Header --------------------------------------------------------------------------------

enum class PlyType : uint8_t { Int8, UInt8, Int16, UInt16, Int32, UInt32, Float32, Float64 };

std::optional<PlyType> parse_type(std::string_view s) {
    if (s == "char" || s == "int8") return PlyType::Int8;
    if (s == "uchar" || s == "uint8") return PlyType::UInt8;
    if (s == "short" || s == "int16") return PlyType::Int16;
    if (s == "ushort" || s == "uint16") return PlyType::UInt16;
    if (s == "int" || s == "int32") return PlyType::Int32;
    if (s == "uint" || s == "uint32") return PlyType::UInt32;
    if (s == "float" || s == "float32") return PlyType::Float32;
    if (s == "double" || s == "float64") return PlyType::Float64;
    return std::nullopt;
}

size_t type_size(PlyType t) {
    switch (t) {
    case PlyType::Int8:
    case PlyType::UInt8:
        return 1;
    case PlyType::Int16:
    case PlyType::UInt16:
        return 2;
    case PlyType::Int32:
    case PlyType::UInt32:
    case PlyType::Float32:
        return 4;
    case PlyType::Float64:
        return 8;
    }
    return 0;
}

bool is_integer(PlyType t) {
    return t != PlyType::Float32 && t != PlyType::Float64;
}

enum class PlyFormat { Ascii, BinaryLittleEndian, BinaryBigEndian };

struct PlyProperty {
    std::string name;
    PlyType type = PlyType::Float32; ///< The value type, or the item type of a list.
    bool is_list = false;
    PlyType count_type = PlyType::UInt8;
};

struct PlyElement {
    std::string name;
    uint64_t count = 0;
    int line = 0; ///< Header line that declared it.
    std::vector<PlyProperty> properties;
};

struct PlyHeader {
    PlyFormat format = PlyFormat::Ascii;
    std::vector<PlyElement> elements;
    size_t data_offset = 0; ///< First byte after the "end_header" line.
    int data_line = 0;      ///< Line number of the first data line (ASCII).
};

std::vector<std::string_view> split_words(std::string_view s) {
    std::vector<std::string_view> words;
    size_t i = 0;
    while (true) {
        i = s.find_first_not_of(" \t\r", i);
        if (i == std::string_view::npos) break;
        size_t e = s.find_first_of(" \t\r", i);
        if (e == std::string_view::npos) e = s.size();
        words.push_back(s.substr(i, e - i));
        i = e;
    }
    return words;
}

PlyHeader parse_header(const fs::path &path, std::string_view data) {
    PlyHeader header;
    bool have_format = false;
    size_t pos = 0;
    int line = 0;
    while (true) {
        if (pos >= data.size())
            throw_scene_error(at(path, line), "bad PLY header: the file ends before 'end_header'");
        size_t end = data.find('\n', pos);
        const bool last = end == std::string_view::npos;
        if (last) end = data.size();
        ++line;
        const std::string_view text = data.substr(pos, end - pos);
        pos = last ? data.size() : end + 1;
        const std::vector<std::string_view> w = split_words(text);

        if (line == 1) {
            if (w.size() != 1 || w[0] != "ply")
                throw_scene_error(at(path, 1),
                                  "bad PLY header: the file does not start with 'ply'");
            continue;
        }
        if (w.empty()) continue;
        const std::string_view key = w[0];
        if (key == "comment" || key == "obj_info") continue;
        if (key == "format") {
            if (w.size() < 2)
                throw_scene_error(at(path, line), "bad PLY header: 'format' without a value");
            if (w[1] == "ascii")
                header.format = PlyFormat::Ascii;
            else if (w[1] == "binary_little_endian")
                header.format = PlyFormat::BinaryLittleEndian;
            else if (w[1] == "binary_big_endian")
                header.format = PlyFormat::BinaryBigEndian;
            else
                throw_scene_error(at(path, line), "bad PLY header: unknown format '{}'", w[1]);
            have_format = true;
        } else if (key == "element") {
            if (w.size() != 3)
                throw_scene_error(at(path, line),
                                  "bad PLY header: expected 'element <name> <count>'");
            PlyElement e;
            e.name = std::string(w[1]);
            e.line = line;
            auto [p, ec] = std::from_chars(w[2].data(), w[2].data() + w[2].size(), e.count);
            if (ec != std::errc() || p != w[2].data() + w[2].size())
                throw_scene_error(at(path, line),
                                  "bad PLY header: invalid count '{}' for element '{}'", w[2],
                                  e.name);
            header.elements.push_back(std::move(e));
        } else if (key == "property") {
            if (header.elements.empty())
                throw_scene_error(at(path, line), "bad PLY header: property before any element");
            PlyProperty prop;
            auto type_of = [&](std::string_view s) {
                const std::optional<PlyType> t = parse_type(s);
                if (!t)
                    throw_scene_error(at(path, line), "bad PLY header: unknown property type '{}'",
                                      s);
                return *t;
            };
            if (w.size() >= 2 && w[1] == "list") {
                if (w.size() != 5)
                    throw_scene_error(at(path, line), "bad PLY header: expected 'property list "
                                                      "<count type> <item type> <name>'");
                prop.is_list = true;
                prop.count_type = type_of(w[2]);
                if (!is_integer(prop.count_type))
                    throw_scene_error(at(path, line),
                                      "bad PLY header: list count type '{}' is not "
                                      "an integer type",
                                      w[2]);
                prop.type = type_of(w[3]);
                prop.name = std::string(w[4]);
            } else {
                if (w.size() != 3)
                    throw_scene_error(at(path, line),
                                      "bad PLY header: expected 'property <type> <name>'");
                prop.type = type_of(w[1]);
                prop.name = std::string(w[2]);
            }
            header.elements.back().properties.push_back(std::move(prop));
        } else if (key == "end_header") {
            header.data_offset = pos;
            header.data_line = line + 1;
            break;
        } else {
            throw_scene_error(at(path, line), "bad PLY header: unknown keyword '{}'", key);
        }
    }
    if (!have_format) throw_scene_error(at(path), "bad PLY header: no 'format' line");
    return header;
}

// ---- Data sources ----------------------------------------------------------------------------

/// What is being read, for error messages.
struct ReadContext {
    const fs::path *path = nullptr;
    const PlyElement *element = nullptr;
    uint64_t index = 0;
};

class BinarySource {
public:
    BinarySource(const char *begin, const char *end, bool swap, ReadContext &ctx)
        : m_p(begin), m_end(end), m_swap(swap), m_ctx(ctx) {}

    /// Line number of the next value (binary data has none).
    int next_line() const { return 0; }
    size_t remaining() const { return size_t(m_end - m_p); }

    double read_real(PlyType t, const PlyProperty &prop) {
        switch (t) {
        case PlyType::Int8:
            return double(int8_t(raw<uint8_t>(prop)));
        case PlyType::UInt8:
            return double(raw<uint8_t>(prop));
        case PlyType::Int16:
            return double(int16_t(raw<uint16_t>(prop)));
        case PlyType::UInt16:
            return double(raw<uint16_t>(prop));
        case PlyType::Int32:
            return double(int32_t(raw<uint32_t>(prop)));
        case PlyType::UInt32:
            return double(raw<uint32_t>(prop));
        case PlyType::Float32:
            return double(std::bit_cast<float>(raw<uint32_t>(prop)));
        case PlyType::Float64:
            return std::bit_cast<double>(raw<uint64_t>(prop));
        }
        return 0;
    }

    /// An integer-typed value (the header guarantees the type is an integer type).
    int64_t read_int(PlyType t, const PlyProperty &prop) {
        switch (t) {
        case PlyType::Int8:
            return int8_t(raw<uint8_t>(prop));
        case PlyType::UInt8:
            return raw<uint8_t>(prop);
        case PlyType::Int16:
            return int16_t(raw<uint16_t>(prop));
        case PlyType::UInt16:
            return raw<uint16_t>(prop);
        case PlyType::Int32:
            return int32_t(raw<uint32_t>(prop));
        case PlyType::UInt32:
            return raw<uint32_t>(prop);
        default:
            return 0;
        }
    }

    void skip(PlyType t, uint64_t n, const PlyProperty &prop) {
        const size_t size = type_size(t);
        if (n > remaining() / size) truncated(prop);
        m_p += n * size;
    }

    /// Whether `n` more values of type `t` can possibly follow.
    bool can_hold(PlyType t, uint64_t n) const { return n <= remaining() / type_size(t); }

    [[noreturn]] void truncated(const PlyProperty &prop) const {
        throw_scene_error(at(*m_ctx.path),
                          "truncated file: the data ends in property '{}' of {} {} "
                          "(of {} declared)",
                          prop.name, m_ctx.element->name, m_ctx.index, m_ctx.element->count);
    }

private:
    template <typename U>
    U raw(const PlyProperty &prop) {
        if (size_t(m_end - m_p) < sizeof(U)) truncated(prop);
        U v;
        std::memcpy(&v, m_p, sizeof(U));
        m_p += sizeof(U);
        if (m_swap) v = byteswap(v);
        return v;
    }

    template <typename U>
    static U byteswap(U v) {
        U r = 0;
        for (size_t i = 0; i < sizeof(U); ++i) r = U((r << 8) | ((v >> (8 * i)) & 0xFF));
        return r;
    }

    const char *m_p, *m_end;
    bool m_swap;
    ReadContext &m_ctx;
};

class AsciiSource {
public:
    AsciiSource(const char *begin, const char *end, int first_line, ReadContext &ctx)
        : m_p(begin), m_end(end), m_line(first_line), m_ctx(ctx) {}

    /// Line number of the next value.
    int next_line() {
        skip_space();
        return m_line;
    }
    size_t remaining() const { return size_t(m_end - m_p); }

    double read_real(PlyType, const PlyProperty &prop) {
        const std::string_view tok = token(prop);
        double v = 0;
        const char *b = tok.data(), *e = tok.data() + tok.size();
        if (b != e && *b == '+') ++b;
        auto [p, ec] = std::from_chars(b, e, v);
        if (ec == std::errc::result_out_of_range) {
            // Over- or underflow: keep the sign and magnitude class.
            v = std::strtod(std::string(tok).c_str(), nullptr);
        } else if (ec != std::errc() || p != e) {
            invalid(tok, prop);
        }
        return v;
    }

    int64_t read_int(PlyType, const PlyProperty &prop) {
        const std::string_view tok = token(prop);
        int64_t v = 0;
        const char *b = tok.data(), *e = tok.data() + tok.size();
        if (b != e && *b == '+') ++b;
        auto [p, ec] = std::from_chars(b, e, v);
        if (ec == std::errc() && p == e) return v;
        // Some writers print integers as "3.0".
        double d = 0;
        auto [p2, ec2] = std::from_chars(b, e, d);
        if (ec2 == std::errc() && p2 == e && d == std::floor(d) && std::abs(d) < 9.0e15)
            return int64_t(d);
        invalid(tok, prop);
    }

    void skip(PlyType, uint64_t n, const PlyProperty &prop) {
        for (uint64_t i = 0; i < n; ++i) token(prop);
    }

    /// Whether `n` more values can possibly follow (each takes a character and a separator).
    bool can_hold(PlyType, uint64_t n) const { return n <= (remaining() + 1) / 2; }

    [[noreturn]] void truncated(const PlyProperty &prop) const {
        throw_scene_error(
            at(*m_ctx.path, m_line),
            "truncated file: the data ends in property '{}' of {} {} (of {} declared)", prop.name,
            m_ctx.element->name, m_ctx.index, m_ctx.element->count);
    }

private:
    void skip_space() {
        while (m_p != m_end && is_space(*m_p)) {
            if (*m_p == '\n') ++m_line;
            ++m_p;
        }
    }

    std::string_view token(const PlyProperty &prop) {
        skip_space();
        if (m_p == m_end) truncated(prop);
        const char *b = m_p;
        while (m_p != m_end && !is_space(*m_p)) ++m_p;
        return std::string_view(b, size_t(m_p - b));
    }

    static bool is_space(char c) {
        return c == ' ' || c == '\t' || c == '\n' || c == '\r' || c == '\f' || c == '\v';
    }

    [[noreturn]] void invalid(std::string_view tok, const PlyProperty &prop) const {
        throw_scene_error(at(*m_ctx.path, m_line), "invalid value '{}' for property '{}' of {} {}",
                          tok, prop.name, m_ctx.element->name, m_ctx.index);
    }

    const char *m_p, *m_end;
    int m_line;
    ReadContext &m_ctx;
};

// ---- Element reading -------------------------------------------------------------------------

/// double -> float without undefined behaviour: out-of-range values become infinities.
float narrow(double d) {
    if (std::isnan(d) || std::abs(d) <= double(FLT_MAX)) return float(d);
    return d > 0 ? std::numeric_limits<float>::infinity() : -std::numeric_limits<float>::infinity();
}

/// What a vertex property is used for: an index into the per-vertex values, or Skip.
constexpr int8_t Skip = -1, PX = 0, PY = 1, PZ = 2, NX = 3, NY = 4, NZ = 5, U = 6, V = 7;
constexpr int SlotCount = 8;

int8_t vertex_slot(std::string_view name) {
    if (name == "x") return PX;
    if (name == "y") return PY;
    if (name == "z") return PZ;
    if (name == "nx") return NX;
    if (name == "ny") return NY;
    if (name == "nz") return NZ;
    if (name == "u" || name == "s" || name == "texture_u" || name == "texture_s") return U;
    if (name == "v" || name == "t" || name == "texture_v" || name == "texture_t") return V;
    return Skip;
}

struct PlyReader {
    const fs::path &path;
    const PlyHeader &header;
    ReadContext ctx;
    MeshData mesh;
    uint64_t vertex_count = 0;
    size_t small_faces = 0;

    template <typename Source>
    void skip_property(Source &src, const PlyProperty &prop) {
        if (!prop.is_list) {
            src.skip(prop.type, 1, prop);
            return;
        }
        const int64_t n = src.read_int(prop.count_type, prop);
        if (n < 0)
            throw_scene_error(at(path, src.next_line()),
                              "negative list length {} in property '{}' of {} {}", n, prop.name,
                              ctx.element->name, ctx.index);
        if (!src.can_hold(prop.type, uint64_t(n))) src.truncated(prop);
        src.skip(prop.type, uint64_t(n), prop);
    }

    template <typename Source>
    void read_vertices(Source &src, const PlyElement &e) {
        int8_t slots[SlotCount];
        std::fill(std::begin(slots), std::end(slots), int8_t(0));
        std::vector<int8_t> role(e.properties.size(), Skip);
        for (size_t i = 0; i < e.properties.size(); ++i) {
            const PlyProperty &p = e.properties[i];
            const int8_t s = vertex_slot(p.name);
            if (s == Skip || slots[s]) continue; // unknown or repeated: skip
            if (p.is_list)
                throw_scene_error(at(path, e.line),
                                  "bad PLY header: vertex property '{}' is a list", p.name);
            slots[s] = 1;
            role[i] = s;
        }
        if (!slots[PX] || !slots[PY] || !slots[PZ])
            throw_scene_error(at(path, e.line), "bad PLY header: the vertex element lacks one of "
                                                "the properties x, y, z");
        const bool normals = slots[NX] && slots[NY] && slots[NZ];
        const bool uvs = slots[U] && slots[V];
        if (!normals && (slots[NX] || slots[NY] || slots[NZ]))
            log_warn("{}: the vertex element has only some of nx, ny, nz; ignoring normals",
                     path.string());
        if (!uvs && (slots[U] || slots[V]))
            log_warn("{}: the vertex element has only one texture coordinate; ignoring them",
                     path.string());
        if (!normals)
            for (auto &r : role)
                if (r >= NX && r <= NZ) r = Skip;
        if (!uvs)
            for (auto &r : role)
                if (r == U || r == V) r = Skip;

        mesh.positions.reserve(size_t(e.count));
        if (normals) mesh.normals.reserve(size_t(e.count));
        if (uvs) mesh.uvs.reserve(size_t(e.count));
        double value[SlotCount] = {};
        for (uint64_t i = 0; i < e.count; ++i) {
            ctx.index = i;
            const int line = src.next_line();
            for (size_t k = 0; k < e.properties.size(); ++k) {
                const PlyProperty &p = e.properties[k];
                if (role[k] == Skip) {
                    skip_property(src, p);
                } else {
                    value[role[k]] = src.read_real(p.type, p);
                }
            }
            const Vec3f pos{narrow(value[PX]), narrow(value[PY]), narrow(value[PZ])};
            if (!is_finite(pos))
                throw_scene_error(at(path, line),
                                  "vertex {} has a non-finite position ({}, {}, {})", i, value[PX],
                                  value[PY], value[PZ]);
            mesh.positions.push_back(pos);
            if (normals)
                mesh.normals.emplace_back(narrow(value[NX]), narrow(value[NY]), narrow(value[NZ]));
            if (uvs) mesh.uvs.emplace_back(narrow(value[U]), narrow(value[V]));
        }
    }

    template <typename Source>
    void read_faces(Source &src, const PlyElement &e) {
        size_t list = e.properties.size();
        for (size_t i = 0; i < e.properties.size(); ++i) {
            const PlyProperty &p = e.properties[i];
            if (p.name == "vertex_indices" || p.name == "vertex_index") {
                if (!p.is_list)
                    throw_scene_error(at(path, e.line),
                                      "bad PLY header: face property '{}' is not "
                                      "a list",
                                      p.name);
                if (!is_integer(p.type))
                    throw_scene_error(at(path, e.line),
                                      "bad PLY header: face property '{}' has a "
                                      "non-integer index type",
                                      p.name);
                list = i;
                break;
            }
        }
        if (list == e.properties.size())
            throw_scene_error(at(path, e.line), "bad PLY header: the face element has no "
                                                "'vertex_indices' list property");
        const PlyProperty &lp = e.properties[list];
        // A typical face (a triangle) needs a count and three indices.
        const size_t typical = std::is_same_v<Source, AsciiSource>
                                   ? 8
                                   : type_size(lp.count_type) + 3 * type_size(lp.type);
        mesh.indices.reserve(3 *
                             size_t(std::min<uint64_t>(e.count, src.remaining() / typical + 1)));

        std::vector<int64_t> face;
        size_t triangle = mesh.triangle_count();
        for (uint64_t f = 0; f < e.count; ++f) {
            ctx.index = f;
            for (size_t k = 0; k < e.properties.size(); ++k) {
                const PlyProperty &p = e.properties[k];
                if (k != list) {
                    skip_property(src, p);
                    continue;
                }
                const int line = src.next_line();
                const int64_t n = src.read_int(p.count_type, p);
                if (n < 0)
                    throw_scene_error(at(path, line), "face {} has a negative vertex count {}", f,
                                      n);
                if (!src.can_hold(p.type, uint64_t(n))) src.truncated(p);
                face.resize(size_t(n));
                for (auto &idx : face) idx = src.read_int(p.type, p);
                if (n < 3) {
                    ++small_faces;
                    continue;
                }
                for (size_t c = 0; c < face.size(); ++c) {
                    if (face[c] < 0 || uint64_t(face[c]) >= vertex_count)
                        throw_scene_error(at(path, line),
                                          "triangle {} (face {}) refers to vertex {}, but the file "
                                          "has {} vertices",
                                          triangle + (c < 2 ? 0 : c - 2), f, face[c], vertex_count);
                }
                for (size_t c = 1; c + 1 < face.size(); ++c) {
                    mesh.indices.push_back(uint32_t(face[0]));
                    mesh.indices.push_back(uint32_t(face[c]));
                    mesh.indices.push_back(uint32_t(face[c + 1]));
                    ++triangle;
                }
            }
        }
    }

    template <typename Source>
    void skip_element(Source &src, const PlyElement &e) {
        if (e.properties.empty()) return;
        for (uint64_t i = 0; i < e.count; ++i) {
            ctx.index = i;
            for (const PlyProperty &p : e.properties) skip_property(src, p);
        }
    }

    template <typename Source>
    void read_all(Source &src) {
        const PlyElement *vertex = nullptr, *face = nullptr;
        for (const PlyElement &e : header.elements) {
            if (e.name == "vertex" && !vertex) vertex = &e;
            if (e.name == "face" && !face) face = &e;
        }
        if (!vertex) throw_scene_error(at(path), "bad PLY header: no 'vertex' element");
        vertex_count = vertex->count;
        if (vertex_count > uint64_t(UINT32_MAX))
            throw_scene_error(at(path, vertex->line),
                              "vertex count {} exceeds the 32-bit index range", vertex_count);

        for (const PlyElement &e : header.elements) {
            ctx.element = &e;
            if (&e == vertex)
                read_vertices(src, e);
            else if (&e == face)
                read_faces(src, e);
            else
                skip_element(src, e);
        }
        if (!face) log_warn("{}: the PLY file has no 'face' element", path.string());
        if (small_faces > 0)
            log_warn("{}: skipped {} faces with fewer than 3 vertices", path.string(), small_faces);
    }
};

/// Rejects element counts that the rest of the file cannot hold, before anything is reserved.
void check_counts(const fs::path &path, const PlyHeader &header, size_t data_bytes) {
    const bool ascii = header.format == PlyFormat::Ascii;
    // Bytes the data may still need; an ASCII file may lack the final separator.
    uint64_t budget = uint64_t(data_bytes) + (ascii ? 1 : 0);
    for (const PlyElement &e : header.elements) {
        uint64_t min_bytes = 0;
        for (const PlyProperty &p : e.properties)
            min_bytes += ascii ? 2 : type_size(p.is_list ? p.count_type : p.type);
        if (min_bytes == 0 || e.count == 0) continue;
        if (e.count > budget / min_bytes)
            throw_scene_error(at(path, e.line),
                              "element '{}' declares {} entries, but the remaining {} bytes of the "
                              "file can hold at most {}",
                              e.name, e.count, budget - (ascii ? 1 : 0), budget / min_bytes);
        budget -= e.count * min_bytes;
    }
}

} // namespace

MeshData read_ply(const fs::path &path) {
    const std::string data = read_whole_file(path, "mesh file");
    const PlyHeader header = parse_header(path, std::string_view(data.data(), data.size()));
    check_counts(path, header, data.size() - header.data_offset);

    PlyReader reader{path, header, ReadContext{&path}, MeshData{}};
    reader.mesh.name = path.stem().string();
    const char *begin = data.data() + header.data_offset, *end = data.data() + data.size();
    if (header.format == PlyFormat::Ascii) {
        AsciiSource src(begin, end, header.data_line, reader.ctx);
        reader.read_all(src);
    } else {
        const bool big = header.format == PlyFormat::BinaryBigEndian;
        const bool swap = big != (std::endian::native == std::endian::big);
        BinarySource src(begin, end, swap, reader.ctx);
        reader.read_all(src);
    }
    return std::move(reader.mesh);
}

} // namespace speculum
