// False-colour error maps: the viridis-like colour curve, the log10 mapping, NaN/Inf marking,
// the PNG codes written, and crops.

#include "speculum/core/error.h"
#include "speculum/image/colormap.h"
#include "support/paths.h"

#include <gtest/gtest.h>

#include <cmath>

using namespace speculum;

TEST(Colormap, ViridisEndsAndMonotoneLightness) {
    const Spectrum a = viridis(0), b = viridis(1);
    EXPECT_NEAR(a.r, 0.267, 1e-6);
    EXPECT_NEAR(a.g, 0.005, 1e-6);
    EXPECT_NEAR(a.b, 0.329, 1e-6);
    EXPECT_NEAR(b.r, 0.993, 1e-6);
    EXPECT_NEAR(b.g, 0.906, 1e-6);
    EXPECT_NEAR(b.b, 0.144, 1e-6);
    // Clamped outside [0, 1]; NaN maps to the dark end.
    EXPECT_EQ(viridis(-3).r, a.r);
    EXPECT_EQ(viridis(7).g, b.g);
    EXPECT_EQ(viridis(std::nan("")).b, a.b);
    // Halfway between the control points at 1/8 and 2/8.
    const Spectrum m = viridis(0.1875);
    EXPECT_NEAR(m.r, 0.5 * (0.283 + 0.254), 1e-6);
    EXPECT_NEAR(m.g, 0.5 * (0.141 + 0.265), 1e-6);
    // Viridis' point: lightness grows monotonically, so error order reads as brightness.
    double prev = -1;
    for (int i = 0; i <= 64; ++i) {
        const Spectrum c = viridis(i / 64.0);
        const double y = 0.2126 * srgb_to_linear(c.r) + 0.7152 * srgb_to_linear(c.g) +
                         0.0722 * srgb_to_linear(c.b);
        EXPECT_GT(y, prev) << i;
        prev = y;
    }
}

TEST(Colormap, LogErrorMapping) {
    Image e(6, 1, 1);
    e.at(0, 0, 0) = 0;                           // no error -> dark end
    e.at(1, 0, 0) = 1e-4f;                       // log10 = -4 -> t = 0
    e.at(2, 0, 0) = float(std::pow(10.0, -1.5)); // midpoint -> t = 0.5
    e.at(3, 0, 0) = 1e3f;                        // beyond the range -> t = 1
    e.at(4, 0, 0) = std::nanf("");
    e.at(5, 0, 0) = INFINITY;
    const Image m = false_colour_log_error(e, ErrorMapRange{-4, 1});
    ASSERT_EQ(m.channels(), 3);
    auto expect_colour = [&](int x, const Spectrum &c) {
        for (int k = 0; k < 3; ++k) EXPECT_NEAR(m.at(x, 0, k), c[k], 1e-5) << "pixel " << x;
    };
    expect_colour(0, viridis(0));
    expect_colour(1, viridis(0));
    expect_colour(2, viridis(0.5));
    expect_colour(3, viridis(1));
    expect_colour(4, error_map_nonfinite_colour());
    expect_colour(5, error_map_nonfinite_colour());
    EXPECT_THROW(false_colour_log_error(e, ErrorMapRange{1, 1}), SceneError);
}

TEST(Colormap, PngStoresTheMapColours) {
    Image e(4, 1, 1);
    for (int x = 0; x < 4; ++x) e.at(x, 0, 0) = float(std::pow(10.0, -4.0 + 5.0 * x / 3.0));
    const std::string path = (test::temp_dir("colormap_png") / "e.png").string();
    write_error_map_png(e, path);
    const Image back = read_image(path, /*srgb=*/false); // raw codes / 255
    ASSERT_EQ(back.width(), 4);
    for (int x = 0; x < 4; ++x) {
        const Spectrum c = viridis(x / 3.0);
        for (int k = 0; k < 3; ++k)
            EXPECT_NEAR(back.at(x, 0, k) * 255.0, std::round(c[k] * 255.0), 1.0) << x;
    }
}

TEST(Colormap, Crop) {
    Image img(5, 4, 3);
    for (int y = 0; y < 4; ++y)
        for (int x = 0; x < 5; ++x) img.set_rgb(x, y, Spectrum(x, y, 10 * x + y));
    const Image c = crop_image(img, 2, 1, 2, 2);
    ASSERT_EQ(c.width(), 2);
    ASSERT_EQ(c.height(), 2);
    EXPECT_EQ(c.rgb(0, 0).b, 21);
    EXPECT_EQ(c.rgb(1, 1).b, 32);
    const Image clipped = crop_image(img, 4, 3, 10, 10); // clipped to the image
    EXPECT_EQ(clipped.width(), 1);
    EXPECT_EQ(clipped.height(), 1);
    EXPECT_EQ(clipped.rgb(0, 0).b, 43);
}
