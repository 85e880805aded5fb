// Wavefront OBJ reader on top of tinyobjloader. tinyobjloader parses the statements; this file
// triangulates, de-indexes the separately indexed position / texture coordinate / normal triples
// into shared vertices and validates everything, re-scanning the text for line numbers only when
// it has an error to report.

#include "speculum/core/error.h"
#include "speculum/core/file_io.h"
#include "speculum/core/log.h"
#include "speculum/geometry/mesh_io.h"

#include <tiny_obj_loader.h>

#include <charconv>
#include <climits>
#include <cmath>
#include <cstring>
#include <fstream>
#include <istream>
#include <map>
#include <streambuf>
#include <string_view>
#include <unordered_map>

namespace fs = std::filesystem;

namespace speculum {

namespace {

SourceLocation at(const fs::path &path, int line = 0) {
    return SourceLocation{path.string(), line};
}


/// A read-only std::streambuf over memory, so tinyobjloader can parse the buffer we keep.
class MemoryBuf : public std::streambuf {
public:
    MemoryBuf(const char *begin, const char *end) {
        char *b = const_cast<char *>(begin);
        setg(b, b, const_cast<char *>(end));
    }
};

/// Calls `fn(line_number, line)` for each line, splitting like tinyobjloader does ("\n", "\r\n"
/// or a lone "\r"). `fn` returns false to stop.
template <typename Fn>
void for_each_line(std::string_view text, Fn &&fn) {
    size_t pos = 0;
    int line = 0;
    while (pos < text.size()) {
        size_t end = text.find_first_of("\r\n", pos);
        if (end == std::string_view::npos) end = text.size();
        ++line;
        if (!fn(line, text.substr(pos, end - pos))) return;
        pos = end;
        if (pos < text.size()) {
            if (text[pos] == '\r' && pos + 1 < text.size() && text[pos + 1] == '\n') ++pos;
            ++pos;
        }
    }
}

std::string_view trim_left(std::string_view s) {
    const size_t i = s.find_first_not_of(" \t");
    return i == std::string_view::npos ? std::string_view{} : s.substr(i);
}

/// Whether `line` is the statement `keyword` (e.g. "v" or "f"); if so `args` is the rest.
bool statement_args(std::string_view line, std::string_view keyword, std::string_view &args) {
    line = trim_left(line);
    if (line.size() <= keyword.size() || line.substr(0, keyword.size()) != keyword) return false;
    const char c = line[keyword.size()];
    if (c != ' ' && c != '\t') return false;
    args = line.substr(keyword.size() + 1);
    return true;
}

size_t count_tokens(std::string_view s) {
    size_t n = 0, i = 0;
    while (true) {
        i = s.find_first_not_of(" \t", i);
        if (i == std::string_view::npos) return n;
        ++n;
        i = s.find_first_of(" \t", i);
        if (i == std::string_view::npos) return n;
    }
}

/// 1-based line of the `ordinal`-th (0-based) "v" statement, or 0.
int vertex_line(std::string_view text, size_t ordinal) {
    int result = 0;
    size_t k = 0;
    for_each_line(text, [&](int line, std::string_view s) {
        std::string_view args;
        if (!statement_args(s, "v", args)) return true;
        if (k++ == ordinal) {
            result = line;
            return false;
        }
        return true;
    });
    return result;
}

/// 1-based line of the `ordinal`-th (0-based) face that tinyobjloader keeps (one with at least
/// three corners), or 0.
int face_line(std::string_view text, size_t ordinal) {
    int result = 0;
    size_t k = 0;
    for_each_line(text, [&](int line, std::string_view s) {
        std::string_view args;
        if (!statement_args(s, "f", args) || count_tokens(args) < 3) return true;
        if (k++ == ordinal) {
            result = line;
            return false;
        }
        return true;
    });
    return result;
}

/// Face indices tinyobjloader would overflow silently (it parses them into an int without a range
/// check, so a huge index can wrap into a valid one): each '/'-separated number of an "f"
/// statement must fit in 32 bits.
void check_face_index_range(const fs::path &path, int line, std::string_view args) {
    size_t i = 0;
    while ((i = args.find_first_of("0123456789", i)) != std::string_view::npos) {
        size_t e = args.find_first_not_of("0123456789", i);
        if (e == std::string_view::npos) e = args.size();
        if (e - i > 10 || std::stoll(std::string(args.substr(i, e - i))) > INT32_MAX)
            throw_scene_error(at(path, line), "face index '{}' is out of range",
                              args.substr(i, e - i));
        i = e;
    }
}

/// tinyobjloader reads "nan" and "inf" as 0, and a missing coordinate as 0; find such position
/// values (and out-of-range face indices) before it hides them.
void check_textual_non_finite(const fs::path &path, std::string_view text) {
    size_t ordinal = 0, short_vertices = 0;
    int first_short_line = 0;
    for_each_line(text, [&](int line, std::string_view s) {
        std::string_view args;
        if (statement_args(s, "f", args)) {
            check_face_index_range(path, line, args);
            return true;
        }
        if (!statement_args(s, "v", args)) return true;
        if (count_tokens(args) < 3 && short_vertices++ == 0) first_short_line = line;
        size_t i = 0;
        for (int c = 0; c < 3; ++c) {
            i = args.find_first_not_of(" \t", i);
            if (i == std::string_view::npos) break;
            size_t e = args.find_first_of(" \t", i);
            if (e == std::string_view::npos) e = args.size();
            const std::string_view tok = args.substr(i, e - i);
            const bool letters = tok.find_first_of("aAiInN") != std::string_view::npos;
            if (letters) {
                double value = 0;
                const char *b = tok.data(), *end = tok.data() + tok.size();
                if (*b == '+') ++b;
                auto [p, ec] = std::from_chars(b, end, value);
                if (ec == std::errc() && !std::isfinite(value))
                    throw_scene_error(at(path, line),
                                      "vertex {} has a non-finite position coordinate '{}'",
                                      ordinal + 1, tok);
            }
            i = e;
        }
        ++ordinal;
        return true;
    });
    if (short_vertices > 0)
        log_warn("{}:{}: {} vertex position(s) have fewer than 3 coordinates (missing ones are "
                 "read as 0; is the file truncated?)",
                 path.string(), first_short_line, short_vertices);
}

std::string trim(std::string s) {
    while (!s.empty() &&
           (s.back() == '\n' || s.back() == '\r' || s.back() == ' ' || s.back() == '.'))
        s.pop_back();
    return s;
}

/// The number after "line " in a tinyobjloader message, or 0.
int line_from_message(const std::string &msg) {
    const size_t p = msg.find("line ");
    if (p == std::string::npos) return 0;
    int line = 0;
    std::from_chars(msg.data() + p + 5, msg.data() + msg.size(), line);
    return line;
}

/// Forwards tinyobjloader's warnings, once per distinct message, leaving out the ones about
/// materials (materials are not read here).
void forward_warnings(const fs::path &path, const std::string &warn) {
    std::map<std::string, int> counts;
    size_t pos = 0;
    while (pos < warn.size()) {
        size_t end = warn.find('\n', pos);
        if (end == std::string::npos) end = warn.size();
        std::string msg = trim(warn.substr(pos, end - pos));
        pos = end + 1;
        if (msg.empty() || msg.find(".mtl") != std::string::npos ||
            msg.find("Empty group name") != std::string::npos)
            continue;
        ++counts[msg];
    }
    for (const auto &[msg, n] : counts) {
        if (n > 1)
            log_warn("{}: {} ({} times)", path.string(), msg, n);
        else
            log_warn("{}: {}", path.string(), msg);
    }
}

struct CornerKey {
    int v, vt, vn;
    bool operator==(const CornerKey &o) const = default;
};

struct CornerKeyHash {
    size_t operator()(const CornerKey &k) const {
        uint64_t h = uint64_t(uint32_t(k.v)) * 0x9E3779B97F4A7C15ull;
        h ^= (uint64_t(uint32_t(k.vt)) + 0x632BE59BD9B4E019ull + (h << 6) + (h >> 2));
        h ^= (uint64_t(uint32_t(k.vn)) * 0xC2B2AE3D27D4EB4Full + (h << 6) + (h >> 2));
        return size_t(h ^ (h >> 31));
    }
};

} // namespace

MeshData read_obj(const fs::path &path, const ObjOptions &opts) {
    const std::string text = read_whole_file(path, "mesh file");
    check_textual_non_finite(path, text);

    tinyobj::attrib_t attrib;
    std::vector<tinyobj::shape_t> shapes;
    std::vector<tinyobj::material_t> materials;
    std::string warn, err;
    {
        MemoryBuf buf(text.data(), text.data() + text.size());
        std::istream in(&buf);
        // No material reader (materials come from the scene file) and no triangulation:
        // tinyobjloader would silently drop quads with bad indices; fans are made below.
        const bool ok = tinyobj::LoadObj(&attrib, &shapes, &materials, &warn, &err, &in, nullptr,
                                         /*triangulate=*/false, /*default_vcols_fallback=*/false);
        if (!ok) {
            const std::string msg = trim(err.empty() ? std::string("parse error") : err);
            throw_scene_error(at(path, line_from_message(msg)), "invalid OBJ file: {}", msg);
        }
    }

    const size_t n_pos = attrib.vertices.size() / 3;
    const size_t n_nrm = attrib.normals.size() / 3;
    const size_t n_tex = attrib.texcoords.size() / 2;

    // Which attributes every face corner has.
    size_t corners = 0, with_normal = 0, with_uv = 0, triangles = 0;
    for (const auto &shape : shapes) {
        size_t face_vertex_sum = 0;
        for (unsigned char fv : shape.mesh.num_face_vertices) {
            face_vertex_sum += fv;
            triangles += fv >= 3 ? fv - 2 : 0;
        }
        if (face_vertex_sum != shape.mesh.indices.size())
            throw_scene_error(at(path),
                              "a face in group '{}' has more than 255 vertices, which "
                              "is not supported",
                              shape.name);
        for (const auto &idx : shape.mesh.indices) {
            ++corners;
            with_normal += idx.normal_index >= 0;
            with_uv += idx.texcoord_index >= 0;
        }
    }
    bool use_normals = with_normal > 0 && with_normal == corners;
    bool use_uvs = with_uv > 0 && with_uv == corners;
    if (with_normal > 0 && !use_normals)
        log_warn("{}: only {} of {} face corners have a normal; ignoring the file's normals",
                 path.string(), with_normal, corners);
    if (with_uv > 0 && !use_uvs)
        log_warn("{}: only {} of {} face corners have a texture coordinate; ignoring the file's "
                 "texture coordinates",
                 path.string(), with_uv, corners);

    MeshData mesh;
    mesh.name = path.stem().string();
    std::unordered_map<CornerKey, uint32_t, CornerKeyHash> vertex_of;
    vertex_of.reserve(std::min(corners, n_pos * 2 + 16));
    mesh.positions.reserve(std::min(corners, n_pos * 2 + 16));
    mesh.indices.reserve(triangles * 3);

    size_t face_ordinal = 0, triangle = 0;
    std::vector<uint32_t> face;
    for (const auto &shape : shapes) {
        size_t offset = 0;
        for (unsigned char fv : shape.mesh.num_face_vertices) {
            face.clear();
            for (size_t k = 0; k < fv; ++k) {
                const tinyobj::index_t &idx = shape.mesh.indices[offset + k];
                // Triangle of the fan that first uses corner k.
                const size_t tri = triangle + (k < 2 ? 0 : k - 2);
                auto fail = [&](const char *what, int index, size_t count) {
                    throw_scene_error(at(path, face_line(text, face_ordinal)),
                                      "triangle {} refers to {} {}, but the file defines only {}",
                                      tri, what, int64_t(index) + 1, count);
                };
                if (idx.vertex_index < 0 || size_t(idx.vertex_index) >= n_pos)
                    fail("vertex position", idx.vertex_index, n_pos);
                if (use_normals && size_t(idx.normal_index) >= n_nrm)
                    fail("normal", idx.normal_index, n_nrm);
                if (use_uvs && size_t(idx.texcoord_index) >= n_tex)
                    fail("texture coordinate", idx.texcoord_index, n_tex);

                const CornerKey key{idx.vertex_index, use_uvs ? idx.texcoord_index : -1,
                                    use_normals ? idx.normal_index : -1};
                auto [it, inserted] = vertex_of.try_emplace(key, uint32_t(mesh.positions.size()));
                if (inserted) {
                    if (mesh.positions.size() >= size_t(UINT32_MAX))
                        throw_scene_error(at(path), "too many vertices for 32-bit indices");
                    const float *p = &attrib.vertices[3 * size_t(key.v)];
                    const Vec3f pos(p[0], p[1], p[2]);
                    if (!is_finite(pos))
                        throw_scene_error(at(path, vertex_line(text, size_t(key.v))),
                                          "vertex {} has a non-finite position ({}, {}, {})",
                                          key.v + 1, pos.x, pos.y, pos.z);
                    mesh.positions.push_back(pos);
                    if (use_normals) {
                        const float *n = &attrib.normals[3 * size_t(key.vn)];
                        mesh.normals.emplace_back(n[0], n[1], n[2]);
                    }
                    if (use_uvs) {
                        const float *t = &attrib.texcoords[2 * size_t(key.vt)];
                        mesh.uvs.emplace_back(t[0], opts.flip_tex_coords ? 1.0f - t[1] : t[1]);
                    }
                }
                face.push_back(it->second);
            }
            for (size_t k = 1; k + 1 < face.size(); ++k) {
                mesh.indices.push_back(face[0]);
                mesh.indices.push_back(face[k]);
                mesh.indices.push_back(face[k + 1]);
                ++triangle;
            }
            offset += fv;
            ++face_ordinal;
        }
    }

    if (!err.empty()) forward_warnings(path, err);
    forward_warnings(path, warn);
    if (mesh.indices.empty()) log_warn("{}: the OBJ file contains no faces", path.string());
    return mesh;
}

} // namespace speculum
