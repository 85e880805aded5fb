#pragma once
// Mitsuba 0.6 `.vol` grid files written by tests (gridvolume data for heterogeneous media).

#include "speculum/core/vector.h"

#include <filesystem>
#include <string>
#include <vector>

namespace speculum::test {

/// Writes a res^3 float32 one-channel `.vol` grid (Mitsuba's binary format, version 3, x fastest)
/// over the box [lo, hi] with values uniform in [vmin, vmax] drawn with a fixed `seed`, into
/// temp_dir(name)/density.vol; returns the file's path.
std::string write_density_grid(const std::string &name, int res, const Vec3 &lo, const Vec3 &hi,
                               float vmin, float vmax, unsigned seed);

/// Writes a one-channel float32 `.vol` grid of resolution `res` over the box [lo, hi] with the
/// node values `values` (x fastest, res.x * res.y * res.z of them) to `file`.
void write_vol_file(const std::filesystem::path &file, const Vec3i &res, const Vec3 &lo,
                    const Vec3 &hi, const std::vector<float> &values);

} // namespace speculum::test
