#include "support/reference_check.h"
#include "support/paths.h"

#include "speculum/image/metrics.h"
#include "speculum/integrator/integrator.h"
#include "speculum/scene/loader.h"
#include "speculum/scene/scene.h"

#include <gtest/gtest.h>

#include <cstdio>

namespace speculum::test {

void check_reference(const std::string &integrator, const ReferenceCase &ref, uint64_t spp,
                     uint64_t seed) {
    const auto scenes = shared_scenes_dir();
    const auto refs = shared_refs_dir();
    if (!scenes || !refs) GTEST_SKIP() << "../shared not present";
    LoadOptions lo;
    lo.film_size = ref.size;
    lo.integrator_type = integrator;
    lo.integrator_params = {{"maxDepth", std::to_string(ref.max_depth)}};
    auto scene = load_scene(*scenes / ref.scene / "scene.xml", lo);
    if (!scene->stats().fallbacks.empty()) {
        std::string missing;
        for (auto &[k, n] : scene->stats().fallbacks) missing += " " + k;
        GTEST_SKIP() << ref.scene << " needs plugins not implemented yet:" << missing;
    }
    RenderOptions opts;
    opts.spp = spp;
    opts.seed = seed;
    opts.progress = false;
    const RenderResult r = scene->integrator()->render(*scene, opts);
    const Image img = read_image((*refs / (std::string(ref.scene) + ".exr")).string());
    const ImageDifference d = compare_images(r.image, img);
    const double bar = 2 * ref.mitsuba_rel_mse_64 * 64.0 / double(spp);
    ::testing::Test::RecordProperty("rel_mse", std::to_string(d.rel_mse));
    ::testing::Test::RecordProperty("mean_ratio", std::to_string(d.mean_luminance_ratio));
    std::printf("%s %s at %llu spp: relMSE %.6f (bar %.6f), mean ratio %.5f, %.1f s\n",
                integrator.c_str(), ref.scene, (unsigned long long)spp, d.rel_mse, bar,
                d.mean_luminance_ratio, r.seconds);
    EXPECT_NEAR(d.mean_luminance_ratio, 1.0, 0.03) << ref.scene;
    EXPECT_LT(d.rel_mse, bar) << ref.scene;
    EXPECT_EQ(d.nonfinite_x, 0u);
    EXPECT_EQ(r.invalid_samples, 0u);
}

} // namespace speculum::test
