#include "support/volume_grid.h"
#include "support/paths.h"

#include <cstdint>
#include <cstring>
#include <fstream>
#include <random>

namespace speculum::test {

namespace {

void append_le32(std::string &s, uint32_t v) {
    for (int i = 0; i < 4; ++i) s.push_back(char((v >> (8 * i)) & 0xff));
}
void append_f32(std::string &s, float f) {
    uint32_t v;
    std::memcpy(&v, &f, 4);
    append_le32(s, v);
}

} // namespace

void write_vol_file(const std::filesystem::path &file, const Vec3i &res, const Vec3 &lo,
                    const Vec3 &hi, const std::vector<float> &values) {
    // Header: "VOL", version 3, encoding 1 (float32), resolution, 1 channel, bounding box.
    std::string s = "VOL";
    s.push_back(char(3));
    append_le32(s, 1);
    for (int i = 0; i < 3; ++i) append_le32(s, uint32_t(res[i]));
    append_le32(s, 1);
    for (double b : {lo.x, lo.y, lo.z, hi.x, hi.y, hi.z}) append_f32(s, float(b));
    for (float v : values) append_f32(s, v);
    std::ofstream(file, std::ios::binary) << s;
}

std::string write_density_grid(const std::string &name, int res, const Vec3 &lo, const Vec3 &hi,
                               float vmin, float vmax, unsigned seed) {
    // Data: res^3 values, x fastest.
    std::mt19937 rng(seed);
    std::uniform_real_distribution<float> u(vmin, vmax);
    std::vector<float> values(size_t(res) * res * res);
    for (float &v : values) v = u(rng);
    const auto file = temp_dir(name) / "density.vol";
    write_vol_file(file, Vec3i(res, res, res), lo, hi, values);
    return file.string();
}

} // namespace speculum::test
