#pragma once
// Volume data sources (Mitsuba 0.6's `constvolume` and `gridvolume`): scalar or RGB fields over
// space, looked up at world-space points. Values are unitless; a medium gives them meaning
// (a density in 1/length once multiplied by the medium's `scale`, or an albedo).

#include "speculum/core/object.h"
#include "speculum/core/spectrum.h"
#include "speculum/core/transform.h"
#include "speculum/core/vector.h"

#include <filesystem>
#include <memory>
#include <string>
#include <vector>

namespace speculum {

class VolumeData : public Object {
public:
    ObjectKind kind() const override { return ObjectKind::Volume; }

    /// Scalar value at a world-space point (0 outside the data).
    virtual Float lookup_float(const Vec3 &p) const = 0;
    /// RGB value at a world-space point (0 outside the data).
    virtual Spectrum lookup_spectrum(const Vec3 &p) const = 0;
    virtual bool supports_float() const = 0;
    virtual bool supports_spectrum() const = 0;
    /// An upper bound of `lookup_float` over all space (the majorant for tracking).
    virtual Float max_float() const = 0;
    /// World-space bounds outside which the data is zero (infinite for constants).
    virtual Bounds3 bounds() const = 0;
    /// Half the smallest cell size in world units (infinite for constants), Mitsuba's stepSize.
    virtual Float step_size() const = 0;
};

using VolumeDataPtr = std::shared_ptr<const VolumeData>;

/// A constant value everywhere (Mitsuba's `constvolume`).
class ConstVolume final : public VolumeData {
public:
    explicit ConstVolume(const Spectrum &value, bool scalar) : m_value(value), m_scalar(scalar) {}
    Float lookup_float(const Vec3 &) const override { return m_value.average(); }
    Spectrum lookup_spectrum(const Vec3 &) const override { return m_value; }
    bool supports_float() const override { return m_scalar; }
    bool supports_spectrum() const override { return true; }
    Float max_float() const override { return m_value.average(); }
    Bounds3 bounds() const override;
    Float step_size() const override { return Infinity; }
    std::string to_string() const override;

private:
    Spectrum m_value;
    bool m_scalar;
};

/// The contents of a Mitsuba binary `.vol` file (version 3):
///   bytes 0-2 "VOL", byte 3 the version (3), int32 encoding (1 = float32, 3 = uint8 mapped to
///   [0, 1]; 2 = float16 and 4 = quantised directions are rejected), int32 xres, yres, zres,
///   int32 channels (1 or 3), six float32 bounds (xmin ymin zmin xmax ymax zmax), then the
///   samples, data[((z * yres + y) * xres + x) * channels + c], little endian.
/// Samples sit at the grid nodes: node (0,0,0) at the box's min corner, (res - 1) at its max.
struct VolGrid {
    Vec3i res{0, 0, 0};
    int channels = 1;
    Bounds3 box;
    std::vector<float> data;

    float at(int x, int y, int z, int c) const {
        return data[((size_t(z) * size_t(res.y) + size_t(y)) * size_t(res.x) + size_t(x)) *
                        size_t(channels) +
                    size_t(c)];
    }
};

/// Reads a `.vol` file; throws SceneError naming the file on any malformed content.
VolGrid read_vol(const std::filesystem::path &path);
/// Parses `.vol` bytes; `name` is used in error messages.
VolGrid parse_vol(const std::string &bytes, const std::string &name);

/// One grid of an OpenVDB file as a node grid (medium/volume_vdb.cpp): float and double scalars
/// (also grids saved as half) give 1 channel, float and double 3-vectors 3 (a colour, e.g. an
/// albedo). OpenVDB's voxel (i, j, k) is a sample at index-space point (i, j, k) (the voxel centre,
/// what its BoxSampler interpolates between), so voxels are the nodes of a `.vol` grid: `grid.box`
/// spans the nodes in index space and `index_to_world` is the grid's transform. Inactive voxels and
/// everything outside the active ones are 0 (a fog volume); a face of the active box with a nonzero
/// value gets one more layer of zero nodes, so that the density falls to 0 over one voxel outside
/// as OpenVDB's trilinear BoxSampler does (faces that are all zero already end in 0).
struct VdbGrid {
    VolGrid grid;
    Transform index_to_world;
    std::string name;
};

/// Whether this build reads OpenVDB files (the CMake option SPECULUM_OPENVDB).
bool openvdb_available();
/// Reads the grid named `grid_name` of an OpenVDB file (empty: the scalar grid "density", else the
/// first float or double grid in OpenVDB's by-name order). Throws SceneError naming the file (and
/// the grid) if the file cannot be read, holds no such grid or one of another value type (int,
/// bool, mask, 2-vectors), is a level set, has a non-affine transform or non-finite values, or if
/// this build lacks OpenVDB.
VdbGrid read_vdb(const std::filesystem::path &path, const std::string &grid_name);

/// A trilinearly interpolated grid (Mitsuba's `gridvolume`). The grid's box (from the file or
/// overridden by `min`/`max`) is in volume space, mapped to the world by `to_world`.
class GridVolume final : public VolumeData {
public:
    GridVolume(VolGrid grid, const Transform &to_world);
    Float lookup_float(const Vec3 &p) const override;
    Spectrum lookup_spectrum(const Vec3 &p) const override;
    bool supports_float() const override { return m_grid.channels == 1; }
    bool supports_spectrum() const override { return true; }
    Float max_float() const override { return m_max; }
    Bounds3 bounds() const override { return m_world_bounds; }
    Float step_size() const override { return m_step; }
    std::string to_string() const override;

    /// World point to continuous grid coordinates (node i at coordinate i).
    Vec3 to_grid(const Vec3 &p) const;
    const VolGrid &grid() const { return m_grid; }

private:
    /// Trilinear interpolation of channel c at grid coordinates g (0 outside the nodes).
    Float interpolate(const Vec3 &g, int c) const;

    VolGrid m_grid;
    Transform m_world_to_volume;
    Vec3 m_grid_scale;
    Bounds3 m_world_bounds;
    Float m_max = 0;
    Float m_step = Infinity;
};

} // namespace speculum
