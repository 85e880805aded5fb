#include "speculum/core/log.h"
#include "speculum/scene/file_resolver.h"
#include "speculum/scene/xml_parser.h"

#include "support/paths.h"

#include <gtest/gtest.h>

#include <chrono>
#include <fstream>
#include <functional>

namespace fs = std::filesystem;
using namespace speculum;

#define EXPECT_CONTAINS(haystack, needle)                                                          \
    EXPECT_NE(std::string(haystack).find(needle), std::string::npos)                               \
        << "message: " << (haystack) << "\nexpected to contain: " << (needle)

namespace {

/// A fresh temp folder named after the running test.
fs::path test_dir() {
    const auto *info = ::testing::UnitTest::GetInstance()->current_test_info();
    return test::temp_dir(std::string("xml_") + info->test_suite_name() + "_" + info->name());
}

fs::path write_file(const fs::path &path, const std::string &text) {
    fs::create_directories(path.parent_path());
    std::ofstream out(path, std::ios::binary);
    out << text;
    return path;
}

/// `<scene version=...>` on line 1; the body starts on line 2.
std::string scene(const std::string &body, const std::string &version = "0.6.0") {
    return "<scene version=\"" + version + "\">\n" + body + "</scene>\n";
}

/// Writes `xml` to <test dir>/scene.xml and parses it.
std::shared_ptr<SceneNode> parse_xml(const std::string &xml, const ParseOptions &opts = {}) {
    return parse_scene_file(write_file(test_dir() / "scene.xml", xml), opts);
}

/// The SceneError message of `f` (a test failure if nothing is thrown).
std::string error_of(const std::function<void()> &f) {
    try {
        f();
    } catch (const SceneError &e) {
        return e.what();
    } catch (const std::exception &e) {
        ADD_FAILURE() << "expected a SceneError, got: " << e.what();
        return {};
    }
    ADD_FAILURE() << "expected a SceneError";
    return {};
}

std::string parse_error(const std::string &xml, const ParseOptions &opts = {}) {
    return error_of([&] { parse_xml(xml, opts); });
}

/// The single child object of the root.
std::shared_ptr<SceneNode> only_child(const std::shared_ptr<SceneNode> &root) {
    EXPECT_EQ(root->children.size(), 1u);
    return root->children.empty() ? nullptr : root->children[0].node;
}

std::shared_ptr<SceneNode> bsdf_with(const std::string &props) {
    return only_child(parse_xml(scene("<bsdf type=\"diffuse\">\n" + props + "</bsdf>\n")));
}

void expect_vec(const Vec3 &a, const Vec3 &b, double eps = 1e-9) {
    EXPECT_NEAR(a.x, b.x, eps);
    EXPECT_NEAR(a.y, b.y, eps);
    EXPECT_NEAR(a.z, b.z, eps);
}

void expect_rgb(const Spectrum &a, const Spectrum &b, double eps = 1e-9) {
    EXPECT_NEAR(a.r, b.r, eps);
    EXPECT_NEAR(a.g, b.g, eps);
    EXPECT_NEAR(a.b, b.b, eps);
}

} // namespace

// --- Document structure ------------------------------------------------------------------

TEST(XmlParser, MinimalSceneAndRoot) {
    auto root = parse_xml(scene(""));
    EXPECT_EQ(root->kind, ObjectKind::Scene);
    EXPECT_TRUE(root->type.empty());
    EXPECT_TRUE(root->children.empty());
    EXPECT_EQ(root->location.line, 1);
    EXPECT_EQ(root->location.column, 1);
    EXPECT_EQ(fs::weakly_canonical(root->directory), fs::weakly_canonical(test_dir()));
}

TEST(XmlParser, AcceptedVersions) {
    for (const char *v : {"0.5.0", "0.5.1", "0.6.0", "0.6.9", "0.6"})
        EXPECT_NO_THROW(parse_xml(scene("", v))) << v;
}

TEST(XmlParser, RejectedVersions) {
    std::string msg = parse_error("<scene>\n</scene>\n");
    EXPECT_CONTAINS(msg, "scene.xml:1");
    EXPECT_CONTAINS(msg, "version");
    msg = parse_error(scene("", "0.4.0"));
    EXPECT_CONTAINS(msg, "scene.xml:1");
    EXPECT_CONTAINS(msg, "'0.4.0'");
    EXPECT_CONTAINS(msg, "unsupported scene version");
    for (const char *v : {"2.0.0", "3.0.0"}) {
        msg = parse_error(scene("", v));
        EXPECT_CONTAINS(msg, std::string("'") + v + "'");
        EXPECT_CONTAINS(msg, "Mitsuba 2/3 scenes use a different format");
    }
    msg = parse_error(scene("", "1.0.0"));
    EXPECT_CONTAINS(msg, "unsupported scene version '1.0.0'");
    msg = parse_error(scene("", "zero.six"));
    EXPECT_CONTAINS(msg, "'zero.six'");
}

TEST(XmlParser, RootMustBeScene) {
    const std::string msg = parse_error("<shape type=\"sphere\"/>\n");
    EXPECT_CONTAINS(msg, "scene.xml:1");
    EXPECT_CONTAINS(msg, "<shape>");
}

TEST(XmlParser, NestedSceneIsAnError) {
    const std::string msg = parse_error(scene("  <scene version=\"0.6.0\"/>\n"));
    EXPECT_CONTAINS(msg, "scene.xml:2:3");
    EXPECT_CONTAINS(msg, "nested <scene>");
}

TEST(XmlParser, MalformedXmlHasLineAndColumn) {
    const std::string msg = parse_error(
        scene("<shape type=\"sphere\">\n  <float name=\"radius\" value=\"1\">\n</shape>\n"));
    EXPECT_CONTAINS(msg, "scene.xml:4:");
    EXPECT_CONTAINS(msg, "XML parse error");
}

TEST(XmlParser, ObjectTagsAndAttributes) {
    const std::pair<const char *, ObjectKind> kinds[] = {
        {"shape", ObjectKind::Shape},           {"bsdf", ObjectKind::BSDF},
        {"texture", ObjectKind::Texture},       {"emitter", ObjectKind::Emitter},
        {"sensor", ObjectKind::Sensor},         {"film", ObjectKind::Film},
        {"rfilter", ObjectKind::RFilter},       {"sampler", ObjectKind::Sampler},
        {"integrator", ObjectKind::Integrator}, {"medium", ObjectKind::Medium},
        {"phase", ObjectKind::Phase},           {"subsurface", ObjectKind::Subsurface},
    };
    std::string body;
    for (const auto &[tag, kind] : kinds)
        body += fmt::format("    <{} type=\"t_{}\" id=\"id_{}\" name=\"n_{}\"/>\n", tag, tag, tag,
                            tag);
    auto root = parse_xml(scene(body));
    ASSERT_EQ(root->children.size(), std::size(kinds));
    for (size_t i = 0; i < std::size(kinds); ++i) {
        const SceneChild &c = root->children[i];
        const std::string tag = kinds[i].first;
        EXPECT_FALSE(c.is_ref);
        EXPECT_EQ(c.name, "n_" + tag);
        EXPECT_EQ(c.node->kind, kinds[i].second);
        EXPECT_EQ(c.node->type, "t_" + tag);
        EXPECT_EQ(c.node->id, "id_" + tag);
        EXPECT_EQ(c.node->props.plugin_type(), "t_" + tag);
        EXPECT_EQ(c.node->props.id(), "id_" + tag);
        EXPECT_EQ(c.node->location.line, int(i) + 2);
        EXPECT_EQ(c.node->location.column, 5);
        EXPECT_CONTAINS(c.node->location.file, "scene.xml");
        EXPECT_EQ(c.location.line, int(i) + 2);
        EXPECT_EQ(object_kind_from_tag(tag), kinds[i].second);
    }
    EXPECT_FALSE(object_kind_from_tag("scene"));
}

TEST(XmlParser, NestedObjectsInDocumentOrder) {
    auto root = parse_xml(scene(R"(<shape type="obj">
    <bsdf type="twosided">
        <bsdf type="diffuse"/>
    </bsdf>
    <emitter type="area"/>
    <ref name="interior" id="m"/>
</shape>
<medium type="homogeneous" id="m"/>
)"));
    ASSERT_EQ(root->children.size(), 2u);
    auto shape = root->children[0].node;
    ASSERT_EQ(shape->children.size(), 3u);
    EXPECT_EQ(shape->children[0].node->type, "twosided");
    EXPECT_EQ(shape->children[0].node->children.at(0).node->type, "diffuse");
    EXPECT_EQ(shape->children[1].node->kind, ObjectKind::Emitter);
    EXPECT_EQ(shape->children[2].name, "interior");
    EXPECT_EQ(shape->children_of(ObjectKind::Medium).size(), 1u);
    EXPECT_EQ(shape->child("interior")->node, root->children[1].node);
}

TEST(XmlParser, MissingTypeIsAnError) {
    const std::string msg = parse_error(scene("<shape id=\"a\">\n</shape>\n"));
    EXPECT_CONTAINS(msg, "scene.xml:2:1");
    EXPECT_CONTAINS(msg, "'type'");
}

TEST(XmlParser, UnknownTagListsValidTags) {
    const std::string msg = parse_error(scene("<shape type=\"sphere\">\n  <luminaire type=\"area\"/>\n</shape>\n"));
    EXPECT_CONTAINS(msg, "scene.xml:3:3");
    EXPECT_CONTAINS(msg, "<luminaire>");
    EXPECT_CONTAINS(msg, "shape, bsdf, texture");
    EXPECT_CONTAINS(msg, "blackbody");
}

TEST(XmlParser, UnexpectedAttributeIsAnError) {
    const std::string msg = parse_error(scene("<shape type=\"sphere\">\n  <float name=\"radius\" valeu=\"2\"/>\n</shape>\n"));
    EXPECT_CONTAINS(msg, "scene.xml:3:24");
    EXPECT_CONTAINS(msg, "'valeu'");
}

TEST(XmlParser, TextContentIsAnError) {
    const std::string msg = parse_error(scene("<shape type=\"sphere\">\n  oops\n</shape>\n"));
    EXPECT_CONTAINS(msg, "scene.xml:3:3");
    EXPECT_CONTAINS(msg, "'oops'");
}

TEST(XmlParser, PropertyInsidePropertyIsAnError) {
    std::string msg = parse_error(scene(R"(<bsdf type="diffuse">
    <float name="a" value="1">
        <integer name="b" value="2"/>
    </float>
</bsdf>
)"));
    EXPECT_CONTAINS(msg, "scene.xml:4:9");
    EXPECT_CONTAINS(msg, "<integer>");
    EXPECT_CONTAINS(msg, "inside <float>");
    msg = parse_error(scene(R"(<shape type="obj">
    <transform name="toWorld">
        <float name="b" value="2"/>
    </transform>
</shape>
)"));
    EXPECT_CONTAINS(msg, "scene.xml:4:9");
    EXPECT_CONTAINS(msg, "<float>");
    msg = parse_error(scene("<shape type=\"obj\">\n<ref id=\"x\"><float name=\"a\" value=\"1\"/></ref>\n</shape>\n"));
    EXPECT_CONTAINS(msg, "scene.xml:3:");
    EXPECT_CONTAINS(msg, "inside <ref>");
}

TEST(XmlParser, MissingNameAndValue) {
    std::string msg = error_of([] { bsdf_with("<float value=\"1\"/>\n"); });
    EXPECT_CONTAINS(msg, "scene.xml:3");
    EXPECT_CONTAINS(msg, "'name'");
    msg = error_of([] { bsdf_with("<float name=\"a\"/>\n"); });
    EXPECT_CONTAINS(msg, "scene.xml:3");
    EXPECT_CONTAINS(msg, "'value'");
}

TEST(XmlParser, DuplicatePropertyNamesBothLocations) {
    const std::string msg = error_of(
        [] { bsdf_with("<float name=\"a\" value=\"1\"/>\n<integer name=\"a\" value=\"2\"/>\n"); });
    EXPECT_CONTAINS(msg, "scene.xml:4");
    EXPECT_CONTAINS(msg, "scene.xml:3");
    EXPECT_CONTAINS(msg, "'a'");
}

TEST(XmlParser, DuplicateChildNamesAreAnError) {
    const std::string msg = parse_error(scene(R"(<medium type="homogeneous" id="m"/>
<shape type="sphere">
    <ref name="interior" id="m"/>
    <ref name="interior" id="m"/>
</shape>
)"));
    EXPECT_CONTAINS(msg, "scene.xml:5");
    EXPECT_CONTAINS(msg, "scene.xml:4");
    EXPECT_CONTAINS(msg, "'interior'");
}

// --- Property values ---------------------------------------------------------------------

TEST(XmlParser, Integers) {
    auto n = bsdf_with(R"(<integer name="a" value="42"/>
<integer name="b" value="-7"/>
<integer name="c" value="9223372036854775807"/>
<integer name="d" value=" 5 "/>
)");
    EXPECT_EQ(n->props.get_int("a"), 42);
    EXPECT_EQ(n->props.get_int("b"), -7);
    EXPECT_EQ(n->props.get_int("c"), INT64_MAX);
    EXPECT_EQ(n->props.get_int("d"), 5);
    EXPECT_EQ(n->props.location_of("b").line, 4);
    EXPECT_CONTAINS(n->props.location_of("b").file, "scene.xml");
    for (const char *bad : {"1.5", "", "12abc", "99999999999999999999", "0x10"}) {
        const std::string msg = error_of([&] {
            bsdf_with(fmt::format("<float name=\"x\" value=\"1\"/>\n<integer name=\"a\" value=\"{}\"/>\n", bad));
        });
        EXPECT_CONTAINS(msg, "scene.xml:4");
        EXPECT_CONTAINS(msg, fmt::format("'{}'", bad));
    }
}

TEST(XmlParser, Floats) {
    auto n = bsdf_with(R"(<float name="a" value="1.5e3"/>
<float name="b" value="-0.25"/>
<float name="c" value=".5"/>
<float name="d" value="7"/>
)");
    EXPECT_DOUBLE_EQ(n->props.get_float("a"), 1500);
    EXPECT_DOUBLE_EQ(n->props.get_float("b"), -0.25);
    EXPECT_DOUBLE_EQ(n->props.get_float("c"), 0.5);
    EXPECT_EQ(n->props.type_of("d"), Properties::Type::Float);
    for (const char *bad : {"abc", "1.5x", "nan", "inf", "-inf", "", "1e999", "1,5"}) {
        const std::string msg = error_of(
            [&] { bsdf_with(fmt::format("<float name=\"a\" value=\"{}\"/>\n", bad)); });
        EXPECT_CONTAINS(msg, "scene.xml:3");
        EXPECT_CONTAINS(msg, fmt::format("'{}'", bad));
    }
}

TEST(XmlParser, Booleans) {
    auto n = bsdf_with(R"(<boolean name="a" value="true"/>
<boolean name="b" value="FALSE"/>
<boolean name="c" value="True"/>
)");
    EXPECT_TRUE(n->props.get_bool("a"));
    EXPECT_FALSE(n->props.get_bool("b"));
    EXPECT_TRUE(n->props.get_bool("c"));
    const std::string msg =
        error_of([] { bsdf_with("<boolean name=\"a\" value=\"yes\"/>\n"); });
    EXPECT_CONTAINS(msg, "scene.xml:3");
    EXPECT_CONTAINS(msg, "'yes'");
}

TEST(XmlParser, Strings) {
    auto n = bsdf_with(R"(<string name="a" value="models/mesh 1.obj"/>
<string name="b" value=""/>
<string name="c" value="a &amp; b"/>
)");
    EXPECT_EQ(n->props.get_string("a"), "models/mesh 1.obj");
    EXPECT_EQ(n->props.get_string("b"), "");
    EXPECT_EQ(n->props.get_string("c"), "a & b");
}

TEST(XmlParser, PointsAndVectors) {
    auto n = bsdf_with(R"(<point name="a" x="1" y="2" z="3"/>
<point name="b" y="5"/>
<vector name="c" value="1, -2, 3.5"/>
<vector name="d" value="4 5 6"/>
)");
    expect_vec(n->props.get_vector("a"), {1, 2, 3});
    expect_vec(n->props.get_vector("b"), {0, 5, 0});
    expect_vec(n->props.get_vector("c"), {1, -2, 3.5});
    expect_vec(n->props.get_vector("d"), {4, 5, 6});
    std::string msg = error_of([] { bsdf_with("<point name=\"a\" x=\"1\" value=\"1 2 3\"/>\n"); });
    EXPECT_CONTAINS(msg, "scene.xml:3");
    msg = error_of([] { bsdf_with("<point name=\"a\" value=\"1 2\"/>\n"); });
    EXPECT_CONTAINS(msg, "scene.xml:3");
    EXPECT_CONTAINS(msg, "\"1 2\"");
    msg = error_of([] { bsdf_with("<vector name=\"a\" x=\"one\"/>\n"); });
    EXPECT_CONTAINS(msg, "scene.xml:3");
    EXPECT_CONTAINS(msg, "'one'");
}

TEST(XmlParser, RgbValues) {
    auto n = bsdf_with(R"(<rgb name="a" value="0.1, 0.2, 0.3"/>
<rgb name="b" value="0.1 0.2   0.3"/>
<rgb name="c" value="0.5"/>
<rgb name="d" value="#ff8000"/>
<rgb name="e" value="0.1,0.2,0.3" intent="reflectance"/>
)");
    expect_rgb(n->props.get_spectrum("a"), {0.1, 0.2, 0.3});
    expect_rgb(n->props.get_spectrum("b"), {0.1, 0.2, 0.3});
    expect_rgb(n->props.get_spectrum("c"), Spectrum(0.5));
    expect_rgb(n->props.get_spectrum("d"), {1.0, srgb_to_linear(128 / 255.0), 0.0});
    expect_rgb(n->props.get_spectrum("e"), {0.1, 0.2, 0.3});
    for (const char *bad : {"#12345", "#gg0000", "1, 2", "1 2 3 4", "a b c"}) {
        const std::string msg =
            error_of([&] { bsdf_with(fmt::format("<rgb name=\"a\" value=\"{}\"/>\n", bad)); });
        EXPECT_CONTAINS(msg, "scene.xml:3");
        EXPECT_CONTAINS(msg, bad[0] == 'a' ? std::string("'a'") : std::string(bad));
    }
}

TEST(XmlParser, SrgbValuesAreLinearised) {
    auto n = bsdf_with(R"(<srgb name="a" value="0.5"/>
<srgb name="b" value="0.2, 0.5, 1"/>
<srgb name="c" value="#f9aa34"/>
)");
    expect_rgb(n->props.get_spectrum("a"), Spectrum(srgb_to_linear(0.5)));
    expect_rgb(n->props.get_spectrum("b"),
               {srgb_to_linear(0.2), srgb_to_linear(0.5), srgb_to_linear(1.0)});
    expect_rgb(n->props.get_spectrum("c"), {srgb_to_linear(0xf9 / 255.0),
                                            srgb_to_linear(0xaa / 255.0),
                                            srgb_to_linear(0x34 / 255.0)});
    EXPECT_NEAR(srgb_to_linear(0.5), 0.214041, 1e-6);
}

TEST(XmlParser, SpectrumValues) {
    const size_t warnings = warning_count();
    auto n = bsdf_with(R"(<spectrum name="a" value="0.7"/>
<spectrum name="b" value="0.1, 0.2, 0.3"/>
<spectrum name="c" value="400:0.2, 500:0.4, 600:0.6, 700:0.8"/>
)");
    expect_rgb(n->props.get_spectrum("a"), Spectrum(0.7));
    expect_rgb(n->props.get_spectrum("b"), {0.1, 0.2, 0.3});
    expect_rgb(n->props.get_spectrum("c"), Spectrum(0.5));
    EXPECT_GE(warning_count(), warnings + 1);
    for (const char *bad : {"1, 2", "400:0.5, 500", "400:x", "1 2 3 4"}) {
        const std::string msg = error_of(
            [&] { bsdf_with(fmt::format("<spectrum name=\"a\" value=\"{}\"/>\n", bad)); });
        EXPECT_CONTAINS(msg, "scene.xml:3");
        EXPECT_CONTAINS(msg, bad);
    }
}

TEST(XmlParser, SpectrumFromSpdFile) {
    const fs::path dir = test_dir();
    write_file(dir / "data" / "eta.spd", "# wavelength value\n400 1.0\n\n500  2.0 # comment\n600\t3.0\n");
    write_file(dir / "data" / "bad.spd", "400 1.0\n500 two\n");
    write_file(dir / "scene.xml",
               scene("<bsdf type=\"conductor\">\n<spectrum name=\"eta\" filename=\"data/eta.spd\"/>\n</bsdf>\n"));
    const size_t warnings = warning_count();
    auto root = parse_scene_file(dir / "scene.xml");
    expect_rgb(root->children.at(0).node->props.get_spectrum("eta"), Spectrum(2.0));
    EXPECT_GE(warning_count(), warnings + 1);

    write_file(dir / "bad.xml",
               scene("<bsdf type=\"conductor\">\n<spectrum name=\"eta\" filename=\"data/bad.spd\"/>\n</bsdf>\n"));
    std::string msg = error_of([&] { parse_scene_file(dir / "bad.xml"); });
    EXPECT_CONTAINS(msg, "bad.spd:2");
    EXPECT_CONTAINS(msg, "'500 two'");

    write_file(dir / "missing.xml",
               scene("<bsdf type=\"conductor\">\n<spectrum name=\"eta\" filename=\"nope.spd\"/>\n</bsdf>\n"));
    msg = error_of([&] { parse_scene_file(dir / "missing.xml"); });
    EXPECT_CONTAINS(msg, "missing.xml:3");
    EXPECT_CONTAINS(msg, "'nope.spd'");
}

TEST(XmlParser, Blackbody) {
    auto n = bsdf_with(R"(<blackbody name="a" temperature="6500"/>
<blackbody name="b" temperature="6500K"/>
<blackbody name="c" temperature="6500" scale="2"/>
<blackbody name="d" temperature="3000K"/>
)");
    const Spectrum a = n->props.get_spectrum("a");
    expect_rgb(n->props.get_spectrum("b"), a, 1e-9 * a.max_component());
    expect_rgb(n->props.get_spectrum("c"), a * 2, 1e-9 * a.max_component());
    // CIE xy chromaticity of the black body locus (CIE 15: 6500 K ~ (0.3135, 0.3237),
    // 3000 K ~ (0.4369, 0.4041)); the analytic fit is accurate to a few thousandths.
    auto xy = [](const Spectrum &s) {
        const double X = 0.412453 * s.r + 0.357580 * s.g + 0.180423 * s.b;
        const double Y = 0.212671 * s.r + 0.715160 * s.g + 0.072169 * s.b;
        const double Z = 0.019334 * s.r + 0.119193 * s.g + 0.950227 * s.b;
        return std::pair{X / (X + Y + Z), Y / (X + Y + Z)};
    };
    const auto [x65, y65] = xy(a);
    EXPECT_NEAR(x65, 0.3135, 0.004);
    EXPECT_NEAR(y65, 0.3237, 0.004);
    const Spectrum d = n->props.get_spectrum("d");
    const auto [x30, y30] = xy(d);
    EXPECT_NEAR(x30, 0.4369, 0.004);
    EXPECT_NEAR(y30, 0.4041, 0.004);
    EXPECT_GT(d.r, d.g);
    EXPECT_GT(d.g, d.b);
    // Radiance units as Mitsuba: W/(m^2 sr nm) normalised by the integral of y-bar.
    // Y(6500 K) = int B ybar / int ybar ~ B(555 nm, 6500 K) = 4.27e4.
    EXPECT_GT(a.luminance(), 3.8e4);
    EXPECT_LT(a.luminance(), 4.6e4);
    for (const char *bad : {"-5", "hot", "0"}) {
        const std::string msg = error_of([&] {
            bsdf_with(fmt::format("<blackbody name=\"a\" temperature=\"{}\"/>\n", bad));
        });
        EXPECT_CONTAINS(msg, "scene.xml:3");
        EXPECT_CONTAINS(msg, fmt::format("'{}'", bad));
    }
}

// --- Transforms ---------------------------------------------------------------------------

namespace {
Transform transform_of(const std::string &ops) {
    auto n = only_child(parse_xml(
        scene("<shape type=\"obj\">\n<transform name=\"toWorld\">\n" + ops + "</transform>\n</shape>\n")));
    return n->props.get_transform("toWorld");
}
std::string transform_error(const std::string &ops) {
    return error_of([&] { transform_of(ops); });
}
} // namespace

TEST(XmlParser, TransformCompositionOrder) {
    // Translate then scale: (1,0,0) -> (2,0,0) -> (4,0,0).
    Transform t = transform_of("<translate x=\"1\"/>\n<scale value=\"2\"/>\n");
    expect_vec(t.point({1, 0, 0}), {4, 0, 0});
    // Scale then translate: (1,0,0) -> (2,0,0) -> (3,0,0).
    t = transform_of("<scale value=\"2\"/>\n<translate x=\"1\"/>\n");
    expect_vec(t.point({1, 0, 0}), {3, 0, 0});
    // Three ops: T = op3 * op2 * op1.
    t = transform_of("<scale x=\"2\"/>\n<rotate z=\"1\" angle=\"90\"/>\n<translate value=\"0 0 5\"/>\n");
    expect_vec(t.point({1, 0, 0}), {0, 2, 5});
    const Transform expected = Transform::translate({0, 0, 5}) *
                               Transform::rotate({0, 0, 1}, 90) * Transform::scale({2, 1, 1});
    for (int i = 0; i < 4; ++i)
        for (int j = 0; j < 4; ++j)
            EXPECT_NEAR(t.matrix().m[i][j], expected.matrix().m[i][j], 1e-12);
    EXPECT_TRUE(transform_of("").is_identity());
}

TEST(XmlParser, TransformOps) {
    expect_vec(transform_of("<translate x=\"1\" y=\"2\" z=\"3\"/>\n").point({0, 0, 0}), {1, 2, 3});
    expect_vec(transform_of("<translate y=\"2\"/>\n").point({0, 0, 0}), {0, 2, 0});
    expect_vec(transform_of("<translate value=\"1, 2, 3\"/>\n").point({0, 0, 0}), {1, 2, 3});
    expect_vec(transform_of("<rotate y=\"1\" angle=\"90\"/>\n").point({1, 0, 0}), {0, 0, -1});
    expect_vec(transform_of("<rotate value=\"0 1 0\" angle=\"90\"/>\n").point({1, 0, 0}),
               {0, 0, -1});
    expect_vec(transform_of("<scale x=\"2\" z=\"-1\"/>\n").point({1, 1, 1}), {2, 1, -1});
    expect_vec(transform_of("<scale value=\"1 2 3\"/>\n").point({1, 1, 1}), {1, 2, 3});
    // Row-major: the last column is the translation.
    const Transform m =
        transform_of("<matrix value=\"0 -1 0 5  1 0 0 6  0 0 1 7  0 0 0 1\"/>\n");
    expect_vec(m.point({1, 0, 0}), {5, 7, 7});
    EXPECT_DOUBLE_EQ(m.matrix().m[0][3], 5);
    EXPECT_DOUBLE_EQ(m.matrix().m[1][0], 1);
}

TEST(XmlParser, LookAt) {
    const Transform t = transform_of(
        "<lookat origin=\"1, 2, 3\" target=\"1, 2, 10\" up=\"0, 1, 0\"/>\n");
    const Transform expected = Transform::look_at({1, 2, 3}, {1, 2, 10}, {0, 1, 0});
    EXPECT_EQ(t.matrix(), expected.matrix());
    expect_vec(t.point({0, 0, 0}), {1, 2, 3});
    expect_vec(t.vector({0, 0, 1}), {0, 0, 1});
    // Without "up" any perpendicular direction is used.
    const Transform u = transform_of("<lookat origin=\"0 0 0\" target=\"5 0 0\"/>\n");
    expect_vec(u.vector({0, 0, 1}), {1, 0, 0});
    EXPECT_NEAR(dot(u.vector({0, 1, 0}), Vec3(1, 0, 0)), 0, 1e-12);
    // A lookat after a translation: the lookat is applied last.
    const Transform v = transform_of(
        "<translate x=\"1\"/>\n<lookat origin=\"0 0 0\" target=\"0 0 1\" up=\"0 1 0\"/>\n");
    expect_vec(v.point({0, 0, 0}), Transform::look_at({0, 0, 0}, {0, 0, 1}, {0, 1, 0}).point({1, 0, 0}));
}

TEST(XmlParser, TransformErrors) {
    std::string msg = transform_error("<matrix value=\"1 0 0 0 0 1 0 0 0 0 0 0 0 0 0 1\"/>\n");
    EXPECT_CONTAINS(msg, "scene.xml:4");
    EXPECT_CONTAINS(msg, "singular");
    msg = transform_error("<matrix value=\"1 0 0 0 0 1 0 0 0 0 1 0 0 0 0\"/>\n");
    EXPECT_CONTAINS(msg, "scene.xml:4");
    EXPECT_CONTAINS(msg, "16");
    msg = transform_error("<scale x=\"0\"/>\n");
    EXPECT_CONTAINS(msg, "scene.xml:4");
    EXPECT_CONTAINS(msg, "x=\"0\"");
    msg = transform_error("<rotate angle=\"30\"/>\n");
    EXPECT_CONTAINS(msg, "scene.xml:4");
    EXPECT_CONTAINS(msg, "axis");
    msg = transform_error("<rotate x=\"1\"/>\n");
    EXPECT_CONTAINS(msg, "scene.xml:4");
    EXPECT_CONTAINS(msg, "'angle'");
    msg = transform_error("<translate x=\"1\" y=\"abc\"/>\n");
    EXPECT_CONTAINS(msg, "scene.xml:4");
    EXPECT_CONTAINS(msg, "'abc'");
    msg = transform_error("<lookat origin=\"1 1 1\" target=\"1 1 1\" up=\"0 1 0\"/>\n");
    EXPECT_CONTAINS(msg, "scene.xml:4");
    EXPECT_CONTAINS(msg, "origin=\"1 1 1\"");
    msg = transform_error("<lookat origin=\"0 0 0\" target=\"0 1 0\" up=\"0 1 0\"/>\n");
    EXPECT_CONTAINS(msg, "scene.xml:4");
    EXPECT_CONTAINS(msg, "parallel");
    msg = transform_error("<lookat origin=\"0 0\" target=\"0 0 1\"/>\n");
    EXPECT_CONTAINS(msg, "scene.xml:4");
    EXPECT_CONTAINS(msg, "\"0 0\"");
    msg = transform_error("<shape type=\"sphere\"/>\n");
    EXPECT_CONTAINS(msg, "scene.xml:4");
    msg = parse_error(scene("<shape type=\"obj\">\n    <translate x=\"1\"/>\n</shape>\n"));
    EXPECT_CONTAINS(msg, "scene.xml:3:5");
    EXPECT_CONTAINS(msg, "only allowed inside <transform>");
    msg = parse_error(scene("<shape type=\"obj\">\n<transform>\n</transform>\n</shape>\n"));
    EXPECT_CONTAINS(msg, "scene.xml:3");
    EXPECT_CONTAINS(msg, "'name'");
}

// --- References, ids, aliases -------------------------------------------------------------

TEST(XmlParser, RefsShareTheSameNode) {
    auto root = parse_xml(scene(R"(<bsdf type="diffuse" id="white"/>
<shape type="sphere">
    <ref id="white"/>
</shape>
<shape type="cube">
    <ref name="bsdf" id="white"/>
</shape>
)"));
    ASSERT_EQ(root->children.size(), 3u);
    auto white = root->children[0].node;
    const SceneChild &r1 = root->children[1].node->children.at(0);
    const SceneChild &r2 = root->children[2].node->children.at(0);
    EXPECT_TRUE(r1.is_ref);
    EXPECT_TRUE(r2.is_ref);
    EXPECT_EQ(r1.node, white);
    EXPECT_EQ(r2.node, white);
    EXPECT_EQ(r2.name, "bsdf");
    EXPECT_EQ(r1.location.line, 4);
    EXPECT_EQ(r1.node->location.line, 2);
    EXPECT_FALSE(root->children[0].is_ref);
}

TEST(XmlParser, ForwardRefs) {
    auto root = parse_xml(scene(R"(<shape type="sphere">
    <ref id="later"/>
</shape>
<bsdf type="diffuse" id="later"/>
)"));
    EXPECT_EQ(root->children[0].node->children.at(0).node, root->children[1].node);
}

TEST(XmlParser, UnknownRefIsAnError) {
    const std::string msg = parse_error(scene("<shape type=\"sphere\">\n    <ref id=\"nothere\"/>\n</shape>\n"));
    EXPECT_CONTAINS(msg, "scene.xml:3:10");
    EXPECT_CONTAINS(msg, "'nothere'");
}

TEST(XmlParser, DuplicateIdNamesBothLocations) {
    const std::string msg = parse_error(scene(R"(<bsdf type="diffuse" id="a"/>
<texture type="bitmap" id="b"/>
<bsdf type="plastic" id="a"/>
)"));
    EXPECT_CONTAINS(msg, "scene.xml:4");
    EXPECT_CONTAINS(msg, "scene.xml:2");
    EXPECT_CONTAINS(msg, "'a'");
}

TEST(XmlParser, ReferenceCyclesAreErrors) {
    std::string msg = parse_error(scene(R"(<bsdf type="twosided" id="self">
    <ref id="self"/>
</bsdf>
)"));
    EXPECT_CONTAINS(msg, "scene.xml:3");
    EXPECT_CONTAINS(msg, "cycle");
    EXPECT_CONTAINS(msg, "'self'");
    msg = parse_error(scene(R"(<bsdf type="mask" id="a">
    <ref id="b"/>
</bsdf>
<bsdf type="mask" id="b">
    <bsdf type="twosided">
        <ref id="a"/>
    </bsdf>
</bsdf>
)"));
    EXPECT_CONTAINS(msg, "cycle");
    EXPECT_CONTAINS(msg, "a -> b");
    // Referencing one's own descendant is not a cycle.
    EXPECT_NO_THROW(parse_xml(scene(R"(<bsdf type="blend" id="a">
    <bsdf type="diffuse" id="inner"/>
    <ref id="inner"/>
</bsdf>
)")));
}

TEST(XmlParser, Aliases) {
    auto root = parse_xml(scene(R"(<alias id="mat" as="other"/>
<bsdf type="diffuse" id="mat"/>
<alias id="other" as="third"/>
<shape type="sphere">
    <ref id="other"/>
    <ref name="x" id="third"/>
</shape>
)"));
    auto mat = root->children.at(0).node;
    EXPECT_EQ(mat->id, "mat");
    auto shape = root->children.at(1).node;
    EXPECT_EQ(shape->children.at(0).node, mat);
    EXPECT_EQ(shape->children.at(1).node, mat);

    std::string msg = parse_error(scene("<alias id=\"ghost\" as=\"b\"/>\n"));
    EXPECT_CONTAINS(msg, "scene.xml:2");
    EXPECT_CONTAINS(msg, "'ghost'");
    msg = parse_error(scene("<bsdf type=\"diffuse\" id=\"a\"/>\n<bsdf type=\"diffuse\" id=\"b\"/>\n<alias id=\"a\" as=\"b\"/>\n"));
    EXPECT_CONTAINS(msg, "scene.xml:4");
    EXPECT_CONTAINS(msg, "scene.xml:3");
    EXPECT_CONTAINS(msg, "'b'");
}

// --- Parameters ---------------------------------------------------------------------------

TEST(XmlParser, DefaultsAndDefines) {
    const std::string xml = scene(R"(<default name="spp" value="16"/>
<default name="mat" value="diffuse"/>
<sampler type="independent">
    <integer name="sampleCount" value="$spp"/>
    <string name="s" value="x$spp-$mat"/>
</sampler>
<bsdf type="$mat" id="m_$mat"/>
)");
    auto root = parse_xml(xml);
    EXPECT_EQ(root->children.at(0).node->props.get_int("sampleCount"), 16);
    EXPECT_EQ(root->children.at(0).node->props.get_string("s"), "x16-diffuse");
    EXPECT_EQ(root->children.at(1).node->type, "diffuse");
    EXPECT_EQ(root->children.at(1).node->id, "m_diffuse");

    ParseOptions opts;
    opts.defines["spp"] = "256";
    root = parse_xml(xml, opts);
    EXPECT_EQ(root->children.at(0).node->props.get_int("sampleCount"), 256);
    EXPECT_EQ(root->children.at(1).node->type, "diffuse");

    // A define without any default.
    opts.defines["extra"] = "0.25";
    root = parse_xml(scene("<bsdf type=\"diffuse\">\n<float name=\"f\" value=\"$extra\"/>\n</bsdf>\n"), opts);
    EXPECT_DOUBLE_EQ(root->children.at(0).node->props.get_float("f"), 0.25);
}

TEST(XmlParser, UndefinedParameterIsAnError) {
    std::string msg = parse_error(scene("<sampler type=\"independent\">\n    <integer name=\"sampleCount\" value=\"$spp\"/>\n</sampler>\n"));
    EXPECT_CONTAINS(msg, "scene.xml:3:33");
    EXPECT_CONTAINS(msg, "'$spp'");
    // A default only applies after it.
    msg = parse_error(scene("<bsdf type=\"$m\"/>\n<default name=\"m\" value=\"diffuse\"/>\n"));
    EXPECT_CONTAINS(msg, "scene.xml:2");
    EXPECT_CONTAINS(msg, "'$m'");
}

// --- Includes -----------------------------------------------------------------------------

TEST(XmlParser, IncludeSplicesChildrenInPlace) {
    const fs::path dir = test_dir();
    write_file(dir / "parts" / "materials.xml", scene(R"(<bsdf type="diffuse" id="white"/>
<include filename="more.xml"/>
)"));
    write_file(dir / "parts" / "more.xml", scene("<bsdf type=\"plastic\" id=\"shiny\"/>\n", "0.5.0"));
    write_file(dir / "scene.xml", scene(R"(<integrator type="path"/>
<include filename="parts/materials.xml"/>
<shape type="sphere">
    <ref id="white"/>
    <include filename="parts/emitter.xml"/>
</shape>
)"));
    write_file(dir / "parts" / "emitter.xml", scene("<emitter type=\"area\"/>\n<float name=\"radius\" value=\"2\"/>\n"));
    auto root = parse_scene_file(dir / "scene.xml");
    ASSERT_EQ(root->children.size(), 4u);
    EXPECT_EQ(root->children[0].node->type, "path");
    EXPECT_EQ(root->children[1].node->id, "white");
    EXPECT_EQ(root->children[2].node->id, "shiny");
    auto shape = root->children[3].node;
    EXPECT_EQ(shape->children.at(0).node, root->children[1].node);
    EXPECT_EQ(shape->children.at(1).node->kind, ObjectKind::Emitter);
    EXPECT_DOUBLE_EQ(shape->props.get_float("radius"), 2);
    // Nodes remember the file (and folder) they were written in.
    EXPECT_CONTAINS(root->children[1].node->location.file, "materials.xml");
    EXPECT_EQ(root->children[1].node->location.line, 2);
    EXPECT_EQ(fs::weakly_canonical(root->children[1].node->directory),
              fs::weakly_canonical(dir / "parts"));
    EXPECT_EQ(fs::weakly_canonical(root->directory), fs::weakly_canonical(dir));
}

TEST(XmlParser, IncludeUsesResolverAndParameters) {
    const fs::path dir = test_dir();
    write_file(dir / "lib" / "mat_red.xml",
               scene("<bsdf type=\"diffuse\" id=\"m\">\n<rgb name=\"reflectance\" value=\"$r, 0, 0\"/>\n</bsdf>\n"));
    const std::string xml = scene(R"(<default name="color" value="red"/>
<default name="r" value="0.5"/>
<include filename="mat_$color.xml"/>
)");
    ParseOptions opts;
    std::string msg = error_of([&] { parse_scene_string(xml, (dir / "main.xml").string(), opts); });
    EXPECT_CONTAINS(msg, "main.xml:4");
    EXPECT_CONTAINS(msg, "'mat_red.xml'");
    opts.resolver.append(dir / "lib");
    auto root = parse_scene_string(xml, (dir / "main.xml").string(), opts);
    expect_rgb(root->children.at(0).node->props.get_spectrum("reflectance"), {0.5, 0, 0});
    opts.defines["r"] = "0.25";
    root = parse_scene_string(xml, (dir / "main.xml").string(), opts);
    expect_rgb(root->children.at(0).node->props.get_spectrum("reflectance"), {0.25, 0, 0});
}

TEST(XmlParser, IdsAreGlobalAcrossIncludes) {
    const fs::path dir = test_dir();
    write_file(dir / "a.xml", scene("<shape type=\"sphere\">\n<ref id=\"main_mat\"/>\n</shape>\n<bsdf type=\"diffuse\" id=\"dup\"/>\n"));
    write_file(dir / "scene.xml", scene("<include filename=\"a.xml\"/>\n<bsdf type=\"diffuse\" id=\"main_mat\"/>\n"));
    auto root = parse_scene_file(dir / "scene.xml");
    EXPECT_EQ(root->children.at(0).node->children.at(0).node, root->children.at(2).node);

    write_file(dir / "dup.xml", scene("<include filename=\"a.xml\"/>\n<bsdf type=\"diffuse\" id=\"main_mat\"/>\n<bsdf type=\"diffuse\" id=\"dup\"/>\n"));
    const std::string msg = error_of([&] { parse_scene_file(dir / "dup.xml"); });
    EXPECT_CONTAINS(msg, "dup.xml:4");
    EXPECT_CONTAINS(msg, "a.xml:5");
    EXPECT_CONTAINS(msg, "'dup'");
}

TEST(XmlParser, IncludeErrors) {
    const fs::path dir = test_dir();
    // Missing file.
    write_file(dir / "missing.xml", scene("<bsdf type=\"diffuse\"/>\n<include filename=\"nope.xml\"/>\n"));
    std::string msg = error_of([&] { parse_scene_file(dir / "missing.xml"); });
    EXPECT_CONTAINS(msg, "missing.xml:3");
    EXPECT_CONTAINS(msg, "'nope.xml'");
    // Cycle A -> B -> A.
    write_file(dir / "a.xml", scene("<include filename=\"b.xml\"/>\n"));
    write_file(dir / "b.xml", scene("<bsdf type=\"diffuse\"/>\n<include filename=\"a.xml\"/>\n"));
    msg = error_of([&] { parse_scene_file(dir / "a.xml"); });
    EXPECT_CONTAINS(msg, "b.xml:3");
    EXPECT_CONTAINS(msg, "include cycle");
    EXPECT_CONTAINS(msg, "a.xml -> ");
    // Self include.
    write_file(dir / "self.xml", scene("<include filename=\"self.xml\"/>\n"));
    msg = error_of([&] { parse_scene_file(dir / "self.xml"); });
    EXPECT_CONTAINS(msg, "self.xml:2");
    EXPECT_CONTAINS(msg, "include cycle");
    // The included file must be a versioned scene.
    write_file(dir / "bare.xml", "<bsdf type=\"diffuse\"/>\n");
    write_file(dir / "c.xml", scene("<include filename=\"bare.xml\"/>\n"));
    msg = error_of([&] { parse_scene_file(dir / "c.xml"); });
    EXPECT_CONTAINS(msg, "bare.xml:1");
    EXPECT_CONTAINS(msg, "c.xml:2");
    // Errors inside an included file point into that file.
    write_file(dir / "badval.xml", scene("<bsdf type=\"diffuse\">\n<float name=\"a\" value=\"x1\"/>\n</bsdf>\n"));
    write_file(dir / "d.xml", scene("<include filename=\"badval.xml\"/>\n"));
    msg = error_of([&] { parse_scene_file(dir / "d.xml"); });
    EXPECT_CONTAINS(msg, "badval.xml:3");
    EXPECT_CONTAINS(msg, "'x1'");
    EXPECT_CONTAINS(msg, "d.xml:2");
    // Including the same file twice (not a cycle) is fine, except for its ids.
    write_file(dir / "plain.xml", scene("<bsdf type=\"diffuse\"/>\n"));
    write_file(dir / "twice.xml", scene("<include filename=\"plain.xml\"/>\n<include filename=\"plain.xml\"/>\n"));
    EXPECT_EQ(parse_scene_file(dir / "twice.xml")->children.size(), 2u);
}

TEST(XmlParser, MissingSceneFile) {
    const std::string msg = error_of([] { parse_scene_file(test_dir() / "absent.xml"); });
    EXPECT_CONTAINS(msg, "absent.xml");
}

TEST(XmlParser, ParseStringUsesVirtualName) {
    auto root = parse_scene_string(scene("<bsdf type=\"diffuse\"/>\n"), "virtual.xml");
    EXPECT_EQ(root->children.at(0).node->location.file, "virtual.xml");
    EXPECT_EQ(root->children.at(0).node->location.line, 2);
    EXPECT_EQ(root->directory, fs::current_path());
    const std::string msg = error_of([] {
        parse_scene_string(scene("<bsdf type=\"diffuse\">\n  <integer name=\"a\" value=\"1.5\"/>\n</bsdf>\n"), "virtual.xml");
    });
    EXPECT_CONTAINS(msg, "virtual.xml:3:");
    EXPECT_CONTAINS(msg, "'1.5'");
}

// --- File resolver ------------------------------------------------------------------------

TEST(FileResolver, SearchOrder) {
    const fs::path dir = test_dir();
    write_file(dir / "a" / "f.txt", "a");
    write_file(dir / "b" / "f.txt", "b");
    write_file(dir / "b" / "g.txt", "b");
    write_file(dir / "c" / "h.txt", "c");
    FileResolver r;
    r.append(dir / "b");
    r.append(dir / "b"); // ignored duplicate
    r.append(dir / "c");
    EXPECT_EQ(r.paths().size(), 2u);
    EXPECT_EQ(r.find("f.txt", dir / "a"), (dir / "a" / "f.txt").lexically_normal());
    EXPECT_EQ(r.find("f.txt"), (dir / "b" / "f.txt").lexically_normal());
    EXPECT_EQ(r.find("g.txt", dir / "a"), (dir / "b" / "g.txt").lexically_normal());
    EXPECT_EQ(r.find("h.txt"), (dir / "c" / "h.txt").lexically_normal());
    EXPECT_FALSE(r.find("nothing.txt"));
    EXPECT_EQ(r.resolve("nothing.txt"), fs::path("nothing.txt"));
    EXPECT_EQ(r.resolve("h.txt"), (dir / "c" / "h.txt").lexically_normal());
    EXPECT_TRUE(r.resolve("h.txt").is_absolute());
    // Absolute names are only checked for existence.
    EXPECT_EQ(r.find((dir / "a" / "f.txt").string()), dir / "a" / "f.txt");
    EXPECT_FALSE(r.find((dir / "a" / "zzz.txt").string()));
    r.prepend(dir / "c");
    EXPECT_EQ(r.paths().front(), (dir / "c").lexically_normal());
    EXPECT_EQ(r.paths().size(), 2u);
}

// --- Real scenes and scale ----------------------------------------------------------------

TEST(XmlParser, SharedScenesParse) {
    const auto scenes = test::shared_scenes_dir();
    if (!scenes) GTEST_SKIP() << "../shared/scenes is absent";
    int parsed = 0;
    for (const auto &entry : fs::directory_iterator(*scenes)) {
        const fs::path file = entry.path() / "scene.xml";
        if (!fs::is_regular_file(file)) continue;
        SCOPED_TRACE(file.string());
        std::shared_ptr<SceneNode> root;
        ASSERT_NO_THROW(root = parse_scene_file(file)) << file;
        EXPECT_GE(root->children_of(ObjectKind::Shape).size(), 1u);
        EXPECT_EQ(root->children_of(ObjectKind::Sensor).size(), 1u);
        // Every reference is resolved.
        std::vector<const SceneNode *> stack{root.get()};
        while (!stack.empty()) {
            const SceneNode *n = stack.back();
            stack.pop_back();
            for (const SceneChild &c : n->children) {
                ASSERT_TRUE(c.node);
                if (!c.is_ref) stack.push_back(c.node.get());
            }
        }
        ++parsed;
    }
    EXPECT_GE(parsed, 1);
}

// A large document parses completely with correct line numbers (no timing assertion: speed is
// a benchmark's business, not a test's).
TEST(XmlParser, LargeSceneLocations) {
    std::string body;
    body.reserve(40 << 20);
    constexpr int n = 20000;
    body += "<bsdf type=\"diffuse\" id=\"m\"/>\n";
    for (int i = 0; i < n; ++i)
        body += fmt::format("<shape type=\"sphere\" id=\"s{}\">\n  <float name=\"radius\" "
                            "value=\"{}\"/>\n  <transform name=\"toWorld\">\n    <translate "
                            "x=\"{}\"/>\n  </transform>\n  <ref id=\"m\"/>\n</shape>\n",
                            i, 1 + i, i);
    auto root = parse_xml(scene(body));
    ASSERT_EQ(root->children.size(), size_t(n) + 1);
    const auto &last = root->children.back();
    EXPECT_EQ(last.node->location.line, 3 + 7 * (n - 1));
    EXPECT_EQ(last.node->children.at(0).node, root->children[0].node);
}
