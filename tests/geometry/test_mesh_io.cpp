// Mesh readers: OBJ, PLY (three encodings) and Mitsuba serialized. Every input is written by the
// tests into a temporary directory.

#include "speculum/core/error.h"
#include "speculum/core/log.h"
#include "speculum/geometry/mesh_io.h"
#include "support/paths.h"

#include <gtest/gtest.h>
#include <zlib.h>

#include <algorithm>
#include <bit>
#include <cmath>
#include <cstring>
#include <fstream>
#include <optional>
#include <string>
#include <vector>

using namespace speculum;
namespace fs = std::filesystem;

namespace {

fs::path write_file(const fs::path &path, const std::string &bytes) {
    std::ofstream out(path, std::ios::binary);
    out.write(bytes.data(), std::streamsize(bytes.size()));
    return path;
}

/// Runs `fn`, expecting a SceneError whose message contains every one of `parts`.
template <typename Fn>
void expect_scene_error(Fn &&fn, const std::vector<std::string> &parts) {
    try {
        fn();
        ADD_FAILURE() << "no SceneError was thrown";
    } catch (const SceneError &e) {
        const std::string msg = e.what();
        for (const std::string &p : parts)
            EXPECT_NE(msg.find(p), std::string::npos)
                << "message \"" << msg << "\" lacks \"" << p << "\"";
    }
}

void expect_vec(const Vec3f &a, float x, float y, float z) {
    EXPECT_FLOAT_EQ(a.x, x);
    EXPECT_FLOAT_EQ(a.y, y);
    EXPECT_FLOAT_EQ(a.z, z);
}

void expect_vec(const Vec2f &a, float x, float y) {
    EXPECT_FLOAT_EQ(a.x, x);
    EXPECT_FLOAT_EQ(a.y, y);
}

// The reference quad used by every format: the unit square in z = 0 facing +z.
const float QuadP[4][3] = {{0, 0, 0}, {1, 0, 0}, {1, 1, 0}, {0, 1, 0}};
const float QuadUV[4][2] = {{0, 0}, {1, 0}, {1, 1}, {0, 1}};

/// Checks a quad read as vertices 0..3 in order, triangles (0 1 2) (0 2 3).
void expect_quad(const MeshData &m, bool normals, bool uvs, bool flipped_v = false) {
    ASSERT_EQ(m.vertex_count(), 4u);
    ASSERT_EQ(m.triangle_count(), 2u);
    for (int i = 0; i < 4; ++i) expect_vec(m.positions[i], QuadP[i][0], QuadP[i][1], QuadP[i][2]);
    if (normals) {
        ASSERT_EQ(m.normals.size(), 4u);
        for (int i = 0; i < 4; ++i) expect_vec(m.normals[i], 0, 0, 1);
    } else {
        EXPECT_TRUE(m.normals.empty());
    }
    if (uvs) {
        ASSERT_EQ(m.uvs.size(), 4u);
        for (int i = 0; i < 4; ++i)
            expect_vec(m.uvs[i], QuadUV[i][0], flipped_v ? 1 - QuadUV[i][1] : QuadUV[i][1]);
    } else {
        EXPECT_TRUE(m.uvs.empty());
    }
    EXPECT_EQ(m.indices, (std::vector<uint32_t>{0, 1, 2, 0, 2, 3}));
}

// ---- OBJ -----------------------------------------------------------------------------------

const char *QuadObj = "# quad\n"
                      "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\n"
                      "vt 0 0\nvt 1 0\nvt 1 1\nvt 0 1\n"
                      "vn 0 0 1\n"
                      "f 1/1/1 2/2/1 3/3/1 4/4/1\n";

TEST(ObjReader, QuadWithNormalsAndUvs) {
    const fs::path dir = test::temp_dir("obj_quad");
    const fs::path p = write_file(dir / "quad.obj", QuadObj);
    expect_quad(read_obj(p), true, true, /*flipped_v=*/true);
    expect_quad(read_obj(p, ObjOptions{.flip_tex_coords = false}), true, true, false);
    EXPECT_EQ(read_obj(p).name, "quad");
}

TEST(ObjReader, MergesGroupsAndDeindexesTriples) {
    const fs::path dir = test::temp_dir("obj_groups");
    // An object and a group, merged; negative (relative) indices. Position 1 is used with two
    // different uvs (two output vertices); position 3 with the same triple twice (one vertex).
    const fs::path p = write_file(dir / "groups.obj", "o first\n"
                                                      "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\n"
                                                      "vt 0 0\nvt 1 0\nvt 1 1\nvt 0.5 0.5\n"
                                                      "vn 0 0 1\n"
                                                      "f 1/1/1 2/2/1 3/3/1\n"
                                                      "g second\n"
                                                      "f -4/-1/-1 3/3/1 -1/4/1\n");
    const MeshData m = read_obj(p, ObjOptions{.flip_tex_coords = false});
    ASSERT_EQ(m.triangle_count(), 2u);
    ASSERT_EQ(m.vertex_count(), 5u);
    ASSERT_EQ(m.normals.size(), 5u);
    ASSERT_EQ(m.uvs.size(), 5u);
    EXPECT_EQ(m.indices, (std::vector<uint32_t>{0, 1, 2, 3, 2, 4}));
    expect_vec(m.positions[3], 0, 0, 0);
    expect_vec(m.uvs[3], 0.5f, 0.5f);
    expect_vec(m.positions[4], 0, 1, 0);
    expect_vec(m.uvs[4], 0.5f, 0.5f);
}

TEST(ObjReader, PolygonsBecomeFans) {
    const fs::path dir = test::temp_dir("obj_fan");
    const fs::path p = write_file(dir / "pentagon.obj", "v 0 0 0\nv 2 0 0\nv 3 1 0\nv 1 2 0\n"
                                                        "v -1 1 0\nf 1 2 3 4 5\n");
    const MeshData m = read_obj(p);
    EXPECT_EQ(m.indices, (std::vector<uint32_t>{0, 1, 2, 0, 2, 3, 0, 3, 4}));
    EXPECT_TRUE(m.normals.empty());
    EXPECT_TRUE(m.uvs.empty());
}

TEST(ObjReader, PartialAttributesAreDroppedWithOneWarning) {
    const fs::path dir = test::temp_dir("obj_partial");
    const fs::path p = write_file(dir / "partial.obj", "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\n"
                                                       "vt 0 0\nvn 0 0 1\n"
                                                       "f 1/1/1 2/1/1 3/1/1\nf 1 3 4\nf 1 3 4\n");
    const size_t before = warning_count();
    const MeshData m = read_obj(p);
    EXPECT_EQ(warning_count() - before, 2u); // one for normals, one for uvs
    EXPECT_TRUE(m.normals.empty());
    EXPECT_TRUE(m.uvs.empty());
    // Without the attributes, equal positions merge: 4 vertices.
    EXPECT_EQ(m.vertex_count(), 4u);
    EXPECT_EQ(m.indices, (std::vector<uint32_t>{0, 1, 2, 0, 2, 3, 0, 2, 3}));
}

TEST(ObjReader, DegenerateTrianglesAreKept) {
    const fs::path dir = test::temp_dir("obj_degenerate");
    const fs::path p = write_file(dir / "degenerate.obj", "v 0 0 0\nv 1 0 0\nf 1 2 2\n");
    EXPECT_EQ(read_obj(p).triangle_count(), 1u);
}

TEST(ObjReader, Errors) {
    const fs::path dir = test::temp_dir("obj_errors");
    expect_scene_error([&] { read_obj(dir / "missing.obj"); }, {"missing.obj", "not found"});

    const fs::path range = write_file(dir / "range.obj", "v 0 0 0\nv 1 0 0\nv 1 1 0\n"
                                                         "f 1 2 3\n# comment\nf 1 3 9\n");
    expect_scene_error([&] { read_obj(range); },
                       {"range.obj:6:", "triangle 1", "vertex position 9", "only 3"});

    const fs::path normal = write_file(dir / "normal.obj", "v 0 0 0\nv 1 0 0\nv 1 1 0\nvn 0 0 1\n"
                                                           "f 1//1 2//1 3//4\n");
    expect_scene_error([&] { read_obj(normal); }, {"normal.obj:5:", "triangle 0", "normal 4"});

    const fs::path inf =
        write_file(dir / "overflow.obj", "v 0 0 0\nv 1e39 0 0\nv 1 1 0\nf 1 2 3\n");
    expect_scene_error([&] { read_obj(inf); }, {"overflow.obj:2:", "vertex 2", "inf"});

    const fs::path nan = write_file(dir / "nan.obj", "v 0 0 0\nv 1 0 0\nv 1 nan 0\nf 1 2 3\n");
    expect_scene_error([&] { read_obj(nan); }, {"nan.obj:3:", "vertex 3", "nan"});

    const fs::path zero = write_file(dir / "zero.obj", "v 0 0 0\nv 1 0 0\nv 1 1 0\nf 0 1 2\n");
    expect_scene_error([&] { read_obj(zero); }, {"zero.obj:4:", "zero value"});

    expect_scene_error([&] { read_obj(dir); }, {"obj_errors", "not a regular file"});
}

TEST(ObjReader, SharedScenes) {
    const auto scenes = test::shared_scenes_dir();
    if (!scenes) GTEST_SKIP() << "../shared/scenes is absent";
    int files = 0;
    for (const auto &entry : fs::recursive_directory_iterator(*scenes)) {
        if (!entry.is_regular_file() || entry.path().extension() != ".obj") continue;
        SCOPED_TRACE(entry.path().string());
        const MeshData m = read_obj(entry.path());
        EXPECT_GT(m.vertex_count(), 0u);
        EXPECT_GT(m.triangle_count(), 0u);
        EXPECT_TRUE(m.normals.empty() || m.normals.size() == m.vertex_count());
        EXPECT_TRUE(m.uvs.empty() || m.uvs.size() == m.vertex_count());
        bool finite = true;
        for (const Vec3f &q : m.positions) finite = finite && is_finite(q);
        EXPECT_TRUE(finite);
        uint32_t max_index = 0;
        for (uint32_t i : m.indices) max_index = std::max(max_index, i);
        EXPECT_LT(max_index, m.vertex_count());
        ++files;
    }
    EXPECT_GT(files, 0);
}

// ---- PLY -----------------------------------------------------------------------------------

enum class Enc { Ascii, LittleEndian, BigEndian };

/// Writes PLY data values in one of the three encodings.
class PlyData {
public:
    explicit PlyData(Enc enc) : m_enc(enc) {}

    template <typename T>
    PlyData &put(T value) {
        if (m_enc == Enc::Ascii) {
            if constexpr (sizeof(T) == 1)
                m_out += std::to_string(int(value));
            else
                m_out += fmt::format("{}", value);
            m_out += ' ';
            return *this;
        }
        unsigned char b[sizeof(T)];
        std::memcpy(b, &value, sizeof(T));
        if (m_enc == Enc::BigEndian) std::reverse(b, b + sizeof(T));
        m_out.append(reinterpret_cast<const char *>(b), sizeof(T));
        return *this;
    }
    PlyData &end_line() {
        if (m_enc == Enc::Ascii) m_out += '\n';
        return *this;
    }
    const std::string &str() const { return m_out; }

private:
    Enc m_enc;
    std::string m_out;
};

const char *format_name(Enc e) {
    return e == Enc::Ascii          ? "ascii"
           : e == Enc::LittleEndian ? "binary_little_endian"
                                    : "binary_big_endian";
}

/// The quad with normals, uvs, a skipped scalar property between them (uchar), a skipped list
/// property, a skipped element and a face element with an extra property.
std::string quad_ply(Enc enc) {
    std::string h =
        fmt::format("ply\nformat {} 1.0\ncomment written by the test\n", format_name(enc));
    h += "element vertex 4\n"
         "property float x\nproperty float y\nproperty float z\n"
         "property uchar red\n"
         "property float nx\nproperty float ny\nproperty float nz\n"
         "property list uchar short extra_list\n"
         "property double u\nproperty float32 v\n"
         "element material 2\nproperty int16 id\nproperty float64 shine\n"
         "element face 1\n"
         "property uint8 flags\n"
         "property list uchar int vertex_indices\n"
         "property float quality\n"
         "end_header\n";
    PlyData d(enc);
    for (int i = 0; i < 4; ++i) {
        d.put(QuadP[i][0]).put(QuadP[i][1]).put(QuadP[i][2]).put(uint8_t(200 + i));
        d.put(0.0f).put(0.0f).put(1.0f);
        d.put(uint8_t(2)).put(int16_t(-7)).put(int16_t(300));
        d.put(double(QuadUV[i][0])).put(QuadUV[i][1]).end_line();
    }
    d.put(int16_t(1)).put(0.5).end_line().put(int16_t(2)).put(0.25).end_line();
    d.put(uint8_t(9))
        .put(uint8_t(4))
        .put(int32_t(0))
        .put(int32_t(1))
        .put(int32_t(2))
        .put(int32_t(3));
    d.put(1.5f).end_line();
    return h + d.str();
}

TEST(PlyReader, QuadInAllEncodings) {
    const fs::path dir = test::temp_dir("ply_quad");
    for (Enc enc : {Enc::Ascii, Enc::LittleEndian, Enc::BigEndian}) {
        SCOPED_TRACE(format_name(enc));
        const fs::path p =
            write_file(dir / fmt::format("quad_{}.ply", format_name(enc)), quad_ply(enc));
        expect_quad(read_ply(p), true, true);
    }
}

TEST(PlyReader, AlternativeNamesAndTypes) {
    const fs::path dir = test::temp_dir("ply_types");
    for (Enc enc : {Enc::Ascii, Enc::LittleEndian, Enc::BigEndian}) {
        SCOPED_TRACE(format_name(enc));
        std::string h = fmt::format("ply\r\nformat {} 1.0\r\n", format_name(enc));
        h += "element vertex 4\r\nproperty double x\r\nproperty int16 y\r\nproperty uint z\r\n"
             "property float s\r\nproperty float t\r\n"
             "element face 1\r\nproperty list ushort uint32 vertex_index\r\nend_header\r\n";
        PlyData d(enc);
        for (int i = 0; i < 4; ++i)
            d.put(double(QuadP[i][0]))
                .put(int16_t(QuadP[i][1]))
                .put(uint32_t(QuadP[i][2]))
                .put(QuadUV[i][0])
                .put(QuadUV[i][1])
                .end_line();
        d.put(uint16_t(4)).put(uint32_t(0)).put(uint32_t(1)).put(uint32_t(2)).put(uint32_t(3));
        const fs::path p =
            write_file(dir / fmt::format("types_{}.ply", format_name(enc)), h + d.str());
        expect_quad(read_ply(p), false, true);
    }
}

TEST(PlyReader, Errors) {
    const fs::path dir = test::temp_dir("ply_errors");
    expect_scene_error([&] { read_ply(dir / "missing.ply"); }, {"missing.ply", "not found"});

    // Truncated binary data.
    std::string le = quad_ply(Enc::LittleEndian);
    const fs::path cut = write_file(dir / "cut.ply", le.substr(0, le.size() - 6));
    expect_scene_error([&] { read_ply(cut); }, {"cut.ply", "truncated", "face 0"});

    // Bad headers.
    const fs::path magic = write_file(dir / "magic.ply", "plx\nformat ascii 1.0\nend_header\n");
    expect_scene_error([&] { read_ply(magic); }, {"magic.ply:1:", "bad PLY header", "'ply'"});
    const fs::path format = write_file(dir / "format.ply", "ply\nformat binary_middle_endian 1.0\n"
                                                           "element vertex 0\nend_header\n");
    expect_scene_error([&] { read_ply(format); }, {"format.ply:2:", "binary_middle_endian"});
    const fs::path type = write_file(dir / "type.ply", "ply\nformat ascii 1.0\nelement vertex 1\n"
                                                       "property float128 x\nend_header\n");
    expect_scene_error([&] { read_ply(type); }, {"type.ply:4:", "float128"});
    const fs::path noend =
        write_file(dir / "noend.ply", "ply\nformat ascii 1.0\nelement vertex 1\n");
    expect_scene_error([&] { read_ply(noend); }, {"noend.ply", "end_header"});
    const fs::path noxyz = write_file(dir / "noxyz.ply", "ply\nformat ascii 1.0\nelement vertex 1\n"
                                                         "property float x\nproperty float y\n"
                                                         "end_header\n1 2\n");
    expect_scene_error([&] { read_ply(noxyz); }, {"noxyz.ply:3:", "x, y, z"});

    const std::string ascii_head = "ply\nformat ascii 1.0\nelement vertex 4\nproperty float x\n"
                                   "property float y\nproperty float z\nelement face 2\n"
                                   "property list uchar int vertex_indices\nend_header\n";
    // Index out of range, ASCII (line 15) and binary.
    const fs::path range = write_file(dir / "range.ply", ascii_head + "0 0 0\n1 0 0\n1 1 0\n0 1 0\n"
                                                                      "3 0 1 2\n4 0 2 3 7\n");
    expect_scene_error([&] { read_ply(range); },
                       {"range.ply:15:", "triangle 2", "face 1", "vertex 7", "4 vertices"});
    {
        std::string h = "ply\nformat binary_big_endian 1.0\nelement vertex 3\nproperty float x\n"
                        "property float y\nproperty float z\nelement face 1\n"
                        "property list uchar int vertex_indices\nend_header\n";
        PlyData d(Enc::BigEndian);
        for (int i = 0; i < 3; ++i) d.put(QuadP[i][0]).put(QuadP[i][1]).put(QuadP[i][2]);
        d.put(uint8_t(3)).put(int32_t(0)).put(int32_t(-5)).put(int32_t(2));
        const fs::path p = write_file(dir / "range_be.ply", h + d.str());
        expect_scene_error([&] { read_ply(p); }, {"range_be.ply", "triangle 0", "vertex -5"});
    }
    // Non-finite position.
    const fs::path nan = write_file(dir / "nan.ply", ascii_head + "0 0 0\n1 0 0\n1 nan 0\n0 1 0\n"
                                                                  "3 0 1 2\n3 0 2 3\n");
    expect_scene_error([&] { read_ply(nan); }, {"nan.ply:12:", "vertex 2", "nan"});
    const fs::path inf = write_file(dir / "inf.ply", ascii_head + "0 0 0\n1 0 0\n1 1 0\n0 1e39 0\n"
                                                                  "3 0 1 2\n3 0 2 3\n");
    expect_scene_error([&] { read_ply(inf); }, {"inf.ply:13:", "vertex 3"});
    // Invalid ASCII token.
    const fs::path bad = write_file(dir / "bad.ply", ascii_head + "0 0 0\n1 0 0\n1 1 zz\n0 1 0\n"
                                                                  "3 0 1 2\n3 0 2 3\n");
    expect_scene_error([&] { read_ply(bad); }, {"bad.ply:12:", "'zz'", "vertex 2"});
    // Counts that the file cannot hold are rejected before reserving.
    const fs::path huge =
        write_file(dir / "huge.ply", "ply\nformat binary_little_endian 1.0\n"
                                     "element vertex 4000000000\nproperty float x\n"
                                     "property float y\nproperty float z\n"
                                     "end_header\n0123456789ab");
    expect_scene_error([&] { read_ply(huge); }, {"huge.ply:3:", "4000000000", "12 bytes"});
    std::string huge_head = ascii_head;
    huge_head.replace(huge_head.find("face 2"), 6, "face 9000000000000");
    const fs::path huge_faces =
        write_file(dir / "huge_faces.ply", huge_head + "0 0 0\n1 0 0\n1 1 0\n0 1 0\n3 0 1 2\n");
    expect_scene_error([&] { read_ply(huge_faces); }, {"huge_faces.ply:7:", "9000000000000"});
    // A huge list length inside a face.
    {
        std::string h = "ply\nformat binary_little_endian 1.0\nelement vertex 3\nproperty float x\n"
                        "property float y\nproperty float z\nelement face 1\n"
                        "property list uint int vertex_indices\nend_header\n";
        PlyData d(Enc::LittleEndian);
        for (int i = 0; i < 3; ++i) d.put(QuadP[i][0]).put(QuadP[i][1]).put(QuadP[i][2]);
        d.put(uint32_t(3000000000u)).put(int32_t(0));
        const fs::path p = write_file(dir / "long_list.ply", h + d.str());
        expect_scene_error([&] { read_ply(p); }, {"long_list.ply", "truncated", "vertex_indices"});
    }
}

// ---- Serialized ----------------------------------------------------------------------------

struct SerializedShape {
    std::string name;
    bool dbl = false;
    std::vector<float> positions, normals, uvs, colors;
    std::vector<uint32_t> indices;
    uint32_t extra_flags = 0;
    // Overrides for corrupt files.
    std::optional<uint64_t> vertex_count, triangle_count;
    size_t cut_compressed = 0; ///< Bytes to drop from the end of the compressed stream.
};

template <typename T>
void append(std::string &s, T v) {
    s.append(reinterpret_cast<const char *>(&v), sizeof(T));
}

std::string encode_shape(const SerializedShape &sh, uint16_t version) {
    std::string raw;
    uint32_t flags = (sh.dbl ? 0x2000u : 0x1000u) | sh.extra_flags;
    if (!sh.normals.empty()) flags |= 0x0001;
    if (!sh.uvs.empty()) flags |= 0x0002;
    if (!sh.colors.empty()) flags |= 0x0008;
    append(raw, flags);
    if (version == 4) raw += sh.name + '\0';
    append(raw, sh.vertex_count.value_or(sh.positions.size() / 3));
    append(raw, sh.triangle_count.value_or(sh.indices.size() / 3));
    for (const auto *arr : {&sh.positions, &sh.normals, &sh.uvs, &sh.colors})
        for (float f : *arr) {
            if (sh.dbl)
                append(raw, double(f));
            else
                append(raw, f);
        }
    for (uint32_t i : sh.indices) append(raw, i);

    uLongf size = compressBound(uLong(raw.size()));
    std::string z(size, '\0');
    EXPECT_EQ(compress(reinterpret_cast<Bytef *>(z.data()), &size,
                       reinterpret_cast<const Bytef *>(raw.data()), uLong(raw.size())),
              Z_OK);
    z.resize(size - sh.cut_compressed);
    std::string out;
    append(out, uint16_t(0x041C));
    append(out, version);
    return out + z;
}

std::string encode_file(const std::vector<SerializedShape> &shapes, uint16_t version = 4) {
    std::string file;
    std::vector<uint64_t> offsets;
    for (const auto &sh : shapes) {
        offsets.push_back(file.size());
        file += encode_shape(sh, version);
    }
    for (uint64_t o : offsets) {
        if (version == 4)
            append(file, o);
        else
            append(file, uint32_t(o));
    }
    append(file, uint32_t(shapes.size()));
    return file;
}

SerializedShape quad_shape(bool dbl, bool normals, bool uvs) {
    SerializedShape sh;
    sh.name = dbl ? "double quad" : "single quad";
    sh.dbl = dbl;
    for (int i = 0; i < 4; ++i) {
        sh.positions.insert(sh.positions.end(), QuadP[i], QuadP[i] + 3);
        if (normals) sh.normals.insert(sh.normals.end(), {0, 0, 1});
        if (uvs) sh.uvs.insert(sh.uvs.end(), QuadUV[i], QuadUV[i] + 2);
    }
    sh.indices = {0, 1, 2, 0, 2, 3};
    return sh;
}

TEST(SerializedReader, TwoShapesSingleAndDouble) {
    const fs::path dir = test::temp_dir("serialized_two");
    SerializedShape second = quad_shape(true, false, true);
    second.colors.assign(12, 0.5f); // skipped
    const fs::path p =
        write_file(dir / "two.serialized", encode_file({quad_shape(false, true, true), second}));
    EXPECT_EQ(serialized_shape_count(p), 2);
    const MeshData a = read_serialized(p, 0);
    EXPECT_EQ(a.name, "single quad");
    expect_quad(a, true, true);
    const MeshData b = read_serialized(p, 1);
    EXPECT_EQ(b.name, "double quad");
    expect_quad(b, false, true);
}

TEST(SerializedReader, Version3) {
    const fs::path dir = test::temp_dir("serialized_v3");
    const fs::path p =
        write_file(dir / "old.serialized",
                   encode_file({quad_shape(true, true, false), quad_shape(false, true, true)}, 3));
    EXPECT_EQ(serialized_shape_count(p), 2);
    const MeshData a = read_serialized(p, 0);
    EXPECT_EQ(a.name, "old"); // version 3 stores no name
    expect_quad(a, true, false);
    expect_quad(read_serialized(p, 1), true, true);
}

TEST(SerializedReader, Errors) {
    const fs::path dir = test::temp_dir("serialized_errors");
    expect_scene_error([&] { read_serialized(dir / "missing.serialized"); },
                       {"missing.serialized", "not found"});

    const fs::path two =
        write_file(dir / "two.serialized",
                   encode_file({quad_shape(false, true, true), quad_shape(true, true, true)}));
    expect_scene_error([&] { read_serialized(two, 2); },
                       {"two.serialized", "shape index 2", "2 shapes"});
    expect_scene_error([&] { read_serialized(two, -1); },
                       {"two.serialized", "shape index -1", "2 shapes"});

    std::string bytes = encode_file({quad_shape(false, true, true)});
    bytes[0] = 0x34;
    bytes[1] = 0x12;
    const fs::path id = write_file(dir / "id.serialized", bytes);
    expect_scene_error([&] { read_serialized(id); }, {"id.serialized", "bad header", "0x1234"});
    bytes = encode_file({quad_shape(false, true, true)});
    bytes[2] = 7;
    const fs::path version = write_file(dir / "version.serialized", bytes);
    expect_scene_error([&] { read_serialized(version); }, {"version.serialized", "version 7"});
    expect_scene_error([&] { read_serialized(write_file(dir / "tiny.serialized", "\x1c\x04")); },
                       {"tiny.serialized", "truncated"});

    SerializedShape cut = quad_shape(false, true, true);
    cut.cut_compressed = 12;
    const fs::path truncated = write_file(dir / "truncated.serialized", encode_file({cut}));
    expect_scene_error([&] { read_serialized(truncated); }, {"truncated.serialized", "truncated"});

    SerializedShape range = quad_shape(false, true, true);
    range.indices[4] = 17;
    const fs::path r =
        write_file(dir / "range.serialized", encode_file({quad_shape(true, false, false), range}));
    expect_scene_error([&] { read_serialized(r, 1); },
                       {"range.serialized", "triangle 1", "vertex 17", "4 vertices"});

    SerializedShape nan = quad_shape(true, true, true);
    nan.positions[7] = std::nanf("");
    const fs::path n = write_file(dir / "nan.serialized", encode_file({nan}));
    expect_scene_error([&] { read_serialized(n); }, {"nan.serialized", "vertex 2", "nan"});

    SerializedShape huge = quad_shape(false, false, false);
    huge.vertex_count = 1000000000000ull;
    const fs::path h = write_file(dir / "huge.serialized", encode_file({huge}));
    expect_scene_error([&] { read_serialized(h); }, {"huge.serialized", "1000000000000"});

    // A dictionary whose count cannot fit the file.
    bytes = encode_file({quad_shape(false, true, true)});
    bytes[bytes.size() - 1] = 0x7f;
    const fs::path dict = write_file(dir / "dict.serialized", bytes);
    expect_scene_error([&] { serialized_shape_count(dict); },
                       {"dict.serialized", "dictionary", "2130706433"});
    expect_quad(read_serialized(dict, 0), true, true); // the first shape needs no dictionary
}

} // namespace
