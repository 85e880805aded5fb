// Film: filter-weighted accumulation, crop windows, splats from many threads, and filters.

#include "speculum/core/error.h"
#include "speculum/sensor/film.h"

#include <gtest/gtest.h>

#include <thread>

using namespace speculum;

TEST(Film, ConstantSignalIsReconstructedExactly) {
    // Whatever the filter, a constant radiance gives that constant in every covered pixel.
    for (RFilterPtr f : {make_box_filter(), make_tent_filter(), make_gaussian_filter()}) {
        Film film(Film::Type::HDR, 8, 6, f);
        film.clear();
        ImageBlock block({0, 0}, {8, 6}, &film.filter());
        for (int y = 0; y < 6; ++y)
            for (int x = 0; x < 8; ++x)
                for (int k = 0; k < 4; ++k)
                    block.put({x + 0.125 + 0.25 * k, y + 0.3 + 0.1 * k}, Spectrum(2.5));
        film.put_block(block);
        const Image img = film.develop();
        for (int y = 0; y < 6; ++y)
            for (int x = 0; x < 8; ++x) EXPECT_NEAR(img.rgb(x, y).g, 2.5, 1e-6) << f->to_string();
    }
}

TEST(Film, TentFilterSpreadsToNeighbours) {
    Film film(Film::Type::HDR, 3, 1, make_tent_filter());
    film.clear();
    ImageBlock block({1, 0}, {1, 1}, &film.filter()); // a block's border reaches other pixels
    block.put({1.5, 0.5}, Spectrum(1)); // centre of pixel 1: weight 1 there, 0 at neighbours
    block.put({1.9, 0.5}, Spectrum(3)); // 0.4 right of centre: weight 0.6 here, 0.6 right
    film.put_block(block);
    const Image img = film.develop();
    EXPECT_NEAR(img.rgb(1, 0).r, (1 * 1 + 3 * 0.6) / 1.6, 1e-6);
    EXPECT_NEAR(img.rgb(2, 0).r, 3.0, 1e-6); // only the second sample reaches pixel 2
    EXPECT_EQ(img.rgb(0, 0).r, 0);
}

TEST(Film, CropWindowStoresOnlyItsPixels) {
    Film film(Film::Type::HDR, 10, 10, make_box_filter());
    film.set_crop({2, 3}, {4, 5});
    film.clear();
    ImageBlock block({2, 3}, {4, 5}, &film.filter());
    block.put({2.5, 3.5}, Spectrum(1, 2, 3)); // first pixel of the crop
    film.put_block(block);
    const Image img = film.develop();
    EXPECT_EQ(img.width(), 4);
    EXPECT_EQ(img.height(), 5);
    EXPECT_EQ(img.rgb(0, 0), Spectrum(1, 2, 3));
    EXPECT_THROW(film.set_crop({8, 0}, {4, 4}), SceneError);
    film.set_size({20, 20}); // the crop window scales with the film
    EXPECT_EQ(film.crop_offset(), Vec2i(4, 6));
    EXPECT_EQ(film.crop_size(), Vec2i(8, 10));
}

TEST(Film, SplatsFromManyThreadsAddUp) {
    Film film(Film::Type::HDR, 4, 4, make_box_filter());
    film.clear();
    std::vector<std::thread> threads;
    for (int t = 0; t < 4; ++t)
        threads.emplace_back([&] {
            for (int i = 0; i < 10000; ++i) film.add_splat({1.5, 2.5}, Spectrum(0.25));
        });
    for (auto &t : threads) t.join();
    film.add_splat({-1, 0}, Spectrum(1)); // outside: ignored
    const Image img = film.develop(0.5);
    EXPECT_DOUBLE_EQ(img.rgb(1, 2).r, 4 * 10000 * 0.25 * 0.5);
    EXPECT_EQ(img.rgb(0, 0).r, 0);
}

TEST(Filter, ShapesAndSupport) {
    auto tent = make_tent_filter(), box = make_box_filter(), gauss = make_gaussian_filter();
    EXPECT_EQ(tent->radius(), 1);
    EXPECT_EQ(tent->eval(0.25), 0.75);
    EXPECT_EQ(tent->eval(1.5), 0);
    EXPECT_EQ(box->radius(), 0.5);
    EXPECT_EQ(box->eval(0.6), 0);
    EXPECT_EQ(gauss->radius(), 2);
    EXPECT_EQ(gauss->eval(2.0), 0);
    EXPECT_GT(gauss->eval(0), gauss->eval(0.5));
    auto mitchell = make_mitchell_filter(1.0 / 3, 1.0 / 3, "mitchell");
    // Mitchell-Netravali with B = C = 1/3: (6 - 2B) / 6 at zero, zero at the support.
    EXPECT_NEAR(mitchell->eval(0), (6 - 2.0 / 3) / 6, 1e-12);
    EXPECT_NEAR(mitchell->eval(2), 0, 1e-12);
}

// splat_edge_gain: 1 / (the part of the unit-integral filter centred on a pixel that falls in
// the row); closed forms for the tent (w = 1 - |x|, total 1: an edge pixel's centre is 0.5 from
// the edge, and int_0.5^1 (1 - x) dx = 0.125 falls outside).
TEST(Filter, SplatEdgeGain) {
    const std::vector<double> box = splat_edge_gain(*make_box_filter(), 0, 5, 5);
    for (double g : box) EXPECT_NEAR(g, 1, 1e-9);
    const std::vector<double> tent = splat_edge_gain(*make_tent_filter(), 0, 4, 4);
    ASSERT_EQ(tent.size(), 4u);
    EXPECT_NEAR(tent[0], 1 / 0.875, 1e-4);
    EXPECT_NEAR(tent[1], 1, 1e-9);
    EXPECT_NEAR(tent[2], 1, 1e-9);
    EXPECT_NEAR(tent[3], 1 / 0.875, 1e-4);
    // One pixel: 0.125 lost on each side.
    EXPECT_NEAR(splat_edge_gain(*make_tent_filter(), 0, 1, 1)[0], 1 / 0.75, 1e-4);
    // The gaussian (stddev 0.5, radius 2): about Phi(1) = 0.84 kept at the edge pixel (less the
    // truncation's shift), the full footprint from the third pixel in.
    const std::vector<double> g = splat_edge_gain(*make_gaussian_filter(), 0, 8, 8);
    EXPECT_GT(g[0], 1 / 0.87);
    EXPECT_LT(g[0], 1 / 0.81);
    EXPECT_GT(g[1], 1);
    EXPECT_LT(g[1], g[0]);
    EXPECT_NEAR(g[2], 1, 1e-9);
    EXPECT_NEAR(g[7], g[0], 1e-12);
    // A window of pixels 1 .. 3 in a row of 8: only its first pixel is near the row's edge.
    const std::vector<double> w = splat_edge_gain(*make_gaussian_filter(), 1, 3, 8);
    EXPECT_NEAR(w[0], g[1], 1e-12);
    EXPECT_NEAR(w[1], 1, 1e-9);
    EXPECT_NEAR(w[2], 1, 1e-9);
}
