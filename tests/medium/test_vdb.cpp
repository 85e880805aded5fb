// OpenVDB density grids (issue 7): .vdb files written here with the OpenVDB API hold the same
// node values as .vol grids and must give the same lookups, bounds, max, optical depths and
// renders; a grid with nonzero faces and active tiles must sample as OpenVDB's own BoxSampler;
// bad files and grid names are SceneErrors naming the scene file and line. Without OpenVDB
// (SPECULUM_OPENVDB off) these tests skip, and a .vdb grid must fail saying the build lacks it.

#include "speculum/core/error.h"
#include "speculum/integrator/integrator.h"
#include "speculum/medium/medium.h"
#include "speculum/medium/volume.h"
#include "speculum/scene/loader.h"
#include "speculum/scene/scene.h"
#include "support/paths.h"
#include "support/snippets.h"
#include "support/volume_grid.h"

#include <fmt/format.h>
#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <random>

#if SPECULUM_TEST_OPENVDB
#include <openvdb/openvdb.h>
#include <openvdb/tools/Interpolation.h>
#endif

namespace fs = std::filesystem;
using namespace speculum;
using namespace speculum::test;

namespace {

/// A heterogeneous box: the density volume `volume_xml` (scale 3, albedo 0.8, `method`) inside
/// a cube over [lo, hi], lit by a point light, seen by a 16x16 volpath camera.
std::string medium_scene(const std::string &volume_xml, const Vec3 &lo, const Vec3 &hi,
                         const std::string &method = "woodcock") {
    const Vec3 c = (lo + hi) * 0.5, h = (hi - lo) * 0.5;
    return fmt::format(R"(<scene version="0.6.0">
  <integrator type="volpath"><integer name="maxDepth" value="6"/></integrator>
  <sensor type="perspective"><float name="fov" value="40"/>
    <transform name="toWorld"><lookat origin="0, 0, -5" target="0, 0, 0" up="0, 1, 0"/></transform>
    <sampler type="independent"><integer name="sampleCount" value="8"/></sampler>
    <film type="hdrfilm"><integer name="width" value="16"/><integer name="height" value="16"/><rfilter type="box"/></film>
  </sensor>
  <medium type="heterogeneous" id="cloud"><string name="method" value="{}"/>
    {}
    <volume name="albedo" type="constvolume"><spectrum name="value" value="0.8"/></volume>
    <float name="scale" value="3"/></medium>
  <shape type="cube"><transform name="toWorld"><scale x="{}" y="{}" z="{}"/><translate x="{}" y="{}" z="{}"/></transform>
    <ref name="interior" id="cloud"/></shape>
  <emitter type="point"><point name="position" x="1" y="2" z="-2"/><spectrum name="intensity" value="20"/></emitter>
</scene>)",
                       method, volume_xml, h.x, h.y, h.z, c.x, c.y, c.z);
}

std::string grid_xml(const fs::path &file, const std::string &extra = "",
                     const std::string &type = "gridvolume") {
    return fmt::format(
        R"(<volume name="density" type="{}"><string name="filename" value="{}"/>{}</volume>)", type,
        file.string(), extra);
}

#if SPECULUM_TEST_OPENVDB

/// Node values of a res.x * res.y * res.z grid over [lo, hi] (x fastest, as .vol).
struct Dense {
    Vec3i res;
    Vec3 lo, hi;
    std::vector<float> values;
    float at(int x, int y, int z) const { return values[(size_t(z) * res.y + y) * res.x + x]; }
};

/// Values uniform in [0.2, 1] at the nodes; with `zero_faces` 0 on the box faces (a cloud that
/// ends in 0, so that the .vdb grid needs no falloff layer and equals the .vol one everywhere).
Dense cloud(const Vec3i &res, const Vec3 &lo, const Vec3 &hi, unsigned seed, bool zero_faces) {
    Dense d{res, lo, hi, {}};
    std::mt19937 rng(seed);
    std::uniform_real_distribution<float> u(0.2f, 1.0f);
    for (int z = 0; z < res.z; ++z)
        for (int y = 0; y < res.y; ++y)
            for (int x = 0; x < res.x; ++x) {
                const bool face = x == 0 || y == 0 || z == 0 || x == res.x - 1 || y == res.y - 1 ||
                                  z == res.z - 1;
                const float v = u(rng);
                d.values.push_back(zero_faces && face ? 0.0f : v);
            }
    return d;
}

/// A uniform point in the box [lo - margin, hi + margin].
Vec3 random_point(std::mt19937 &rng, const Vec3 &lo, const Vec3 &hi, Float margin) {
    std::uniform_real_distribution<Float> u(0, 1);
    Vec3 p;
    for (int a = 0; a < 3; ++a) p[a] = lo[a] - margin + (hi[a] - lo[a] + 2 * margin) * u(rng);
    return p;
}

const HeterogeneousMedium &interior(const Scene &scene) {
    const auto *m = dynamic_cast<const HeterogeneousMedium *>(scene.shapes().at(0)->interior());
    if (!m) throw std::runtime_error("no heterogeneous interior");
    return *m;
}

/// Voxel index of node (0, 0, 0): not the origin, so that the transform's translation matters.
const openvdb::Coord Offset(5, -3, 2);

/// The dense values as a float grid: node (x, y, z) is voxel Offset + (x, y, z), every node
/// active (zeros too), the transform mapping voxel centres onto the .vol grid's nodes.
openvdb::FloatGrid::Ptr float_grid(const Dense &d, const std::string &name) {
    auto grid = openvdb::FloatGrid::create(0.0f);
    auto acc = grid->getAccessor();
    for (int z = 0; z < d.res.z; ++z)
        for (int y = 0; y < d.res.y; ++y)
            for (int x = 0; x < d.res.x; ++x)
                acc.setValueOn(Offset + openvdb::Coord(x, y, z), d.at(x, y, z));
    // Row vectors: world = index * M, M = scale by the node spacing, then translate.
    openvdb::Mat4d m = openvdb::Mat4d::identity();
    for (int a = 0; a < 3; ++a) {
        const double s = (d.hi[a] - d.lo[a]) / (d.res[a] - 1);
        m(a, a) = s;
        m(3, a) = d.lo[a] - Offset[a] * s;
    }
    grid->setTransform(openvdb::math::Transform::createLinearTransform(m));
    grid->setName(name);
    grid->setGridClass(openvdb::GRID_FOG_VOLUME);
    return grid;
}

void write_vdb(const fs::path &file, const openvdb::GridPtrVec &grids) {
    openvdb::initialize();
    openvdb::io::File(file.string()).write(grids);
}

/// A .vol grid and a .vdb file with the same `density` data (after a vector grid, which the
/// default grid choice must skip, and before a `temperature` grid).
struct GridPair {
    Dense density, temperature;
    fs::path vol, vol_temperature, vdb;
};

GridPair grid_pair(const std::string &name) {
    GridPair g;
    const Vec3 lo(-1, -0.5, -0.75), hi(1, 1, 0.75);
    g.density = cloud({9, 7, 8}, lo, hi, 11, true);
    g.temperature = cloud({9, 7, 8}, lo, hi, 12, true);
    const fs::path dir = temp_dir(name);
    g.vol = dir / "density.vol";
    g.vol_temperature = dir / "temperature.vol";
    g.vdb = dir / "cloud.vdb";
    write_vol_file(g.vol, g.density.res, lo, hi, g.density.values);
    write_vol_file(g.vol_temperature, g.temperature.res, lo, hi, g.temperature.values);
    auto velocity = openvdb::Vec3SGrid::create();
    velocity->tree().setValueOn(openvdb::Coord(0, 0, 0), openvdb::Vec3s(1, 0, 0));
    velocity->setName("velocity");
    write_vdb(g.vdb, {velocity, float_grid(g.density, "density"),
                      float_grid(g.temperature, "temperature")});
    return g;
}

#define SKIP_WITHOUT_OPENVDB() (void)0
#else
#define SKIP_WITHOUT_OPENVDB() GTEST_SKIP() << "built without OpenVDB (SPECULUM_OPENVDB off)"
#endif

} // namespace

TEST(VdbGrid, LookupsBoundsAndMaxAgreeWithVol) {
    SKIP_WITHOUT_OPENVDB();
#if SPECULUM_TEST_OPENVDB
    const GridPair g = grid_pair("vdb-agree");
    const VdbGrid vdb = read_vdb(g.vdb, "");
    EXPECT_EQ(vdb.name, "density"); // the default
    // Zero faces: no falloff layer, the node grid is the .vol one.
    EXPECT_EQ(vdb.grid.res, g.density.res);
    // Plain and through a toWorld (rotation, anisotropic scale, translation).
    const Transform to_world = Transform::translate(Vec3(0.3, -0.2, 1)) *
                               Transform::rotate(Vec3(1, 2, 3), 37) *
                               Transform::scale(Vec3(1.5, 0.7, 1.1));
    for (const Transform &xf : {Transform(), to_world}) {
        const GridVolume a(read_vol(g.vol), xf), b(vdb.grid, xf * vdb.index_to_world);
        EXPECT_EQ(a.max_float(), b.max_float());
        EXPECT_GT(a.max_float(), 0.9);
        EXPECT_NEAR(a.step_size(), b.step_size(), 1e-12);
        for (int i = 0; i < 3; ++i) {
            EXPECT_NEAR(a.bounds().min[i], b.bounds().min[i], 1e-9);
            EXPECT_NEAR(a.bounds().max[i], b.bounds().max[i], 1e-9);
        }
        // Random points in and around the grid: 10^4 lookups within 1e-6.
        std::mt19937 rng(5);
        int nonzero = 0;
        for (int i = 0; i < 10000; ++i) {
            const Vec3 p = xf.point(random_point(rng, g.density.lo, g.density.hi, 0.3));
            const Float va = a.lookup_float(p), vb = b.lookup_float(p);
            ASSERT_NEAR(va, vb, 1e-6) << "at " << p.x << " " << p.y << " " << p.z;
            nonzero += va > 0;
        }
        EXPECT_GT(nonzero, 3000); // most of the points are inside
    }
    // The named grid.
    const VdbGrid t = read_vdb(g.vdb, "temperature");
    EXPECT_EQ(t.grid.data, read_vol(g.vol_temperature).data);
#endif
}

TEST(VdbGrid, SamplesAsOpenVdbBoxSampler) {
    SKIP_WITHOUT_OPENVDB();
#if SPECULUM_TEST_OPENVDB
    // Nonzero faces (the density falls to 0 over one voxel outside them) and an active 8^3
    // tile of value 0.5 (a sparse tree: filled without voxels) next to the voxels.
    const Dense d = cloud({6, 5, 7}, Vec3(0, 0, 0), Vec3(1, 0.8, 1.2), 21, false);
    auto grid = float_grid(d, "smoke");
    grid->fill(openvdb::CoordBBox(openvdb::Coord(16, 0, 8), openvdb::Coord(23, 7, 15)), 0.5f, true);
    ASSERT_GT(grid->tree().activeTileCount(), 0u);
    const fs::path file = temp_dir("vdb-boxsampler") / "tile.vdb";
    auto color = openvdb::Vec3SGrid::create();
    color->tree().setValueOn(openvdb::Coord(0, 0, 0), openvdb::Vec3s(1, 0, 0));
    color->setName("color");
    write_vdb(file, {color, grid});
    // No "density" grid: the default is the first float grid (the vector grid is skipped).
    const VdbGrid vdb = read_vdb(file, "");
    EXPECT_EQ(vdb.name, "smoke");
    const GridVolume v(vdb.grid, vdb.index_to_world);
    const openvdb::CoordBBox active = grid->evalActiveVoxelBoundingBox();
    // Bounds: the active box and one falloff voxel on each side (every face has a nonzero
    // value).
    for (int a = 0; a < 3; ++a) {
        EXPECT_EQ(vdb.grid.res[a], active.dim()[a] + 2) << a;
    }
    const openvdb::Vec3d wlo = grid->indexToWorld(active.min().asVec3d() - openvdb::Vec3d(1));
    const openvdb::Vec3d whi = grid->indexToWorld(active.max().asVec3d() + openvdb::Vec3d(1));
    for (int a = 0; a < 3; ++a) {
        EXPECT_NEAR(v.bounds().min[a], wlo[a], 1e-9);
        EXPECT_NEAR(v.bounds().max[a], whi[a], 1e-9);
    }
    EXPECT_EQ(v.max_float(), Float(openvdb::tools::minMax(grid->tree()).max()));
    // 10^4 random world points in and around the padded box against OpenVDB's trilinear
    // sampler of the same tree.
    std::mt19937 rng(6);
    const Vec3 lo(wlo[0], wlo[1], wlo[2]), hi(whi[0], whi[1], whi[2]);
    int in_tile = 0;
    for (int i = 0; i < 10000; ++i) {
        const Vec3 p = random_point(rng, lo, hi, 0.1);
        const openvdb::Vec3d ip = grid->worldToIndex(openvdb::Vec3d(p.x, p.y, p.z));
        const float ref = openvdb::tools::BoxSampler::sample(grid->tree(), ip);
        ASSERT_NEAR(v.lookup_float(p), ref, 1e-6) << "index " << ip;
        in_tile += ip[0] >= 16 && ip[0] <= 23 && ip[1] <= 7 && ip[2] >= 8 && ip[2] <= 15;
    }
    EXPECT_GT(in_tile, 100);
#endif
}

TEST(VdbGrid, DoubleHalfAndVectorGrids) {
    SKIP_WITHOUT_OPENVDB();
#if SPECULUM_TEST_OPENVDB
    // One cloud as a float grid, a double grid, a float grid saved as half, and the three
    // channels of a colour as float grids "r", "g", "b" beside a Vec3s and a Vec3d grid of them.
    const Vec3i res(7, 6, 5);
    const Vec3 lo(-1, -0.5, -0.75), hi(1, 1, 0.75);
    const Dense d = cloud(res, lo, hi, 31, false);
    const Dense ch[3] = {cloud(res, lo, hi, 32, false), cloud(res, lo, hi, 33, false),
                         cloud(res, lo, hi, 34, false)};
    auto as_double = openvdb::DoubleGrid::create(0.0);
    auto as_vec3s = openvdb::Vec3SGrid::create();
    auto as_vec3d = openvdb::Vec3DGrid::create();
    {
        auto ad = as_double->getAccessor();
        auto as = as_vec3s->getAccessor();
        auto av = as_vec3d->getAccessor();
        for (int z = 0; z < res.z; ++z)
            for (int y = 0; y < res.y; ++y)
                for (int x = 0; x < res.x; ++x) {
                    const openvdb::Coord c = Offset + openvdb::Coord(x, y, z);
                    ad.setValueOn(c, d.at(x, y, z));
                    const openvdb::Vec3s v(ch[0].at(x, y, z), ch[1].at(x, y, z), ch[2].at(x, y, z));
                    as.setValueOn(c, v);
                    av.setValueOn(c, openvdb::Vec3d(v));
                }
    }
    auto reference = float_grid(d, "float");
    for (openvdb::GridBase::Ptr g : {openvdb::GridBase::Ptr(as_double),
                                     openvdb::GridBase::Ptr(as_vec3s),
                                     openvdb::GridBase::Ptr(as_vec3d)})
        g->setTransform(reference->transform().copy());
    as_double->setName("double");
    as_vec3s->setName("color");
    as_vec3d->setName("color_d");
    auto half = float_grid(d, "half");
    half->setSaveFloatAsHalf(true);
    const fs::path file = temp_dir("vdb-types") / "types.vdb";
    write_vdb(file, {reference, as_double, half, as_vec3s, as_vec3d, float_grid(ch[0], "r"),
                     float_grid(ch[1], "g"), float_grid(ch[2], "b")});

    auto volume = [&](const std::string &name) {
        const VdbGrid v = read_vdb(file, name);
        return GridVolume(v.grid, v.index_to_world);
    };
    const GridVolume f = volume("float"), dbl = volume("double"), hlf = volume("half");
    const GridVolume rgb[3] = {volume("r"), volume("g"), volume("b")};
    const GridVolume vs = volume("color"), vd = volume("color_d");
    EXPECT_TRUE(dbl.supports_float());
    EXPECT_FALSE(vs.supports_float());
    // OpenVDB's own reading of the half grid (values rounded to 16 bits).
    openvdb::io::File in(file.string());
    in.open(false);
    auto half_read = openvdb::gridPtrCast<openvdb::FloatGrid>(in.readGrid("half"));
    in.close();
    ASSERT_TRUE(half_read);
    std::mt19937 rng(9);
    double half_max_diff = 0;
    for (int i = 0; i < 5000; ++i) {
        const Vec3 p = random_point(rng, lo, hi, 0.2);
        ASSERT_NEAR(dbl.lookup_float(p), f.lookup_float(p), 1e-6);
        const openvdb::Vec3d ip = half_read->worldToIndex(openvdb::Vec3d(p.x, p.y, p.z));
        ASSERT_NEAR(hlf.lookup_float(p), openvdb::tools::BoxSampler::sample(half_read->tree(), ip),
                    1e-6);
        half_max_diff = std::max(half_max_diff, double(std::abs(hlf.lookup_float(p) -
                                                                f.lookup_float(p))));
        const Spectrum cs = vs.lookup_spectrum(p), cd = vd.lookup_spectrum(p);
        for (int c = 0; c < 3; ++c) {
            ASSERT_NEAR(cs[c], rgb[c].lookup_float(p), 1e-6) << c;
            ASSERT_NEAR(cd[c], rgb[c].lookup_float(p), 1e-6) << c;
        }
    }
    // Half precision: a relative step of 2^-11 on values below 1, and it was used.
    EXPECT_GT(half_max_diff, 0.0);
    EXPECT_LT(half_max_diff, 1.0 / 2048);
    // A colour grid as a heterogeneous medium's albedo loads and renders.
    const std::string albedo = fmt::format(
        R"(<volume name="albedo" type="gridvolume"><string name="filename" value="{}"/><string name="grid" value="color"/></volume>)",
        file.string());
    std::string xml = medium_scene(grid_xml(file, R"(<string name="grid" value="double"/>)"), lo, hi);
    const std::string const_albedo =
        R"(<volume name="albedo" type="constvolume"><spectrum name="value" value="0.8"/></volume>)";
    xml.replace(xml.find(const_albedo), const_albedo.size(), albedo);
    auto scene = load_scene_string(xml, "vdb.xml");
    const Vec3 mid = (lo + hi) * 0.5;
    Spectrum sigma_s, sigma_a;
    interior(*scene).coefficients(mid, sigma_s, sigma_a);
    for (int c = 0; c < 3; ++c)
        EXPECT_NEAR(sigma_s[c] / (sigma_s[c] + sigma_a[c]), rgb[c].lookup_float(mid), 1e-6) << c;
#endif
}

TEST(VdbMedium, OpticalDepthAndRenderAgreeWithVol) {
    SKIP_WITHOUT_OPENVDB();
#if SPECULUM_TEST_OPENVDB
    const GridPair g = grid_pair("vdb-medium");
    const Vec3 lo = g.density.lo, hi = g.density.hi;
    for (const std::string method : {"woodcock", "simpson"}) {
        auto sv = load_scene_string(medium_scene(grid_xml(g.vol), lo, hi, method), "vol.xml");
        auto sb = load_scene_string(medium_scene(grid_xml(g.vdb), lo, hi, method), "vdb.xml");
        const HeterogeneousMedium &mv = interior(*sv), &mb = interior(*sb);
        EXPECT_EQ(mv.majorant(), mb.majorant());
        // Transmittance (the exact optical depth and the sampling densities) along 500 random
        // rays through the box.
        std::mt19937 rng(7);
        for (int i = 0; i < 500; ++i) {
            const Vec3 o = random_point(rng, lo, hi, 1.0), q = random_point(rng, lo, hi, 0);
            const Ray ray(o, normalize(q - o));
            const Float t1 = 2 * norm(q - o);
            const Float tv = mv.optical_depth(ray, 0, t1), tb = mb.optical_depth(ray, 0, t1);
            ASSERT_NEAR(tv, tb, 1e-6 * std::max(Float(1), tv)) << i;
            const MediumDensity dv = mv.eval_density(ray, 0.5 * t1),
                                db = mb.eval_density(ray, 0.5 * t1);
            ASSERT_NEAR(dv.transmittance.r, db.transmittance.r, 1e-6) << i;
            ASSERT_NEAR(dv.pdf_success, db.pdf_success, 1e-6 * std::max(Float(1), dv.pdf_success));
        }
        // The same render with the same seed: equal up to float rounding.
        RenderOptions opts;
        opts.seed = 3;
        opts.progress = false;
        const RenderResult rv = sv->integrator()->render(*sv, opts);
        const RenderResult rb = sb->integrator()->render(*sb, opts);
        double sum = 0, max_diff = 0;
        for (int y = 0; y < 16; ++y)
            for (int x = 0; x < 16; ++x)
                for (int c = 0; c < 3; ++c) {
                    const double a = rv.image.at(x, y, c), b = rb.image.at(x, y, c);
                    sum += a;
                    max_diff = std::max(max_diff, std::abs(a - b) / std::max(1e-3, std::abs(a)));
                }
        std::printf("%s: image sum %.6f, max relative pixel difference %.3g\n", method.c_str(), sum,
                    max_diff);
        EXPECT_GT(sum, 1.0) << method; // the medium is lit and seen
        EXPECT_LT(max_diff, 1e-4) << method;
    }
    // The named grid and the vdbvolume alias (Bo Zhou's Mitsuba plugin name, `fieldname`).
    auto st = load_scene_string(
        medium_scene(grid_xml(g.vdb, R"(<string name="grid" value="temperature"/>)"), lo, hi),
        "vdb.xml");
    auto sa = load_scene_string(
        medium_scene(
            grid_xml(g.vdb, R"(<string name="fieldname" value="temperature"/>)", "vdbvolume"), lo,
            hi),
        "vdb.xml");
    auto sr = load_scene_string(medium_scene(grid_xml(g.vol_temperature), lo, hi), "vol.xml");
    std::mt19937 rng(8);
    for (int i = 0; i < 1000; ++i) {
        const Vec3 p = random_point(rng, lo, hi, 0.1);
        ASSERT_NEAR(interior(*st).sigma_t(p), interior(*sr).sigma_t(p), 1e-6);
        ASSERT_NEAR(interior(*sa).sigma_t(p), interior(*sr).sigma_t(p), 1e-6);
    }
#endif
}

TEST(VdbMedium, BadInputIsASceneErrorWithFileAndLine) {
    SKIP_WITHOUT_OPENVDB();
#if SPECULUM_TEST_OPENVDB
    const GridPair g = grid_pair("vdb-bad");
    const fs::path dir = g.vdb.parent_path();
    // A file with only a vector grid, one that is not a VDB file at all, and a truncated one.
    auto velocity = openvdb::Vec3SGrid::create();
    velocity->tree().setValueOn(openvdb::Coord(0, 0, 0), openvdb::Vec3s(1, 0, 0));
    velocity->setName("velocity");
    write_vdb(dir / "vectors.vdb", {velocity});
    auto count = openvdb::Int32Grid::create(0);
    count->tree().setValueOn(openvdb::Coord(0, 0, 0), 3);
    count->setName("count");
    write_vdb(dir / "ints.vdb", {count});
    std::ofstream(dir / "garbage.vdb", std::ios::binary) << "not a vdb file";
    // A file of one grid cut in the middle of its data, and cut at every tenth of it.
    write_vdb(dir / "whole.vdb", {float_grid(g.density, "density")});
    const auto whole = fs::file_size(dir / "whole.vdb");
    fs::copy_file(dir / "whole.vdb", dir / "truncated.vdb", fs::copy_options::overwrite_existing);
    fs::resize_file(dir / "truncated.vdb", whole / 2);
    for (int k = 1; k < 10; ++k) {
        const fs::path cut = dir / fmt::format("cut{}.vdb", k);
        fs::copy_file(dir / "whole.vdb", cut, fs::copy_options::overwrite_existing);
        fs::resize_file(cut, whole * k / 10);
        const std::string msg = scene_error_of([&] { (void)read_vdb(cut, ""); });
        // Not a std::bad_alloc: nothing is allocated from sizes past the end.
        EXPECT_NE(msg.find("cannot read OpenVDB file: it ends in the middle of its data"),
                  std::string::npos)
            << k << ": " << msg;
    }
    struct Case {
        std::string volume, message;
    };
    const Case cases[] = {
        {grid_xml(dir / "missing.vdb"),
         "gridvolume: file '" + (dir / "missing.vdb").string() + "' not found"},
        {grid_xml(dir / "vectors.vdb"), "the file has no float or double grid (its grids: "
                                        "'velocity' (vec3s))"},
        {grid_xml(g.vdb, R"(<string name="grid" value="pressure"/>)"),
         "the file has no grid named 'pressure' (its grids: 'density' (float), 'temperature' "
         "(float), 'velocity' (vec3s))"},
        {grid_xml(g.vdb, R"(<string name="grid" value="velocity"/>)"),
         "must be a scalar volume (one channel)"},
        {grid_xml(dir / "ints.vdb", R"(<string name="grid" value="count"/>)"),
         "grid 'count' holds int32 values, not float or double scalars or 3-vectors"},
        {grid_xml(dir / "garbage.vdb"), "cannot read OpenVDB file"},
        // Cut in the middle of its data. OpenVDB 10.0.1 does not check its reads and would take a
        // blosc block size from past the end (~100 TB: AddressSanitizer aborts on the
        // allocation); the reader's stream throws first.
        {grid_xml(dir / "truncated.vdb"), "cannot read OpenVDB file: it ends in the middle"},
        {grid_xml(g.vdb, R"(<vector name="min" x="0" y="0" z="0"/>)"),
         "parameter 'min' is not supported for OpenVDB grids"},
    };
    for (const Case &c : cases) {
        const std::string msg = scene_error_of([&] {
            load_scene_string(medium_scene(c.volume, Vec3(0, 0, 0), Vec3(1, 1, 1)), "vdb.xml");
        });
        EXPECT_NE(msg.find("vdb.xml:9:"), std::string::npos) << msg; // the filename or grid line
        EXPECT_NE(msg.find(c.message), std::string::npos) << msg;
    }
#endif
}

TEST(VdbMedium, WithoutOpenVdbTheBuildSaysSo) {
    if (openvdb_available()) GTEST_SKIP() << "built with OpenVDB";
    const fs::path file = temp_dir("vdb-none") / "cloud.vdb";
    std::ofstream(file, std::ios::binary) << "any bytes";
    const std::string msg = scene_error_of([&] {
        load_scene_string(medium_scene(grid_xml(file), Vec3(0, 0, 0), Vec3(1, 1, 1)), "vdb.xml");
    });
    EXPECT_NE(msg.find("vdb.xml:9:"), std::string::npos) << msg;
    EXPECT_NE(msg.find("this build lacks OpenVDB"), std::string::npos) << msg;
}
