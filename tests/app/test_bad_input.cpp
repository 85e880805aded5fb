// The bad-input corpus (tests/data/bad_input, listed in cases.txt): the real `speculum render`
// runs on each malformed scene or asset and must end with the expected status and message
// (naming file and line), never crash or hang, and write no output file on error, or a valid
// image on a warning.

#include "speculum/image/image.h"
#include "support/paths.h"
#include "support/process.h"

#include <gtest/gtest.h>

#include <fstream>
#include <sstream>

namespace fs = std::filesystem;
using namespace speculum;

namespace {

fs::path binary() { return test::binary_dir() / "src" / "speculum"; }
fs::path data_dir() { return test::source_dir() / "tests" / "data" / "bad_input"; }

struct Case {
    int line = 0;
    std::string file;
    int status = 0;
    std::string message;
    std::vector<std::string> extra_args;
};

std::string trim(const std::string &s) {
    const size_t b = s.find_first_not_of(" \t"), e = s.find_last_not_of(" \t\r");
    return b == std::string::npos ? "" : s.substr(b, e - b + 1);
}

std::vector<std::string> split(const std::string &s, const std::string &sep) {
    std::vector<std::string> out;
    size_t pos = 0;
    while (true) {
        const size_t e = s.find(sep, pos);
        out.push_back(s.substr(pos, e == std::string::npos ? std::string::npos : e - pos));
        if (e == std::string::npos) return out;
        pos = e + sep.size();
    }
}

std::vector<Case> read_cases() {
    std::vector<Case> cases;
    std::ifstream in(data_dir() / "cases.txt");
    std::string line;
    for (int n = 1; std::getline(in, line); ++n) {
        if (trim(line).empty() || trim(line)[0] == '#') continue;
        const auto f = split(line, " | ");
        if (f.size() < 2) ADD_FAILURE() << "cases.txt:" << n << ": needs at least two fields";
        if (f.size() < 2) continue;
        Case c;
        c.line = n;
        c.file = trim(f[0]);
        c.status = std::stoi(trim(f[1]));
        // "/PATH/" stands for the corpus folder, as messages about assets give absolute paths.
        c.message = f.size() > 2 ? trim(f[2]) : "";
        if (const size_t p = c.message.find("/PATH/"); p != std::string::npos)
            c.message.replace(p, 6, data_dir().string() + "/");
        if (f.size() > 3) {
            std::istringstream ss(f[3]);
            for (std::string a; ss >> a;) c.extra_args.push_back(a);
        }
        cases.push_back(c);
    }
    return cases;
}

/// Renders `scene` (relative to the corpus folder, which is the working directory) to `out`.
test::ProcessResult render(const std::string &scene, const fs::path &out,
                           const std::vector<std::string> &extra = {},
                           const std::string &spp = "2", const std::string &size = "8x8") {
    std::vector<std::string> args{"render", scene, "-q", "--size", size, "--spp", spp, "--threads",
                                  "2", "-o", out.string()};
    args.insert(args.end(), extra.begin(), extra.end());
    return test::run_process(binary(), args, std::chrono::seconds(60), data_dir());
}

} // namespace

TEST(BadInput, EveryCaseFailsClearlyOrWarnsAndRenders) {
    const std::vector<Case> cases = read_cases();
    ASSERT_GE(cases.size(), 40u);
    const fs::path dir = test::temp_dir("bad_input");
    for (const Case &c : cases) {
        SCOPED_TRACE("cases.txt:" + std::to_string(c.line) + ": " + c.file);
        ASSERT_TRUE(fs::exists(data_dir() / c.file));
        const fs::path out = dir / (fs::path(c.file).stem().string() + ".exr");
        fs::remove(out);
        const test::ProcessResult r = render(c.file, out, c.extra_args);

        // --- No crash, no hang, the expected status and message -----------------------------
        EXPECT_FALSE(r.timed_out) << r.output;
        EXPECT_EQ(r.signal, 0) << r.output;
        EXPECT_EQ(r.status, c.status) << r.output;
        EXPECT_NE(r.output.find(c.message), std::string::npos)
            << "expected: " << c.message << "\ngot: " << r.output;
        EXPECT_EQ(r.output.find("terminate called"), std::string::npos) << r.output;

        // --- No output on error; a valid image on a warning ----------------------------------
        if (c.status != 0) {
            EXPECT_FALSE(fs::exists(out)) << r.output;
            EXPECT_NE(r.output.find("error: "), std::string::npos) << r.output;
        } else if (fs::exists(out)) {
            const Image img = read_image(out.string());
            EXPECT_EQ(img.width(), 8);
            EXPECT_EQ(img.height(), 8);
            EXPECT_EQ(img.count_nonfinite(), 0u);
            EXPECT_FALSE(img.mean().has_negative());
            if (!c.message.empty()) {
                EXPECT_NE(r.output.find("warning: "), std::string::npos);
            }
        } else {
            ADD_FAILURE() << "no image written: " << r.output;
        }
    }
    // Nothing else (temporaries of an interrupted write) may be left in the output folder.
    for (const auto &e : fs::directory_iterator(dir))
        EXPECT_EQ(e.path().extension(), ".exr") << e.path();
}

TEST(BadInput, DegenerateTrianglesRenderLikeTheCleanMesh) {
    // The same quad with and without three zero-area triangles: identical sample paths (same
    // seed), so the images agree up to intersection round-off.
    const fs::path dir = test::temp_dir("bad_input_degenerate");
    const auto a = render("degenerate_triangles.xml", dir / "a.exr", {}, "16", "16x16");
    const auto b = render("degenerate_reference.xml", dir / "b.exr", {}, "16", "16x16");
    ASSERT_EQ(a.status, 0) << a.output;
    ASSERT_EQ(b.status, 0) << b.output;
    const Image x = read_image((dir / "a.exr").string()), y = read_image((dir / "b.exr").string());
    ASSERT_EQ(x.size(), y.size());
    EXPECT_GT(y.mean().average(), 0);
    double max_diff = 0;
    for (size_t i = 0; i < x.size(); ++i)
        max_diff = std::max(max_diff, double(std::abs(x.data()[i] - y.data()[i])));
    EXPECT_LT(max_diff, 1e-3) << "the degenerate triangles change the image";
}

TEST(BadInput, NonUtf8FileNamesWork) {
    // Latin-1 bytes in the scene's name, in a mesh name the scene refers to, and in the output
    // name: POSIX names are bytes, and they must pass through unchanged.
    const fs::path dir = test::temp_dir("bad_input_latin1");
    const std::string latin1_scene = "sc\xe8ne.xml", latin1_out = "r\xe9sultat.exr";
    fs::copy_file(data_dir() / "non_utf8_contents.xml", dir / latin1_scene);
    fs::copy_file(data_dir() / "degenerate_reference.obj", dir / "caf\xe9.obj");
    const auto r = test::run_process(
        binary(), {"render", latin1_scene, "-q", "--size", "8x8", "--spp", "2", "-o", latin1_out},
        std::chrono::seconds(60), dir);
    ASSERT_EQ(r.status, 0) << r.output;
    const Image img = read_image((dir / latin1_out).string());
    EXPECT_EQ(img.width(), 8);
    EXPECT_EQ(img.count_nonfinite(), 0u);
}

TEST(BadInput, FailedRenderKeepsAnExistingOutput) {
    // An existing output file is replaced only by a complete new image, never by an error.
    const fs::path dir = test::temp_dir("bad_input_keep");
    const fs::path out = dir / "keep.exr";
    { std::ofstream(out) << "previous contents"; }
    const auto r = render("truncated.xml", out);
    EXPECT_EQ(r.status, 1) << r.output;
    std::ifstream in(out);
    std::string s;
    std::getline(in, s);
    EXPECT_EQ(s, "previous contents");
}
