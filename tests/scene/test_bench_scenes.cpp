// The project's own benchmark scenes (bench/scenes, MIT; bench/README.md "unseen scenes") load
// with every plugin implemented (strict: no fallbacks) and render one sample per pixel with
// bdpt and with the MEPT configuration of issue 6 (erpt + manifold perturbation) to a finite,
// non-black image with no invalid samples.

#include "support/paths.h"

#include "speculum/image/metrics.h"
#include "speculum/integrator/integrator.h"
#include "speculum/scene/loader.h"
#include "speculum/scene/scene.h"

#include <gtest/gtest.h>

#include <string>
#include <utility>
#include <vector>

using namespace speculum;

namespace {

void check_renders(const std::string &name, const std::string &integrator,
                   std::vector<std::pair<std::string, std::string>> params) {
    LoadOptions lo;
    lo.strict = true;
    lo.integrator_type = integrator;
    lo.integrator_params = std::move(params);
    lo.film_size = Vec2i(40, 30);
    auto scene = load_scene(test::source_dir() / "bench" / "scenes" / name / "scene.xml", lo);
    EXPECT_TRUE(scene->stats().fallbacks.empty()) << name;
    RenderOptions opts;
    opts.spp = 1;
    opts.threads = 1;
    opts.progress = false;
    const RenderResult r = scene->integrator()->render(*scene, opts);
    EXPECT_EQ(count_nonfinite(r.image), 0u) << name << " " << integrator;
    EXPECT_EQ(r.invalid_samples, 0u) << name << " " << integrator;
    double sum = 0;
    for (int y = 0; y < r.image.height(); ++y)
        for (int x = 0; x < r.image.width(); ++x) sum += r.image.at(x, y, 0);
    EXPECT_GT(sum, 0) << name << " " << integrator << ": black image";
}

const char *const k_scenes[] = {"caustic-through-glass", "glass-of-water", "glossy-chain"};

} // namespace

TEST(BenchScenes, LoadAndRenderBdpt) {
    for (const char *name : k_scenes) check_renders(name, "bdpt", {{"maxDepth", "10"}});
}

TEST(BenchScenes, LoadAndRenderMept) {
    for (const char *name : k_scenes)
        check_renders(name, "erpt", {{"maxDepth", "10"}, {"manifoldPerturbation", "true"}});
}
