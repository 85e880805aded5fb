#include "speculum/medium/volume.h"
#include "speculum/core/error.h"
#include "speculum/core/file_io.h"

#include <fmt/format.h>

#include <cmath>
#include <cstring>

namespace speculum {

Bounds3 ConstVolume::bounds() const {
    Bounds3 b;
    b.min = Vec3(-Infinity, -Infinity, -Infinity);
    b.max = Vec3(Infinity, Infinity, Infinity);
    return b;
}

std::string ConstVolume::to_string() const {
    return fmt::format("constvolume[{}, {}, {}]", m_value.r, m_value.g, m_value.b);
}

// --- The .vol reader ---------------------------------------------------------------------------

namespace {

class VolReader {
public:
    VolReader(const std::string &bytes, const std::string &name) : m_bytes(bytes), m_name(name) {}

    [[noreturn]] void fail(const std::string &what) const {
        throw SceneError(SourceLocation{m_name}, fmt::format("invalid volume data file: {}", what));
    }
    void need(size_t n, const char *what) const {
        if (m_bytes.size() - m_pos < n)
            fail(fmt::format("truncated while reading {} (offset {}, file size {})", what, m_pos,
                             m_bytes.size()));
    }
    int32_t read_int(const char *what) {
        need(4, what);
        uint32_t v = 0;
        for (int i = 0; i < 4; ++i) v |= uint32_t(uint8_t(m_bytes[m_pos + i])) << (8 * i);
        m_pos += 4;
        return int32_t(v);
    }
    float read_float(const char *what) {
        const uint32_t bits = uint32_t(read_int(what));
        float f;
        std::memcpy(&f, &bits, 4);
        return f;
    }
    uint8_t read_byte(const char *what) {
        need(1, what);
        return uint8_t(m_bytes[m_pos++]);
    }
    size_t remaining() const { return m_bytes.size() - m_pos; }

private:
    const std::string &m_bytes;
    std::string m_name;
    size_t m_pos = 0;
};

} // namespace

VolGrid parse_vol(const std::string &bytes, const std::string &name) {
    VolReader in(bytes, name);
    if (bytes.size() < 3 || bytes.compare(0, 3, "VOL") != 0)
        in.fail("the file does not start with 'VOL' (not a Mitsuba .vol file)");
    in.need(3, "the header");
    for (int i = 0; i < 3; ++i) in.read_byte("the header");
    const int version = in.read_byte("the version");
    if (version != 3) in.fail(fmt::format("unsupported version {} (expected 3)", version));
    const int encoding = in.read_int("the encoding");
    VolGrid g;
    g.res.x = in.read_int("the x resolution");
    g.res.y = in.read_int("the y resolution");
    g.res.z = in.read_int("the z resolution");
    g.channels = in.read_int("the channel count");
    if (encoding == 2) in.fail("float16 volumes are not supported");
    if (encoding == 4) in.fail("quantised direction volumes are not supported");
    if (encoding != 1 && encoding != 3)
        in.fail(
            fmt::format("unknown encoding {} (1 = float32 and 3 = uint8 are supported)", encoding));
    if (g.channels != 1 && g.channels != 3)
        in.fail(fmt::format("unsupported channel count {} (1 or 3)", g.channels));
    if (g.res.x <= 0 || g.res.y <= 0 || g.res.z <= 0)
        in.fail(fmt::format("invalid resolution {}x{}x{}", g.res.x, g.res.y, g.res.z));
    float box[6];
    for (float &b : box) b = in.read_float("the bounding box");
    g.box.min = Vec3(box[0], box[1], box[2]);
    g.box.max = Vec3(box[3], box[4], box[5]);
    for (float b : box)
        if (!std::isfinite(b)) in.fail("the bounding box is not finite");
    if (!(g.box.max.x > g.box.min.x && g.box.max.y > g.box.min.y && g.box.max.z > g.box.min.z))
        in.fail("the bounding box is empty");

    const size_t bytes_per = encoding == 1 ? 4 : 1;
    // Overflow-safe size check before allocating.
    const unsigned __int128 count =
        (unsigned __int128)size_t(g.res.x) * size_t(g.res.y) * size_t(g.res.z) * size_t(g.channels);
    if (count * bytes_per > in.remaining())
        in.fail(fmt::format("truncated: {}x{}x{} x {} channels need {} bytes of data, the file "
                            "has {}",
                            g.res.x, g.res.y, g.res.z, g.channels,
                            uint64_t(std::min<unsigned __int128>(count * bytes_per, UINT64_MAX)),
                            in.remaining()));
    g.data.resize(size_t(count));
    for (float &v : g.data) {
        v = encoding == 1 ? in.read_float("the data") : float(in.read_byte("the data")) / 255.0f;
        if (!std::isfinite(v)) in.fail("the data contains a non-finite value");
    }
    return g;
}

VolGrid read_vol(const std::filesystem::path &path) {
    return parse_vol(read_whole_file(path, "volume data file"), path.string());
}

// --- Grid volumes --------------------------------------------------------------------------------

GridVolume::GridVolume(VolGrid grid, const Transform &to_world)
    : m_grid(std::move(grid)), m_world_to_volume(to_world.inverse()) {
    const Vec3 ext = m_grid.box.extent();
    for (int i = 0; i < 3; ++i) {
        m_grid_scale[i] = (m_grid.res[i] - 1) / ext[i];
        // The cell edge along axis i, measured in world units (its doc in volume.h).
        Vec3 edge(0, 0, 0);
        edge[i] = ext[i] / (m_grid.res[i] - 1);
        if (m_grid.res[i] > 1) m_step = std::min(m_step, 0.5 * norm(to_world.vector(edge)));
    }
    for (int i = 0; i < 8; ++i)
        m_world_bounds.expand(to_world.point(Vec3(i & 1 ? m_grid.box.max.x : m_grid.box.min.x,
                                                  i & 2 ? m_grid.box.max.y : m_grid.box.min.y,
                                                  i & 4 ? m_grid.box.max.z : m_grid.box.min.z)));
    for (float v : m_grid.data) m_max = std::max(m_max, Float(v));
}

Vec3 GridVolume::to_grid(const Vec3 &p) const {
    const Vec3 q = m_world_to_volume.point(p) - m_grid.box.min;
    return {q.x * m_grid_scale.x, q.y * m_grid_scale.y, q.z * m_grid_scale.z};
}

Float GridVolume::interpolate(const Vec3 &g, int c) const {
    int i0[3];
    Float f[3];
    for (int a = 0; a < 3; ++a) {
        const int n = m_grid.res[a];
        if (!(g[a] >= 0 && g[a] <= n - 1) || n < 2) return 0;
        // The max face belongs to the last cell (Mitsuba returns 0 exactly on it).
        i0[a] = std::min(int(std::floor(g[a])), n - 2);
        f[a] = g[a] - i0[a];
    }
    Float r = 0;
    for (int k = 0; k < 8; ++k) {
        const int dx = k & 1, dy = (k >> 1) & 1, dz = (k >> 2) & 1;
        const Float w = (dx ? f[0] : 1 - f[0]) * (dy ? f[1] : 1 - f[1]) * (dz ? f[2] : 1 - f[2]);
        r += w * m_grid.at(i0[0] + dx, i0[1] + dy, i0[2] + dz, c);
    }
    return r;
}

Float GridVolume::lookup_float(const Vec3 &p) const {
    return interpolate(to_grid(p), 0);
}

Spectrum GridVolume::lookup_spectrum(const Vec3 &p) const {
    const Vec3 g = to_grid(p);
    if (m_grid.channels == 1) return Spectrum(interpolate(g, 0));
    return {interpolate(g, 0), interpolate(g, 1), interpolate(g, 2)};
}

std::string GridVolume::to_string() const {
    return fmt::format("gridvolume[{}x{}x{}, {} channel(s)]", m_grid.res.x, m_grid.res.y,
                       m_grid.res.z, m_grid.channels);
}

} // namespace speculum
