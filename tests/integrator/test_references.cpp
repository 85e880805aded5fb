// Renders of the shared third-party scenes against the Mitsuba 0.6 references in ../shared/refs
// (refs/README.md). The bar at 64 spp: mean luminance within 3 % and relative MSE at most twice
// Mitsuba's own 64-spp figure. The default run uses fewer samples with the threshold scaled by
// 64 / spp (variance-dominated error); the Long* tests run the full 64 spp. Scenes whose
// plugins are not all implemented yet are skipped, naming the missing plugins.

#include "speculum/image/metrics.h"
#include "speculum/integrator/integrator.h"
#include "speculum/scene/loader.h"
#include "support/paths.h"

#include <gtest/gtest.h>

using namespace speculum;

namespace {

struct Reference {
    const char *scene;
    int max_depth;
    Vec2i size;
    double mitsuba_rel_mse_64; // Mitsuba 0.6's own 64-spp relMSE against the reference
};

const Reference cornell{"cornell-box", 65, {256, 256}, 0.001322};
const Reference veach_mis{"veach-mis", 5, {320, 180}, 0.003375};
const Reference teapot{"teapot", 65, {320, 180}, 0.007167};
const Reference dining{"dining-room", 65, {320, 180}, 0.02522};

void check_reference(const Reference &ref, uint64_t spp) {
    const auto scenes = test::shared_scenes_dir();
    const auto refs = test::shared_refs_dir();
    if (!scenes || !refs) GTEST_SKIP() << "../shared not present";
    LoadOptions lo;
    lo.film_size = ref.size;
    lo.integrator_type = "path";
    lo.integrator_params = {{"maxDepth", std::to_string(ref.max_depth)}};
    auto scene = load_scene(*scenes / ref.scene / "scene.xml", lo);
    if (!scene->stats().fallbacks.empty()) {
        std::string missing;
        for (auto &[k, n] : scene->stats().fallbacks) missing += " " + k;
        GTEST_SKIP() << ref.scene << " needs plugins not implemented yet:" << missing;
    }
    RenderOptions opts;
    opts.spp = spp;
    opts.progress = false;
    const RenderResult r = scene->integrator()->render(*scene, opts);
    const Image img = read_image((*refs / (std::string(ref.scene) + ".exr")).string());
    const ImageDifference d = compare_images(r.image, img);
    const double bar = 2 * ref.mitsuba_rel_mse_64 * 64.0 / double(spp);
    ::testing::Test::RecordProperty("rel_mse", std::to_string(d.rel_mse));
    ::testing::Test::RecordProperty("mean_ratio", std::to_string(d.mean_luminance_ratio));
    std::printf("%s at %llu spp: relMSE %.6f (bar %.6f), mean ratio %.5f\n", ref.scene,
                (unsigned long long)spp, d.rel_mse, bar, d.mean_luminance_ratio);
    EXPECT_NEAR(d.mean_luminance_ratio, 1.0, 0.03) << ref.scene;
    EXPECT_LT(d.rel_mse, bar) << ref.scene;
    EXPECT_EQ(d.nonfinite_x, 0u);
    EXPECT_EQ(r.invalid_samples, 0u);
}

} // namespace

TEST(Reference, VeachMis16spp) { check_reference(veach_mis, 16); }
TEST(Reference, Teapot16spp) { check_reference(teapot, 16); }

TEST(LongReference, CornellBox64spp) { check_reference(cornell, 64); }
TEST(LongReference, VeachMis64spp) { check_reference(veach_mis, 64); }
TEST(LongReference, Teapot64spp) { check_reference(teapot, 64); }
TEST(LongReference, DiningRoom64spp) { check_reference(dining, 64); }
