// The OpenVDB reader (CMake option SPECULUM_OPENVDB): the only file of the build that includes
// OpenVDB's headers. A float grid becomes a dense node grid (VdbGrid, see volume.h for the
// conventions) that GridVolume samples exactly as a `.vol` grid, so the heterogeneous medium's
// exact per-cell integration and its majorant (the grid's max) hold unchanged.

#include "speculum/core/error.h"
#include "speculum/core/log.h"
#include "speculum/medium/volume.h"

#include <fmt/format.h>
#include <openvdb/openvdb.h>

#include <cmath>
#include <mutex>

namespace speculum {

namespace {

/// The most nodes a dense copy may have (4 GiB of float32).
constexpr uint64_t MaxNodes = uint64_t(1) << 30;

[[noreturn]] void fail(const std::filesystem::path &path, const std::string &what) {
    throw SceneError(SourceLocation{path.string()}, what);
}

/// Opens the file and reads the chosen float grid (empty name: the first float grid).
openvdb::FloatGrid::Ptr read_float_grid(const std::filesystem::path &path,
                                        const std::string &name) {
    static std::once_flag init;
    std::call_once(init, [] { openvdb::initialize(); });
    try {
        openvdb::io::File file(path.string());
        file.open(false); // no delayed loading: the file is read once, here
        const openvdb::GridPtrVecPtr grids = file.readAllGridMetadata();
        // OpenVDB lists a file's grids by name. The default is the float grid "density" (the
        // name pbrt-v4 and Blender read), else the first float grid in that order.
        std::string chosen, first_float, listed;
        for (const auto &g : *grids) {
            listed += fmt::format("{}'{}' ({})", listed.empty() ? "" : ", ", g->getName(),
                                  g->valueType());
            const bool is_float = g->isType<openvdb::FloatGrid>();
            if (is_float && first_float.empty()) first_float = g->getName();
            if (is_float && g->getName() == (name.empty() ? "density" : name))
                chosen = g->getName();
            if (!name.empty() && g->getName() == name && !is_float)
                fail(path, fmt::format("grid '{}' holds {} values, not float densities", name,
                                       g->valueType()));
        }
        if (chosen.empty() && name.empty()) chosen = first_float;
        if (listed.empty()) listed = "none";
        if (chosen.empty() && name.empty())
            fail(path, fmt::format("the file has no float grid (its grids: {})", listed));
        if (chosen.empty())
            fail(path,
                 fmt::format("the file has no grid named '{}' (its grids: {})", name, listed));
        auto grid = openvdb::gridPtrCast<openvdb::FloatGrid>(file.readGrid(chosen));
        file.close();
        if (!grid) fail(path, fmt::format("grid '{}' could not be read as a float grid", chosen));
        return grid;
    } catch (const SceneError &) {
        throw;
    } catch (const std::exception &e) {
        // OpenVDB's own exceptions and those of its stream and codec layers (corrupt files).
        fail(path, fmt::format("cannot read OpenVDB file: {}", e.what()));
    }
}

/// The grid's index-to-world transform (OpenVDB's row-vector matrix, transposed).
Transform index_to_world(const std::filesystem::path &path, const openvdb::FloatGrid &grid) {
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

} // namespace

bool openvdb_available() {
    return true;
}

VdbGrid read_vdb(const std::filesystem::path &path, const std::string &grid_name) {
    const openvdb::FloatGrid::Ptr grid = read_float_grid(path, grid_name);
    VdbGrid out;
    out.name = grid->getName();
    out.index_to_world = index_to_world(path, *grid);
    // Reject what is not a density.
    if (grid->getGridClass() == openvdb::GRID_LEVEL_SET)
        fail(path, fmt::format("grid '{}' is a level set (signed distances), not a density (fog "
                               "volume)",
                               out.name));
    if (grid->background() != 0)
        log_warn("{}: grid '{}' has background value {}; it is taken as 0 outside the active "
                 "voxels",
                 path.string(), out.name, grid->background());
    const openvdb::CoordBBox active = grid->evalActiveVoxelBoundingBox();
    if (active.empty()) fail(path, fmt::format("grid '{}' has no active voxels", out.name));

    // Each face of the active box with a nonzero value gets a layer of zero nodes (the
    // falloff of OpenVDB's BoxSampler towards the background); an axis one voxel thick gets
    // one so that every axis has a cell.
    openvdb::Coord lo = active.min(), hi = active.max();
    for (auto it = grid->cbeginValueOn(); it; ++it) {
        const float v = *it;
        if (!std::isfinite(v))
            fail(path,
                 fmt::format("grid '{}' has a non-finite value at voxel ({}, {}, {})", out.name,
                             it.getCoord().x(), it.getCoord().y(), it.getCoord().z()));
        if (v == 0) continue;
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
    if (nodes > MaxNodes)
        fail(path, fmt::format("grid '{}' spans {}x{}x{} voxels; a dense copy of more than {} "
                               "is not supported (sparse sampling is not implemented)",
                               out.name, g.res.x, g.res.y, g.res.z, MaxNodes));
    g.channels = 1;
    g.box.min = Vec3(lo.x(), lo.y(), lo.z());
    g.box.max = Vec3(hi.x(), hi.y(), hi.z());
    g.data.assign(size_t(nodes), 0.0f);

    // The active values (voxels and tiles), inactive ones stay 0.
    for (auto it = grid->cbeginValueOn(); it; ++it) {
        openvdb::CoordBBox b;
        it.getBoundingBox(b);
        const float v = *it;
        for (int z = b.min().z(); z <= b.max().z(); ++z)
            for (int y = b.min().y(); y <= b.max().y(); ++y)
                for (int x = b.min().x(); x <= b.max().x(); ++x)
                    g.data[(size_t(z - lo.z()) * size_t(g.res.y) + size_t(y - lo.y())) *
                               size_t(g.res.x) +
                           size_t(x - lo.x())] = v;
    }
    return out;
}

} // namespace speculum
