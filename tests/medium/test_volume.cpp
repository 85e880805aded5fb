// Volume data: Mitsuba's binary .vol format read from hand-written files (1 and 3 channels,
// float32 and uint8), node-centred trilinear lookups through toWorld, zero outside, and clear
// errors naming the file for truncated or garbled files. The plugins: homogeneous and
// heterogeneous media (with gridvolume and constvolume) and phase functions instantiated from
// XML through the plugin tables, with Mitsuba's parameter names, defaults and errors.

#include "speculum/core/error.h"
#include "speculum/medium/medium.h"
#include "speculum/scene/plugins.h"
#include "speculum/scene/xml_parser.h"
#include "support/snippets.h"

#include <gtest/gtest.h>

#include <cstring>
#include <filesystem>
#include <fstream>
#include <unistd.h>

namespace fs = std::filesystem;
using namespace speculum;
using speculum::test::scene_error_of;

namespace {

fs::path temp_dir() {
    static const fs::path d = [] {
        fs::path p = fs::temp_directory_path() / ("speculum-test-vol-" + std::to_string(getpid()));
        fs::create_directories(p);
        return p;
    }();
    return d;
}

void put_int(std::string &s, int32_t v) {
    for (int i = 0; i < 4; ++i) s.push_back(char((uint32_t(v) >> (8 * i)) & 0xff));
}
void put_float(std::string &s, float f) {
    int32_t v;
    std::memcpy(&v, &f, 4);
    put_int(s, v);
}

/// A .vol file as bytes: header, box, then `values` (float32) or bytes (uint8).
std::string vol_bytes(Vec3i res, int channels, const std::vector<float> &values, int encoding = 1,
                      Vec3 lo = {0, 0, 0}, Vec3 hi = {1, 1, 1}) {
    std::string s = "VOL";
    s.push_back(char(3));
    put_int(s, encoding);
    put_int(s, res.x);
    put_int(s, res.y);
    put_int(s, res.z);
    put_int(s, channels);
    for (Float v : {lo.x, lo.y, lo.z, hi.x, hi.y, hi.z}) put_float(s, float(v));
    for (float v : values) {
        if (encoding == 1)
            put_float(s, v);
        else
            s.push_back(char(uint8_t(v)));
    }
    return s;
}

fs::path write(const std::string &name, const std::string &bytes) {
    const fs::path p = temp_dir() / name;
    std::ofstream(p, std::ios::binary) << bytes;
    return p;
}

/// f(x, y, z) = x + 10 y + 100 z at the nodes of a 3 x 2 x 2 grid (trilinear: exact everywhere).
std::vector<float> affine_values(int channels) {
    std::vector<float> v;
    for (int z = 0; z < 2; ++z)
        for (int y = 0; y < 2; ++y)
            for (int x = 0; x < 3; ++x)
                for (int c = 0; c < channels; ++c) v.push_back(float(x + 10 * y + 100 * z + c));
    return v;
}

} // namespace

TEST(VolFile, ReadsOneChannelFloat32) {
    const auto p =
        write("one.vol", vol_bytes({3, 2, 2}, 1, affine_values(1), 1, {-1, 0, 2}, {1, 4, 3}));
    const VolGrid g = read_vol(p);
    EXPECT_EQ(g.res, Vec3i(3, 2, 2));
    EXPECT_EQ(g.channels, 1);
    EXPECT_EQ(g.box.min, Vec3(-1, 0, 2));
    EXPECT_EQ(g.box.max, Vec3(1, 4, 3));
    EXPECT_EQ(g.at(2, 1, 0, 0), 12.0f);
    EXPECT_EQ(g.at(1, 0, 1, 0), 101.0f);

    // Node (i, j, k) sits at min + (i, j, k) * extent / (res - 1); with toWorld = translate.
    Matrix4 m = Matrix4::identity();
    m.m[1][3] = 5;
    GridVolume vol(g, Transform(m));
    EXPECT_NEAR(vol.lookup_float(Vec3(0, 5 + 4, 2)), 1 + 10, 1e-5); // node (1, 1, 0)
    EXPECT_NEAR(vol.lookup_float(Vec3(-0.5, 5 + 1, 2.25)), 0.5 + 2.5 + 25, 1e-5);
    EXPECT_NEAR(vol.lookup_float(Vec3(1, 5 + 4, 3)), 2 + 10 + 100, 1e-5); // the max corner
    EXPECT_EQ(vol.lookup_float(Vec3(0, 4.9, 2.5)), 0);                    // outside
    EXPECT_EQ(vol.lookup_float(Vec3(1.01, 6, 2.5)), 0);
    EXPECT_EQ(vol.max_float(), 112);
    EXPECT_NEAR(vol.step_size(), 0.5, 1e-12); // half the smallest cell (1 along x and z)
    EXPECT_EQ(vol.bounds().min, Vec3(-1, 5, 2));
    EXPECT_EQ(vol.bounds().max, Vec3(1, 9, 3));
    EXPECT_TRUE(vol.supports_float());
}

TEST(VolFile, ReadsThreeChannelsAndUint8) {
    const auto p = write("rgb.vol", vol_bytes({3, 2, 2}, 3, affine_values(3)));
    GridVolume vol(read_vol(p), Transform());
    EXPECT_FALSE(vol.supports_float());
    const Spectrum s = vol.lookup_spectrum(Vec3(0.75, 0.5, 0.5)); // grid (1.5, 0.5, 0.5)
    EXPECT_NEAR(s.r, 1.5 + 5 + 50, 1e-5);
    EXPECT_NEAR(s.g, 1.5 + 5 + 50 + 1, 1e-5);
    EXPECT_NEAR(s.b, 1.5 + 5 + 50 + 2, 1e-5);

    std::vector<float> bytes(12, 0);
    bytes[11] = 255; // node (2, 1, 1)
    const auto q = write("u8.vol", vol_bytes({3, 2, 2}, 1, bytes, 3));
    GridVolume u8(read_vol(q), Transform());
    EXPECT_NEAR(u8.lookup_float(Vec3(1, 1, 1)), 1, 1e-6);
    EXPECT_NEAR(u8.lookup_float(Vec3(0.75, 1, 1)), 0.5, 1e-6);
}

TEST(VolFile, ErrorsNameTheFile) {
    const std::string good = vol_bytes({3, 2, 2}, 1, affine_values(1));
    struct Case {
        const char *file;
        std::string bytes;
        const char *message;
    };
    std::string bad_version = good, bad_channels = good, bad_encoding = good;
    bad_version[3] = 2;
    bad_channels[20] = 2;
    bad_encoding[4] = 7;
    std::string nan_data = good;
    const float nan = std::nanf("");
    std::memcpy(&nan_data[48], &nan, 4);
    const Case cases[] = {
        {"truncated_data.vol", good.substr(0, good.size() - 5),
         "truncated: 3x2x2 x 1 channels need 48 bytes of data, the file has 43"},
        {"truncated_header.vol", good.substr(0, 30), "truncated while reading the bounding box"},
        {"wrong_magic.vol", "VOX" + good.substr(3), "does not start with 'VOL'"},
        {"empty.vol", "", "does not start with 'VOL'"},
        {"version.vol", bad_version, "unsupported version 2"},
        {"channels.vol", bad_channels, "unsupported channel count 2"},
        {"encoding.vol", bad_encoding, "unknown encoding 7"},
        {"nan.vol", nan_data, "non-finite value"},
        {"huge.vol", vol_bytes({1 << 30, 1 << 30, 1 << 30}, 3, {}), "truncated: 1073741824x"},
        {"negative.vol", vol_bytes({3, -2, 2}, 1, {}), "invalid resolution 3x-2x2"},
        {"empty_box.vol", vol_bytes({3, 2, 2}, 1, affine_values(1), 1, {0, 0, 0}, {1, 0, 1}),
         "the bounding box is empty"},
    };
    for (const Case &c : cases) {
        const auto p = write(c.file, c.bytes);
        const std::string msg = scene_error_of([&] { read_vol(p); });
        EXPECT_NE(msg.find(p.string()), std::string::npos) << msg;
        EXPECT_NE(msg.find(c.message), std::string::npos) << c.file << ": " << msg;
    }
    const std::string missing = scene_error_of([&] { read_vol(temp_dir() / "missing.vol"); });
    EXPECT_NE(missing.find("missing.vol"), std::string::npos) << missing;
}

// --- Plugins from XML ----------------------------------------------------------------------------

namespace {

/// Instantiates a parsed node through the plugin tables, children first (as the loader does),
/// and checks that every parameter was read.
ObjectPtr instantiate(const SceneNode &node) {
    Properties props = node.props;
    for (const SceneChild &c : node.children)
        props.add_object(c.name, instantiate(*c.node), c.location);
    PluginContext ctx;
    ctx.directory = node.directory;
    for (const PluginEntry &e : plugin_table(node.kind))
        if (node.type == e.name) {
            ObjectPtr obj = e.create(props, ctx);
            for (auto &[name, loc] : props.unqueried())
                ADD_FAILURE() << node.describe() << ": parameter '" << name << "' unread";
            return obj;
        }
    throw SceneError(node.location, "no plugin " + node.type);
}

ObjectPtr load(const std::string &xml) {
    auto root = parse_scene_string("<scene version=\"0.6.0\">" + xml + "</scene>", "media.xml");
    return instantiate(*root->children.at(0).node);
}

template <typename T>
std::shared_ptr<const T> load_as(const std::string &xml) {
    auto obj = std::dynamic_pointer_cast<const T>(load(xml));
    EXPECT_TRUE(obj);
    return obj;
}

std::string load_error(const std::string &xml) {
    return scene_error_of([&] { load(xml); });
}

void expect_spectrum(const Spectrum &a, const Spectrum &b, const char *what) {
    for (int i = 0; i < 3; ++i)
        EXPECT_NEAR(a[i], b[i], 1e-12 * std::max(1.0, std::abs(b[i]))) << what;
}

} // namespace

TEST(MediumPlugins, HomogeneousFromXml) {
    auto m = load_as<HomogeneousMedium>(R"(<medium type="homogeneous" id="fog">
        <rgb name="sigmaA" value="0.1, 0.2, 0.3"/><spectrum name="sigmaS" value="0.5"/>
        <float name="scale" value="2"/>
        <phase type="hg"><float name="g" value="0.7"/></phase></medium>)");
    expect_spectrum(m->sigma_a(), Spectrum(0.2, 0.4, 0.6), "sigmaA");
    expect_spectrum(m->sigma_s(), Spectrum(1), "sigmaS");
    auto hg = dynamic_cast<const HGPhase *>(&m->phase());
    ASSERT_TRUE(hg);
    EXPECT_EQ(hg->g(), 0.7);
    EXPECT_EQ(m->medium_sampling_weight(), std::max(1 / 1.2, 0.5));

    auto ta = load_as<HomogeneousMedium>(R"(<medium type="homogeneous">
        <spectrum name="sigmaT" value="2"/><spectrum name="albedo" value="0.25"/></medium>)");
    expect_spectrum(ta->sigma_s(), Spectrum(0.5), "sigmaT/albedo");
    expect_spectrum(ta->sigma_a(), Spectrum(1.5), "sigmaT/albedo");
    EXPECT_TRUE(dynamic_cast<const IsotropicPhase *>(&ta->phase())); // the default
}

TEST(MediumPlugins, HomogeneousPresetsAndDefaults) {
    // No coefficients: Mitsuba's default preset skin1, in 1/mm times 100.
    auto skin = load_as<HomogeneousMedium>(R"(<medium type="homogeneous"/>)");
    expect_spectrum(skin->sigma_s(), Spectrum(74, 88, 101), "skin1");
    expect_spectrum(skin->sigma_a(), Spectrum(3.2, 17, 48), "skin1");
    auto ketchup = load_as<HomogeneousMedium>(R"(<medium type="homogeneous">
        <string name="material" value="Ketchup"/><float name="scale" value="0.01"/></medium>)");
    expect_spectrum(ketchup->sigma_s(), Spectrum(0.18, 0.07, 0.03), "ketchup");
    // Only sigmaS given: sigmaA comes from the preset (Mitsuba's lookupMaterial).
    auto partial = load_as<HomogeneousMedium>(R"(<medium type="homogeneous">
        <spectrum name="sigmaS" value="1"/></medium>)");
    expect_spectrum(partial->sigma_a(), Spectrum(3.2, 17, 48), "partial");
    // A medium-level g reduces sigma_s to sigma_s (1 - g).
    auto reduced = load_as<HomogeneousMedium>(R"(<medium type="homogeneous">
        <spectrum name="sigmaS" value="2"/><spectrum name="sigmaA" value="0"/>
        <float name="g" value="0.75"/></medium>)");
    expect_spectrum(reduced->sigma_s(), Spectrum(0.5), "reduced");
}

TEST(MediumPlugins, HomogeneousErrors) {
    EXPECT_NE(
        load_error(R"(<medium type="homogeneous"><string name="material" value="fog"/></medium>)")
            .find("media.xml:1:51: homogeneous: parameter 'material' names an unknown medium "
                  "preset 'fog'"),
        std::string::npos)
        << load_error(
               R"(<medium type="homogeneous"><string name="material" value="fog"/></medium>)");
    EXPECT_NE(
        load_error(
            R"(<medium type="homogeneous"><float name="sigmaA" value="1"/><float name="sigmaT" value="1"/></medium>)")
            .find("parameter 'sigmaT' cannot be combined with sigmaA/sigmaS"),
        std::string::npos);
    EXPECT_NE(
        load_error(
            R"(<medium type="homogeneous"><float name="sigmaA" value="1"/><string name="material" value="apple"/></medium>)")
            .find("parameter 'material' cannot be combined"),
        std::string::npos);
    EXPECT_NE(load_error(R"(<medium type="homogeneous"><float name="sigmaA" value="-1"/></medium>)")
                  .find("parameter 'sigmaA' must be finite and non-negative"),
              std::string::npos);
    EXPECT_NE(
        load_error(
            R"(<medium type="homogeneous"><string name="strategy" value="maximum"/></medium>)")
            .find("'maximum'"),
        std::string::npos);
    EXPECT_NE(
        load_error(
            R"(<medium type="homogeneous"><float name="densityMultiplier" value="2"/></medium>)")
            .find("called 'scale'"),
        std::string::npos);
    EXPECT_NE(load_error(R"(<phase type="hg"><float name="g" value="1"/></phase>)")
                  .find("hg: parameter 'g' must lie in (-1, 1), got 1"),
              std::string::npos);
}

TEST(MediumPlugins, HeterogeneousWithGridVolume) {
    const auto p = write("density.vol",
                         vol_bytes({3, 2, 2}, 1, {0, 0.5f, 1, 0, 0.5f, 1, 0, 0.5f, 1, 0, 0.5f, 1}));
    auto m = load_as<HeterogeneousMedium>(R"(<medium type="heterogeneous" id="smoke">
        <string name="method" value="woodcock"/>
        <volume name="density" type="gridvolume">
            <string name="filename" value=")" +
                                          p.string() + R"("/>
            <transform name="toWorld"><scale x="2"/></transform>
        </volume>
        <volume name="albedo" type="constvolume"><spectrum name="value" value="0.9"/></volume>
        <phase type="rayleigh"/>
        <float name="scale" value="200"/></medium>)");
    EXPECT_NEAR(m->majorant(), 200, 1e-12);
    EXPECT_NEAR(m->sigma_t(Vec3(1, 0.5, 0.5)), 100, 1e-9); // world x = 1 is grid x = 0.5
    Spectrum ss, sa;
    m->coefficients(Vec3(1.5, 0.5, 0.5), ss, sa);
    EXPECT_NEAR(ss.g, 0.9 * 150, 1e-9);
    EXPECT_NEAR(sa.g, 0.1 * 150, 1e-9);
    EXPECT_TRUE(dynamic_cast<const RayleighPhase *>(&m->phase()));
    // Optical depth through the grid along x: 200 * integral_0^2 (x / 2) dx = 200.
    EXPECT_NEAR(m->optical_depth(Ray(Vec3(-1, 0.5, 0.5), Vec3(1, 0, 0)), 0, 5), 200, 1e-9);
}

TEST(MediumPlugins, HeterogeneousErrors) {
    EXPECT_NE(load_error(R"(<medium type="heterogeneous">
        <volume name="albedo" type="constvolume"><float name="value" value="0.5"/></volume></medium>)")
                  .find("no 'density' volume given"),
              std::string::npos);
    const auto rgb = write("rgb_density.vol", vol_bytes({3, 2, 2}, 3, affine_values(3)));
    EXPECT_NE(load_error(R"(<medium type="heterogeneous">
        <volume name="density" type="gridvolume"><string name="filename" value=")" +
                         rgb.string() + R"("/></volume>
        <volume name="albedo" type="constvolume"><float name="value" value="0.5"/></volume></medium>)")
                  .find("parameter 'density' must be a scalar volume"),
              std::string::npos);
    EXPECT_NE(
        load_error(R"(<medium type="heterogeneous"><spectrum name="sigmaS" value="1"/></medium>)")
            .find("only supported by homogeneous media"),
        std::string::npos);
    EXPECT_NE(
        load_error(R"(<medium type="heterogeneous"><string name="method" value="euler"/></medium>)")
            .find("parameter 'method' has unknown value 'euler'"),
        std::string::npos);
    // A broken .vol file: the XML location and the file are both named.
    const auto bad = write("bad.vol", "VOL\x03garbage");
    const std::string msg =
        load_error(R"(<volume type="gridvolume"><string name="filename" value=")" + bad.string() +
                   R"("/></volume>)");
    EXPECT_NE(msg.find("media.xml:1:"), std::string::npos) << msg;
    EXPECT_NE(msg.find(bad.string() + ": invalid volume data file: truncated"), std::string::npos)
        << msg;
}

TEST(MediumPlugins, HeterogeneousSimpsonMethod) {
    auto m = load_as<HeterogeneousMedium>(R"(<medium type="heterogeneous">
        <string name="method" value="Simpson"/><float name="stepSize" value="0.1"/>
        <volume name="density" type="constvolume"><float name="value" value="2"/></volume>
        <volume name="albedo" type="constvolume"><rgb name="value" value="0.1, 0.2, 0.3"/></volume>
        </medium>)");
    EXPECT_EQ(m->method(), TrackingMethod::Simpson);
    EXPECT_NEAR(m->optical_depth(Ray(Vec3(0, 0, 0), Vec3(0, 0, 1)), 0, 1.5), 3, 1e-12);
    auto w = load_as<HeterogeneousMedium>(R"(<medium type="heterogeneous">
        <volume name="density" type="constvolume"><float name="value" value="2"/></volume>
        <volume name="albedo" type="constvolume"><float name="value" value="1"/></volume>
        </medium>)");
    EXPECT_EQ(w->method(), TrackingMethod::Woodcock); // Mitsuba's default
}
