// The image tools beside the renderer: `speculum diff -o` (error map), `speculum convert`
// (exposure, gamma) and `speculum compare` end to end through the command line.

#include "speculum/image/colormap.h"
#include "speculum/image/image.h"
#include "speculum/image/metrics.h"
#include "support/paths.h"
#include "support/process.h"

#include <gtest/gtest.h>

#include <cmath>
#include <fstream>

namespace fs = std::filesystem;
using namespace speculum;

namespace {

fs::path binary() {
    return test::binary_dir() / "src" / "speculum";
}

test::ProcessResult run(const std::vector<std::string> &args) {
    return test::run_process(binary(), args, std::chrono::seconds(120));
}

Image constant_image(int w, int h, float v) {
    Image img(w, h, 3);
    for (size_t i = 0; i < img.size(); ++i) img.data()[i] = v;
    return img;
}

} // namespace

TEST(ImgTool, ConvertAppliesExposureAndGamma) {
    const fs::path dir = test::temp_dir("imgtool_convert");
    write_image(constant_image(3, 2, 0.25f), (dir / "in.exr").string());
    const auto r = run({"convert", (dir / "in.exr").string(), (dir / "out.png").string(),
                        "--exposure", "1", "--gamma", "2"});
    ASSERT_EQ(r.status, 0) << r.output;
    const Image png = read_image((dir / "out.png").string(), false);
    ASSERT_EQ(png.width(), 3);
    // 0.25 * 2^1 = 0.5, then 0.5^(1/2) = 0.7071 -> code 180.
    EXPECT_NEAR(png.at(1, 1, 0) * 255.0, 180.0, 1e-3);
    // Default: sRGB curve, no exposure: linear 0.25 -> code 137.
    ASSERT_EQ(run({"convert", (dir / "in.exr").string(), (dir / "srgb.png").string()}).status, 0);
    EXPECT_NEAR(read_image((dir / "srgb.png").string(), false).at(0, 0, 2) * 255.0, 137.0, 1e-3);
    // PFM -> EXR keeps the values.
    write_image(constant_image(2, 2, 3.5f), (dir / "in.pfm").string());
    ASSERT_EQ(run({"convert", (dir / "in.pfm").string(), (dir / "o.exr").string()}).status, 0);
    EXPECT_EQ(read_image((dir / "o.exr").string()).at(1, 1, 1), 3.5f);
    // A missing input is an error naming the file.
    const auto bad = run({"convert", (dir / "nope.exr").string(), (dir / "x.png").string()});
    EXPECT_NE(bad.status, 0);
    EXPECT_NE(bad.output.find("nope.exr"), std::string::npos) << bad.output;
}

TEST(ImgTool, DiffWritesErrorMap) {
    const fs::path dir = test::temp_dir("imgtool_diff");
    Image ref = constant_image(4, 2, 1.0f), x = constant_image(4, 2, 1.0f);
    x.set_rgb(3, 1, Spectrum(2.0)); // relative squared error 1 / 1.01
    write_image(ref, (dir / "ref.exr").string());
    write_image(x, (dir / "x.exr").string());
    const auto r = run({"diff", (dir / "x.exr").string(), (dir / "ref.exr").string(), "-o",
                        (dir / "err.png").string()});
    ASSERT_EQ(r.status, 0) << r.output;
    EXPECT_NE(r.output.find("relMSE"), std::string::npos);
    EXPECT_EQ(r.output.find("excluding"), std::string::npos);
    // --exclude: the one wrong pixel left out, and a malformed rectangle is an error.
    const auto e = run({"diff", (dir / "x.exr").string(), (dir / "ref.exr").string(), "--exclude",
                        "3,1,1,1"});
    ASSERT_EQ(e.status, 0) << e.output;
    EXPECT_NE(e.output.find("excluding  0 (relative MSE over the 7 pixels"), std::string::npos)
        << e.output;
    const auto bad = run({"diff", (dir / "x.exr").string(), (dir / "ref.exr").string(),
                          "--exclude", "3,1,1"});
    EXPECT_NE(bad.status, 0);
    EXPECT_NE(bad.output.find("'3,1,1'"), std::string::npos) << bad.output;
    const Image map = read_image((dir / "err.png").string(), false);
    ASSERT_EQ(map.width(), 4);
    ASSERT_EQ(map.height(), 2);
    // Zero error -> dark end; 1/1.01 -> t = (log10(1/1.01) + 4) / 5.
    const Spectrum lo = viridis(0), hi = viridis((std::log10(1 / 1.01) + 4) / 5);
    for (int k = 0; k < 3; ++k) {
        EXPECT_NEAR(map.at(0, 0, k), lo[k], 1.0 / 255);
        EXPECT_NEAR(map.at(3, 1, k), hi[k], 1.0 / 255);
    }
}

TEST(ImgTool, CompareCommandWritesReport) {
    const fs::path dir = test::temp_dir("imgtool_compare");
    std::ofstream(dir / "s.xml") << R"(<scene version="0.6.0">
  <sensor type="perspective"><float name="fov" value="60"/>
    <transform name="toWorld"><lookat origin="0, 0, -3" target="0, 0, 0" up="0, 1, 0"/></transform>
    <film type="hdrfilm"><integer name="width" value="32"/><integer name="height" value="32"/></film>
  </sensor>
  <shape type="sphere"><bsdf type="diffuse"/></shape>
  <shape type="rectangle">
    <transform name="toWorld"><rotate x="1" angle="90"/><translate y="3"/></transform>
    <emitter type="area"><rgb name="radiance" value="4, 4, 4"/></emitter></shape>
</scene>)";
    // A 12x12 reference: the film is resized to the reference (--size not needed).
    ASSERT_EQ(run({"render", (dir / "s.xml").string(), "--size", "12x12", "--spp", "64", "-q", "-o",
                   (dir / "ref.exr").string()})
                  .status,
              0);
    const auto r = run({"compare", (dir / "s.xml").string(), "--ref", (dir / "ref.exr").string(),
                        "--time", "0.1", "--snapshots", "1", "--threads", "1", "--integrators",
                        "path maxDepth=3;ptracer", "-q", "-o", (dir / "rep").string()});
    ASSERT_EQ(r.status, 0) << r.output;
    EXPECT_NE(r.output.find("path maxDepth=3"), std::string::npos) << r.output;
    for (const char *f : {"index.html", "results.json", "results.csv", "reference.png",
                          "path_maxdepth_3.exr", "ptracer_error.png", "crop_ptracer.png"})
        EXPECT_TRUE(fs::is_regular_file(dir / "rep" / f)) << f;
    EXPECT_EQ(read_image((dir / "rep" / "ptracer.exr").string()).width(), 12);

    // Bad configurations and a reference of another size than --size are errors.
    const auto bad =
        run({"compare", (dir / "s.xml").string(), "--ref", (dir / "ref.exr").string(), "--time",
             "0.1", "--integrators", "path maxDepth", "-o", (dir / "rep2").string()});
    EXPECT_EQ(bad.status, 1);
    EXPECT_NE(bad.output.find("name=value"), std::string::npos) << bad.output;
    const auto size =
        run({"compare", (dir / "s.xml").string(), "--ref", (dir / "ref.exr").string(), "--time",
             "0.1", "--size", "8x8", "--integrators", "path", "-o", (dir / "rep3").string()});
    EXPECT_EQ(size.status, 1);
    EXPECT_NE(size.output.find("12x12"), std::string::npos) << size.output;
    const auto unknown =
        run({"compare", (dir / "s.xml").string(), "--ref", (dir / "ref.exr").string(), "--time",
             "0.1", "--integrators", "nosuchintegrator", "-o", (dir / "rep4").string()});
    EXPECT_EQ(unknown.status, 1); // not a silent fallback to another integrator
    EXPECT_NE(unknown.output.find("nosuchintegrator"), std::string::npos) << unknown.output;
}
