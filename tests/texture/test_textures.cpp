// Textures: bilinear and nearest lookups on tiny images (exact values), every wrap mode, the
// uv transform, Mitsuba's checkerboard pattern, 8-bit decoding (sRGB and the `gamma` override),
// means, the scale texture, and the XML parameter names and errors of each plugin.

#include "speculum/core/error.h"
#include "speculum/emitter/emitter.h"
#include "speculum/image/image.h"
#include "speculum/scene/loader.h"
#include "speculum/texture/bitmap.h"
#include "speculum/texture/checkerboard.h"
#include "speculum/texture/scale.h"
#include "support/paths.h"

#include <fmt/format.h>
#include <gtest/gtest.h>

#include <fstream>

using namespace speculum;

namespace {

const Spectrum A(1, 0, 0), B(0, 2, 0), C(0, 0, 4), D(8, 8, 8);

/// The 2x2 image [A B; C D] (A at the top-left).
Image image_2x2() {
    Image img(2, 2, 3);
    img.set_rgb(0, 0, A);
    img.set_rgb(1, 0, B);
    img.set_rgb(0, 1, C);
    img.set_rgb(1, 1, D);
    return img;
}

BitmapTexture bitmap_2x2(WrapMode wu, WrapMode wv, TextureFilter f = TextureFilter::Bilinear,
                         UVTransform t = {}) {
    return BitmapTexture(image_2x2(), wu, wv, f, t);
}

void expect_spectrum(const Spectrum &got, const Spectrum &want, double tol = 1e-6,
                     const std::string &what = {}) {
    EXPECT_NEAR(got.r, want.r, tol) << what;
    EXPECT_NEAR(got.g, want.g, tol) << what;
    EXPECT_NEAR(got.b, want.b, tol) << what;
}

SurfaceInteraction at_uv(double u, double v) {
    SurfaceInteraction si;
    si.uv = Vec2(u, v);
    return si;
}

/// Loads a scene whose one area light has the texture `texture_xml` as radiance, and returns
/// that texture (the loader path for every texture plugin).
TexturePtr load_texture(const std::string &texture_xml, std::unique_ptr<Scene> &keep) {
    const std::string xml = R"(<scene version="0.6.0">
  <sensor type="perspective"><float name="fov" value="45"/></sensor>
  <shape type="rectangle"><emitter type="area">
)" + texture_xml + R"(
  </emitter></shape>
</scene>)";
    keep = load_scene_string(xml, "tex.xml");
    auto *area = dynamic_cast<const AreaEmitter *>(keep->emitters().at(0).get());
    if (!area) throw std::runtime_error("no area emitter");
    return area->radiance();
}

void expect_error(const std::string &texture_xml, std::initializer_list<std::string> parts) {
    std::unique_ptr<Scene> keep;
    try {
        load_texture(texture_xml, keep);
        FAIL() << "expected a SceneError for " << texture_xml;
    } catch (const SceneError &e) {
        for (auto &p : parts)
            EXPECT_NE(std::string(e.what()).find(p), std::string::npos)
                << "message '" << e.what() << "' lacks '" << p << "'";
    }
}

} // namespace

TEST(Bitmap, BilinearIsExactOnTwoByTwo) {
    const BitmapTexture t = bitmap_2x2(WrapMode::Clamp, WrapMode::Clamp);
    // Pixel centres are at (x + 0.5) / 2: the texel values themselves.
    expect_spectrum(t.lookup({0.25, 0.25}), A);
    expect_spectrum(t.lookup({0.75, 0.25}), B);
    expect_spectrum(t.lookup({0.25, 0.75}), C);
    expect_spectrum(t.lookup({0.75, 0.75}), D);
    // Between centres: the bilinear weights.
    expect_spectrum(t.lookup({0.5, 0.5}), (A + B + C + D) * 0.25);
    expect_spectrum(t.lookup({0.375, 0.25}), A * 0.75 + B * 0.25);
    expect_spectrum(t.lookup({0.25, 0.625}), A * 0.25 + C * 0.75);
    expect_spectrum(t.lookup({0.375, 0.625}),
                    A * (0.75 * 0.25) + B * (0.25 * 0.25) + C * (0.75 * 0.75) + D * (0.25 * 0.75));
    // v = 0 is the top row of the image (Mitsuba's MIP map convention).
    expect_spectrum(t.lookup({0.25, 0.0}), A);
    expect_spectrum(t.lookup({0.25, 1.0}), C);
}

TEST(Bitmap, NearestReadsOneTexel) {
    const BitmapTexture t = bitmap_2x2(WrapMode::Repeat, WrapMode::Repeat, TextureFilter::Nearest);
    expect_spectrum(t.lookup({0.3, 0.7}), C);
    expect_spectrum(t.lookup({0.51, 0.49}), B);
    expect_spectrum(t.lookup({0.99, 0.99}), D);
    expect_spectrum(t.lookup({1.3, -0.3}), C); // repeat: (0.3, 0.7)
}

TEST(Bitmap, WrapModes) {
    // u = 0 lies half a texel left of pixel 0's centre: its left neighbour is index -1.
    const Vec2 left_edge(0.0, 0.25), beyond(1.25, 0.25);
    struct Case {
        WrapMode mode;
        Spectrum at_left_edge, at_beyond;
    };
    const Case cases[] = {
        {WrapMode::Repeat, (A + B) * 0.5, A}, // -1 -> 1; 1.25 -> 0.25
        {WrapMode::Clamp, A, B},              // clamped to the edge texels
        {WrapMode::Mirror, A, B},             // -1 -> 0; x = 2 -> 1
        {WrapMode::Zero, A * 0.5, Spectrum(0)},
        {WrapMode::One, (A + Spectrum(1)) * 0.5, Spectrum(1)},
    };
    for (const Case &c : cases) {
        const BitmapTexture t = bitmap_2x2(c.mode, WrapMode::Clamp);
        expect_spectrum(t.lookup(left_edge), c.at_left_edge, 1e-6,
                        fmt::format("mode {}", int(c.mode)));
        expect_spectrum(t.lookup(beyond), c.at_beyond, 1e-6, fmt::format("mode {}", int(c.mode)));
    }
    // Mirror over a full period: u in [1, 2] reads the image backwards.
    const BitmapTexture m = bitmap_2x2(WrapMode::Mirror, WrapMode::Clamp);
    expect_spectrum(m.lookup({1.75, 0.25}), A);
    expect_spectrum(m.lookup({2.25, 0.25}), A);
    // The two axes are independent: zero in v only.
    const BitmapTexture zv = bitmap_2x2(WrapMode::Clamp, WrapMode::Zero);
    expect_spectrum(zv.lookup({-0.5, 0.25}), A);
    expect_spectrum(zv.lookup({0.25, -0.5}), Spectrum(0));
}

TEST(Bitmap, UVTransformAndMean) {
    UVTransform t;
    t.scale = Vec2(0.5, 2);
    t.offset = Vec2(0.25, -0.5);
    const BitmapTexture tex =
        bitmap_2x2(WrapMode::Clamp, WrapMode::Clamp, TextureFilter::Nearest, t);
    // (u, v) = (1, 0.5) -> (0.75, 0.5): pixel (1, 1).
    expect_spectrum(tex.eval(at_uv(1, 0.5)), D);
    // (0, 0.4) -> (0.25, 0.3): pixel (0, 0).
    expect_spectrum(tex.eval(at_uv(0, 0.4)), A);
    expect_spectrum(tex.mean(), (A + B + C + D) * 0.25);
}

TEST(Bitmap, EightBitDecodingAndGammaOverride) {
    const auto dir = test::temp_dir("tex-gamma");
    // An 8-bit PNG whose codes are 128 (red), 64 (green), 255 (blue): write_png encodes with
    // the sRGB curve, so linear srgb_to_linear(code / 255) round-trips to exactly that code.
    Image img(1, 1, 3);
    img.set_rgb(0, 0, Spectrum(srgb_to_linear(128 / 255.0), srgb_to_linear(64 / 255.0), 1.0));
    const std::string png = (dir / "codes.png").string();
    write_image(img, png);
    const double c[3] = {128 / 255.0, 64 / 255.0, 1.0};
    std::unique_ptr<Scene> keep;
    auto value = [&](const std::string &extra) {
        TexturePtr t = load_texture(fmt::format(R"(<texture type="bitmap" name="radiance">
            <string name="filename" value="{}"/>{}</texture>)",
                                                png, extra),
                                    keep);
        return t->eval(at_uv(0.5, 0.5));
    };
    // Default: sRGB.
    expect_spectrum(value(""), Spectrum(srgb_to_linear(c[0]), srgb_to_linear(c[1]), 1.0), 1e-6);
    // gamma = -1: sRGB as well.
    expect_spectrum(value(R"(<float name="gamma" value="-1"/>)"),
                    Spectrum(srgb_to_linear(c[0]), srgb_to_linear(c[1]), 1.0), 1e-6);
    // gamma = 1: linear codes.
    expect_spectrum(value(R"(<float name="gamma" value="1"/>)"), Spectrum(c[0], c[1], 1.0), 1e-6);
    // gamma = 2.2: v^2.2 (Mitsuba's setGamma).
    expect_spectrum(value(R"(<float name="gamma" value="2.2"/>)"),
                    Spectrum(std::pow(c[0], 2.2), std::pow(c[1], 2.2), 1.0), 1e-6);
    // The sRGB curve is not a plain gamma: the two must differ (the test can fail).
    EXPECT_GT(std::abs(srgb_to_linear(c[1]) - std::pow(c[1], 2.2)), 1e-3);
}

TEST(Bitmap, FloatImagesAreLinearAndLoaderReadsEveryParameter) {
    const auto dir = test::temp_dir("tex-params");
    const std::string exr = (dir / "img.exr").string();
    write_image(image_2x2(), exr);
    std::unique_ptr<Scene> keep;
    TexturePtr t = load_texture(fmt::format(R"(<texture type="bitmap" name="radiance">
        <string name="filename" value="{}"/>
        <string name="filterType" value="nearest"/>
        <string name="wrapModeU" value="zero"/>
        <string name="wrapModeV" value="one"/>
        <float name="maxAnisotropy" value="8"/>
        <boolean name="cache" value="false"/>
        <float name="uoffset" value="0.5"/><float name="voffset" value="0"/>
        <float name="uscale" value="1"/><float name="vscale" value="1"/>
      </texture>)",
                                            exr),
                                keep);
    expect_spectrum(t->eval(at_uv(0.1, 0.1)), B); // u + 0.5
    expect_spectrum(t->eval(at_uv(0.6, 0.1)), Spectrum(0));
    expect_spectrum(t->eval(at_uv(0.1, 1.1)), Spectrum(1));
    expect_spectrum(t->mean(), (A + B + C + D) * 0.25);
    // wrapMode sets both axes; the default filter (ewa) is a bilinear lookup.
    t = load_texture(fmt::format(R"(<texture type="bitmap" name="radiance">
        <string name="filename" value="{}"/><string name="wrapMode" value="mirror"/></texture>)",
                                 exr),
                     keep);
    expect_spectrum(t->eval(at_uv(0.5, 0.5)), (A + B + C + D) * 0.25);
    expect_spectrum(t->eval(at_uv(-0.25, -0.25)), A);
}

TEST(Bitmap, BadInputNamesFileAndLine) {
    const auto dir = test::temp_dir("tex-bad");
    // A missing file: the parameter's line in the XML and the file name.
    expect_error(R"(<texture type="bitmap" name="radiance">
        <string name="filename" value="no_such_texture.png"/></texture>)",
                 {"tex.xml:5", "no_such_texture.png", "not found"});
    // A corrupt PNG.
    const std::string bad = (dir / "corrupt.png").string();
    std::ofstream(bad) << "\x89PNG\r\n\x1a\n this is not a PNG body";
    expect_error(fmt::format(R"(<texture type="bitmap" name="radiance">
        <string name="filename" value="{}"/></texture>)",
                             bad),
                 {"tex.xml:5", "corrupt.png"});
    const std::string good = (dir / "good.exr").string();
    write_image(image_2x2(), good);
    expect_error(fmt::format(R"(<texture type="bitmap" name="radiance">
        <string name="filename" value="{}"/><string name="wrapMode" value="wobble"/></texture>)",
                             good),
                 {"tex.xml:5", "wrapMode", "wobble"});
    expect_error(fmt::format(R"(<texture type="bitmap" name="radiance">
        <string name="filename" value="{}"/><string name="filterType" value="cubic"/></texture>)",
                             good),
                 {"filterType", "cubic"});
    expect_error(fmt::format(R"(<texture type="bitmap" name="radiance">
        <string name="filename" value="{}"/><float name="gamma" value="-2"/></texture>)",
                             good),
                 {"gamma", "-2"});
    expect_error(fmt::format(R"(<texture type="bitmap" name="radiance">
        <string name="filename" value="{}"/><float name="wobble" value="1"/></texture>)",
                             good),
                 {"wobble", "not used"});
}

TEST(Checkerboard, MitsubaPattern) {
    const CheckerboardTexture t(A, B, UVTransform{});
    // Cells of half a unit; color0 where both cell indices have the same parity.
    expect_spectrum(t.lookup({0.25, 0.25}), A);
    expect_spectrum(t.lookup({0.75, 0.25}), B);
    expect_spectrum(t.lookup({0.25, 0.75}), B);
    expect_spectrum(t.lookup({0.75, 0.75}), A);
    expect_spectrum(t.lookup({1.25, 0.25}), A);
    // Mitsuba truncates towards zero: (-0.25, 0.25) is in the same cell as (0.25, 0.25), and
    // (-0.75, 0.25) in cell -1, odd.
    expect_spectrum(t.lookup({-0.25, 0.25}), A);
    expect_spectrum(t.lookup({-0.75, 0.25}), B);
    expect_spectrum(t.mean(), (A + B) * 0.5);
}

TEST(Checkerboard, LoaderParametersAsInTheTeapotScene) {
    std::unique_ptr<Scene> keep;
    TexturePtr t = load_texture(R"(<texture name="radiance" type="checkerboard">
        <rgb name="color1" value="0.325, 0.31, 0.25"/>
        <rgb name="color0" value="0.725, 0.71, 0.68"/>
        <float name="uoffset" value="0"/><float name="voffset" value="0"/>
        <float name="uscale" value="10"/><float name="vscale" value="10"/>
      </texture>)",
                                keep);
    const Spectrum c0(0.725, 0.71, 0.68), c1(0.325, 0.31, 0.25);
    // uv scaled by 10: (0.01, 0.01) -> (0.1, 0.1), cell (0, 0); (0.06, 0.01) -> cell (1, 0).
    expect_spectrum(t->eval(at_uv(0.01, 0.01)), c0);
    expect_spectrum(t->eval(at_uv(0.06, 0.01)), c1);
    expect_spectrum(t->eval(at_uv(0.06, 0.06)), c0);
    expect_spectrum(t->mean(), (c0 + c1) * 0.5);
    // Defaults: 0.4 and 0.2.
    t = load_texture(R"(<texture name="radiance" type="checkerboard"/>)", keep);
    expect_spectrum(t->eval(at_uv(0.25, 0.25)), Spectrum(0.4));
    expect_spectrum(t->eval(at_uv(0.75, 0.25)), Spectrum(0.2));
    expect_error(
        R"(<texture name="radiance" type="checkerboard"><float name="uscale" value="nan"/></texture>)",
        {"uscale"});
}

TEST(Scale, ScalesNestedTextureOrValue) {
    std::unique_ptr<Scene> keep;
    TexturePtr t = load_texture(R"(<texture name="radiance" type="scale">
        <float name="scale" value="0.5"/>
        <texture type="checkerboard"><rgb name="color0" value="2, 4, 6"/></texture>
      </texture>)",
                                keep);
    expect_spectrum(t->eval(at_uv(0.25, 0.25)), Spectrum(1, 2, 3));
    expect_spectrum(t->eval(at_uv(0.75, 0.25)), Spectrum(0.1));
    expect_spectrum(t->mean(), (Spectrum(1, 2, 3) + Spectrum(0.1)) * 0.5);
    t = load_texture(R"(<texture name="radiance" type="scale">
        <rgb name="scale" value="1, 2, 3"/><spectrum name="value" value="0.5"/></texture>)",
                     keep);
    expect_spectrum(t->eval(at_uv(0.3, 0.3)), Spectrum(0.5, 1, 1.5));
    EXPECT_TRUE(t->is_constant());
    expect_error(R"(<texture name="radiance" type="scale"><float name="scale" value="-1"/>
        <texture type="checkerboard"/></texture>)",
                 {"scale", "positive"});
    expect_error(
        R"(<texture name="radiance" type="scale"><float name="scale" value="2"/></texture>)",
        {"nested texture"});
}
