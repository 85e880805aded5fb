// The volumetric path tracers (volpath, volpath_simple).
//
// - Without media they agree with `path` in expectation (per-region Welch tests, as the
//   agreement suite), on a Cornell-like box and on one with mask and null surfaces.
// - Beer-Lambert: an absorbing-only slab between the camera and an emitting wall gives
//   L exp(-sigma_a d) per channel (no scattering: every sample is that value).
// - Furnace: the camera inside a null-bounded sphere of non-absorbing medium inside a black,
//   uniformly emitting sphere (radiance L) sees exactly L in expectation, for isotropic and HG
//   (g = 0.9, -0.5) phase functions and for a heterogeneous grid with both tracking methods.
//   This exercises NEE through a null boundary and its MIS against phase sampling (the emitter
//   found beyond the boundary): wrong weights or pdfs change the answer.
// - Single scattering: a thin slab (optical depth 0.04) lit by a point light, seen against
//   black; maxDepth 4 lets only single scattering reach the light (the shadow ray of a second
//   interaction may cross no boundary), and the image mean matches the single-scattering
//   integral computed by quadrature.
// - The shared volumetric-caustic scene against its Mitsuba reference (image means).
// - Bad parameters name the parameter.

#include "speculum/core/error.h"
#include "speculum/core/log.h"
#include "speculum/image/image.h"
#include "speculum/integrator/integrator.h"
#include "speculum/integrator/volpath/volpath.h"
#include "speculum/medium/medium.h"
#include "speculum/medium/transport.h"
#include "speculum/sampler/sampler.h"
#include "speculum/scene/loader.h"
#include "speculum/scene/scene.h"
#include "support/agreement.h"
#include "support/paths.h"
#include "support/volume_grid.h"

#include <fmt/format.h>
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <sstream>

using namespace speculum;
using namespace speculum::test;

namespace {

RenderResult render_xml(const std::string &xml, uint64_t seed = 1, uint64_t spp = 0) {
    auto scene = load_scene_string(xml, "volpath.xml");
    RenderOptions opts;
    opts.seed = seed;
    opts.spp = spp;
    opts.progress = false;
    return scene->integrator()->render(*scene, opts);
}

/// Per-channel image mean and its standard error, treating pixels as independent (box filter).
struct ChannelStats {
    Spectrum mean, se;
};

ChannelStats channel_stats(const Image &img) {
    const double n = double(img.width()) * img.height();
    Spectrum s(0), s2(0);
    for (int y = 0; y < img.height(); ++y)
        for (int x = 0; x < img.width(); ++x) {
            const Spectrum v = img.rgb(x, y);
            s += v;
            s2 += v * v;
        }
    ChannelStats r;
    r.mean = s / n;
    for (int c = 0; c < 3; ++c) {
        const double var = std::max(0.0, s2[c] / n - r.mean[c] * r.mean[c]) * n / (n - 1);
        r.se[c] = std::sqrt(var / n);
    }
    return r;
}

// --- Agreement with path when there are no media -----------------------------------------------

/// The agreement box with a half-opaque mask sheet and a null-BSDF sphere (no media declared)
/// in front of a diffuse sphere: NEE of volpath passes both, path's is blocked.
std::string mask_null_scene(const std::string &integ, int w, int h) {
    return header(integ, w, h, "") + box_walls() + area_light() + R"(
  <shape type="sphere"><point name="center" x="-0.35" y="-0.6" z="0.2"/><float name="radius" value="0.4"/>
    <bsdf type="diffuse"><rgb name="reflectance" value="0.8, 0.8, 0.5"/></bsdf></shape>
  <shape type="rectangle"><transform name="toWorld"><scale x="0.6" y="0.5"/><rotate x="1" angle="70"/><translate x="0.3" y="0.3" z="-0.1"/></transform>
    <bsdf type="mask"><rgb name="opacity" value="0.3, 0.6, 0.8"/>
      <bsdf type="diffuse"><rgb name="reflectance" value="0.5, 0.6, 0.7"/></bsdf></bsdf></shape>
  <shape type="sphere"><point name="center" x="0.4" y="-0.5" z="0"/><float name="radius" value="0.35"/>
    <bsdf type="null"/></shape>
</scene>)";
}

/// The agreement box with a null-bounded fog sphere (HG g = 0.5, some absorption) in front of a
/// diffuse sphere, and a glass sphere whose interior is fog too: surfaces, media and
/// index-matched and refracting boundaries together.
std::string glass_fog_box_scene(const std::string &integ, int w, int h) {
    return header(integ, w, h, "") + R"(
  <medium type="homogeneous" id="fog"><rgb name="sigmaS" value="1.2, 1.5, 1.8"/>
    <rgb name="sigmaA" value="0.2, 0.1, 0.05"/><phase type="hg"><float name="g" value="0.5"/></phase></medium>
  <medium type="homogeneous" id="ink"><rgb name="sigmaS" value="0.5, 0.5, 0.5"/>
    <rgb name="sigmaA" value="0.5, 0.2, 0.1"/></medium>)" +
           box_walls() + area_light() + R"(
  <shape type="sphere"><point name="center" x="-0.35" y="-0.6" z="0.2"/><float name="radius" value="0.4"/>
    <bsdf type="diffuse"><rgb name="reflectance" value="0.8, 0.8, 0.5"/></bsdf></shape>
  <shape type="sphere"><point name="center" x="0.1" y="0" z="-0.2"/><float name="radius" value="0.55"/>
    <ref name="interior" id="fog"/></shape>
  <shape type="sphere"><point name="center" x="0.5" y="-0.55" z="0.4"/><float name="radius" value="0.3"/>
    <bsdf type="dielectric"/><ref name="interior" id="ink"/></shape>
</scene>)";
}

void check_agreement_with_path(SceneFn fn, int max_depth, int spp, int K, uint64_t seed) {
    uint64_t invalid = 0;
    const RegionStats p = render_stats(fn, "path", max_depth, spp, K, 32, 32, seed, &invalid);
    const RegionStats v =
        render_stats(fn, "volpath", max_depth, spp, K, 32, 32, seed + 101, &invalid);
    const RegionStats s =
        render_stats(fn, "volpath_simple", max_depth, spp, K, 32, 32, seed + 202, &invalid);
    expect_agree(p, v, K, "path vs volpath");
    expect_agree(p, s, K, "path vs volpath_simple");
    EXPECT_EQ(invalid, 0u);
}

// --- Beer-Lambert ------------------------------------------------------------------------------

std::string absorbing_slab_scene(const std::string &integ, const std::string &sigma_a) {
    // A slab z in [0, 1] (a cube scaled wide in x, y), the camera on the axis at z = -3 with a
    // 1-degree field of view: 1 / cos(angle) - 1 < 4e-5 over the image. The wall at z = 2 faces
    // the camera.
    return fmt::format(R"(<scene version="0.6.0">
  <integrator type="{0}"/>
  <medium type="homogeneous" id="ink"><rgb name="sigmaA" value="{1}"/><rgb name="sigmaS" value="0, 0, 0"/></medium>
  <sensor type="perspective"><float name="fov" value="1"/>
    <transform name="toWorld"><lookat origin="0, 0, -3" target="0, 0, 1" up="0, 1, 0"/></transform>
    <sampler type="independent"><integer name="sampleCount" value="4"/></sampler>
    <film type="hdrfilm"><integer name="width" value="8"/><integer name="height" value="8"/><rfilter type="box"/></film>
  </sensor>
  <shape type="cube"><transform name="toWorld"><scale x="5" y="5" z="0.5"/><translate z="0.5"/></transform>
    <ref name="interior" id="ink"/></shape>
  <shape type="rectangle"><transform name="toWorld"><scale x="10" y="10"/><rotate y="1" angle="180"/><translate z="2"/></transform>
    <bsdf type="diffuse"><spectrum name="reflectance" value="0"/></bsdf>
    <emitter type="area"><rgb name="radiance" value="2, 3, 4"/></emitter></shape>
</scene>)",
                       integ, sigma_a);
}

// --- Furnace -----------------------------------------------------------------------------------

/// Camera inside a unit sphere of medium `medium_xml` (id "fog"), bounded by a null surface,
/// inside a black sphere of radius 2 emitting radiance (1, 2, 0.5) inwards.
std::string furnace_scene(const std::string &integ, const std::string &medium_xml, int spp) {
    return fmt::format(R"(<scene version="0.6.0">
  <integrator type="{0}"/>
  {1}
  <sensor type="perspective"><float name="fov" value="70"/><ref id="fog"/>
    <transform name="toWorld"><lookat origin="0.1, -0.2, -0.3" target="0.3, 0, 1" up="0, 1, 0"/></transform>
    <sampler type="independent"><integer name="sampleCount" value="{2}"/></sampler>
    <film type="hdrfilm"><integer name="width" value="16"/><integer name="height" value="16"/><rfilter type="box"/></film>
  </sensor>
  <shape type="sphere"><float name="radius" value="1"/><ref name="interior" id="fog"/></shape>
  <shape type="sphere"><float name="radius" value="2"/><boolean name="flipNormals" value="true"/>
    <bsdf type="diffuse"><spectrum name="reflectance" value="0"/></bsdf>
    <emitter type="area"><rgb name="radiance" value="1, 2, 0.5"/></emitter></shape>
</scene>)",
                       integ, medium_xml, spp);
}

/// The furnace with a `constant` environment of radiance (1, 2, 0.5) instead of the sphere.
std::string environment_furnace_scene(const std::string &integ, const std::string &medium_xml,
                                      int spp) {
    std::string xml = furnace_scene(integ, medium_xml, spp);
    const size_t a = xml.find("  <shape type=\"sphere\"><float name=\"radius\" value=\"2\"/>");
    const size_t b = xml.find("</scene>");
    return xml.substr(0, a) +
           R"(  <emitter type="constant"><rgb name="radiance" value="1, 2, 0.5"/></emitter>
</scene>)" +
           xml.substr(b + 8);
}

void check_furnace(const std::string &medium_xml, int spp, const char *what,
                   bool environment = false, uint64_t seed = 17) {
    const Spectrum L(1, 2, 0.5);
    for (const char *integ : {"volpath", "volpath_simple"}) {
        const RenderResult r =
            render_xml(environment ? environment_furnace_scene(integ, medium_xml, spp)
                                   : furnace_scene(integ, medium_xml, spp),
                       seed);
        EXPECT_EQ(r.invalid_samples, 0u);
        const ChannelStats s = channel_stats(r.image);
        std::printf("furnace %s %s: mean (%.5f %.5f %.5f) se (%.5f %.5f %.5f), %.2f s\n", what,
                    integ, s.mean[0], s.mean[1], s.mean[2], s.se[0], s.se[1], s.se[2], r.seconds);
        for (int c = 0; c < 3; ++c) {
            // 4.5 standard errors over 6 channel tests per call: family-wise level ~4e-5.
            EXPECT_NEAR(s.mean[c], L[c], 4.5 * s.se[c]) << what << " " << integ << " channel " << c;
            // The test must be able to tell a few percent error (volpath), or ~10 %
            // (volpath_simple, whose NEE without MIS is noisy for peaked phase functions).
            EXPECT_LT(s.se[c], (std::strcmp(integ, "volpath") == 0 ? 0.01 : 0.04) * L[c])
                << what << " " << integ;
        }
    }
}

std::string homogeneous_fog(const std::string &phase) {
    return R"(<medium type="homogeneous" id="fog"><rgb name="sigmaS" value="0.8, 1, 1.4"/>
    <rgb name="sigmaA" value="0, 0, 0"/>)" +
           phase + "</medium>";
}

std::string heterogeneous_fog(const std::string &method, const std::string &phase) {
    // A 5^3 grid over [-1, 1]^3 with values in [0.2, 1] (fixed seed).
    static const std::string grid =
        write_density_grid("volpath-grid", 5, Vec3(-1, -1, -1), Vec3(1, 1, 1), 0.2f, 1.0f, 7);
    return fmt::format(R"(<medium type="heterogeneous" id="fog"><string name="method" value="{0}"/>
    <volume name="density" type="gridvolume"><string name="filename" value="{1}"/></volume>
    <volume name="albedo" type="constvolume"><spectrum name="value" value="1"/></volume>
    <float name="scale" value="2.5"/>{2}</medium>)",
                       method, grid, phase);
}

// --- Single scattering -------------------------------------------------------------------------

constexpr double SsSigmaS = 0.03, SsSigmaA = 0.01, SsG = 0.5, SsI = 10;
constexpr double SsLightY = 1, SsLightZ = 2.5;

std::string single_scatter_scene(const std::string &integ, int spp) {
    // Slab z in [0, 1]; camera at z = -2 looking along +z (1-degree field of view); point
    // light behind the slab at (0, 1, 2.5): forward scattering towards the camera.
    return fmt::format(R"(<scene version="0.6.0">
  <integrator type="{0}"><integer name="maxDepth" value="4"/></integrator>
  <medium type="homogeneous" id="haze"><spectrum name="sigmaS" value="{2}"/><spectrum name="sigmaA" value="{3}"/>
    <phase type="hg"><float name="g" value="{4}"/></phase></medium>
  <sensor type="perspective"><float name="fov" value="1"/>
    <transform name="toWorld"><lookat origin="0, 0, -2" target="0, 0, 1" up="0, 1, 0"/></transform>
    <sampler type="independent"><integer name="sampleCount" value="{1}"/></sampler>
    <film type="hdrfilm"><integer name="width" value="16"/><integer name="height" value="16"/><rfilter type="box"/></film>
  </sensor>
  <shape type="cube"><transform name="toWorld"><scale x="5" y="5" z="0.5"/><translate z="0.5"/></transform>
    <ref name="interior" id="haze"/></shape>
  <emitter type="point"><point name="position" x="0" y="{6}" z="{7}"/><spectrum name="intensity" value="{5}"/></emitter>
</scene>)",
                       integ, spp, SsSigmaS, SsSigmaA, SsG, SsI, SsLightY, SsLightZ);
}

/// The single-scattering radiance along the camera axis: integral over the slab depth z of
/// sigma_s T(camera, x) p_HG(theta) I / r^2 T(x, light), by composite Simpson's rule.
double single_scatter_reference() {
    const double st = SsSigmaS + SsSigmaA;
    auto f = [&](double z) {
        const double dy = SsLightY, dz = SsLightZ - z;
        const double r = std::sqrt(dy * dy + dz * dz);
        // Deflection: light travels from the light to x, then towards the camera (-z).
        const double cos_theta = dz / r;
        const double phase =
            (1 - SsG * SsG) / (4 * M_PI * std::pow(1 + SsG * SsG - 2 * SsG * cos_theta, 1.5));
        const double inside = r * (1 - z) / dz; // length of x -> light inside the slab
        return SsSigmaS * std::exp(-st * z) * phase * SsI / (r * r) * std::exp(-st * inside);
    };
    const int n = 2000;
    double sum = f(0) + f(1);
    for (int i = 1; i < n; ++i) sum += f(double(i) / n) * (i % 2 ? 4 : 2);
    return sum / (3.0 * n);
}

std::string read_text(const std::filesystem::path &p) {
    std::ifstream in(p);
    std::stringstream ss;
    ss << in.rdbuf();
    return ss.str();
}

} // namespace

TEST(Volpath, AgreesWithPathWithoutMediaCornellBox) {
    check_agreement_with_path(cornell_scene, 5, 8, 16, 9001);
}

TEST(Volpath, AgreesWithPathWithoutMediaMaskAndNull) {
    check_agreement_with_path(mask_null_scene, 6, 8, 16, 9101);
}

TEST(LongVolpath, AgreesWithPathWithoutMedia) {
    check_agreement_with_path(cornell_scene, -1, 64, 32, 9201);
    check_agreement_with_path(mask_null_scene, -1, 64, 32, 9301);
}

/// volpath against volpath_simple: two estimators of the same transport (with and without MIS,
/// emission found by different strategies) on surfaces and media together. Not on scenes with
/// an area light inside a medium (agreement.h's hg_fog_scene): there volpath_simple's emitter
/// sampling without MIS has infinite variance (medium points arbitrarily close to the light,
/// area density / r^2), which a t-test cannot handle; volpath's MIS with phase sampling bounds it.
void check_volpath_vs_simple(int spp, int K, uint64_t seed, bool unbounded_too) {
    uint64_t invalid = 0;
    std::vector<int> depths = {6};
    if (unbounded_too) depths.push_back(-1);
    for (int max_depth : depths) {
        const RegionStats v =
            render_stats(glass_fog_box_scene, "volpath", max_depth, spp, K, 32, 32, seed, &invalid);
        const RegionStats s = render_stats(glass_fog_box_scene, "volpath_simple", max_depth, spp, K,
                                           32, 32, seed + 100, &invalid);
        expect_agree(v, s, K,
                     max_depth < 0 ? "volpath vs volpath_simple, fog box, unbounded"
                                   : "volpath vs volpath_simple, fog box, maxDepth 6");
    }
    EXPECT_EQ(invalid, 0u);
}

TEST(Volpath, AgreesWithVolpathSimpleInFog) {
    check_volpath_vs_simple(16, 16, 9401, false);
}

TEST(LongVolpath, AgreesWithVolpathSimpleInFog) {
    check_volpath_vs_simple(64, 32, 9601, true);
}

TEST(Volpath, DepthCountsIndexMatchedCrossingsAsMitsuba) {
    // Camera -> slab front face (null, depth 1) -> back face (null, depth 2) -> emitting wall
    // (depth 3): Mitsuba 0.6's volpath counts null crossings, so the wall appears at maxDepth 3,
    // not at maxDepth 2.
    for (const char *integ : {"volpath", "volpath_simple"}) {
        for (int max_depth : {2, 3}) {
            std::string xml = absorbing_slab_scene(integ, "0.5, 1, 2");
            const std::string block = fmt::format(R"(<integrator type="{}"/>)", integ);
            xml.replace(xml.find(block), block.size(), integrator_block(integ, max_depth));
            const RenderResult r = render_xml(xml);
            const double v = r.image.rgb(4, 4)[0];
            if (max_depth == 2)
                EXPECT_EQ(v, 0) << integ;
            else
                EXPECT_NEAR(v, 2 * std::exp(-0.5), 1e-3) << integ;
        }
    }
}

TEST(Volpath, AbsorbingSlabIsBeerLambert) {
    const Spectrum Le(2, 3, 4), sigma_a(0.5, 1, 2);
    for (const char *integ : {"volpath", "volpath_simple"}) {
        const RenderResult r = render_xml(absorbing_slab_scene(integ, "0.5, 1, 2"));
        for (int y = 0; y < r.image.height(); ++y)
            for (int x = 0; x < r.image.width(); ++x)
                for (int c = 0; c < 3; ++c)
                    ASSERT_NEAR(r.image.rgb(x, y)[c], Le[c] * std::exp(-sigma_a[c]), 2e-4 * Le[c])
                        << integ << " pixel " << x << "," << y << " channel " << c;
    }
}

TEST(Volpath, FurnaceIsotropic) {
    check_furnace(homogeneous_fog("<phase type=\"isotropic\"/>"), 256, "isotropic");
}

TEST(Volpath, FurnaceHGForward) {
    check_furnace(homogeneous_fog(R"(<phase type="hg"><float name="g" value="0.9"/></phase>)"), 256,
                  "hg 0.9");
}

TEST(Volpath, FurnaceHGBackward) {
    check_furnace(homogeneous_fog(R"(<phase type="hg"><float name="g" value="-0.5"/></phase>)"),
                  256, "hg -0.5");
}

TEST(Volpath, FurnaceEnvironment) {
    // A constant environment instead of the emitting sphere: escaped rays, NEE to an infinite
    // emitter through the null boundary, and its MIS against phase sampling.
    check_furnace(homogeneous_fog(R"(<phase type="hg"><float name="g" value="0.7"/></phase>)"), 256,
                  "environment hg 0.7", true);
}

TEST(Volpath, FurnaceSurfacesInFog) {
    // The camera in fog (sensor medium) inside a two-sided diffuse sphere (albedo 0.5, emitting
    // 1) with fog on both sides: no null boundary, surfaces inside a medium, L = 1 / (1 - 0.5).
    // volpath only: the emitter surrounds the medium, so volpath_simple's emitter sampling from
    // medium points near the wall has infinite variance (no MIS), see check_volpath_vs_simple.
    for (const char *integ : {"volpath"}) {
        const std::string xml = fmt::format(R"(<scene version="0.6.0">
  <integrator type="{0}"/>
  <medium type="homogeneous" id="fog"><rgb name="sigmaS" value="0.6, 1, 1.5"/><rgb name="sigmaA" value="0, 0, 0"/>
    <phase type="hg"><float name="g" value="0.4"/></phase></medium>
  <sensor type="perspective"><float name="fov" value="70"/><ref id="fog"/>
    <transform name="toWorld"><lookat origin="0.1, -0.2, -0.3" target="0.3, 0, 1" up="0, 1, 0"/></transform>
    <sampler type="independent"><integer name="sampleCount" value="256"/></sampler>
    <film type="hdrfilm"><integer name="width" value="16"/><integer name="height" value="16"/><rfilter type="box"/></film>
  </sensor>
  <shape type="sphere"><float name="radius" value="1"/><boolean name="flipNormals" value="true"/>
    <bsdf type="twosided"><bsdf type="diffuse"><spectrum name="reflectance" value="0.5"/></bsdf></bsdf>
    <ref name="interior" id="fog"/><ref name="exterior" id="fog"/>
    <emitter type="area"><spectrum name="radiance" value="1"/></emitter></shape>
</scene>)",
                                            integ);
        const RenderResult r = render_xml(xml, 23);
        EXPECT_EQ(r.invalid_samples, 0u);
        const ChannelStats st = channel_stats(r.image);
        std::printf("furnace surfaces in fog %s: mean (%.5f %.5f %.5f) se (%.5f %.5f %.5f)\n",
                    integ, st.mean[0], st.mean[1], st.mean[2], st.se[0], st.se[1], st.se[2]);
        for (int c = 0; c < 3; ++c) {
            EXPECT_NEAR(st.mean[c], 2, 4.5 * st.se[c]) << integ << " channel " << c;
            EXPECT_LT(st.se[c], 0.02) << integ;
        }
    }
}

TEST(LongVolpath, Furnaces) {
    check_furnace(homogeneous_fog("<phase type=\"isotropic\"/>"), 4096, "isotropic (long)", false,
                  31);
    check_furnace(homogeneous_fog(R"(<phase type="hg"><float name="g" value="0.9"/></phase>)"),
                  4096, "hg 0.9 (long)", false, 32);
    check_furnace(homogeneous_fog(R"(<phase type="hg"><float name="g" value="-0.5"/></phase>)"),
                  4096, "hg -0.5 (long)", false, 33);
    check_furnace(homogeneous_fog(R"(<phase type="hg"><float name="g" value="0.7"/></phase>)"),
                  4096, "environment (long)", true, 34);
    check_furnace(heterogeneous_fog("woodcock", "<phase type=\"isotropic\"/>"), 4096,
                  "heterogeneous woodcock (long)", false, 35);
    check_furnace(
        heterogeneous_fog("simpson", R"(<phase type="hg"><float name="g" value="0.6"/></phase>)"),
        4096, "heterogeneous simpson (long)", false, 36);
}

TEST(Volpath, FurnaceHeterogeneousWoodcock) {
    check_furnace(
        heterogeneous_fog("woodcock", R"(<phase type="hg"><float name="g" value="0.6"/></phase>)"),
        256, "heterogeneous woodcock");
}

TEST(Volpath, FurnaceHeterogeneousSimpson) {
    check_furnace(heterogeneous_fog("simpson", "<phase type=\"isotropic\"/>"), 256,
                  "heterogeneous simpson");
}

TEST(Volpath, SingleScatteringMatchesQuadrature) {
    const double ref = single_scatter_reference();
    for (const char *integ : {"volpath", "volpath_simple"}) {
        const RenderResult r = render_xml(single_scatter_scene(integ, 1024), 5);
        EXPECT_EQ(r.invalid_samples, 0u);
        const ChannelStats s = channel_stats(r.image);
        const double mean = s.mean.average(), se = (s.se[0] + s.se[1] + s.se[2]) / 3;
        std::printf("single scattering %s: %.6f +- %.6f, quadrature %.6f (ratio %.4f), %.2f s\n",
                    integ, mean, se, ref, mean / ref, r.seconds);
        // The channels are identical (grey medium and light); the off-axis pixels differ from
        // the axis by O(angle^2) < 1e-4 relative.
        EXPECT_NEAR(mean, ref, 4 * se + 1e-4 * ref) << integ;
        EXPECT_LT(se, 0.02 * ref) << integ;
    }
}

// The shared scene: a glass sphere focusing a tiny (0.005 x 0.004), very bright light into fog.
// Our 64-spp 128x128 volpath render against the Mitsuba bdpt reference (256x256): image means.
// Noise: two independent 32-spp halves (box filter, so pixels are independent) give the
// variance of our image mean. Two parts of the image are found by volpath only through rare
// events whose sample variance at 64 spp says little: the directly visible light (a
// sub-pixel emitter of radiance 5e5, hit by a camera ray about once per image) with its
// glow, and every path on which light reaches the sphere before scattering (the caustic:
// next-event estimation cannot pass the dielectric, so only BSDF / phase sampling that
// happens to hit the tiny light finds it). The bands therefore allow, below the reference, the
// reference's share in the light window and in the beam, plus the fraction of the light's power
// that reaches the sphere unscattered (computed below), on top of 4.5 standard errors of our
// noise and 1 % for the reference's own noise (966 spp of bdpt).
TEST(Volpath, VolumetricCausticSharedScene) {
    const auto scenes = shared_scenes_dir();
    const auto refs = shared_refs_dir();
    if (!scenes || !refs ||
        !std::filesystem::exists(*scenes / "volumetric-caustic" / "scene.xml") ||
        !std::filesystem::exists(*refs / "volumetric-caustic.exr"))
        GTEST_SKIP() << "../shared/scenes/volumetric-caustic not present";
    std::string xml = read_text(*scenes / "volumetric-caustic" / "scene.xml");
    const std::string tent = "<rfilter type=\"tent\" />";
    const size_t at = xml.find(tent);
    ASSERT_NE(at, std::string::npos);
    xml.replace(at, tent.size(), "<rfilter type=\"box\"/>");
    LoadOptions lo;
    lo.film_size = Vec2i(128, 128);
    // As the reference (refs/README.md): strictNormals left at its default.
    lo.integrator_params = {{"strictNormals", "false"}};
    auto scene =
        load_scene_string(xml, (*scenes / "volumetric-caustic" / "scene.xml").string(), lo);
    ASSERT_NE(dynamic_cast<const VolumetricPathTracer *>(scene->integrator().get()), nullptr);
    RenderOptions opts;
    opts.spp = 32;
    opts.progress = false;
    opts.seed = 3;
    const RenderResult a = scene->integrator()->render(*scene, opts);
    opts.seed = 4;
    const RenderResult b = scene->integrator()->render(*scene, opts);
    EXPECT_EQ(a.invalid_samples + b.invalid_samples, 0u);
    const Image ref = read_image((*refs / "volumetric-caustic.exr").string());

    // Regions in normalised image coordinates (y down), measured on the reference: the beam, a
    // quadrilateral from under the sphere down to the floor, and a window around the light.
    auto in_beam = [](double u, double v) {
        if (v < 0.47 || v > 0.97) return false;
        const double s = (v - 0.47) / 0.5;
        const double lo = 0.31 + s * (0.21 - 0.31), hi = 0.47 + s * (0.40 - 0.47);
        return u >= lo && u <= hi;
    };
    auto in_light = [](double u, double v) {
        return std::abs(u - 0.498) < 0.035 && std::abs(v - 0.096) < 0.035;
    };
    struct Sums {
        double all = 0, noise = 0, out = 0, noise_out = 0, beam = 0, light = 0;
        size_t n = 0, n_out = 0;
    };
    auto accumulate = [&](Sums &s, int x, int y, int w, int h, double m, double var) {
        const double u = (x + 0.5) / w, v = (y + 0.5) / h;
        s.all += m;
        s.noise += var;
        ++s.n;
        if (in_beam(u, v)) s.beam += m;
        if (in_light(u, v)) s.light += m;
        if (!in_beam(u, v) && !in_light(u, v)) {
            s.out += m;
            s.noise_out += var;
            ++s.n_out;
        }
    };
    Sums ours, theirs;
    const int w = a.image.width(), h = a.image.height();
    for (int y = 0; y < h; ++y)
        for (int x = 0; x < w; ++x) {
            const Spectrum va = a.image.rgb(x, y), vb = b.image.rgb(x, y);
            for (int c = 0; c < 3; ++c)
                ASSERT_TRUE(std::isfinite(va[c]) && std::isfinite(vb[c])) << x << "," << y;
            // The 64-spp pixel is the mean of the halves; its variance is Var(a - b) / 4.
            const double d = (va - vb).average();
            accumulate(ours, x, y, w, h, (va + vb).average() / 2, d * d / 4);
        }
    for (int y = 0; y < ref.height(); ++y)
        for (int x = 0; x < ref.width(); ++x)
            accumulate(theirs, x, y, ref.width(), ref.height(), ref.rgb(x, y).average(), 0);

    // The fraction of the light's power that reaches the sphere without scattering: the light
    // as a cosine emitter at its centre facing -y, the fog's sigma_t = 1 (scene.xml).
    double caustic = 0;
    {
        const Vec3 light(-0.005, 1.98, -0.03), centre(-0.22827, 1.2, 0.152505);
        const double radius = 0.3;
        const int nt = 600, np = 1200;
        for (int i = 0; i < nt; ++i)
            for (int j = 0; j < np; ++j) {
                const double theta = (i + 0.5) / nt * M_PI / 2, phi = (j + 0.5) / np * 2 * M_PI;
                const Vec3 d(std::sin(theta) * std::cos(phi), -std::cos(theta),
                             std::sin(theta) * std::sin(phi));
                const Vec3 oc = light - centre;
                const double bq = dot(oc, d), cq = dot(oc, oc) - radius * radius;
                const double disc = bq * bq - cq;
                if (disc < 0) continue;
                const double t = -bq - std::sqrt(disc);
                if (t <= 0) continue;
                // cos(theta) dOmega / pi
                caustic += std::exp(-t) * std::cos(theta) * std::sin(theta) * (M_PI / 2 / nt) *
                           (2 * M_PI / np) / M_PI;
            }
    }

    const double mean = ours.all / ours.n, se = std::sqrt(ours.noise) / ours.n;
    const double out = ours.out / ours.n_out, se_out = std::sqrt(ours.noise_out) / ours.n_out;
    const double ref_mean = theirs.all / theirs.n, ref_out = theirs.out / theirs.n_out;
    const double beam_share = theirs.beam / theirs.all, light_share = theirs.light / theirs.all;
    std::printf("volumetric-caustic volpath 64 spp 128x128: mean %.5f +- %.5f, ref %.5f, ratio "
                "%.4f; outside the beam and the light window: %.5f +- %.5f, ref %.5f, ratio "
                "%.4f; reference shares: beam %.3f, light window %.3f; light power reaching the "
                "sphere unscattered %.3f; %.1f s\n",
                mean, se, ref_mean, mean / ref_mean, out, se_out, ref_out, out / ref_out,
                beam_share, light_share, caustic, a.seconds + b.seconds);
    EXPECT_GT(caustic, 0.01); // the quadrature found the sphere
    const double noise_rel_out = 4.5 * se_out / ref_out + 0.01;
    EXPECT_GT(out / ref_out, 1 - caustic - noise_rel_out);
    EXPECT_LT(out / ref_out, 1 + noise_rel_out);
    const double noise_rel = 4.5 * se / ref_mean + 0.01;
    EXPECT_GT(mean / ref_mean, 1 - caustic - beam_share - light_share - noise_rel);
    EXPECT_LT(mean / ref_mean, 1 + noise_rel);
}

TEST(Volpath, ShadowRaysKeepTheMediumAcrossSurfacesWithoutMedia) {
    // A null-BSDF sheet that declares no media inside a fog sphere: crossing it must not change
    // the medium (Mitsuba's isMediumTransition); a wrong switch to vacuum would halve the
    // optical depth here. Also: a boundary whose near side disagrees with the current medium
    // blocks (Mitsuba's medium inconsistency).
    auto scene = load_scene_string(R"(<scene version="0.6.0">
  <medium type="homogeneous" id="fog"><rgb name="sigmaS" value="0.3, 0.6, 0.9"/><rgb name="sigmaA" value="0.2, 0.1, 0"/></medium>
  <shape type="sphere"><float name="radius" value="1"/><ref name="interior" id="fog"/></shape>
  <shape type="rectangle"><transform name="toWorld"><scale x="0.5" y="0.5"/><translate z="0.5"/></transform>
    <bsdf type="null"/></shape>
  <sensor type="perspective"><transform name="toWorld"><translate z="-5"/></transform>
    <film type="hdrfilm"><integer name="width" value="4"/><integer name="height" value="4"/></film></sensor>
  <emitter type="point"><point name="position" x="0" y="0" z="3"/></emitter>
</scene>)",
                                   "sheet.xml");
    const Medium *fog = scene->shapes()[0]->interior();
    ASSERT_NE(fog, nullptr);
    IndependentSampler sampler(1);
    const Spectrum sigma_t(0.5, 0.7, 0.9);
    // From the centre to z = 2: sheet at z = 0.5, sphere boundary at z = 1.
    const Ray ray(Vec3(0, 0, 0), Vec3(0, 0, 1), 0, 2);
    const Spectrum tr = eval_transmittance(*scene, ray, fog, sampler, -1);
    for (int c = 0; c < 3; ++c) EXPECT_NEAR(tr[c], std::exp(-sigma_t[c]), 1e-6) << c;
    // Only one crossing allowed: the sphere boundary blocks.
    EXPECT_EQ(eval_transmittance(*scene, ray, fog, sampler, 1).max_component(), 0);
    // Starting "in vacuum" inside the sphere contradicts the boundary: blocked.
    EXPECT_EQ(eval_transmittance(*scene, ray, nullptr, sampler, -1).max_component(), 0);
}

TEST(Volpath, BadParametersAreErrors) {
    auto load_error = [](const std::string &params) {
        const std::string xml = R"(<scene version="0.6.0"><integrator type="volpath">)" + params +
                                R"(</integrator>
  <sensor type="perspective"><film type="hdrfilm"><integer name="width" value="4"/><integer name="height" value="4"/></film></sensor>
</scene>)";
        try {
            load_scene_string(xml, "bad.xml");
        } catch (const SceneError &e) {
            return std::string(e.what());
        }
        return std::string();
    };
    EXPECT_NE(load_error(R"(<integer name="maxDepth" value="0"/>)").find("maxDepth"),
              std::string::npos);
    EXPECT_NE(load_error(R"(<integer name="rrDepth" value="-1"/>)").find("rrDepth"),
              std::string::npos);
    EXPECT_NE(load_error(R"(<integer name="maxDepth" value="-2"/>)").find("maxDepth"),
              std::string::npos);
    EXPECT_EQ(
        load_error(
            R"(<integer name="maxDepth" value="-1"/><boolean name="hideEmitters" value="true"/>)"),
        "");
}

TEST(Volpath, HideEmittersHidesEmittersSeenThroughNullBoundaries) {
    // The emitting wall behind the absorbing slab: with hideEmitters it is invisible, since
    // only index-matched crossings lie between it and the camera.
    std::string xml = absorbing_slab_scene("volpath", "0.5, 1, 2");
    const std::string integ = R"(<integrator type="volpath"/>)";
    xml.replace(
        xml.find(integ), integ.size(),
        R"(<integrator type="volpath"><boolean name="hideEmitters" value="true"/></integrator>)");
    const RenderResult r = render_xml(xml);
    EXPECT_EQ(channel_stats(r.image).mean.max_component(), 0);
}

TEST(Volpath, PathWarnsAtMostOnceAboutMedia) {
    const size_t before = warning_count();
    for (int i = 0; i < 2; ++i) {
        std::string xml = absorbing_slab_scene("path", "0.5, 1, 2");
        const RenderResult r = render_xml(xml);
        // path ignores the medium (Mitsuba's path does too): the wall at full radiance.
        EXPECT_NEAR(r.image.rgb(3, 3)[0], 2, 1e-6);
    }
    EXPECT_LE(warning_count() - before, 1u);
}
