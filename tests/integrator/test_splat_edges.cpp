// Splat images at the window's edges (sensor/rfilter.h, splat_edge_gain): a splat puts a
// sample's unit-integral filter footprint around its film position, and samples come only from
// the window, so without the gain a pixel within the filter radius of an edge gets less than an
// interior one (Mitsuba's gaussian: 0.84 at the edge), while the film's weighted average of
// camera samples does not. The light image (ptracer, bdpt's t = 1) and the Markov chains (erpt,
// mlt, pssmlt) were 16 % dark on the outermost pixels: on the glossy-chain bench scene erpt's
// bottom 20 rows were 0.75 % below the reference at 7 standard errors (bench/README.md).
//   - ChainSplatter + MarkovResult::image: splats on a fine regular grid over the window give
//     the same value in every pixel, edges included (and about 0.84 there without the gains);
//   - ptracer (whole film) and pssmlt (crop window) against the path tracer on a box with the
//     gaussian filter: the mean of the outermost ring of pixels, and of the interior, agree
//     within 4.5 standard errors over 8 seeds each. Without the gains ptracer's ring is at
//     z -19.6 and pssmlt's at z -47 (its interior at +18.5: the normalisation to the mean moves
//     the energy the edges lose inwards).

#include "speculum/integrator/markov_driver.h"
#include "speculum/scene/loader.h"
#include "speculum/scene/scene.h"
#include "speculum/sensor/film.h"
#include "support/agreement.h"

#include <fmt/format.h>
#include <gtest/gtest.h>

#include <cmath>

using namespace speculum;
using namespace speculum::test;

namespace {

std::string gaussian_film(std::string xml) {
    const std::string box = R"(<rfilter type="box"/>)";
    const size_t at = xml.find(box);
    EXPECT_NE(at, std::string::npos);
    if (at != std::string::npos) xml.replace(at, box.size(), R"(<rfilter type="gaussian"/>)");
    return xml;
}

/// Mean luminance of the outermost ring of pixels and of the rest.
void ring_and_interior(const Image &img, double *ring, double *inner) {
    double r = 0, i = 0;
    int nr = 0, ni = 0;
    for (int y = 0; y < img.height(); ++y)
        for (int x = 0; x < img.width(); ++x) {
            const bool edge = x == 0 || y == 0 || x == img.width() - 1 || y == img.height() - 1;
            (edge ? r : i) += img.rgb(x, y).luminance();
            ++(edge ? nr : ni);
        }
    *ring = r / nr;
    *inner = i / ni;
}

struct MeanSE {
    double mean = 0, se = 0;
};

MeanSE mean_se(const std::vector<double> &v) {
    MeanSE m;
    for (double x : v) m.mean += x;
    m.mean /= double(v.size());
    double var = 0;
    for (double x : v) var += (x - m.mean) * (x - m.mean);
    m.se = std::sqrt(var / double(v.size() - 1) / double(v.size()));
    return m;
}

} // namespace

TEST(SplatEdges, GridSplatsGiveAConstantImage) {
    auto scene = load_scene_string(gaussian_film(cornell_scene(integrator_block("erpt", 3), 12, 9)),
                                   "edges.xml");
    const Film &film = scene->sensor().film();
    ChainSplatter splat(film);
    constexpr int sub = 16; // positions per pixel and axis
    for (int y = 0; y < 9 * sub; ++y)
        for (int x = 0; x < 12 * sub; ++x)
            splat.splat(Vec2((x + 0.5) / sub, (y + 0.5) / sub), Spectrum(1));
    MarkovResult r;
    r.size = film.crop_size();
    r.sums = splat.data();
    const double scale = 1.0 / (sub * sub);
    const Image plain = r.image(scale);
    r.gain_x = splat_edge_gain(film.filter(), 0, r.size.x, r.size.x);
    r.gain_y = splat_edge_gain(film.filter(), 0, r.size.y, r.size.y);
    const Image img = r.image(scale);
    for (int y = 0; y < 9; ++y)
        for (int x = 0; x < 12; ++x) EXPECT_NEAR(img.rgb(x, y).g, 1, 2e-3) << x << ", " << y;
    EXPECT_NEAR(plain.rgb(5, 4).g, 1, 2e-3);
    EXPECT_LT(plain.rgb(0, 4).g, 0.9);
    EXPECT_LT(plain.rgb(11, 0).g, 0.8);
}

// The domain of the splats: the film for light tracing, the crop window for the chains (as the path
// tracer's weighted average over the window's own camera samples). On a crop window light
// tracing and the path tracer legitimately differ at the window's edges (light paths from
// outside it reach them), so ptracer renders the whole film.
TEST(SplatEdges, RingAgreesWithPathTracer) {
    constexpr int K = 8, W = 12, H = 10;
    auto stats = [&](const std::string &integ, bool cropped, uint64_t spp, uint64_t seed0,
                     std::vector<double> *ring, std::vector<double> *inner) {
        for (int k = 0; k < K; ++k) {
            const std::string xml = cropped ? cropped_cornell_scene(integ, W, H)
                                            : cornell_scene(integ, W, H);
            const RenderResult r = render_once(gaussian_film(xml), spp, seed0 + k, 0);
            double a, b;
            ring_and_interior(r.image, &a, &b);
            ring->push_back(a);
            inner->push_back(b);
        }
    };
    const struct {
        const char *name;
        std::string integ;
        bool cropped;
        uint64_t spp;
    } cases[] = {
        {"ptracer", integrator_block("ptracer", 4), false, 256},
        // Everything through the chains (no direct pass), on the window. pssmlt rather than
        // erpt (the same driver and splats): its image is normalised to the bootstrap's mean,
        // so 8 seeds resolve the ring to 0.3 % (erpt's: 3 %).
        {"pssmlt",
         R"(<integrator type="pssmlt"><integer name="maxDepth" value="4"/>)"
         R"(<integer name="directSamples" value="-1"/></integrator>)",
         true, 256},
    };
    for (const auto &c : cases) {
        std::vector<double> pr, pi, r, i;
        stats(integrator_block("path", 4), c.cropped, 256, 100, &pr, &pi);
        stats(c.integ, c.cropped, c.spp, 200, &r, &i);
        const MeanSE path_ring = mean_se(pr), path_inner = mean_se(pi);
        const MeanSE ring = mean_se(r), inner = mean_se(i);
        const double z_ring = (ring.mean - path_ring.mean) / std::hypot(ring.se, path_ring.se);
        const double z_inner =
            (inner.mean - path_inner.mean) / std::hypot(inner.se, path_inner.se);
        fmt::print("{}: ring {:.5f} +- {:.5f} (path {:.5f} +- {:.5f}, z {:.2f}); interior "
                   "{:.5f} +- {:.5f} (path {:.5f} +- {:.5f}, z {:.2f})\n",
                   c.name, ring.mean, ring.se, path_ring.mean, path_ring.se, z_ring, inner.mean,
                   inner.se, path_inner.mean, path_inner.se, z_inner);
        EXPECT_LT(std::abs(z_ring), 4.5) << c.name;
        EXPECT_LT(std::abs(z_inner), 4.5) << c.name;
    }
}
