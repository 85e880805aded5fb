// Segments through media and index-matched boundaries (medium/transport.h): the transmittance
// of a chord through a fog sphere equals exp(-sigma_t * chord) in closed form, blocking surfaces
// give zero, and the far-end medium is the one behind the last boundary.

#include "speculum/medium/medium.h"
#include "speculum/medium/transport.h"
#include "speculum/sampler/sampler.h"
#include "speculum/scene/loader.h"
#include "speculum/scene/scene.h"

#include <gtest/gtest.h>

#include <cmath>

using namespace speculum;

namespace {

/// A unit sphere of fog (sigma_t = 0.7 + 0.3 = 1, per channel 1, 2, 0.5 scaled) bounded by a
/// null surface, a diffuse wall at z = 3, vacuum elsewhere; inside the fog a small null sheet
/// without media at z = 0 (x in [-0.45, 0.45], y in [-1, -0.1]), which must leave the medium alone.
const char *fog_sphere = R"(<scene version="0.6.0">
  <medium type="homogeneous" id="fog"><rgb name="sigmaS" value="0.7, 1.4, 0.35"/>
    <rgb name="sigmaA" value="0.3, 0.6, 0.15"/></medium>
  <shape type="sphere"><float name="radius" value="1"/><ref name="interior" id="fog"/></shape>
  <shape type="rectangle"><transform name="toWorld"><translate z="3"/></transform></shape>
  <shape type="rectangle"><bsdf type="null"/><transform name="toWorld"><scale value="0.45"/>
    <translate y="-0.55"/></transform></shape>
  <sensor type="perspective"><transform name="toWorld"><translate z="-5"/></transform>
    <film type="hdrfilm"><integer name="width" value="4"/><integer name="height" value="4"/></film>
  </sensor>
  <emitter type="point"><point name="position" x="0" y="0" z="-4"/></emitter>
</scene>)";

} // namespace

TEST(Transport, ChordThroughNullBoundedFogMatchesClosedForm) {
    auto scene = load_scene_string(fog_sphere, "fog.xml");
    IndependentSampler sampler(3);
    const Spectrum sigma_t(1, 2, 0.5);
    for (Float y : {0.0, 0.3, 0.8}) {
        // From z = -2 to z = 2.5, passing the sphere at height y: chord 2 sqrt(1 - y^2).
        Ray ray(Vec3(0, y, -2), Vec3(0, 0, 1), 0, 4.5);
        int crossings = -1;
        Spectrum tr = eval_transmittance(*scene, ray, nullptr, sampler, 64, &crossings);
        const Float chord = 2 * std::sqrt(1 - y * y);
        for (int c = 0; c < 3; ++c)
            EXPECT_NEAR(tr[c], std::exp(-sigma_t[c] * chord), 1e-4) << "y " << y << " c " << c;
        EXPECT_EQ(crossings, 2);
        EXPECT_EQ(medium_after(*scene, ray, nullptr), nullptr);
    }
    // Ending inside the sphere: half the chord, and the far-end medium is the fog.
    Ray half(Vec3(0, 0, -2), Vec3(0, 0, 1), 0, 2);
    Spectrum tr = eval_transmittance(*scene, half, nullptr, sampler);
    EXPECT_NEAR(tr[0], std::exp(-1.0), 1e-4);
    EXPECT_EQ(medium_after(*scene, half, nullptr), scene->shapes()[0]->interior());
    // Starting inside (the caller knows its medium) and leaving.
    Ray out(Vec3(0, 0, 0), Vec3(0, 1, 0), 0, 2);
    EXPECT_NEAR(eval_transmittance(*scene, out, scene->shapes()[0]->interior(), sampler)[1],
                std::exp(-2.0), 1e-4);
}

TEST(Transport, OpaqueSurfacesBlockAndCrossingsAreCapped) {
    auto scene = load_scene_string(fog_sphere, "fog.xml");
    IndependentSampler sampler(3);
    // Through the sphere into the diffuse wall at z = 3.
    Ray blocked(Vec3(0, 0, -2), Vec3(0, 0, 1), 0, 6);
    EXPECT_EQ(eval_transmittance(*scene, blocked, nullptr, sampler).max_component(), 0);
    EXPECT_EQ(medium_after(*scene, blocked, nullptr), nullptr);
    // A cap of one crossing cannot pass both boundaries.
    Ray through(Vec3(0, 0, -2), Vec3(0, 0, 1), 0, 4.5);
    EXPECT_EQ(eval_transmittance(*scene, through, nullptr, sampler, 1).max_component(), 0);
    // Missing the sphere entirely: vacuum, transmittance one.
    Ray miss(Vec3(0, 2, -2), Vec3(0, 0, 1), 0, 4.5);
    EXPECT_EQ(eval_transmittance(*scene, miss, nullptr, sampler)[2], 1);
}

TEST(Transport, SurfacesWithoutMediaKeepTheMediumAndMismatchesBlock) {
    auto scene = load_scene_string(fog_sphere, "fog.xml");
    IndependentSampler sampler(3);
    const Medium *fog = scene->shapes()[0]->interior();
    // Through the sheet at y = -0.5 (chord 2 sqrt(0.75)): the fog continues behind it.
    Ray ray(Vec3(0, -0.5, -2), Vec3(0, 0, 1), 0, 4.5);
    int crossings = -1;
    Spectrum tr = eval_transmittance(*scene, ray, nullptr, sampler, -1, &crossings);
    EXPECT_EQ(crossings, 3);
    EXPECT_NEAR(tr[0], std::exp(-2 * std::sqrt(0.75)), 1e-4);
    // Stopping just behind the sheet: still in the fog.
    EXPECT_EQ(medium_after(*scene, Ray(Vec3(0, -0.5, -2), Vec3(0, 0, 1), 0, 2.2), nullptr), fog);
    // A segment that claims to start in the fog outside the sphere meets a boundary whose near
    // side is vacuum: inconsistent, blocked.
    EXPECT_EQ(eval_transmittance(*scene, Ray(Vec3(0, 0.3, -2), Vec3(0, 0, 1), 0, 4.5), fog, sampler)
                  .max_component(),
              0);
}
