// image/: the Image class, EXR / PNG / PFM / stb readers and writers, write_image's atomic
// write, error reporting on bad files, and the error metrics (also against ../shared/refs).

#include "speculum/core/error.h"
#include "speculum/image/image.h"
#include "speculum/image/metrics.h"
#include "support/paths.h"

#include <gtest/gtest.h>
#include <png.h>
#include <stb/stb_image_write.h>

#include <bit>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <functional>
#include <limits>
#include <map>
#include <regex>
#include <string>
#include <unistd.h>
#include <vector>

namespace fs = std::filesystem;
using namespace speculum;

namespace {

// ---- Helpers --------------------------------------------------------------------------------

/// A deterministic pseudo-random image with values spread over many magnitudes.
Image test_image(int w, int h, int nc, uint32_t seed = 1) {
    Image img(w, h, nc);
    uint32_t s = seed * 2654435761u + 12345u;
    for (size_t i = 0; i < img.size(); ++i) {
        s = s * 1664525u + 1013904223u;
        const double u = (s >> 8) / double(1 << 24);
        img.data()[i] = float(std::pow(10.0, 6 * u - 4) * (i % 7 == 3 ? -1 : 1));
    }
    return img;
}

/// Values in [0, 1] (and a few outside) for LDR round trips.
Image ldr_test_image(int w, int h, int nc) {
    Image img(w, h, nc);
    for (size_t i = 0; i < img.size(); ++i) img.data()[i] = float((i * 37 % 256) / 255.0);
    return img;
}

bool bit_equal(const Image &a, const Image &b) {
    return a.width() == b.width() && a.height() == b.height() && a.channels() == b.channels() &&
           std::memcmp(a.data(), b.data(), a.size() * sizeof(float)) == 0;
}

std::vector<char> read_bytes(const fs::path &p) {
    std::ifstream in(p, std::ios::binary);
    return std::vector<char>(std::istreambuf_iterator<char>(in), {});
}

void write_bytes(const fs::path &p, const std::vector<char> &bytes) {
    std::ofstream out(p, std::ios::binary | std::ios::trunc);
    out.write(bytes.data(), std::streamsize(bytes.size()));
}

void write_bytes(const fs::path &p, const std::string &bytes) {
    write_bytes(p, std::vector<char>(bytes.begin(), bytes.end()));
}

/// Expects `f` to throw a SceneError whose message names `path` (and contains `fragment`).
void expect_scene_error(const std::function<void()> &f, const std::string &path,
                        const std::string &fragment = "") {
    try {
        f();
        ADD_FAILURE() << "no SceneError for " << path;
    } catch (const SceneError &e) {
        const std::string msg = e.what();
        EXPECT_NE(msg.find(path), std::string::npos) << "message does not name the file: " << msg;
        if (!fragment.empty()) {
            EXPECT_NE(msg.find(fragment), std::string::npos)
                << "message lacks '" << fragment << "': " << msg;
        }
    } catch (const std::exception &e) {
        ADD_FAILURE() << "not a SceneError for " << path << ": " << e.what();
    }
}

std::vector<std::string> directory_entries(const fs::path &dir) {
    std::vector<std::string> names;
    for (const auto &e : fs::directory_iterator(dir)) names.push_back(e.path().filename());
    std::sort(names.begin(), names.end());
    return names;
}

/// d(srgb_to_linear)/ds.
double srgb_to_linear_slope(double s) {
    return s <= 0.04045 ? 1 / 12.92 : 2.4 / 1.055 * std::pow((s + 0.055) / 1.055, 1.4);
}

/// The largest linear error from rounding a value to 8-bit sRGB: half a code step times the
/// curve's steepest slope within that half step (the slope grows with s).
double srgb_8bit_tolerance(double linear) {
    const double s = std::clamp(linear_to_srgb(std::clamp(linear, 0.0, 1.0)), 0.0, 1.0);
    return 0.5 / 255 * srgb_to_linear_slope(std::min(1.0, s + 0.5 / 255)) + 1e-7;
}

/// Reads (pixel type per channel, compression) from an EXR header by hand.
struct ExrHeaderInfo {
    std::map<std::string, int> channel_types; // 0 uint, 1 half, 2 float
    int compression = -1;
};
ExrHeaderInfo parse_exr_header(const fs::path &p) {
    const std::vector<char> b = read_bytes(p);
    ExrHeaderInfo info;
    size_t pos = 8; // magic + version
    auto cstring = [&] {
        std::string s(b.data() + pos);
        pos += s.size() + 1;
        return s;
    };
    auto int32 = [&](size_t at) {
        int32_t v;
        std::memcpy(&v, b.data() + at, 4);
        return v;
    };
    while (pos < b.size() && b[pos] != 0) {
        const std::string name = cstring(), type = cstring();
        const int32_t size = int32(pos);
        pos += 4;
        if (name == "compression") info.compression = (unsigned char)b[pos];
        if (name == "channels") {
            size_t c = pos;
            while (b[c] != 0) {
                std::string ch(b.data() + c);
                c += ch.size() + 1;
                info.channel_types[ch] = int32(c);
                c += 16;
            }
        }
        pos += size_t(size);
    }
    return info;
}

} // namespace

// ---- Image ----------------------------------------------------------------------------------

TEST(Image, ConstructionAccessAndStatistics) {
    Image img(4, 2, 3);
    EXPECT_EQ(img.width(), 4);
    EXPECT_EQ(img.height(), 2);
    EXPECT_EQ(img.channels(), 3);
    EXPECT_EQ(img.size(), 24u);
    EXPECT_FALSE(img.empty());
    EXPECT_TRUE(Image().empty());
    EXPECT_EQ(img.mean(), Spectrum(0.0));

    img.set_rgb(3, 1, Spectrum(8, 16, 24));
    EXPECT_EQ(img.at(3, 1, 0), 8);
    EXPECT_EQ(img.data()[(1 * 4 + 3) * 3 + 2], 24); // row-major, (0, 0) top-left
    EXPECT_EQ(img.rgb(3, 1), Spectrum(8, 16, 24));
    EXPECT_EQ(img.mean(), Spectrum(1, 2, 3));

    EXPECT_EQ(img.count_nonfinite(), 0u);
    img.at(0, 0, 1) = std::numeric_limits<float>::quiet_NaN();
    img.at(1, 0, 2) = std::numeric_limits<float>::infinity();
    img.at(2, 0, 0) = -std::numeric_limits<float>::infinity();
    EXPECT_EQ(img.count_nonfinite(), 3u);

    Image grey(2, 2, 1);
    grey.set_rgb(1, 0, Spectrum(1, 1, 1));
    EXPECT_FLOAT_EQ(grey.at(1, 0, 0), 1.0f);
    EXPECT_EQ(grey.rgb(1, 0), Spectrum(grey.at(1, 0, 0)));
    grey.set_rgb(0, 1, Spectrum(0, 1, 0));
    EXPECT_FLOAT_EQ(grey.at(0, 1, 0), float(Spectrum(0, 1, 0).luminance()));

    Image rgba(1, 1, 4);
    rgba.at(0, 0, 3) = 0.5f;
    rgba.set_rgb(0, 0, Spectrum(1, 2, 3));
    EXPECT_EQ(rgba.at(0, 0, 3), 0.5f);
    EXPECT_EQ(rgba.rgb(0, 0), Spectrum(1, 2, 3));
}

TEST(Image, FormatFromPath) {
    EXPECT_EQ(image_format_from_path("a/b.exr"), ImageFormat::EXR);
    EXPECT_EQ(image_format_from_path("B.EXR"), ImageFormat::EXR);
    EXPECT_EQ(image_format_from_path("x.Png"), ImageFormat::PNG);
    EXPECT_EQ(image_format_from_path("x.pfm"), ImageFormat::PFM);
    EXPECT_EQ(image_format_from_path("x.jpg"), ImageFormat::JPEG);
    EXPECT_EQ(image_format_from_path("x.jpeg"), ImageFormat::JPEG);
    EXPECT_EQ(image_format_from_path("x.hdr"), ImageFormat::HDR);
    EXPECT_EQ(image_format_from_path("x.bmp"), ImageFormat::BMP);
    EXPECT_EQ(image_format_from_path("x.tga"), ImageFormat::TGA);
    EXPECT_EQ(image_format_from_path("x.tiff"), ImageFormat::Unknown);
    EXPECT_EQ(image_format_from_path("exr"), ImageFormat::Unknown);
}

TEST(Image, DimensionLimits) {
    EXPECT_NO_THROW(check_image_dimensions("f", 1 << 15, 1 << 13));
    expect_scene_error([] { check_image_dimensions("f.exr", (1 << 15) + 1, 1); }, "f.exr",
                       "too large");
    expect_scene_error([] { check_image_dimensions("f.exr", 1 << 15, (1 << 13) + 1); }, "f.exr",
                       "too large");
    expect_scene_error([] { check_image_dimensions("f.exr", 0, 5); }, "f.exr");
    expect_scene_error([] { check_image_dimensions("f.exr", 5, -1); }, "f.exr");
}

// ---- EXR ------------------------------------------------------------------------------------

TEST(Exr, RoundTripIsBitExact) {
    const fs::path dir = test::temp_dir("exr_round_trip");
    for (auto [w, h] : {std::pair{7, 5}, {1, 1}, {64, 33}, {3, 40}}) {
        for (int nc : {1, 3, 4}) {
            Image img = test_image(w, h, nc, uint32_t(w * 100 + h + nc));
            // Special values survive too.
            img.data()[0] = std::numeric_limits<float>::denorm_min();
            if (img.size() > 3) {
                img.data()[1] = -0.0f;
                img.data()[2] = std::numeric_limits<float>::infinity();
                img.data()[3] = std::numeric_limits<float>::max();
            }
            const std::string path = (dir / fmt::format("{}x{}x{}.exr", w, h, nc)).string();
            write_exr(img, path);
            const Image back = read_exr(path);
            EXPECT_TRUE(bit_equal(img, back)) << path;
            const Image via_dispatch = read_image(path);
            EXPECT_TRUE(bit_equal(img, via_dispatch)) << path;
        }
    }
}

TEST(Exr, WritesFloat32ZipWithoutAlpha) {
    const fs::path dir = test::temp_dir("exr_header");
    write_image(test_image(7, 5, 3), (dir / "rgb.exr").string());
    ExrHeaderInfo rgb = parse_exr_header(dir / "rgb.exr");
    EXPECT_EQ(rgb.compression, 3); // ZIP_COMPRESSION
    EXPECT_EQ(rgb.channel_types, (std::map<std::string, int>{{"B", 2}, {"G", 2}, {"R", 2}}));

    write_image(test_image(7, 5, 4), (dir / "rgba.exr").string());
    EXPECT_EQ(parse_exr_header(dir / "rgba.exr").channel_types,
              (std::map<std::string, int>{{"A", 2}, {"B", 2}, {"G", 2}, {"R", 2}}));
    write_image(test_image(7, 5, 1), (dir / "y.exr").string());
    EXPECT_EQ(parse_exr_header(dir / "y.exr").channel_types,
              (std::map<std::string, int>{{"Y", 2}}));
}

TEST(Exr, ReadsHalfAndHonoursDataWindow) {
    const fs::path dir = test::temp_dir("exr_half");
    Image img(6, 3, 3);
    for (int y = 0; y < 3; ++y)
        for (int x = 0; x < 6; ++x) img.set_rgb(x, y, Spectrum(x, y, 0.25 * (x + y)));

    // Half: the values above are exact in half.
    ExrWriteOptions half;
    half.half = true;
    write_exr(img, (dir / "half.exr").string(), half);
    EXPECT_EQ(parse_exr_header(dir / "half.exr").channel_types["R"], 1);
    EXPECT_TRUE(bit_equal(read_exr((dir / "half.exr").string()), img));

    // A data window at (5, 7) in a 20x20 display window: the image is the data window.
    ExrWriteOptions crop;
    crop.data_x = 5;
    crop.data_y = 7;
    crop.display_width = 20;
    crop.display_height = 20;
    write_exr(img, (dir / "crop.exr").string(), crop);
    const Image back = read_exr((dir / "crop.exr").string());
    EXPECT_TRUE(bit_equal(back, img));
    // And a negative origin.
    crop.data_x = -3;
    crop.data_y = -2;
    write_exr(img, (dir / "crop_neg.exr").string(), crop);
    EXPECT_TRUE(bit_equal(read_exr((dir / "crop_neg.exr").string()), img));
}

/// Renames the one-letter channels of an EXR file in place (each entry of the header's chlist is
/// name, NUL, 16 bytes), keeping their sorted order so the pixel layout is unchanged.
static void rename_exr_channels(const fs::path &in, const fs::path &out, const std::string &names) {
    std::vector<char> bytes = read_bytes(in);
    const std::string key("channels\0chlist\0", 16);
    auto it = std::search(bytes.begin(), bytes.end(), key.begin(), key.end());
    ASSERT_NE(it, bytes.end());
    auto entry = it + 16 + 4;
    for (char name : names) {
        ASSERT_EQ(*(entry + 1), '\0');
        *entry = name;
        entry += 18;
    }
    ASSERT_EQ(*entry, '\0'); // end of the list
    write_bytes(out, bytes);
}

TEST(Exr, GreyAndGreyWithAlpha) {
    const fs::path dir = test::temp_dir("exr_grey");
    Image grey = test_image(5, 4, 1);
    write_exr(grey, (dir / "y.exr").string());
    const Image back = read_image((dir / "y.exr").string());
    ASSERT_EQ(back.channels(), 1);
    EXPECT_TRUE(bit_equal(back, grey));
    EXPECT_EQ(back.rgb(2, 3), Spectrum(grey.at(2, 3, 0)));

    // Y + A (from an RGBA file whose channels A,B,G,R are renamed A,C,D,Y): grey is replicated.
    Image rgba = test_image(5, 4, 4);
    write_exr(rgba, (dir / "rgba.exr").string());
    EXPECT_TRUE(bit_equal(read_exr((dir / "rgba.exr").string()), rgba));
    rename_exr_channels(dir / "rgba.exr", dir / "ya.exr", "ACDY");
    const Image ya = read_exr((dir / "ya.exr").string());
    ASSERT_EQ(ya.channels(), 4);
    for (int y = 0; y < 4; ++y)
        for (int x = 0; x < 5; ++x) {
            EXPECT_EQ(ya.rgb(x, y), Spectrum(rgba.at(x, y, 0)));
            EXPECT_EQ(ya.at(x, y, 3), rgba.at(x, y, 3));
        }
}

TEST(Exr, CorruptAndTruncatedFilesThrow) {
    const fs::path dir = test::temp_dir("exr_corrupt");
    const fs::path good = dir / "good.exr";
    write_exr(test_image(64, 48, 3), good.string());
    const std::vector<char> bytes = read_bytes(good);

    // Truncated in the pixel data, and in the header.
    for (size_t keep : {bytes.size() / 2, bytes.size() - 10, size_t(40), size_t(6)}) {
        const fs::path p = dir / fmt::format("truncated_{}.exr", keep);
        write_bytes(p, std::vector<char>(bytes.begin(), bytes.begin() + ptrdiff_t(keep)));
        expect_scene_error([&] { read_image(p.string()); }, p.string());
        expect_scene_error([&] { read_exr(p.string()); }, p.string());
    }
    // Garbage after the magic number.
    std::vector<char> corrupt = bytes;
    for (size_t i = 8; i < 60; ++i) corrupt[i] = char(0xa5 ^ i);
    write_bytes(dir / "corrupt.exr", corrupt);
    expect_scene_error([&] { read_image((dir / "corrupt.exr").string()); },
                       (dir / "corrupt.exr").string());
    // Not an EXR at all.
    write_bytes(dir / "text.exr", std::string("hello, this is not an image\n"));
    expect_scene_error([&] { read_image((dir / "text.exr").string()); },
                       (dir / "text.exr").string());
}

TEST(Exr, UnsupportedChannelLayoutThrows) {
    // Only a "Z" channel (a Y file with its channel renamed).
    const fs::path dir = test::temp_dir("exr_layout");
    write_exr(test_image(4, 4, 1), (dir / "y.exr").string());
    rename_exr_channels(dir / "y.exr", dir / "z.exr", "Z");
    expect_scene_error([&] { read_image((dir / "z.exr").string()); }, (dir / "z.exr").string(),
                       "channel layout");
    // R and G without B.
    write_exr(test_image(4, 4, 3), (dir / "rgb.exr").string());
    rename_exr_channels(dir / "rgb.exr", dir / "cgr.exr", "CGR");
    expect_scene_error([&] { read_image((dir / "cgr.exr").string()); }, (dir / "cgr.exr").string(),
                       "channels: C, G, R");
}

// ---- PFM ------------------------------------------------------------------------------------

TEST(Pfm, RoundTripIsExact) {
    const fs::path dir = test::temp_dir("pfm_round_trip");
    for (int nc : {1, 3}) {
        Image img = test_image(7, 5, nc, uint32_t(nc));
        img.data()[1] = std::numeric_limits<float>::infinity();
        const std::string path = (dir / fmt::format("img{}.pfm", nc)).string();
        write_pfm(img, path);
        EXPECT_TRUE(bit_equal(read_pfm(path), img)) << path;
        EXPECT_TRUE(bit_equal(read_image(path), img)) << path;
    }
    // Four channels: alpha is dropped.
    const Image rgba = test_image(3, 2, 4);
    write_pfm(rgba, (dir / "rgba.pfm").string());
    const Image back = read_pfm((dir / "rgba.pfm").string());
    ASSERT_EQ(back.channels(), 3);
    for (int y = 0; y < 2; ++y)
        for (int x = 0; x < 3; ++x) EXPECT_EQ(back.rgb(x, y), rgba.rgb(x, y));
}

TEST(Pfm, RowOrderByteOrderAndScale) {
    const fs::path dir = test::temp_dir("pfm_layout");
    // Written by us: header text, little endian, bottom row first.
    Image img(1, 2, 1);
    img.at(0, 0, 0) = 2.0f; // top
    img.at(0, 1, 0) = 1.0f; // bottom
    write_pfm(img, (dir / "a.pfm").string());
    std::vector<char> bytes = read_bytes(dir / "a.pfm");
    const std::string header = "Pf\n1 2\n-1.0\n";
    ASSERT_EQ(bytes.size(), header.size() + 8);
    EXPECT_EQ(std::string(bytes.data(), header.size()), header);
    float first;
    std::memcpy(&first, bytes.data() + header.size(), 4);
    EXPECT_EQ(first, 1.0f); // the bottom row comes first

    // Big endian, scale 2 (values are multiplied by |scale|), odd whitespace in the header.
    std::string be = "PF\n2  1\r\n2.0\n";
    for (float v : {1.0f, 2.0f, 3.0f, 4.0f, 5.0f, 6.0f}) {
        const uint32_t u = std::bit_cast<uint32_t>(v);
        for (int s = 24; s >= 0; s -= 8) be.push_back(char((u >> s) & 0xff));
    }
    write_bytes(dir / "be.pfm", be);
    const Image b = read_pfm((dir / "be.pfm").string());
    ASSERT_EQ(b.width(), 2);
    ASSERT_EQ(b.height(), 1);
    EXPECT_EQ(b.rgb(0, 0), Spectrum(2, 4, 6));
    EXPECT_EQ(b.rgb(1, 0), Spectrum(8, 10, 12));
}

TEST(Pfm, CorruptAndTruncatedFilesThrow) {
    const fs::path dir = test::temp_dir("pfm_corrupt");
    write_pfm(test_image(7, 5, 3), (dir / "good.pfm").string());
    const std::vector<char> bytes = read_bytes(dir / "good.pfm");
    auto check = [&](const std::string &name, const std::string &content,
                     const std::string &fragment = "") {
        const fs::path p = dir / name;
        write_bytes(p, content);
        expect_scene_error([&] { read_image(p.string()); }, p.string(), fragment);
    };
    check("truncated.pfm", std::string(bytes.begin(), bytes.end() - 4), "truncated");
    check("header_only.pfm", "PF\n7 5\n-1.0\n", "truncated");
    check("bad_width.pfm", "PF\nseven 5\n-1.0\n" + std::string(420, '\0'), "corrupt");
    check("bad_scale.pfm", "PF\n7 5\nx\n" + std::string(420, '\0'), "corrupt");
    check("zero_scale.pfm", "PF\n7 5\n0\n" + std::string(420, '\0'), "corrupt");
    check("cut_header.pfm", "PF\n7", "corrupt");
    check("negative.pfm", "Pf\n-7 5\n-1\n" + std::string(420, '\0'));
    check("huge_side.pfm", "Pf\n40000 1\n-1\n" + std::string(16, '\0'), "too large");
    check("huge_area.pfm", "Pf\n20000 20000\n-1\n" + std::string(16, '\0'), "too large");
    check("overflow.pfm", "Pf\n99999999999999999999999 1\n-1\n", "corrupt");
    // Wrong magic with a .pfm extension goes to the PFM reader, which says so.
    const fs::path p = dir / "wrong.pfm";
    write_bytes(p, std::string("P6\n1 1\n255\n\0\0\0", 14));
    expect_scene_error([&] { read_pfm(p.string()); }, p.string(), "not a PFM");
}

// ---- PNG and the stb readers ----------------------------------------------------------------

TEST(Png, RoundTripThroughReadLdrWithinQuantisation) {
    const fs::path dir = test::temp_dir("png_round_trip");
    Image img(64, 4, 3);
    for (int y = 0; y < 4; ++y)
        for (int x = 0; x < 64; ++x) {
            const double v = std::pow(x / 63.0, 1 + y); // dense near 0 for larger y
            img.set_rgb(x, y, Spectrum(v, 1 - v, 0.5 * v));
        }
    const std::string path = (dir / "a.png").string();
    write_image(img, path);
    const Image back = read_ldr(path, true);
    ASSERT_EQ(back.width(), 64);
    ASSERT_EQ(back.height(), 4);
    ASSERT_EQ(back.channels(), 3);
    for (int y = 0; y < 4; ++y)
        for (int x = 0; x < 64; ++x)
            for (int c = 0; c < 3; ++c)
                EXPECT_NEAR(back.at(x, y, c), img.at(x, y, c), srgb_8bit_tolerance(img.at(x, y, c)))
                    << x << "," << y << "," << c;
    // read_image decodes the same way.
    EXPECT_TRUE(bit_equal(read_image(path), back));

    // Without the curve, values are code / 255, i.e. the sRGB-encoded values.
    const Image raw = read_ldr(path, false);
    for (int x = 0; x < 64; ++x)
        EXPECT_NEAR(raw.at(x, 0, 0), linear_to_srgb(img.at(x, 0, 0)), 0.5 / 255 + 1e-6);
}

TEST(Png, EncodingClampsRoundsAndZeroesNonFinite) {
    EXPECT_EQ(encode_ldr_8bit(0.0f, 0), 0);
    EXPECT_EQ(encode_ldr_8bit(1.0f, 0), 255);
    EXPECT_EQ(encode_ldr_8bit(7.0f, 0), 255);
    EXPECT_EQ(encode_ldr_8bit(-1.0f, 0), 0);
    EXPECT_EQ(encode_ldr_8bit(std::numeric_limits<float>::quiet_NaN(), 0), 0);
    EXPECT_EQ(encode_ldr_8bit(std::numeric_limits<float>::infinity(), 0), 0);
    EXPECT_EQ(encode_ldr_8bit(0.5f, 0), uint8_t(std::lround(linear_to_srgb(0.5) * 255)));
    EXPECT_EQ(encode_ldr_8bit(0.5f, 2.2), uint8_t(std::lround(std::pow(0.5, 1 / 2.2) * 255)));
    EXPECT_EQ(encode_ldr_8bit(0.5f, 1.0), 128); // 127.5 rounds to nearest (up)
    // Rounding to nearest: the code's decoded value is the closest of all 256.
    for (int i = 0; i <= 100; ++i) {
        const float v = float(i / 100.0);
        const int code = encode_ldr_8bit(v, 0);
        const double err = std::abs(linear_to_srgb(v) * 255 - code);
        EXPECT_LE(err, 0.5 + 1e-9) << v;
    }

    const fs::path dir = test::temp_dir("png_special");
    Image img(4, 1, 3);
    img.set_rgb(0, 0, Spectrum(std::numeric_limits<double>::quiet_NaN(), 2.0, -3.0));
    img.set_rgb(1, 0, Spectrum(std::numeric_limits<double>::infinity(), 1.0, 0.0));
    write_image(img, (dir / "s.png").string());
    const Image back = read_ldr((dir / "s.png").string(), false);
    EXPECT_EQ(back.rgb(0, 0), Spectrum(0, 1, 0));
    EXPECT_EQ(back.rgb(1, 0), Spectrum(0, 1, 0));
}

TEST(Png, ExposureDoublesValuesAndGammaOption) {
    const fs::path dir = test::temp_dir("png_exposure");
    const Image img = ldr_test_image(16, 8, 3);
    Image doubled = img;
    for (size_t i = 0; i < doubled.size(); ++i) doubled.data()[i] *= 2;
    Image half = img;
    for (size_t i = 0; i < half.size(); ++i) half.data()[i] *= 0.5f;

    WriteOptions plus_one;
    plus_one.exposure = 1;
    write_image(half, (dir / "exposed.png").string(), plus_one);
    write_image(img, (dir / "plain.png").string());
    // 2^1 * half == img exactly in float, so the files are identical.
    EXPECT_EQ(read_bytes(dir / "exposed.png"), read_bytes(dir / "plain.png"));

    write_image(img, (dir / "doubled_by_exposure.png").string(), plus_one);
    const Image back = read_ldr((dir / "doubled_by_exposure.png").string(), true);
    for (size_t i = 0; i < img.size(); ++i) {
        const double expect = std::min(1.0, 2.0 * img.data()[i]);
        EXPECT_NEAR(back.data()[i], expect, srgb_8bit_tolerance(expect)) << i;
    }

    WriteOptions gamma;
    gamma.gamma = 2.2;
    write_image(img, (dir / "gamma.png").string(), gamma);
    const Image g = read_ldr((dir / "gamma.png").string(), false);
    for (size_t i = 0; i < img.size(); ++i)
        EXPECT_NEAR(g.data()[i], std::pow(img.data()[i], 1 / 2.2), 0.5 / 255 + 1e-6) << i;
}

TEST(Png, GreyAndRgbaLayouts) {
    const fs::path dir = test::temp_dir("png_layouts");
    const Image grey = ldr_test_image(9, 3, 1);
    write_image(grey, (dir / "grey.png").string());
    const Image g = read_ldr((dir / "grey.png").string(), true);
    ASSERT_EQ(g.channels(), 1);
    for (size_t i = 0; i < grey.size(); ++i)
        EXPECT_NEAR(g.data()[i], grey.data()[i], srgb_8bit_tolerance(grey.data()[i]));

    Image rgba = ldr_test_image(9, 3, 4);
    write_image(rgba, (dir / "rgba.png").string());
    const Image r = read_ldr((dir / "rgba.png").string(), true);
    ASSERT_EQ(r.channels(), 4);
    for (size_t i = 0; i < rgba.size(); ++i) {
        const double tol = i % 4 == 3 ? 0.5 / 255 + 1e-6 : srgb_8bit_tolerance(rgba.data()[i]);
        EXPECT_NEAR(r.data()[i], rgba.data()[i], tol) << i; // alpha is linear
    }
}

TEST(Ldr, SixteenBitPng) {
    // Written with libpng directly: 2x1 RGB, 16 bits per sample (big endian).
    const fs::path dir = test::temp_dir("png16");
    const fs::path p = dir / "16.png";
    const uint16_t samples[6] = {0, 65535, 32768, 1000, 50000, 65535};
    std::FILE *f = std::fopen(p.c_str(), "wb");
    ASSERT_TRUE(f);
    png_structp png = png_create_write_struct(PNG_LIBPNG_VER_STRING, nullptr, nullptr, nullptr);
    png_infop info = png_create_info_struct(png);
    png_init_io(png, f);
    png_set_IHDR(png, info, 2, 1, 16, PNG_COLOR_TYPE_RGB, PNG_INTERLACE_NONE,
                 PNG_COMPRESSION_TYPE_DEFAULT, PNG_FILTER_TYPE_DEFAULT);
    png_write_info(png, info);
    uint8_t row[12];
    for (int i = 0; i < 6; ++i) {
        row[2 * i] = uint8_t(samples[i] >> 8);
        row[2 * i + 1] = uint8_t(samples[i] & 0xff);
    }
    png_write_row(png, row);
    png_write_end(png, info);
    png_destroy_write_struct(&png, &info);
    std::fclose(f);

    const Image lin = read_ldr(p.string(), true);
    const Image raw = read_ldr(p.string(), false);
    ASSERT_EQ(lin.width(), 2);
    ASSERT_EQ(lin.channels(), 3);
    for (int i = 0; i < 6; ++i) {
        EXPECT_NEAR(raw.data()[i], samples[i] / 65535.0, 1e-7);
        EXPECT_NEAR(lin.data()[i], srgb_to_linear(samples[i] / 65535.0), 1e-6);
    }
}

TEST(Ldr, JpegBmpTgaAndHdr) {
    const fs::path dir = test::temp_dir("ldr_formats");
    const int w = 8, h = 4;
    std::vector<uint8_t> rgb(w * h * 3);
    for (size_t i = 0; i < rgb.size(); ++i) rgb[i] = uint8_t(i * 7);
    // Flat colour for JPEG (lossy): a uniform image decodes almost exactly.
    std::vector<uint8_t> flat(w * h * 3);
    for (size_t i = 0; i < flat.size(); ++i) flat[i] = uint8_t(i % 3 == 0 ? 200 : 60);
    ASSERT_TRUE(stbi_write_bmp((dir / "a.bmp").c_str(), w, h, 3, rgb.data()));
    ASSERT_TRUE(stbi_write_tga((dir / "a.tga").c_str(), w, h, 3, rgb.data()));
    ASSERT_TRUE(stbi_write_jpg((dir / "a.jpg").c_str(), w, h, 3, flat.data(), 100));

    for (const char *name : {"a.bmp", "a.tga"}) {
        const Image img = read_image((dir / name).string(), true);
        const Image raw = read_image((dir / name).string(), false);
        ASSERT_EQ(img.width(), w);
        ASSERT_EQ(img.height(), h);
        ASSERT_EQ(img.channels(), 3);
        for (size_t i = 0; i < rgb.size(); ++i) {
            EXPECT_FLOAT_EQ(raw.data()[i], rgb[i] / 255.0f) << name << i;
            EXPECT_FLOAT_EQ(img.data()[i], float(srgb_to_linear(rgb[i] / 255.0))) << name << i;
        }
    }
    const Image jpg = read_image((dir / "a.jpg").string(), false);
    ASSERT_EQ(jpg.channels(), 3);
    EXPECT_NEAR(jpg.at(3, 2, 0), 200 / 255.0, 3 / 255.0);
    EXPECT_NEAR(jpg.at(3, 2, 1), 60 / 255.0, 3 / 255.0);

    // Radiance HDR: float data, never passed through the sRGB curve.
    std::vector<float> hdr(w * h * 3);
    for (size_t i = 0; i < hdr.size(); ++i) hdr[i] = float(0.01 * (i + 1) * (i % 2 ? 30 : 1));
    ASSERT_TRUE(stbi_write_hdr((dir / "a.hdr").c_str(), w, h, 3, hdr.data()));
    for (bool srgb : {true, false}) {
        const Image img = read_image((dir / "a.hdr").string(), srgb);
        ASSERT_EQ(img.channels(), 3);
        for (size_t i = 0; i < hdr.size(); i += 3) {
            const float m = std::max({hdr[i], hdr[i + 1], hdr[i + 2]});
            for (int c = 0; c < 3; ++c) // RGBE: 8-bit mantissas against the largest component
                EXPECT_NEAR(img.data()[i + c], hdr[i + c], m / 128) << i;
        }
    }
}

TEST(Ldr, MagicBytesWinOverTheExtension) {
    const fs::path dir = test::temp_dir("ldr_magic");
    const Image img = test_image(3, 3, 3);
    write_exr(img, (dir / "actually_exr.png").string());
    EXPECT_TRUE(bit_equal(read_image((dir / "actually_exr.png").string()), img));
    write_pfm(img, (dir / "no_extension").string());
    EXPECT_TRUE(bit_equal(read_image((dir / "no_extension").string()), img));
    write_bytes(dir / "mystery.xyz", std::string("nothing recognisable here"));
    expect_scene_error([&] { read_image((dir / "mystery.xyz").string()); },
                       (dir / "mystery.xyz").string(), "unrecognised");
}

TEST(Ldr, CorruptAndTruncatedFilesThrow) {
    const fs::path dir = test::temp_dir("ldr_corrupt");
    write_image(ldr_test_image(40, 30, 3), (dir / "good.png").string());
    const std::vector<char> png = read_bytes(dir / "good.png");
    auto check = [&](const std::string &name, const std::vector<char> &content,
                     const std::string &fragment = "") {
        const fs::path p = dir / name;
        write_bytes(p, content);
        expect_scene_error([&] { read_image(p.string()); }, p.string(), fragment);
        expect_scene_error([&] { read_ldr(p.string(), true); }, p.string(), fragment);
    };
    // Truncated in the middle of the pixel data, and right after the signature.
    check("truncated.png", std::vector<char>(png.begin(), png.begin() + ptrdiff_t(png.size() / 2)));
    check("signature_only.png", std::vector<char>(png.begin(), png.begin() + 8));
    // A corrupt IHDR (zero width).
    std::vector<char> bad = png;
    std::memset(bad.data() + 16, 0, 4);
    check("zero_width.png", bad);
    // An absurd width in IHDR.
    bad = png;
    const uint32_t huge = 100000;
    for (int i = 0; i < 4; ++i) bad[16 + i] = char((huge >> (24 - 8 * i)) & 0xff);
    check("huge.png", bad, "too large");
    // JPEG and HDR headers followed by garbage, an empty file, garbage with each extension.
    const std::string jpeg_garbage = std::string("\xff\xd8\xff\xe0", 4) + std::string(64, 'x');
    check("garbage.jpg", std::vector<char>(jpeg_garbage.begin(), jpeg_garbage.end()));
    const std::string hdr_garbage = "#?RADIANCE\nFORMAT=32-bit_rle_rgbe\n\n-Y abc +X 7\nxxxx";
    check("garbage.hdr", std::vector<char>(hdr_garbage.begin(), hdr_garbage.end()));
    check("empty.png", {}, "empty");
    check("garbage.bmp", std::vector<char>(100, 'B'));
    check("garbage.tga", std::vector<char>(3, '\x7f'));

    // A missing file.
    const std::string missing = (dir / "does_not_exist.png").string();
    expect_scene_error([&] { read_image(missing); }, missing, "not found");
    expect_scene_error([&] { read_ldr(missing, true); }, missing);
    expect_scene_error([&] { read_exr(missing); }, missing);
    expect_scene_error([&] { read_pfm(missing); }, missing);
    expect_scene_error([&] { read_image(dir.string()); }, dir.string(), "directory");
}

// ---- write_image ----------------------------------------------------------------------------

TEST(WriteImage, DispatchesOnExtensionAndCreatesDirectories) {
    const fs::path dir = test::temp_dir("write_dispatch");
    const Image img = test_image(7, 5, 3);
    write_image(img, (dir / "a/b/c.EXR").string());
    EXPECT_TRUE(bit_equal(read_image((dir / "a/b/c.EXR").string()), img));
    write_image(img, (dir / "x.pfm").string());
    EXPECT_TRUE(bit_equal(read_image((dir / "x.pfm").string()), img));
    write_image(ldr_test_image(7, 5, 3), (dir / "x.png").string());
    EXPECT_EQ(read_image((dir / "x.png").string()).width(), 7);
    // Overwriting replaces the file.
    const Image other = test_image(2, 2, 1);
    write_image(other, (dir / "x.pfm").string());
    EXPECT_TRUE(bit_equal(read_image((dir / "x.pfm").string()), other));
    // No temporaries are left behind.
    EXPECT_EQ(directory_entries(dir), (std::vector<std::string>{"a", "x.pfm", "x.png"}));
}

TEST(WriteImage, FailuresThrowAndLeaveNoFile) {
    const fs::path dir = test::temp_dir("write_fail");
    const Image img = test_image(7, 5, 3);

    // Unknown extension: the message lists the supported ones.
    const std::string tiff = (dir / "out.tiff").string();
    expect_scene_error([&] { write_image(img, tiff); }, tiff, ".exr, .png, .pfm");
    expect_scene_error([&] { write_image(img, (dir / "noext").string()); },
                       (dir / "noext").string());

    // The parent "directory" is a regular file.
    write_bytes(dir / "file", std::string("x"));
    const std::string under_file = (dir / "file" / "out.exr").string();
    expect_scene_error([&] { write_image(img, under_file); }, under_file);

    // The destination is an existing directory: the temporary is written, the rename fails,
    // and the temporary is removed.
    fs::create_directories(dir / "taken.exr" / "inside");
    const std::string taken = (dir / "taken.exr").string();
    expect_scene_error([&] { write_image(img, taken); }, taken);
    EXPECT_TRUE(fs::is_directory(dir / "taken.exr" / "inside"));

    // Empty images are refused.
    expect_scene_error([&] { write_image(Image(), (dir / "empty.exr").string()); },
                       (dir / "empty.exr").string(), "empty");

    // A read-only directory (permissions do not bind root, so only checked otherwise).
    if (::geteuid() != 0) {
        fs::create_directories(dir / "ro");
        fs::permissions(dir / "ro", fs::perms::owner_read | fs::perms::owner_exec);
        const std::string ro = (dir / "ro" / "out.png").string();
        expect_scene_error([&] { write_image(img, ro); }, ro);
        fs::permissions(dir / "ro", fs::perms::owner_all);
        EXPECT_TRUE(fs::is_empty(dir / "ro"));
        fs::remove(dir / "ro");
    }

    EXPECT_EQ(directory_entries(dir), (std::vector<std::string>{"file", "taken.exr"}));
    EXPECT_EQ(directory_entries(dir / "taken.exr"), (std::vector<std::string>{"inside"}));
}

// ---- Metrics --------------------------------------------------------------------------------

TEST(Metrics, KnownValues) {
    Image ref(4, 3, 3), x(4, 3, 3);
    for (size_t i = 0; i < ref.size(); ++i) ref.data()[i] = 1.0f;
    EXPECT_EQ(relative_mse(ref, ref), 0.0);
    EXPECT_EQ(mse(ref, ref), 0.0);
    EXPECT_EQ(mae(ref, ref), 0.0);
    EXPECT_DOUBLE_EQ(mean_luminance_ratio(ref, ref), 1.0);

    for (size_t i = 0; i < x.size(); ++i) x.data()[i] = 2.0f;
    EXPECT_DOUBLE_EQ(relative_mse(x, ref), 1.0 / 1.01);
    EXPECT_DOUBLE_EQ(relative_mse(x, ref, 1.0), 0.5);
    EXPECT_DOUBLE_EQ(mse(x, ref), 1.0);
    EXPECT_DOUBLE_EQ(mae(x, ref), 1.0);
    EXPECT_DOUBLE_EQ(mean_luminance_ratio(x, ref), 2.0);

    // One differing value out of 36: (0.5 - 1)^2 = 0.25.
    Image y = ref;
    y.at(2, 1, 1) = 0.5f;
    EXPECT_DOUBLE_EQ(mse(y, ref), 0.25 / 36);
    EXPECT_DOUBLE_EQ(mae(y, ref), 0.5 / 36);
    EXPECT_DOUBLE_EQ(relative_mse(y, ref), 0.25 / 1.01 / 36);
    // Against a black reference the eps dominates: x = 0.1 -> 0.01 / 0.01 = 1.
    Image black(4, 3, 3), dim(4, 3, 3);
    for (size_t i = 0; i < dim.size(); ++i) dim.data()[i] = 0.1f;
    EXPECT_NEAR(relative_mse(dim, black), 1.0, 1e-6);

    const ImageDifference d = compare_images(y, ref);
    EXPECT_DOUBLE_EQ(d.mse, mse(y, ref));
    EXPECT_DOUBLE_EQ(d.mae, mae(y, ref));
    EXPECT_DOUBLE_EQ(d.rel_mse, relative_mse(y, ref));
    EXPECT_DOUBLE_EQ(d.mean_luminance_ratio, mean_luminance_ratio(y, ref));
    EXPECT_EQ(d.mean_ref, Spectrum(1.0));
    EXPECT_EQ(d.nonfinite_x, 0u);

    const Image err = relative_error_image(y, ref);
    ASSERT_EQ(err.channels(), 1);
    EXPECT_FLOAT_EQ(err.at(2, 1, 0), float(0.25 / 1.01 / 3));
    EXPECT_EQ(err.at(0, 0, 0), 0.0f);
}

TEST(Metrics, NonFiniteTrimmingAndSizes) {
    Image ref(10, 10, 3), x(10, 10, 3);
    for (size_t i = 0; i < ref.size(); ++i) ref.data()[i] = x.data()[i] = 0.5f;
    // A firefly: trimming the largest 1% of the 300 values (3 of them) removes it.
    x.at(4, 4, 0) = 1000.0f;
    EXPECT_GT(relative_mse(x, ref), 1000.0);
    EXPECT_EQ(relative_mse_trimmed(x, ref, 0.01), 0.0);
    EXPECT_DOUBLE_EQ(relative_mse_trimmed(x, ref, 0.0), relative_mse(x, ref));
    // Excluding the firefly's pixel leaves 99 exact pixels; excluding a rectangle elsewhere
    // averages the same terms over fewer pixels.
    size_t kept = 0;
    EXPECT_EQ(relative_mse_excluding(x, ref, {{4, 4, 1, 1}}, &kept), 0.0);
    EXPECT_EQ(kept, 99u);
    EXPECT_NEAR(relative_mse_excluding(x, ref, {{0, 0, 2, 5}}, &kept),
                relative_mse(x, ref) * 100.0 / 90.0, 1e-9 * relative_mse(x, ref));
    EXPECT_EQ(kept, 90u);
    EXPECT_DOUBLE_EQ(relative_mse_excluding(x, ref, {}), relative_mse(x, ref));
    EXPECT_THROW(relative_mse_excluding(x, ref, {{8, 8, 3, 1}}), SceneError);
    EXPECT_THROW(relative_mse_excluding(x, ref, {{0, 0, 0, 1}}), SceneError);

    x.at(1, 1, 1) = std::numeric_limits<float>::quiet_NaN();
    x.at(2, 1, 1) = std::numeric_limits<float>::infinity();
    EXPECT_EQ(count_nonfinite(x), 2u);
    EXPECT_TRUE(std::isnan(relative_mse(x, ref)));
    EXPECT_EQ(compare_images(x, ref).nonfinite_x, 2u);
    EXPECT_EQ(compare_images(x, ref).nonfinite_ref, 0u);
    EXPECT_EQ(relative_mse_trimmed(x, ref, 0.01), 0.0); // NaN, Inf and the firefly trimmed

    const Image other(10, 9, 3);
    EXPECT_THROW(relative_mse(other, ref), SceneError);
    EXPECT_THROW(mse(other, ref), SceneError);
    EXPECT_THROW(mae(other, ref), SceneError);
    EXPECT_THROW(mean_luminance_ratio(other, ref), SceneError);
    EXPECT_THROW(compare_images(other, ref), SceneError);
    EXPECT_THROW(relative_error_image(other, ref), SceneError);
    EXPECT_THROW(relative_mse_trimmed(other, ref), SceneError);

    // A grey image compares as RGB.
    Image grey(10, 10, 1);
    for (size_t i = 0; i < grey.size(); ++i) grey.data()[i] = 0.5f;
    EXPECT_EQ(relative_mse(grey, ref), 0.0);
}

// ---- Mitsuba references ---------------------------------------------------------------------

TEST(SharedRefs, MeansMatchTheReadmeTable) {
    const auto refs = test::shared_refs_dir();
    if (!refs) GTEST_SKIP() << "../shared/refs not found";

    // | name | ... | (r, g, b) |  -- the last column of the table.
    std::ifstream readme(*refs / "README.md");
    ASSERT_TRUE(readme) << "no README.md in " << refs->string();
    const std::regex row(R"(^\| *([A-Za-z0-9_-]+) *\|.*\| *\(([0-9.eE+-]+), *([0-9.eE+-]+), *)"
                         R"(([0-9.eE+-]+)\) *\| *$)");
    std::map<std::string, std::array<std::string, 3>> table;
    for (std::string line; std::getline(readme, line);) {
        std::smatch m;
        if (std::regex_match(line, m, row)) table[m[1]] = {m[2], m[3], m[4]};
    }
    ASSERT_FALSE(table.empty());

    int checked = 0;
    for (const auto &entry : fs::directory_iterator(*refs)) {
        if (entry.path().extension() != ".exr") continue;
        const std::string name = entry.path().stem().string();
        SCOPED_TRACE(name);
        const Image img = read_image(entry.path().string());
        EXPECT_EQ(img.count_nonfinite(), 0u);
        EXPECT_GE(img.channels(), 3);
        const auto it = table.find(name);
        ASSERT_NE(it, table.end()) << "no mean RGB for " << name << " in README.md";
        const Spectrum mean = img.mean();
        for (int c = 0; c < 3; ++c) {
            const std::string &text = it->second[size_t(c)];
            const double expect = std::stod(text);
            // 1e-4 relative, but never tighter than the table's own rounding (half a unit in
            // its last printed digit).
            const size_t dot = text.find('.');
            const int decimals = dot == std::string::npos ? 0 : int(text.size() - dot - 1);
            const double rounding = 0.5 * std::pow(10.0, -decimals);
            EXPECT_NEAR(mean[c], expect, std::max(1e-4 * std::abs(expect), rounding * 1.0001))
                << "channel " << c;
        }
        ++checked;
    }
    EXPECT_GT(checked, 0);
}
