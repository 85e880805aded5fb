// The OpenVDB reader (CMake option SPECULUM_OPENVDB): the only file of the build that includes
// OpenVDB's headers. A float or double grid (one channel; grids saved as half are read as float)
// or a float/double 3-vector grid (three channels, a colour) becomes a dense node grid (VdbGrid,
// see volume.h for the conventions) that GridVolume samples exactly as a `.vol` grid, so the
// heterogeneous medium's exact per-cell integration and its majorant (the grid's max) hold
// unchanged.

#include "speculum/core/error.h"
#include "speculum/core/log.h"
#include "speculum/medium/volume.h"

#include <fmt/format.h>
#include <openvdb/io/Stream.h>
#include <openvdb/openvdb.h>

#include <algorithm>
#include <cmath>
#include <fstream>
#include <iterator>
#include <mutex>
#include <sstream>
#include <type_traits>
#include <vector>

namespace speculum {

namespace {

/// The most values (nodes times channels) a dense copy may have (4 GiB of float32).
constexpr uint64_t MaxValues = uint64_t(1) << 30;

[[noreturn]] void fail(const std::filesystem::path &path, const std::string &what) {
    throw SceneError(SourceLocation{path.string()}, what);
}

/// Number of channels a grid of OpenVDB value type `type` becomes: 1 for float and double
/// scalars (OpenVDB reads grids saved as half as float grids), 3 for float and double vectors
/// (a colour, e.g. an albedo), 0 for anything else.
int channels_of(const openvdb::GridBase &g) {
    if (g.isType<openvdb::FloatGrid>() || g.isType<openvdb::DoubleGrid>()) return 1;
    if (g.isType<openvdb::Vec3SGrid>() || g.isType<openvdb::Vec3DGrid>()) return 3;
    return 0;
}

/// Opens the file and reads the chosen grid: the one named `name`, a scalar or vector grid
/// (empty name: the scalar grid "density", else the first scalar grid).
openvdb::GridBase::Ptr read_grid(const std::filesystem::path &path, const std::string &name) {
    static std::once_flag init;
    std::call_once(init, [] { openvdb::initialize(); });
    try {
        // The whole file is read into memory and parsed from a stream that throws on a read
        // past its end: OpenVDB does not check its reads, so on a truncated file it would
        // otherwise take a compressed block's size from bytes it never read (OpenVDB 10.0.1
        // then allocates ~100 TB) instead of failing.
        std::ifstream f(path, std::ios::binary);
        if (!f) fail(path, "cannot open the file");
        std::string bytes((std::istreambuf_iterator<char>(f)), std::istreambuf_iterator<char>());
        std::istringstream in(std::move(bytes));
        in.exceptions(std::ios::failbit | std::ios::badbit | std::ios::eofbit);
        openvdb::io::Stream stream(in, false);
        const openvdb::GridPtrVecPtr read = stream.getGrids();
        // By name, the order in which OpenVDB's File lists a file's grids. The default is the
        // scalar grid "density" (the name pbrt-v4 and Blender read), else the first scalar grid
        // in that order.
        std::vector<openvdb::GridBase::Ptr> grids;
        if (read) grids.assign(read->begin(), read->end());
        std::stable_sort(grids.begin(), grids.end(),
                         [](const auto &a, const auto &b) { return a->getName() < b->getName(); });
        std::string chosen, first_scalar, listed;
        for (const auto &g : grids) {
            listed += fmt::format("{}'{}' ({})", listed.empty() ? "" : ", ", g->getName(),
                                  g->valueType());
            const int channels = channels_of(*g);
            if (channels == 1 && first_scalar.empty()) first_scalar = g->getName();
            if (channels == 1 && name.empty() && g->getName() == "density") chosen = g->getName();
            if (!name.empty() && g->getName() == name) {
                if (channels == 0)
                    fail(path, fmt::format("grid '{}' holds {} values, not float or double "
                                           "scalars or 3-vectors",
                                           name, g->valueType()));
                chosen = g->getName();
            }
        }
        if (chosen.empty() && name.empty()) chosen = first_scalar;
        if (listed.empty()) listed = "none";
        if (chosen.empty() && name.empty())
            fail(path, fmt::format("the file has no float or double grid (its grids: {})", listed));
        if (chosen.empty())
            fail(path,
                 fmt::format("the file has no grid named '{}' (its grids: {})", name, listed));
        openvdb::GridBase::Ptr grid;
        for (const auto &g : grids)
            if (g->getName() == chosen) grid = g;
        return grid;
    } catch (const SceneError &) {
        throw;
    } catch (const std::ios_base::failure &) {
        fail(path, "cannot read OpenVDB file: it ends in the middle of its data (truncated)");
    } catch (const std::exception &e) {
        // OpenVDB's own exceptions and those of its stream and codec layers (corrupt files).
        fail(path, fmt::format("cannot read OpenVDB file: {}", e.what()));
    }
}

/// The grid's index-to-world transform (OpenVDB's row-vector matrix, transposed).
Transform index_to_world(const std::filesystem::path &path, const openvdb::GridBase &grid) {
    const openvdb::math::Transform &xf = grid.transform();
    if (!xf.isLinear())
        fail(path, fmt::format("grid '{}' has a non-affine ({}) transform, which is not supported",
                               grid.getName(), xf.mapType()));
    const openvdb::Mat4d m = xf.baseMap()->getAffineMap()->getMat4();
    Matrix4 r;
    for (int i = 0; i < 4; ++i)
        for (int j = 0; j < 4; ++j) r.m[i][j] = m(j, i);
    try {
        return Transform(r);
    } catch (const std::invalid_argument &) {
        fail(path, fmt::format("grid '{}' has a singular transform", grid.getName()));
    }
}

/// Whether any channel of a value is nonzero, and whether all are finite.
template <typename T>
bool nonzero(const T &v) {
    if constexpr (std::is_arithmetic_v<T>)
        return v != 0;
    else
        return v[0] != 0 || v[1] != 0 || v[2] != 0;
}
template <typename T>
bool finite(const T &v) {
    if constexpr (std::is_arithmetic_v<T>)
        return std::isfinite(v);
    else
        return std::isfinite(v[0]) && std::isfinite(v[1]) && std::isfinite(v[2]);
}

/// The dense node grid of a typed grid (see VdbGrid): `channels` floats per node.
template <typename GridT>
void densify(const std::filesystem::path &path, const GridT &grid, int channels, VdbGrid &out) {
    if (nonzero(grid.background()))
        log_warn("{}: grid '{}' has a nonzero background value; it is taken as 0 outside the "
                 "active voxels",
                 path.string(), out.name);
    const openvdb::CoordBBox active = grid.evalActiveVoxelBoundingBox();
    if (active.empty()) fail(path, fmt::format("grid '{}' has no active voxels", out.name));

    // Each face of the active box with a nonzero value gets a layer of zero nodes (the
    // falloff of OpenVDB's BoxSampler towards the background); an axis one voxel thick gets
    // one so that every axis has a cell.
    openvdb::Coord lo = active.min(), hi = active.max();
    for (auto it = grid.cbeginValueOn(); it; ++it) {
        const auto v = *it;
        if (!finite(v))
            fail(path,
                 fmt::format("grid '{}' has a non-finite value at voxel ({}, {}, {})", out.name,
                             it.getCoord().x(), it.getCoord().y(), it.getCoord().z()));
        if (!nonzero(v)) continue;
        openvdb::CoordBBox b;
        it.getBoundingBox(b);
        for (int a = 0; a < 3; ++a) {
            if (b.min()[a] <= active.min()[a]) lo[a] = active.min()[a] - 1;
            if (b.max()[a] >= active.max()[a]) hi[a] = active.max()[a] + 1;
        }
    }
    for (int a = 0; a < 3; ++a)
        if (hi[a] == lo[a]) ++hi[a];
    VolGrid &g = out.grid;
    g.res = Vec3i(hi.x() - lo.x() + 1, hi.y() - lo.y() + 1, hi.z() - lo.z() + 1);
    const uint64_t nodes = uint64_t(g.res.x) * uint64_t(g.res.y) * uint64_t(g.res.z);
    if (nodes * uint64_t(channels) > MaxValues)
        fail(path, fmt::format("grid '{}' spans {}x{}x{} voxels of {} channel(s); a dense copy of "
                               "more than {} values is not supported (sparse sampling is not "
                               "implemented)",
                               out.name, g.res.x, g.res.y, g.res.z, channels, MaxValues));
    g.channels = channels;
    g.box.min = Vec3(lo.x(), lo.y(), lo.z());
    g.box.max = Vec3(hi.x(), hi.y(), hi.z());
    g.data.assign(size_t(nodes) * size_t(channels), 0.0f);

    // The active values (voxels and tiles), inactive ones stay 0.
    for (auto it = grid.cbeginValueOn(); it; ++it) {
        openvdb::CoordBBox b;
        it.getBoundingBox(b);
        const auto v = *it;
        for (int z = b.min().z(); z <= b.max().z(); ++z)
            for (int y = b.min().y(); y <= b.max().y(); ++y)
                for (int x = b.min().x(); x <= b.max().x(); ++x) {
                    float *node =
                        &g.data[((size_t(z - lo.z()) * size_t(g.res.y) + size_t(y - lo.y())) *
                                     size_t(g.res.x) +
                                 size_t(x - lo.x())) *
                                size_t(channels)];
                    if constexpr (std::is_arithmetic_v<std::decay_t<decltype(v)>>)
                        node[0] = float(v);
                    else
                        for (int c = 0; c < 3; ++c) node[c] = float(v[c]);
                }
    }
}

} // namespace

bool openvdb_available() {
    return true;
}

VdbGrid read_vdb(const std::filesystem::path &path, const std::string &grid_name) {
    const openvdb::GridBase::Ptr grid = read_grid(path, grid_name);
    VdbGrid out;
    out.name = grid->getName();
    out.index_to_world = index_to_world(path, *grid);
    // Reject what is not a density or a colour.
    if (grid->getGridClass() == openvdb::GRID_LEVEL_SET)
        fail(path, fmt::format("grid '{}' is a level set (signed distances), not a density (fog "
                               "volume)",
                               out.name));
    if (auto f = openvdb::gridPtrCast<openvdb::FloatGrid>(grid))
        densify(path, *f, 1, out);
    else if (auto d = openvdb::gridPtrCast<openvdb::DoubleGrid>(grid))
        densify(path, *d, 1, out);
    else if (auto v = openvdb::gridPtrCast<openvdb::Vec3SGrid>(grid))
        densify(path, *v, 3, out);
    else
        densify(path, *openvdb::gridPtrCast<openvdb::Vec3DGrid>(grid), 3, out);
    return out;
}

} // namespace speculum
