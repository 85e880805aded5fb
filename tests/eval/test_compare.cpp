// `speculum compare` engine and report: configuration parsing, the SVG plot, and a tiny real run
// (16x16 scene, two integrators, 0.2 s each) whose JSON/CSV numbers must equal the metrics
// recomputed from the images it wrote, and whose page must reference only files that exist.
// The browser test opens the page in headless Chromium (skipped when it is not installed).

#include "speculum/core/error.h"
#include "speculum/eval/compare.h"
#include "speculum/eval/report_html.h"
#include "speculum/image/colormap.h"
#include "speculum/image/metrics.h"
#include "speculum/integrator/integrator.h"
#include "speculum/scene/scene.h"
#include "support/paths.h"
#include "support/process.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <fstream>
#include <map>
#include <regex>
#include <set>
#include <sstream>

namespace fs = std::filesystem;
using namespace speculum;

namespace {

const char *k_scene_xml = R"(<scene version="0.6.0">
  <sensor type="perspective"><float name="fov" value="60"/>
    <transform name="toWorld"><lookat origin="0, 0, -3" target="0, 0, 0" up="0, 1, 0"/></transform>
    <sampler type="independent"><integer name="sampleCount" value="4"/></sampler>
    <film type="hdrfilm"><integer name="width" value="16"/><integer name="height" value="16"/></film>
  </sensor>
  <shape type="sphere"><bsdf type="diffuse"/></shape>
  <shape type="rectangle">
    <transform name="toWorld"><rotate x="1" angle="90"/><translate y="3"/></transform>
    <emitter type="area"><rgb name="radiance" value="4, 4, 4"/></emitter></shape>
</scene>)";

std::string read_text(const fs::path &p) {
    std::ifstream f(p);
    std::stringstream s;
    s << f.rdbuf();
    return s.str();
}

/// The number after `"key": ` at or after position `from` in a JSON text (null -> NaN).
double json_number_after(const std::string &js, size_t from, const std::string &key) {
    const std::string k = "\"" + key + "\": ";
    const size_t p = js.find(k, from);
    if (p == std::string::npos) {
        ADD_FAILURE() << "no " << key << " after offset " << from;
        return std::nan("");
    }
    const std::string rest = js.substr(p + k.size(), 40);
    if (rest.rfind("null", 0) == 0) return std::nan("");
    return std::strtod(rest.c_str(), nullptr);
}

struct TinyReport {
    fs::path dir, reference;
    CompareReport report;
};

/// Renders a reference (path, 256 spp) and runs the comparison once for the whole file.
const TinyReport &tiny_report() {
    static const TinyReport r = [] {
        TinyReport t;
        const fs::path base = test::temp_dir("eval_tiny");
        const fs::path scene = base / "scene.xml";
        std::ofstream(scene) << k_scene_xml;
        LoadOptions lo;
        lo.integrator_type = "path";
        auto s = load_scene(scene, lo);
        RenderOptions ro;
        ro.spp = 256;
        ro.seed = 99;
        ro.progress = false;
        t.reference = base / "ref.exr";
        write_image(s->integrator()->render(*s, ro).image, t.reference.string());

        CompareOptions o;
        o.scene = scene.string();
        o.reference = t.reference.string();
        o.configs = parse_integrator_configs("path;ptracer");
        o.time = 0.2;
        o.snapshots = 2;
        o.repeat = 1;
        o.threads = 2;
        o.quiet = true;
        t.dir = base / "report";
        o.output_dir = t.dir.string();
        t.report = run_compare(o);
        return t;
    }();
    return r;
}

std::optional<fs::path> find_chromium() {
    for (const char *name : {"chromium", "chromium-browser"}) {
        const char *path = std::getenv("PATH");
        std::stringstream dirs(path ? path : "/usr/bin");
        std::string d;
        while (std::getline(dirs, d, ':'))
            if (!d.empty() && fs::exists(fs::path(d) / name)) return fs::path(d) / name;
    }
    return std::nullopt;
}

/// Opens `page` in headless Chromium and returns the DOM after load (and the virtual-time
/// budget that lets the page's load handler run).
test::ProcessResult dump_dom(const fs::path &chromium, const fs::path &page,
                             const std::string &profile_name) {
    const fs::path profile = test::temp_dir(profile_name);
    return test::run_process(
        chromium,
        {"--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
         "--disable-background-networking", "--disable-component-update", "--disable-sync",
         "--disable-dev-shm-usage", "--user-data-dir=" + profile.string(),
         "--virtual-time-budget=5000", "--dump-dom", "file://" + fs::absolute(page).string()},
        std::chrono::seconds(90));
}

size_t count_of(const std::string &s, const std::string &what) {
    size_t n = 0;
    for (size_t p = s.find(what); p != std::string::npos; p = s.find(what, p + 1)) ++n;
    return n;
}

} // namespace

TEST(CompareConfigs, Parse) {
    const auto c = parse_integrator_configs(" path ;bdpt maxDepth=5 rrDepth=3, bdpt maxDepth=5");
    ASSERT_EQ(c.size(), 3u);
    EXPECT_EQ(c[0].name, "path");
    EXPECT_TRUE(c[0].params.empty());
    EXPECT_EQ(c[1].name, "bdpt");
    ASSERT_EQ(c[1].params.size(), 2u);
    EXPECT_EQ(c[1].params[0], (std::pair<std::string, std::string>{"maxDepth", "5"}));
    EXPECT_EQ(c[1].params[1], (std::pair<std::string, std::string>{"rrDepth", "3"}));
    EXPECT_EQ(c[1].label(), "bdpt maxDepth=5 rrDepth=3");
    EXPECT_EQ(c[0].slug, "path");
    EXPECT_EQ(c[1].slug, "bdpt_maxdepth_5_rrdepth_3");
    EXPECT_EQ(c[2].slug, "bdpt_maxdepth_5");
    const auto d = parse_integrator_configs("bdpt maxDepth=5;bdpt   maxDepth=5");
    EXPECT_NE(d[0].slug, d[1].slug); // file names never collide

    EXPECT_THROW(parse_integrator_configs("path;;bdpt"), SceneError);
    EXPECT_THROW(parse_integrator_configs("bdpt maxDepth"), SceneError);
    EXPECT_THROW(parse_integrator_configs("bdpt =5"), SceneError);
    EXPECT_THROW(parse_integrator_configs(""), SceneError);
}

TEST(CompareOptionsCheck, BadOptionsAreErrors) {
    CompareOptions o;
    o.scene = "none.xml";
    o.reference = "none.exr";
    o.configs = parse_integrator_configs("path");
    o.output_dir = test::temp_dir("eval_bad").string();
    o.time = 0;
    EXPECT_THROW(run_compare(o), SceneError);
    o.time = 1;
    o.snapshots = 0;
    EXPECT_THROW(run_compare(o), SceneError);
    o.snapshots = 1;
    o.repeat = 0;
    EXPECT_THROW(run_compare(o), SceneError);
    o.repeat = 1;
    EXPECT_THROW(run_compare(o), SceneError); // the reference does not exist
}

TEST(ReportHtml, LogLogPlotAndEscaping) {
    EXPECT_EQ(html_escape("a<b & \"c\" 'd'>"), "a&lt;b &amp; &quot;c&quot; &#39;d&#39;&gt;");
    const std::string svg = svg_loglog_plot(
        "t<1>", "x", "y",
        {{"one", {{0.1, 1.0}, {1.0, 0.1}, {-1.0, 0.5}, {2.0, 0.0}, {3.0, std::nan("")}}},
         {"two", {{0.5, 0.5}}}});
    EXPECT_EQ(svg.rfind("<svg class=\"plot\"", 0), 0u);
    EXPECT_EQ(count_of(svg, "<polyline"), 2u);
    // Points with x <= 0, y <= 0 or NaN are left out: 2 + 1 circles.
    EXPECT_EQ(count_of(svg, "<circle"), 3u);
    EXPECT_NE(svg.find("t&lt;1&gt;"), std::string::npos);
    // Decade labels 1e-1 and 1e0 on both axes.
    EXPECT_GE(count_of(svg, ">1e-1<"), 2u);
    EXPECT_GE(count_of(svg, ">1e0<"), 2u);
    // Log axes: x = 0.1 is at the left edge (70), x = 1 at the right edge (70 + 360).
    EXPECT_NE(svg.find("<circle cx=\"70.0\""), std::string::npos);
    EXPECT_NE(svg.find("<circle cx=\"430.0\""), std::string::npos);
}

TEST(CompareReport, JsonAndCsvMatchMetricsOfWrittenImages) {
    const TinyReport &t = tiny_report();
    const Image ref = read_image(t.reference.string());
    ASSERT_EQ(t.report.scenes.size(), 1u);
    const SceneResult &sr = t.report.scenes[0];
    ASSERT_EQ(sr.results.size(), 2u);
    EXPECT_EQ(sr.width, 16);
    EXPECT_EQ(sr.height, 16);
    EXPECT_TRUE(sr.complete);
    EXPECT_FALSE(t.report.interrupted);
    EXPECT_EQ(sr.folder, ""); // one scene: its files at the top of the report folder
    const std::string js = read_text(t.dir / "results.json");
    const std::string csv = read_text(t.dir / "results.csv");
    ASSERT_FALSE(js.empty());
    ASSERT_FALSE(csv.empty());
    for (const std::string slug : {"path", "ptracer"}) {
        SCOPED_TRACE(slug);
        const Image img = read_image((t.dir / (slug + ".exr")).string());
        const size_t at = js.find("\"slug\": \"" + slug + "\"");
        ASSERT_NE(at, std::string::npos);
        const size_t fin = js.find("\"final\": ", at);
        ASSERT_NE(fin, std::string::npos);
        // The final run of repetition 0 is the written image: its numbers, recomputed.
        EXPECT_DOUBLE_EQ(json_number_after(js, fin, "rel_mse"), relative_mse(img, ref));
        EXPECT_DOUBLE_EQ(json_number_after(js, fin, "rel_mse_trimmed"),
                         relative_mse_trimmed(img, ref));
        EXPECT_DOUBLE_EQ(json_number_after(js, fin, "mse"), mse(img, ref));
        EXPECT_DOUBLE_EQ(json_number_after(js, fin, "mae"), mae(img, ref));
        EXPECT_DOUBLE_EQ(json_number_after(js, fin, "mean_ratio"), mean_luminance_ratio(img, ref));
        EXPECT_EQ(json_number_after(js, fin, "nonfinite"), double(count_nonfinite(img)));
        EXPECT_DOUBLE_EQ(json_number_after(js, fin, "budget_s"), 0.2);
        const double samples = json_number_after(js, fin, "samples");
        EXPECT_GT(samples, 0);
        EXPECT_DOUBLE_EQ(json_number_after(js, fin, "spp"), samples / 256.0);
        // A converging estimate of the same scene.
        EXPECT_GT(mean_luminance_ratio(img, ref), 0.8);
        EXPECT_LT(mean_luminance_ratio(img, ref), 1.25);

        // The CSV row of the same run (repetition 0, budget 0.2) carries the same numbers.
        std::stringstream lines(csv);
        std::string line;
        bool found = false;
        while (std::getline(lines, line)) {
            // The first field is the scene's label (its folder: eval_tiny).
            if (line.rfind("eval_tiny," + slug + ",", 0) != 0) continue;
            std::vector<std::string> f;
            std::string cell;
            // Fields are unquoted except the integrator description, which holds commas.
            const size_t q0 = line.find('"'), q1 = line.find('"', q0 + 1);
            const std::string tail = line.substr(q1 + 2);
            std::stringstream cells(tail);
            while (std::getline(cells, cell, ',')) f.push_back(cell);
            ASSERT_EQ(f.size(), 14u) << line;
            if (std::stod(f[1]) != 0.2) continue;
            found = true;
            EXPECT_DOUBLE_EQ(std::stod(f[9]), relative_mse(img, ref));
            EXPECT_DOUBLE_EQ(std::stod(f[10]), relative_mse_trimmed(img, ref));
            EXPECT_DOUBLE_EQ(std::stod(f[12]), mae(img, ref));
            EXPECT_DOUBLE_EQ(std::stod(f[13]), mean_luminance_ratio(img, ref));
            EXPECT_EQ(std::stod(f[5]), samples);
        }
        EXPECT_TRUE(found) << csv;

        // The error map is the false-colour map of the recomputed per-pixel error.
        const Image map = read_image((t.dir / (slug + "_error.png")).string(), false);
        const Image want = false_colour_log_error(relative_error_image(img, ref));
        ASSERT_EQ(map.width(), 16);
        double worst = 0;
        for (int y = 0; y < 16; ++y)
            for (int x = 0; x < 16; ++x)
                for (int c = 0; c < 3; ++c)
                    worst = std::max(worst, double(std::abs(map.at(x, y, c) - want.at(x, y, c))));
        EXPECT_LE(worst, 1.0 / 255.0 + 1e-6);
    }
    // Two snapshots per configuration: budgets T/2 and T, each a separate render.
    for (const ConfigResult &c : sr.results) {
        ASSERT_EQ(c.runs.size(), 2u);
        EXPECT_EQ(c.image_run, 1);
        EXPECT_DOUBLE_EQ(c.runs[0].budget, 0.1);
        EXPECT_DOUBLE_EQ(c.runs[1].budget, 0.2);
        EXPECT_NE(c.runs[0].seed, c.runs[1].seed);
        EXPECT_LT(c.runs[0].samples, c.runs[1].samples);
    }
}

TEST(CompareReport, EveryReferencedFileExists) {
    const TinyReport &t = tiny_report();
    const std::string html = read_text(t.dir / "index.html");
    const std::regex ref_re("(src|href)=\"([^\"]+)\"");
    size_t images = 0, links = 0;
    for (auto it = std::sregex_iterator(html.begin(), html.end(), ref_re);
         it != std::sregex_iterator(); ++it) {
        const std::string target = (*it)[2];
        EXPECT_TRUE(fs::is_regular_file(t.dir / target)) << target;
        ((*it)[1] == "src" ? images : links)++;
    }
    // reference + its crop, and per configuration: image, error map, crop.
    EXPECT_EQ(images, 2u + 3u * 2u);
    EXPECT_EQ(count_of(html, "<img "), images);
    EXPECT_GE(links, 2u); // results.json, results.csv (and the EXRs)
    EXPECT_EQ(count_of(html, "<svg class=\"plot\""), 2u);
    EXPECT_NE(html.find("id=\"report-status\""), std::string::npos);
    // The table of final numbers: every row has as many cells as the header.
    const size_t t0 = html.find("<table>"), t1 = html.find("</table>");
    ASSERT_NE(t0, std::string::npos);
    const std::string table = html.substr(t0, t1 - t0);
    std::stringstream rows(table);
    std::string row;
    const size_t columns = count_of(table.substr(0, table.find("</tr>")), "<th>");
    EXPECT_EQ(columns, 10u);
    size_t data_rows = 0;
    for (size_t p = table.find("<tr><td>"); p != std::string::npos;
         p = table.find("<tr><td>", p + 1)) {
        const std::string r = table.substr(p, table.find("</tr>", p) - p);
        EXPECT_EQ(count_of(r, "<td"), columns) << r;
        ++data_rows;
    }
    EXPECT_EQ(data_rows, 2u);
}

TEST(CompareReport, OpensInHeadlessChromium) {
    const auto chromium = find_chromium();
    if (!chromium) GTEST_SKIP() << "chromium is not installed (scripts/install-deps.sh)";
    const TinyReport &t = tiny_report();
    const size_t images = count_of(read_text(t.dir / "index.html"), "<img ");

    const test::ProcessResult r = dump_dom(*chromium, t.dir / "index.html", "eval_chromium");
    ASSERT_FALSE(r.timed_out) << r.output.substr(0, 2000);
    ASSERT_EQ(r.status, 0) << r.output.substr(0, 2000);
    const std::string want = fmt::format("report-ok images={0}/{0} plots=2/2", images);
    EXPECT_NE(r.output.find("data-status=\"ok\""), std::string::npos) << r.output.substr(0, 4000);
    EXPECT_NE(r.output.find(want), std::string::npos) << r.output.substr(0, 4000);

    // The check can fail: a copy of the report with one image missing is reported as such.
    const fs::path broken = test::temp_dir("eval_broken");
    for (const auto &e : fs::directory_iterator(t.dir))
        if (e.path().filename() != "crop_path.png")
            fs::copy(e.path(), broken / e.path().filename());
    const test::ProcessResult b = dump_dom(*chromium, broken / "index.html", "eval_chromium_b");
    ASSERT_FALSE(b.timed_out);
    EXPECT_NE(b.output.find("data-status=\"fail\""), std::string::npos) << b.output.substr(0, 4000);
    EXPECT_NE(b.output.find("missing=crop_path.png"), std::string::npos);
}

TEST(CompareReport, MakesTheReferenceWhenAsked) {
    const fs::path base = test::temp_dir("eval_makeref");
    std::ofstream(base / "scene.xml") << k_scene_xml;
    CompareOptions o;
    o.scene = (base / "scene.xml").string();
    o.reference = (base / "made" / "ref.exr").string(); // parent folder created by write_image
    o.make_reference = parse_integrator_configs("path maxDepth=4")[0];
    o.reference_spp = 16;
    o.configs = parse_integrator_configs("path maxDepth=4");
    o.time = 0.05;
    o.snapshots = 1;
    o.threads = 1;
    o.quiet = true;
    o.output_dir = (base / "report").string();
    const CompareReport r = run_compare(o);
    const Image ref = read_image(o.reference);
    EXPECT_EQ(ref.width(), 16);
    EXPECT_NE(r.scenes[0].reference_made_by.find("16.0 spp"), std::string::npos)
        << r.scenes[0].reference_made_by;
    EXPECT_NE(read_text(base / "report" / "results.json").find("\"reference_made_by\": \"path"),
              std::string::npos);
    EXPECT_NE(read_text(base / "report" / "index.html").find("reference was rendered"),
              std::string::npos);
    // The numbers are against the reference it made.
    const Image img = read_image((base / "report" / "path_maxdepth_4.exr").string());
    EXPECT_DOUBLE_EQ(r.scenes[0].results[0].runs[0].rel_mse, relative_mse(img, ref));

    o.make_reference = parse_integrator_configs("nosuchintegrator")[0];
    EXPECT_THROW(run_compare(o), SceneError);
}

TEST(CompareReport, EqualSampleBudgets) {
    const TinyReport &t = tiny_report(); // for its scene and reference
    CompareOptions o;
    o.scene = (t.dir.parent_path() / "scene.xml").string();
    o.reference = t.reference.string();
    o.configs = parse_integrator_configs("path");
    o.time = 0;
    o.spp = 8;
    o.snapshots = 2;
    o.repeat = 2;
    o.threads = 1;
    o.quiet = true;
    o.output_dir = test::temp_dir("eval_spp").string();
    const CompareReport r = run_compare(o);
    const auto &runs = r.scenes[0].results[0].runs;
    ASSERT_EQ(runs.size(), 4u); // 2 repetitions x 2 snapshots
    for (int rep = 0; rep < 2; ++rep) {
        EXPECT_EQ(runs[2 * rep].budget_spp, 4u);
        EXPECT_EQ(runs[2 * rep].samples, 4u * 256u);
        EXPECT_EQ(runs[2 * rep + 1].budget_spp, 8u);
        EXPECT_EQ(runs[2 * rep + 1].samples, 8u * 256u);
    }
    EXPECT_NE(runs[1].seed, runs[3].seed); // repetitions are independent
    EXPECT_NE(runs[1].rel_mse, runs[3].rel_mse);
    // The per-snapshot mean is the mean over the repetitions.
    EXPECT_DOUBLE_EQ(r.scenes[0].results[0].mean_per_snapshot[1].rel_mse,
                     0.5 * (runs[1].rel_mse + runs[3].rel_mse));
    o.spp = 0;
    EXPECT_THROW(run_compare(o), SceneError); // neither time nor samples
}

// --- Integrator statistics --------------------------------------------------------------------

namespace {

/// Renders with the wrapped integrator and reports statistics that the test can predict:
/// "fake.seed" (the run's seed), "fake.spp" (its samples per pixel) and, in the runs of
/// repetition 0 only (seed below 1000003), "fake.first_repetition" = 1.
class StatsIntegrator final : public Integrator {
public:
    explicit StatsIntegrator(IntegratorPtr inner) : m_inner(std::move(inner)) {}
    RenderResult render(const Scene &scene, const RenderOptions &opts) override {
        RenderResult r = m_inner->render(scene, opts);
        const double px = double(r.image.width()) * r.image.height();
        r.stats.emplace_back("fake.seed", double(opts.seed));
        r.stats.emplace_back("fake.spp", double(r.samples) / px);
        if (opts.seed < 1000003u) r.stats.emplace_back("fake.first_repetition", 1.0);
        return r;
    }
    std::string to_string() const override { return "stats(" + m_inner->to_string() + ")"; }

private:
    IntegratorPtr m_inner;
};

} // namespace

TEST(CompareStats, MeanOverTheRunsThatReportEach) {
    const StatList m = mean_stats({{{"a", 1}, {"b", 10}}, {{"b", 20}, {"c", 5}}, {{"a", 4}}});
    ASSERT_EQ(m.size(), 3u);
    EXPECT_EQ(m[0].first, "a");
    EXPECT_DOUBLE_EQ(m[0].second, 2.5);
    EXPECT_EQ(m[1].first, "b");
    EXPECT_DOUBLE_EQ(m[1].second, 15);
    EXPECT_EQ(m[2].first, "c");
    EXPECT_DOUBLE_EQ(m[2].second, 5);
    EXPECT_TRUE(mean_stats({{}, {}}).empty());
}

TEST(CompareStats, ReportTableOnlyWithStatistics) {
    CompareReport rep;
    rep.snapshots = 1;
    rep.scenes.resize(1);
    rep.scenes[0].scene = "s.xml";
    rep.scenes[0].width = rep.scenes[0].height = 4;
    for (const char *name : {"mlt", "path"}) {
        ConfigResult c;
        c.config = parse_integrator_configs(name)[0];
        RunMetrics m;
        if (std::string(name) == "mlt")
            m.stats = {{"mlt.bidirectional.acceptance", 0.25}, {"mlt.luminance", 1.5}};
        c.runs.push_back(m);
        c.mean_per_snapshot.push_back(m);
        rep.scenes[0].results.push_back(c);
    }
    const std::string html = report_html(rep);
    const size_t t0 = html.find("<table class=\"stats\">");
    ASSERT_NE(t0, std::string::npos) << html;
    const std::string table = html.substr(t0, html.find("</table>", t0) - t0);
    EXPECT_NE(table.find("<th>mlt</th><th>path</th>"), std::string::npos) << table;
    EXPECT_NE(table.find("<tr><td><code>mlt.bidirectional.acceptance</code></td><td "
                         "class=\"n\">0.25</td><td class=\"n\">&ndash;</td></tr>"),
              std::string::npos)
        << table;
    EXPECT_NE(table.find("<code>mlt.luminance</code></td><td class=\"n\">1.5</td>"),
              std::string::npos)
        << table;
    EXPECT_EQ(count_of(table, "<tr>"), 3u); // header and two statistics

    for (ConfigResult &c : rep.scenes[0].results) c.runs[0].stats = c.mean_per_snapshot[0].stats = {};
    EXPECT_EQ(report_html(rep).find("class=\"stats\""), std::string::npos);
    EXPECT_EQ(report_html(rep).find("Integrator statistics"), std::string::npos);
}

TEST(CompareStats, IntegratorWithoutStatisticsHasNoTable) {
    const TinyReport &t = tiny_report(); // path and ptracer report no statistics
    EXPECT_EQ(read_text(t.dir / "index.html").find("Integrator statistics"), std::string::npos);
    EXPECT_EQ(read_text(t.dir / "results.csv").find("stat:"), std::string::npos);
    EXPECT_NE(read_text(t.dir / "results.json").find("\"stats\": {}"), std::string::npos);
}

TEST(CompareStats, CollectedPerRunAndAveragedOverRepetitions) {
    const TinyReport &t = tiny_report(); // for its scene and reference
    CompareOptions o;
    o.scene = (t.dir.parent_path() / "scene.xml").string();
    o.reference = t.reference.string();
    o.configs = parse_integrator_configs("path");
    o.time = 0;
    o.spp = 4;
    o.snapshots = 2;
    o.repeat = 3;
    o.threads = 1;
    o.seed = 5;
    o.quiet = true;
    o.output_dir = test::temp_dir("eval_stats").string();
    o.wrap_integrator = [](IntegratorPtr i) { return std::make_shared<StatsIntegrator>(i); };
    const CompareReport r = run_compare(o);
    const ConfigResult &c = r.scenes[0].results[0];
    EXPECT_EQ(c.integrator.rfind("stats(", 0), 0u) << c.integrator; // the wrapper rendered
    ASSERT_EQ(c.runs.size(), 6u);
    for (const RunMetrics &m : c.runs) {
        ASSERT_GE(m.stats.size(), 2u);
        EXPECT_EQ(m.stats[0].second, double(m.seed));
        EXPECT_EQ(m.stats[1].second, m.spp);
        EXPECT_EQ(m.stats.size(), m.repetition == 0 ? 3u : 2u);
    }
    for (int k = 0; k < 2; ++k) {
        const StatList &mean = c.mean_per_snapshot[size_t(k)].stats;
        ASSERT_EQ(mean.size(), 3u);
        double seeds = 0;
        for (int rep = 0; rep < 3; ++rep) seeds += double(c.runs[size_t(rep * 2 + k)].seed);
        EXPECT_DOUBLE_EQ(mean[0].second, seeds / 3);
        EXPECT_DOUBLE_EQ(mean[1].second, k == 0 ? 2.0 : 4.0);
        EXPECT_EQ(mean[2].first, "fake.first_repetition");
        EXPECT_DOUBLE_EQ(mean[2].second, 1.0); // averaged over the one run that has it
    }

    // JSON: per run and in the means; CSV: one column per statistic, empty where missing.
    const fs::path dir(o.output_dir);
    const std::string js = read_text(dir / "results.json");
    EXPECT_NE(js.find(fmt::format("\"stats\": {{\"fake.seed\": {}, \"fake.spp\": 4, "
                                  "\"fake.first_repetition\": 1}}",
                                  c.runs[1].seed)),
              std::string::npos)
        << js;
    EXPECT_NE(js.find(fmt::format("\"stats\": {{\"fake.seed\": {}, \"fake.spp\": 4}}",
                                  c.runs[5].seed)),
              std::string::npos)
        << js;
    const std::string csv = read_text(dir / "results.csv");
    const std::string header = csv.substr(0, csv.find('\n'));
    EXPECT_NE(header.find(",mean_ratio,stat:fake.seed,stat:fake.spp,stat:fake.first_repetition"),
              std::string::npos)
        << header;
    size_t rows_without_first = 0;
    std::stringstream lines(csv);
    std::string line;
    while (std::getline(lines, line))
        if (line.size() > 1 && line.back() == ',') ++rows_without_first;
    EXPECT_EQ(rows_without_first, 4u) << csv; // repetitions 1 and 2, two snapshots each
    const std::string html = read_text(dir / "index.html");
    EXPECT_NE(html.find("<code>fake.spp</code></td><td class=\"n\">4</td>"), std::string::npos);
}

// --- Several scenes, unknown integrators, interruption ------------------------------------------

namespace {

/// Two scene folders "a" and "b" (b's light is twice as bright) with 16 spp references, and a
/// scene list naming them (b with maxDepth=2 for every configuration).
struct TwoScenes {
    fs::path base, list;
};

const TwoScenes &two_scenes() {
    static const TwoScenes t = [] {
        TwoScenes s;
        s.base = test::temp_dir("eval_two");
        for (const char *name : {"a", "b"}) {
            fs::create_directories(s.base / name);
            std::string xml = k_scene_xml;
            if (std::string(name) == "b") xml.replace(xml.find("4, 4, 4"), 7, "8, 8, 8");
            std::ofstream(s.base / name / "scene.xml") << xml;
            LoadOptions lo;
            lo.integrator_type = "path";
            auto sc = load_scene(s.base / name / "scene.xml", lo);
            RenderOptions ro;
            ro.spp = 16;
            ro.progress = false;
            write_image(sc->integrator()->render(*sc, ro).image,
                        (s.base / (std::string(name) + "_ref.exr")).string());
        }
        s.list = s.base / "scenes.txt";
        std::ofstream(s.list) << "# two scenes\n\na/scene.xml a_ref.exr\n"
                                 "b/scene.xml  b_ref.exr   maxDepth=2  # b: direct light only\n";
        return s;
    }();
    return t;
}

CompareOptions two_scene_options(const std::string &out) {
    CompareOptions o;
    o.scenes = read_scene_list(two_scenes().list.string());
    o.configs = parse_integrator_configs("path;ptracer maxDepth=3");
    o.time = 0;
    o.spp = 2;
    o.snapshots = 2;
    o.threads = 1;
    o.quiet = true;
    o.output_dir = test::temp_dir(out).string();
    return o;
}

/// Wraps an integrator and cancels on its `n`-th render: sets the flag and reports the render
/// as cancelled, as a render stopped by Ctrl-C does.
class CancellingIntegrator final : public Integrator {
public:
    CancellingIntegrator(IntegratorPtr inner, std::atomic<bool> *flag, int *calls, int n)
        : m_inner(std::move(inner)), m_flag(flag), m_calls(calls), m_n(n) {}
    RenderResult render(const Scene &scene, const RenderOptions &opts) override {
        const bool cancel = ++*m_calls == m_n;
        if (cancel) m_flag->store(true);
        RenderResult r = m_inner->render(scene, opts);
        if (cancel) r.cancelled = true;
        return r;
    }
    std::string to_string() const override { return m_inner->to_string(); }

private:
    IntegratorPtr m_inner;
    std::atomic<bool> *m_flag;
    int *m_calls;
    int m_n;
};

/// Every src= and href= of the page that is not an anchor names a file of the report folder.
void expect_references_exist(const fs::path &dir, const std::string &html) {
    const std::regex ref_re("(src|href)=\"([^\"#][^\"]*)\"");
    for (auto it = std::sregex_iterator(html.begin(), html.end(), ref_re);
         it != std::sregex_iterator(); ++it)
        EXPECT_TRUE(fs::is_regular_file(dir / (*it)[2].str())) << (*it)[2];
}

} // namespace

TEST(CompareScenes, ReadSceneList) {
    const TwoScenes &t = two_scenes();
    const auto s = read_scene_list(t.list.string());
    ASSERT_EQ(s.size(), 2u);
    EXPECT_EQ(s[0].scene, (t.base / "a/scene.xml").string()); // relative to the list
    EXPECT_EQ(s[0].reference, (t.base / "a_ref.exr").string());
    EXPECT_TRUE(s[0].params.empty());
    EXPECT_EQ(s[1].reference, (t.base / "b_ref.exr").string());
    ASSERT_EQ(s[1].params.size(), 1u);
    EXPECT_EQ(s[1].params[0], (std::pair<std::string, std::string>{"maxDepth", "2"}));

    const fs::path dir = test::temp_dir("eval_list_bad");
    auto error_of = [&](const std::string &text) {
        std::ofstream(dir / "l.txt") << text;
        try {
            read_scene_list((dir / "l.txt").string());
        } catch (const SceneError &e) {
            return std::string(e.what());
        }
        return std::string("no error");
    };
    EXPECT_NE(error_of("a.xml a.exr\nb.xml\n").find("l.txt:2:"), std::string::npos);
    EXPECT_NE(error_of("a.xml maxDepth=3\n").find("l.txt:1:"), std::string::npos);
    EXPECT_NE(error_of("\n\na.xml a.exr maxDepth\n").find("l.txt:3:"), std::string::npos);
    EXPECT_NE(error_of("# nothing\n").find("no scenes"), std::string::npos);
    EXPECT_THROW(read_scene_list((dir / "none.txt").string()), SceneError);
}

TEST(CompareScenes, OneReportWithASectionPerScene) {
    const CompareOptions o = two_scene_options("eval_two_report");
    const CompareReport r = run_compare(o);
    const fs::path dir(o.output_dir);
    ASSERT_EQ(r.scenes.size(), 2u);
    EXPECT_FALSE(r.interrupted);
    EXPECT_EQ(r.runs_done(), 8u);
    EXPECT_EQ(r.runs_planned(), 8u);
    const TwoScenes &t = two_scenes();
    for (int i = 0; i < 2; ++i) {
        const SceneResult &s = r.scenes[size_t(i)];
        const std::string name = i == 0 ? "a" : "b";
        SCOPED_TRACE(name);
        EXPECT_EQ(s.label, name);
        EXPECT_EQ(s.folder, name + "/");
        EXPECT_TRUE(s.complete);
        EXPECT_TRUE(s.error.empty());
        ASSERT_EQ(s.results.size(), 2u);
        // The scene's parameters are added; a configuration's own value wins.
        EXPECT_EQ(s.results[0].config.label(), i == 0 ? "path" : "path maxDepth=2");
        EXPECT_EQ(s.results[1].config.label(), "ptracer maxDepth=3");
        EXPECT_NE(s.results[0].integrator.find(i == 0 ? "maxDepth -1" : "maxDepth 2"),
                  std::string::npos)
            << s.results[0].integrator;
        // Each scene is measured against its own reference.
        const Image ref = read_image((t.base / (name + "_ref.exr")).string());
        const Image img = read_image((dir / name / "path.exr").string());
        EXPECT_DOUBLE_EQ(s.results[0].runs[1].rel_mse, relative_mse(img, ref));
        for (const char *f : {"reference.png", "crop_reference.png", "path.png", "path_error.png",
                              "crop_path.png", "ptracer_maxdepth_3.exr"})
            EXPECT_TRUE(fs::is_regular_file(dir / name / f)) << f;
    }

    const std::string html = read_text(dir / "index.html");
    expect_references_exist(dir, html);
    EXPECT_NE(html.find("<table class=\"index\">"), std::string::npos);
    EXPECT_NE(html.find("<a href=\"#scene-a\">a</a></td><td>complete</td>"), std::string::npos);
    EXPECT_NE(html.find("<a href=\"#scene-b\">b</a></td><td>complete</td>"), std::string::npos);
    EXPECT_NE(html.find("<section id=\"scene-a\">"), std::string::npos);
    EXPECT_NE(html.find("<section id=\"scene-b\">"), std::string::npos);
    EXPECT_LT(html.find("<table class=\"index\">"), html.find("<section id=\"scene-a\">"));
    EXPECT_EQ(count_of(html, "<svg class=\"plot\""), 4u);
    EXPECT_EQ(count_of(html, "<img "), 2u * (2u + 3u * 2u));
    EXPECT_EQ(html.find("Incomplete"), std::string::npos);

    const std::string js = read_text(dir / "results.json");
    EXPECT_NE(js.find("\"label\": \"a\", \"slug\": \"a\""), std::string::npos);
    EXPECT_NE(js.find("\"label\": \"b\", \"slug\": \"b\""), std::string::npos);
    EXPECT_NE(js.find("\"params\": {\"maxDepth\": \"2\"}"), std::string::npos);
    EXPECT_NE(js.find("\"image_exr\": \"b/path.exr\""), std::string::npos);
    EXPECT_NE(js.find("\"interrupted\": false, \"runs_done\": 8, \"runs_planned\": 8"),
              std::string::npos);
    const std::string csv = read_text(dir / "results.csv");
    EXPECT_EQ(count_of(csv, "\na,path,"), 2u);
    EXPECT_EQ(count_of(csv, "\nb,path maxDepth=2,"), 2u);
    EXPECT_EQ(count_of(csv, "\nb,ptracer maxDepth=3,"), 2u);
    EXPECT_EQ(count_of(csv, "\n"), 9u); // header and 8 runs
}

TEST(CompareScenes, AFailingSceneDoesNotStopTheOthers) {
    CompareOptions o = two_scene_options("eval_two_fail");
    o.scenes[0].reference = (two_scenes().base / "missing.exr").string();
    const CompareReport r = run_compare(o);
    EXPECT_FALSE(r.scenes[0].error.empty());
    EXPECT_NE(r.scenes[0].error.find("missing.exr"), std::string::npos) << r.scenes[0].error;
    EXPECT_TRUE(r.scenes[1].complete);
    const std::string html = read_text(fs::path(o.output_dir) / "index.html");
    EXPECT_NE(html.find("<td>failed: "), std::string::npos);
    expect_references_exist(o.output_dir, html);
    // With one scene the error is the comparison's.
    o.scenes.resize(1);
    EXPECT_THROW(run_compare(o), SceneError);
}

TEST(CompareScenes, UnknownIntegratorsFailOrAreSkipped) {
    CompareOptions o = two_scene_options("eval_unknown");
    o.scenes.resize(1);
    o.configs = parse_integrator_configs("path;nosuchintegrator maxDepth=3");
    try {
        run_compare(o);
        ADD_FAILURE() << "no error";
    } catch (const SceneError &e) {
        EXPECT_NE(std::string(e.what()).find("'nosuchintegrator' is not implemented"),
                  std::string::npos)
            << e.what();
        EXPECT_NE(std::string(e.what()).find("path"), std::string::npos) << e.what();
    }
    EXPECT_FALSE(fs::exists(fs::path(o.output_dir) / "index.html")); // nothing ran
    o.skip_unknown = true;
    const CompareReport r = run_compare(o);
    ASSERT_EQ(r.skipped.size(), 1u);
    EXPECT_NE(r.skipped[0].find("nosuchintegrator maxDepth=3"), std::string::npos);
    ASSERT_EQ(r.scenes[0].results.size(), 1u);
    EXPECT_EQ(r.scenes[0].results[0].config.name, "path");
    EXPECT_NE(read_text(fs::path(o.output_dir) / "index.html").find("Configurations left out"),
              std::string::npos);
    EXPECT_NE(read_text(fs::path(o.output_dir) / "results.json").find("\"skipped\": [\"nosuch"),
              std::string::npos);
    o.configs = parse_integrator_configs("nosuchintegrator");
    EXPECT_THROW(run_compare(o), SceneError); // nothing left to run
}

TEST(CompareInterrupted, ReportHoldsTheCompletedRuns) {
    CompareOptions o = two_scene_options("eval_cancel");
    o.repeat = 2; // per scene: 2 configurations x 2 repetitions x 2 snapshots
    std::atomic<bool> flag{false};
    int calls = 0;
    o.cancel = &flag;
    // The third render (path, repetition 1, first snapshot) is interrupted.
    o.wrap_integrator = [&](IntegratorPtr i) {
        return std::make_shared<CancellingIntegrator>(i, &flag, &calls, 3);
    };
    const CompareReport r = run_compare(o);
    EXPECT_EQ(calls, 3); // nothing ran after the interruption
    EXPECT_TRUE(r.interrupted);
    EXPECT_EQ(r.runs_done(), 2u);
    EXPECT_EQ(r.runs_planned(), 16u);
    const SceneResult &a = r.scenes[0];
    EXPECT_TRUE(a.started);
    EXPECT_FALSE(a.complete);
    ASSERT_EQ(a.results.size(), 1u); // ptracer never started
    const ConfigResult &c = a.results[0];
    ASSERT_EQ(c.runs.size(), 2u); // repetition 0; the interrupted render is not kept
    EXPECT_EQ(c.image_run, 1);
    ASSERT_EQ(c.mean_per_snapshot.size(), 2u);
    EXPECT_EQ(c.mean_per_snapshot[1].averaged, 1);
    EXPECT_DOUBLE_EQ(c.mean_per_snapshot[1].rel_mse, c.runs[1].rel_mse);
    EXPECT_FALSE(r.scenes[1].started);

    const fs::path dir(o.output_dir);
    const std::string html = read_text(dir / "index.html");
    expect_references_exist(dir, html);
    EXPECT_NE(html.find("id=\"report-incomplete\""), std::string::npos);
    EXPECT_NE(html.find("interrupted after 2 of 16 runs"), std::string::npos);
    EXPECT_NE(html.find("<td>incomplete: 2 of 8 runs</td>"), std::string::npos) << html;
    EXPECT_NE(html.find("<td>not run (interrupted before)</td>"), std::string::npos);
    EXPECT_NE(html.find("(incomplete: 2 of 4 runs"), std::string::npos);
    EXPECT_TRUE(fs::is_regular_file(dir / "a" / "path.exr"));
    EXPECT_FALSE(fs::exists(dir / "a" / "ptracer_maxdepth_3.exr"));
    const std::string js = read_text(dir / "results.json");
    EXPECT_NE(js.find("\"interrupted\": true, \"runs_done\": 2, \"runs_planned\": 16"),
              std::string::npos);
    EXPECT_NE(js.find("\"started\": false, \"complete\": false"), std::string::npos);
    EXPECT_EQ(count_of(read_text(dir / "results.csv"), "\n"), 3u);

    // Interrupted in the very first render: a report without any run, still a valid page.
    flag = false;
    calls = 0;
    o.wrap_integrator = [&](IntegratorPtr i) {
        return std::make_shared<CancellingIntegrator>(i, &flag, &calls, 1);
    };
    o.output_dir = test::temp_dir("eval_cancel_first").string();
    const CompareReport r0 = run_compare(o);
    EXPECT_TRUE(r0.interrupted);
    EXPECT_EQ(r0.runs_done(), 0u);
    ASSERT_EQ(r0.scenes[0].results.size(), 1u);
    EXPECT_EQ(r0.scenes[0].results[0].image_run, -1);
    const std::string html0 = read_text(fs::path(o.output_dir) / "index.html");
    expect_references_exist(o.output_dir, html0);
    EXPECT_EQ(count_of(html0, "<svg class=\"plot\""), 0u);
    EXPECT_NE(read_text(fs::path(o.output_dir) / "results.json").find("\"final\": null"),
              std::string::npos);
}

TEST(CompareScenes, MultiSceneReportOpensInHeadlessChromium) {
    const auto chromium = find_chromium();
    if (!chromium) GTEST_SKIP() << "chromium is not installed (scripts/install-deps.sh)";
    const CompareOptions o = two_scene_options("eval_two_chromium");
    run_compare(o);
    const fs::path page = fs::path(o.output_dir) / "index.html";
    const size_t images = count_of(read_text(page), "<img ");
    EXPECT_EQ(images, 16u);
    const test::ProcessResult r = dump_dom(*chromium, page, "eval_chromium_two");
    ASSERT_FALSE(r.timed_out) << r.output.substr(0, 2000);
    ASSERT_EQ(r.status, 0) << r.output.substr(0, 2000);
    EXPECT_NE(r.output.find(fmt::format("report-ok images={0}/{0} plots=4/4", images)),
              std::string::npos)
        << r.output.substr(0, 4000);
}

TEST(CompareScenes, AFailingConfigurationDoesNotStopTheOthers) {
    CompareOptions o = two_scene_options("eval_two_badcfg");
    o.configs = parse_integrator_configs("path;path maxDepth=oops");
    const CompareReport r = run_compare(o);
    for (const SceneResult &s : r.scenes) {
        ASSERT_EQ(s.results.size(), 2u);
        EXPECT_TRUE(s.results[0].error.empty());
        EXPECT_EQ(s.results[0].runs.size(), 2u);
        EXPECT_NE(s.results[1].error.find("maxDepth"), std::string::npos) << s.results[1].error;
        EXPECT_TRUE(s.results[1].runs.empty());
        EXPECT_FALSE(s.complete);
    }
    const fs::path dir(o.output_dir);
    const std::string html = read_text(dir / "index.html");
    expect_references_exist(dir, html);
    EXPECT_NE(html.find("<td>1 of 2 configurations failed</td>"), std::string::npos) << html;
    EXPECT_NE(html.find("path maxDepth=oops failed: "), std::string::npos);
    EXPECT_EQ(html.find("interrupted"), std::string::npos); // it was not
    EXPECT_NE(read_text(dir / "results.json").find("\"error\": \"" ), std::string::npos);
    o.scenes.resize(1);
    EXPECT_THROW(run_compare(o), SceneError); // one scene: the error is the comparison's
}

// --- The equal-time benchmark set ----------------------------------------------------------------

TEST(EqualTimeBench, ConfigListsEveryImplementedIntegrator) {
    // bench/equal_time/scenes.conf must compare every light-transport integrator of the build:
    // one "integrator NAME ..." line at least per implemented plugin.
    std::stringstream conf(read_text(test::source_dir() / "bench" / "equal_time" / "scenes.conf"));
    std::set<std::string> listed;
    std::string line;
    size_t scenes = 0;
    while (std::getline(conf, line)) {
        std::stringstream words(line.substr(0, line.find('#')));
        std::string key, spec, rest;
        words >> key;
        if (key == "scene") ++scenes;
        if (key != "integrator") continue;
        std::getline(words, rest);
        const auto cfgs = parse_integrator_configs(rest); // each line parses as a configuration
        ASSERT_EQ(cfgs.size(), 1u) << line;
        listed.insert(cfgs[0].name);
    }
    EXPECT_GE(scenes, 5u);
    for (const std::string &name : implemented_integrators())
        EXPECT_TRUE(listed.count(name)) << "bench/equal_time/scenes.conf has no 'integrator "
                                        << name << "' line";
    // And the ones about to land, which the script leaves out until the binary has them.
    for (const char *name : {"pssmlt", "mlt", "erpt"}) EXPECT_TRUE(listed.count(name)) << name;
}

TEST(CompareInterrupted, BeforeAnyScene) {
    CompareOptions o = two_scene_options("eval_cancel_before");
    std::atomic<bool> flag{true};
    o.cancel = &flag;
    const CompareReport r = run_compare(o);
    EXPECT_TRUE(r.interrupted);
    EXPECT_EQ(r.runs_done(), 0u);
    for (const SceneResult &s : r.scenes) EXPECT_FALSE(s.started);
    const std::string html = read_text(fs::path(o.output_dir) / "index.html");
    EXPECT_EQ(count_of(html, "<td>not run (interrupted before)</td>"), 2u);
    expect_references_exist(o.output_dir, html);
}
