// Scene loading: every shared third-party scene loads; plugin errors name file, line and value;
// command-line overrides (--size, --integrator, --set) behave as documented.

#include "speculum/bsdf/bsdf.h"
#include "speculum/core/error.h"
#include "speculum/core/log.h"
#include "speculum/integrator/path/path.h"
#include "speculum/emitter/emitter.h"
#include "speculum/scene/loader.h"
#include "speculum/scene/scene.h"
#include "speculum/sensor/sensor.h"
#include "support/paths.h"

#include <gtest/gtest.h>

#include <fstream>

using namespace speculum;

namespace {

const char *minimal_scene = R"(<scene version="0.6.0">
  <sensor type="perspective"><float name="fov" value="45"/>
    <film type="hdrfilm"><integer name="width" value="64"/><integer name="height" value="32"/></film>
  </sensor>
  <shape type="sphere"><emitter type="area"><rgb name="radiance" value="1, 1, 1"/></emitter></shape>
</scene>)";

/// Loads `xml` expecting a SceneError whose message contains every string in `parts`.
void expect_error(const std::string &xml, std::initializer_list<std::string> parts,
                  const LoadOptions &opts = {}) {
    try {
        load_scene_string(xml, "bad.xml", opts);
        FAIL() << "expected a SceneError";
    } catch (const SceneError &e) {
        for (auto &p : parts)
            EXPECT_NE(std::string(e.what()).find(p), std::string::npos)
                << "message '" << e.what() << "' lacks '" << p << "'";
    }
}

std::string with_shape(const std::string &shape) {
    return std::string(R"(<scene version="0.6.0">
  <sensor type="perspective"><float name="fov" value="45"/></sensor>
  )") + shape + "\n</scene>";
}

} // namespace

TEST(Loader, SharedScenesLoad) {
    const auto dir = test::shared_scenes_dir();
    if (!dir) GTEST_SKIP() << "../shared/scenes not present";
    // Expected shape and triangle counts per scene (meshes as stored in the shared copies).
    struct Expect {
        const char *name;
        size_t shapes;
        Vec2i film;
    };
    const Expect expected[] = {{"cornell-box", 8, {1024, 1024}},   {"dining-room", 53, {1280, 720}},
                               {"teapot", 3, {1280, 720}},         {"veach-bidir", 14, {1024, 1024}},
                               {"veach-mis", 9, {1280, 720}},      {"volumetric-caustic", 8, {1024, 1024}},
                               {"water-caustic", 10, {1024, 1024}}};
    for (const Expect &e : expected) {
        SCOPED_TRACE(e.name);
        auto scene = load_scene(*dir / e.name / "scene.xml");
        EXPECT_EQ(scene->shapes().size(), e.shapes);
        EXPECT_EQ(scene->sensor().film().size(), e.film);
        EXPECT_TRUE(scene->bounds().valid());
        for (auto &s : scene->shapes()) EXPECT_GT(s->surface_area(), 0) << s->to_string();
    }
}

TEST(Loader, StrictModeRejectsFallbacks) {
    // A plugin this build lacks (Mitsuba's photon mapper): a fallback normally, an error in
    // strict mode.
    const std::string xml = R"(<scene version="0.6.0">
  <integrator type="sppm"><integer name="maxDepth" value="9"/></integrator>
  <sensor type="perspective"><float name="fov" value="45"/></sensor>
  <shape type="sphere"><emitter type="area"><rgb name="radiance" value="1, 1, 1"/></emitter></shape>
</scene>)";
    EXPECT_NO_THROW(load_scene_string(xml, "scene.xml"));
    LoadOptions o;
    o.strict = true;
    try {
        load_scene_string(xml, "scene.xml", o);
        FAIL() << "strict mode accepted an unimplemented plugin";
    } catch (const SceneError &e) {
        EXPECT_NE(std::string(e.what()).find("scene.xml:"), std::string::npos);
        EXPECT_NE(std::string(e.what()).find("this build has"), std::string::npos);
    }
}

TEST(Loader, FallbackWarnsOncePerType) {
    const std::string xml = with_shape(R"(<shape type="sphere"><bsdf type="irawan"><float name="alpha" value="0.1"/></bsdf></shape>
  <shape type="sphere"><float name="radius" value="0.5"/><bsdf type="irawan"/></shape>)");
    reset_warning_count();
    auto scene = load_scene_string(xml, "fallback.xml");
    EXPECT_EQ(scene->stats().fallbacks.at("bsdf:irawan"), 2u);
    EXPECT_EQ(warning_count(), 2u); // one for the type, one for "no emitters"
}

TEST(Loader, ErrorsNameFileLineAndValue) {
    expect_error(with_shape(R"(<shape type="teapot"/>)"), {"bad.xml:3:", "teapot", "sphere"});
    expect_error(with_shape(R"(<shape type="sphere"><float name="radus" value="2"/></shape>)"),
                 {"bad.xml:3:", "radus", "not used"});
    expect_error(with_shape(R"(<shape type="sphere"><string name="radius" value="big"/></shape>)"),
                 {"bad.xml:3:", "radius", "float"});
    expect_error(with_shape(R"(<shape type="sphere"><float name="radius" value="-1"/></shape>)"),
                 {"bad.xml:3:", "radius", "-1"});
    expect_error(with_shape(R"(<shape type="obj"><string name="filename" value="missing.obj"/></shape>)"),
                 {"bad.xml:3:", "missing.obj", "not found"});
    expect_error(R"(<scene version="0.6.0"><shape type="sphere"/></scene>)", {"no sensor"});
}

TEST(Loader, SizeOverrideKeepsFieldOfView) {
    LoadOptions o;
    o.film_size = Vec2i(16, 8);
    auto scene = load_scene_string(minimal_scene, "min.xml", o);
    EXPECT_EQ(scene->sensor().film().size(), Vec2i(16, 8));
    auto *cam = dynamic_cast<PerspectiveCamera *>(&scene->sensor());
    ASSERT_NE(cam, nullptr);
    EXPECT_NEAR(cam->fov_x(), 45, 1e-12);
    // The same ray direction at the same relative film position.
    auto full = load_scene_string(minimal_scene, "min.xml");
    const Vec3 a = scene->sensor().sample_ray({4, 2}, {0.5, 0.5})->ray.d;
    const Vec3 b = full->sensor().sample_ray({16, 8}, {0.5, 0.5})->ray.d;
    EXPECT_NEAR(dot(a, b), 1, 1e-12);
}

TEST(Loader, FovAxisConversions) {
    // fovAxis y at aspect 2: tan(fx/2) = 2 tan(fy/2).
    EXPECT_NEAR(std::tan(deg_to_rad(horizontal_fov(30, FovAxis::Y, 2)) / 2),
                2 * std::tan(deg_to_rad(15)), 1e-12);
    // diagonal: the diagonal half-extent is sqrt(1 + 1/aspect^2) times the horizontal one.
    const Float fx = horizontal_fov(60, FovAxis::Diagonal, 2);
    EXPECT_NEAR(std::tan(deg_to_rad(fx) / 2) * std::sqrt(1 + 0.25), std::tan(deg_to_rad(30)), 1e-12);
    EXPECT_EQ(horizontal_fov(50, FovAxis::Smaller, 0.5), 50); // portrait: x is smaller
    EXPECT_NEAR(horizontal_fov(50, FovAxis::Smaller, 2), horizontal_fov(50, FovAxis::Y, 2), 1e-12);
}

TEST(Loader, IntegratorOverrides) {
    LoadOptions o;
    o.integrator_type = "path";
    o.integrator_params = {{"maxDepth", "3"}, {"hideEmitters", "true"}};
    auto scene = load_scene_string(minimal_scene, "min.xml", o);
    auto *pt = dynamic_cast<PathTracer *>(scene->integrator().get());
    ASSERT_NE(pt, nullptr);
    EXPECT_EQ(pt->settings().max_depth, 3);
    EXPECT_TRUE(pt->settings().hide_emitters);

    LoadOptions bad;
    bad.integrator_params = {{"maxDepht", "3"}};
    expect_error(minimal_scene, {"command line", "maxDepht"}, bad);
    LoadOptions wrong_type;
    wrong_type.integrator_params = {{"maxDepth", "deep"}};
    expect_error(minimal_scene, {"maxDepth", "integer"}, wrong_type);
    LoadOptions unknown;
    unknown.integrator_type = "photonmapper2000";
    unknown.strict = true;
    expect_error(minimal_scene, {"photonmapper2000", "path"}, unknown);
}

TEST(Loader, SearchDirsResolveMeshes) {
    const auto dir = test::temp_dir("loader_search");
    std::filesystem::create_directories(dir / "meshes");
    std::ofstream(dir / "meshes" / "tri.obj") << "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n";
    const std::string xml = with_shape(R"(<shape type="obj"><string name="filename" value="tri.obj"/></shape>)");
    expect_error(xml, {"tri.obj", "not found"});
    LoadOptions o;
    o.search_dirs = {dir / "meshes"};
    auto scene = load_scene_string(xml, "s.xml", o);
    EXPECT_EQ(scene->stats().triangles, 1u);
}

TEST(Loader, ShapeWithoutBSDFBetweenMediaIsANullBoundary) {
    // Mitsuba 0.6: a shape without a BSDF that declares media is an index-matched boundary.
    const std::string xml = R"(<scene version="0.6.0">
      <medium type="homogeneous" id="fog"><rgb name="sigmaS" value="1, 1, 1"/>
        <rgb name="sigmaA" value="0, 0, 0"/></medium>
      <shape type="rectangle"><ref name="interior" id="fog"/></shape>
      <shape type="sphere"/>
      <sensor type="perspective"><film type="hdrfilm"><integer name="width" value="4"/>
        <integer name="height" value="4"/></film></sensor>
    </scene>)";
    auto scene = load_scene_string(xml, "boundary.xml");
    ASSERT_EQ(scene->shapes().size(), 2u);
    EXPECT_EQ(scene->shapes()[0]->bsdf()->to_string(), "null");
    EXPECT_EQ(scene->shapes()[0]->bsdf()->flags(), BSDFFlags::Null);
    EXPECT_NE(scene->shapes()[1]->bsdf()->to_string(), "null");
}

TEST(Loader, MediaAreAssignedAsMitsubaDoes) {
    // Shapes take `interior`/`exterior`, the sensor and point lights an unnamed medium, area
    // lights their shape's exterior [Mitsuba 0.6 Shape/Sensor/AbstractEmitter::addChild].
    const std::string xml = R"(<scene version="0.6.0">
      <medium type="homogeneous" id="fog"><rgb name="sigmaS" value="1, 1, 1"/>
        <rgb name="sigmaA" value="0, 0, 0"/></medium>
      <medium type="homogeneous" id="ink"><rgb name="sigmaS" value="2, 2, 2"/>
        <rgb name="sigmaA" value="1, 1, 1"/></medium>
      <shape type="sphere"><bsdf type="dielectric"/><ref name="interior" id="ink"/>
        <ref name="exterior" id="fog"/></shape>
      <shape type="rectangle"><ref name="exterior" id="fog"/>
        <emitter type="area"><rgb name="radiance" value="1, 1, 1"/></emitter></shape>
      <emitter type="point"><ref id="fog"/><point name="position" x="0" y="2" z="0"/></emitter>
      <shape type="disk"/>
      <sensor type="perspective"><ref id="fog"/><film type="hdrfilm">
        <integer name="width" value="4"/><integer name="height" value="4"/></film></sensor>
    </scene>)";
    auto scene = load_scene_string(xml, "media.xml");
    ASSERT_EQ(scene->shapes().size(), 3u);
    const Shape &sphere = *scene->shapes()[0];
    ASSERT_NE(sphere.interior(), nullptr);
    ASSERT_NE(sphere.exterior(), nullptr);
    EXPECT_NE(sphere.interior(), sphere.exterior());
    EXPECT_EQ(sphere.bsdf()->to_string().find("null"), std::string::npos);
    EXPECT_EQ(scene->shapes()[1]->interior(), nullptr);
    EXPECT_EQ(scene->shapes()[1]->exterior(), sphere.exterior());
    EXPECT_EQ(scene->shapes()[2]->interior(), nullptr);
    EXPECT_EQ(scene->sensor().medium(), sphere.exterior());
    ASSERT_EQ(scene->emitters().size(), 2u);
    for (const auto &e : scene->emitters()) EXPECT_EQ(e->medium(), sphere.exterior());
    EXPECT_TRUE(scene->has_media());

    // The side a direction leaves the surface to picks the medium (geometric normal).
    Ray ray(Vec3(0, 0, -5), Vec3(0, 0, 1));
    SurfaceInteraction si;
    ASSERT_TRUE(scene->intersect(ray, si));
    ASSERT_EQ(si.shape, &sphere);
    EXPECT_EQ(si.target_medium(ray.d), sphere.interior());
    EXPECT_EQ(si.target_medium(-ray.d), sphere.exterior());

    auto plain = load_scene_string(minimal_scene, "min.xml");
    EXPECT_FALSE(plain->has_media());
}

TEST(Loader, MisnamedMediaAreErrors) {
    const std::string fog = R"(<medium type="homogeneous" id="fog"><rgb name="sigmaS" value="1, 1, 1"/>
        <rgb name="sigmaA" value="0, 0, 0"/></medium>)";
    expect_error(with_shape(fog + R"(<shape type="sphere"><ref name="inside" id="fog"/></shape>)"),
                 {"bad.xml:", "interior", "'inside'"});
    expect_error(with_shape(fog + R"(<shape type="sphere"><ref id="fog"/></shape>)"),
                 {"bad.xml:", "interior", "''"});
    expect_error(with_shape(fog + R"(<shape type="sphere"><ref name="interior" id="fog"/>
        <ref name="interior" id="fog"/></shape>)"),
                 {"bad.xml:5", "interior", "specified twice"});
    expect_error(R"(<scene version="0.6.0">)" + fog + R"(
      <sensor type="perspective"><ref name="exterior" id="fog"/></sensor></scene>)",
                 {"bad.xml:", "takes no name", "'exterior'"});
}
