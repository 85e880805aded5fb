// The HTML page of a `speculum compare` report (see report_html.h).

#include "speculum/eval/report_html.h"

#include "speculum/image/colormap.h"
#include "speculum/image/metrics.h"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>

namespace speculum {

namespace {

constexpr const char *k_palette[] = {"#1f77b4", "#d62728", "#2ca02c", "#ff7f0e", "#9467bd",
                                     "#8c564b", "#e377c2", "#17becf", "#7f7f7f", "#bcbd22"};

std::string num(double v) {
    if (std::isnan(v)) return "NaN";
    if (std::isinf(v)) return v > 0 ? "Inf" : "-Inf";
    return fmt::format("{:.4g}", v);
}

constexpr const char *k_css = R"(
body { font-family: system-ui, sans-serif; margin: 1.5em; color: #222; background: #fafafa; }
h1 { font-size: 1.4em; } h2 { font-size: 1.15em; margin-top: 1.6em; }
h3 { font-size: 1.0em; margin-top: 1.3em; }
section > h2 { font-size: 1.3em; border-top: 2px solid #999; padding-top: 0.6em; }
table { border-collapse: collapse; } td, th { border: 1px solid #ccc; padding: 3px 8px; }
th { background: #eee; } td.n { text-align: right; font-variant-numeric: tabular-nums; }
.grid { display: flex; flex-wrap: wrap; gap: 14px; }
figure { margin: 0; background: #fff; padding: 6px; border: 1px solid #ddd; }
figcaption { font-size: 0.85em; max-width: 320px; overflow-wrap: anywhere; }
img.full { width: 320px; height: auto; image-rendering: pixelated; display: block; }
.crop { overflow: hidden; width: 200px; height: 200px; }
.crop img { width: 200px; height: 200px; image-rendering: pixelated; display: block;
  transition: transform 0.15s; transform-origin: center; }
.crop:hover img { transform: scale(2.5); }
svg.plot { background: #fff; border: 1px solid #ddd; }
#report-status { font-size: 0.75em; color: #888; }
.warn { background: #fff3cd; border: 1px solid #e0c060; padding: 6px 10px; }
)";

constexpr const char *k_script = R"(
window.addEventListener('load', function () {
  var imgs = Array.prototype.slice.call(document.images);
  var bad = imgs.filter(function (i) { return !(i.complete && i.naturalWidth > 0); });
  var plots = Array.prototype.slice.call(document.querySelectorAll('svg.plot'));
  var drawn = plots.filter(function (p) { return p.querySelectorAll('polyline, circle').length > 0; });
  var ok = imgs.length > 0 && bad.length === 0 && plots.length > 0 && drawn.length === plots.length;
  var st = document.getElementById('report-status');
  st.setAttribute('data-status', ok ? 'ok' : 'fail');
  st.textContent = (ok ? 'report-ok' : 'report-fail') + ' images=' + (imgs.length - bad.length) +
    '/' + imgs.length + ' plots=' + drawn.length + '/' + plots.length +
    (bad.length ? ' missing=' + bad.map(function (i) { return i.getAttribute('src'); }).join(' ') : '');
});
)";

/// A horizontal bar of the error map's colours with its log10 range.
std::string colour_bar(double lo, double hi, const std::string &id) {
    std::ostringstream s;
    s << "<svg class=\"colourbar\" width=\"340\" height=\"40\" "
         "xmlns=\"http://www.w3.org/2000/svg\">"
      << "<defs><linearGradient id=\"" << id << "\">";
    for (int i = 0; i <= 16; ++i) {
        const Spectrum c = viridis(i / 16.0);
        s << fmt::format("<stop offset=\"{:.4f}\" stop-color=\"rgb({},{},{})\"/>", i / 16.0,
                         int(std::lround(c.r * 255)), int(std::lround(c.g * 255)),
                         int(std::lround(c.b * 255)));
    }
    s << "</linearGradient></defs><rect x=\"20\" y=\"4\" width=\"300\" height=\"16\" "
         "fill=\"url(#" << id << ")\"/>";
    for (int e = int(std::ceil(lo)); e <= int(std::floor(hi)); ++e) {
        const double x = 20 + 300 * (e - lo) / (hi - lo);
        s << fmt::format("<text x=\"{:.1f}\" y=\"34\" font-size=\"10\" text-anchor=\"middle\">"
                         "1e{}</text>",
                         x, e);
    }
    s << "</svg>";
    return s.str();
}

} // namespace

std::string html_escape(const std::string &s) {
    std::string out;
    for (char c : s) {
        switch (c) {
        case '&':
            out += "&amp;";
            break;
        case '<':
            out += "&lt;";
            break;
        case '>':
            out += "&gt;";
            break;
        case '"':
            out += "&quot;";
            break;
        case '\'':
            out += "&#39;";
            break;
        default:
            out += c;
        }
    }
    return out;
}

std::string svg_loglog_plot(const std::string &title, const std::string &x_label,
                            const std::string &y_label, const std::vector<PlotSeries> &series) {
    const double W = 600, H = 380, left = 70, right = 170, top = 30, bottom = 50;
    const double pw = W - left - right, ph = H - top - bottom;
    double x0 = std::numeric_limits<double>::infinity(), x1 = -x0, y0 = x0, y1 = -x0;
    auto usable = [](double x, double y) {
        return std::isfinite(x) && std::isfinite(y) && x > 0 && y > 0;
    };
    for (const auto &s : series)
        for (auto [x, y] : s.points)
            if (usable(x, y)) {
                x0 = std::min(x0, std::log10(x));
                x1 = std::max(x1, std::log10(x));
                y0 = std::min(y0, std::log10(y));
                y1 = std::max(y1, std::log10(y));
            }
    if (!std::isfinite(x0)) x0 = -1, x1 = 0, y0 = -1, y1 = 0; // nothing to draw: an empty frame
    // Whole decades around the data.
    x0 = std::floor(x0), x1 = std::max(std::ceil(x1), x0 + 1);
    y0 = std::floor(y0), y1 = std::max(std::ceil(y1), y0 + 1);
    auto px = [&](double x) { return left + pw * (std::log10(x) - x0) / (x1 - x0); };
    auto py = [&](double y) { return top + ph * (1 - (std::log10(y) - y0) / (y1 - y0)); };

    std::ostringstream s;
    s << fmt::format("<svg class=\"plot\" width=\"{}\" height=\"{}\" viewBox=\"0 0 {} {}\" "
                     "xmlns=\"http://www.w3.org/2000/svg\" font-family=\"sans-serif\">",
                     W, H, W, H);
    s << fmt::format("<text x=\"{}\" y=\"18\" font-size=\"14\" text-anchor=\"middle\">{}</text>",
                     left + pw / 2, html_escape(title));
    // Decade grid lines, with faint lines at 2..9 x 10^e.
    for (int e = int(x0); e <= int(x1); ++e)
        for (int m = 1; m <= 9 && (e < int(x1) || m == 1); ++m) {
            const double x = px(m * std::pow(10.0, e));
            s << fmt::format("<line x1=\"{0:.1f}\" y1=\"{1}\" x2=\"{0:.1f}\" y2=\"{2}\" "
                             "stroke=\"{3}\"/>",
                             x, top, top + ph, m == 1 ? "#bbb" : "#eee");
            if (m == 1)
                s << fmt::format("<text x=\"{:.1f}\" y=\"{}\" font-size=\"11\" "
                                 "text-anchor=\"middle\">1e{}</text>",
                                 x, top + ph + 16, e);
        }
    for (int e = int(y0); e <= int(y1); ++e)
        for (int m = 1; m <= 9 && (e < int(y1) || m == 1); ++m) {
            const double y = py(m * std::pow(10.0, e));
            s << fmt::format("<line x1=\"{}\" y1=\"{:.1f}\" x2=\"{}\" y2=\"{:.1f}\" "
                             "stroke=\"{}\"/>",
                             left, y, left + pw, y, m == 1 ? "#bbb" : "#eee");
            if (m == 1)
                s << fmt::format("<text x=\"{}\" y=\"{:.1f}\" font-size=\"11\" "
                                 "text-anchor=\"end\">1e{}</text>",
                                 left - 6, y + 4, e);
        }
    s << fmt::format("<rect x=\"{}\" y=\"{}\" width=\"{}\" height=\"{}\" fill=\"none\" "
                     "stroke=\"#444\"/>",
                     left, top, pw, ph);
    s << fmt::format("<text x=\"{}\" y=\"{}\" font-size=\"12\" text-anchor=\"middle\">{}</text>",
                     left + pw / 2, H - 10, html_escape(x_label));
    s << fmt::format("<text x=\"16\" y=\"{0}\" font-size=\"12\" text-anchor=\"middle\" "
                     "transform=\"rotate(-90 16 {0})\">{1}</text>",
                     top + ph / 2, html_escape(y_label));
    for (size_t i = 0; i < series.size(); ++i) {
        const char *col = k_palette[i % std::size(k_palette)];
        std::string pts;
        std::string dots;
        for (auto [x, y] : series[i].points) {
            if (!usable(x, y)) continue;
            pts += fmt::format("{:.1f},{:.1f} ", px(x), py(y));
            dots += fmt::format("<circle cx=\"{:.1f}\" cy=\"{:.1f}\" r=\"3\" fill=\"{}\"/>", px(x),
                                py(y), col);
        }
        s << "<g><title>" << html_escape(series[i].label) << "</title>";
        if (!pts.empty())
            s << fmt::format("<polyline fill=\"none\" stroke=\"{}\" stroke-width=\"2\" "
                             "points=\"{}\"/>",
                             col, pts);
        s << dots << "</g>";
        const double ly = top + 14 + 18 * double(i);
        s << fmt::format(
            "<line x1=\"{0}\" y1=\"{1}\" x2=\"{2}\" y2=\"{1}\" stroke=\"{3}\" "
            "stroke-width=\"3\"/><text x=\"{4}\" y=\"{5}\" font-size=\"11\">{6}</text>",
            left + pw + 10, ly, left + pw + 30, col, left + pw + 35, ly + 4,
            html_escape(series[i].label.substr(0, 24)));
    }
    s << "</svg>";
    return s.str();
}

namespace {

/// A statistic's value: integers as integers (counts), others with 4 significant digits.
std::string stat_num(double v) {
    if (std::isfinite(v) && v == std::round(v) && std::abs(v) < 1e15)
        return fmt::format("{}", static_cast<long long>(v));
    return num(v);
}

/// Budget text "5 s", "16 spp", "5 s or 16 spp".
std::string budget_text(double time, uint64_t spp) {
    std::string t = time > 0 ? num(time) + " s" : std::string();
    if (time > 0 && spp > 0) t += " or ";
    if (spp > 0) t += std::to_string(spp) + " spp";
    return t;
}

std::string scene_status(const CompareReport &rep, const SceneResult &s) {
    size_t done = 0;
    for (const ConfigResult &c : s.results) done += c.runs.size();
    const size_t planned = rep.configs.size() * size_t(rep.repeat) * size_t(rep.snapshots);
    size_t failed = 0;
    for (const ConfigResult &c : s.results) failed += c.error.empty() ? 0 : 1;
    if (!s.error.empty()) return "failed: " + s.error;
    if (!s.started) return "not run (interrupted before)";
    if (s.complete) return "complete";
    std::string st = failed ? fmt::format("{} of {} configurations failed", failed,
                                          rep.configs.size())
                            : std::string();
    if (done + failed * size_t(rep.repeat) * size_t(rep.snapshots) < planned)
        st += (st.empty() ? "" : "; ") + fmt::format("incomplete: {} of {} runs", done, planned);
    return st;
}

/// One scene's section: tables, plots, crops, images. `hx` is the heading level of its parts.
void scene_section(std::ostringstream &h, const CompareReport &rep, const SceneResult &s,
                   bool multi) {
    const char *hx = multi ? "h3" : "h2";
    h << "<section id=\"scene-" << html_escape(s.slug) << "\">\n";
    if (multi)
        h << "<h2>" << html_escape(s.label) << "</h2>\n<p>Scene <code>" << html_escape(s.scene)
          << "</code>.";
    else
        h << "<p>";
    h << " Reference <code>" << html_escape(s.reference) << "</code>";
    if (s.width > 0) h << " (" << s.width << "x" << s.height << ")";
    h << ".";
    if (!s.params.empty()) {
        h << " Parameters added to every configuration:";
        for (const auto &[k, v] : s.params) h << " <code>" << html_escape(k + "=" + v) << "</code>";
        h << ".";
    }
    h << "</p>\n";
    if (!s.error.empty())
        h << "<p class=\"warn error\">This scene failed: " << html_escape(s.error) << "</p>\n";
    else if (!s.started)
        h << "<p class=\"warn\">Not run: the comparison was interrupted before this scene.</p>\n";
    for (const ConfigResult &c : s.results)
        if (!c.error.empty())
            h << "<p class=\"warn error\">" << html_escape(c.config.label())
              << " failed: " << html_escape(c.error) << "</p>\n";
    if (s.error.empty() && s.started && !s.complete && rep.interrupted) {
        size_t done = 0;
        for (const ConfigResult &c : s.results) done += c.runs.size();
        h << "<p class=\"warn incomplete\">Incomplete: " << done << " of "
          << rep.configs.size() * size_t(rep.repeat) * size_t(rep.snapshots)
          << " runs completed before the comparison was interrupted; the numbers below are of "
             "those runs.</p>\n";
    }
    if (!s.reference_made_by.empty())
        h << "<p>The reference was rendered for this report with "
          << html_escape(s.reference_made_by) << ".</p>\n";
    if (!s.fallbacks.empty()) {
        h << "<p class=\"warn\">Warning: these plugins of the scene are not implemented and loaded "
             "as fallbacks, so every configuration renders a different scene than the file "
             "describes:";
        for (const std::string &f : s.fallbacks) h << " <code>" << html_escape(f) << "</code>";
        h << "</p>\n";
    }
    if (s.results.empty()) {
        h << "</section>\n";
        return;
    }
    const size_t planned = size_t(rep.repeat) * size_t(rep.snapshots);

    // --- Table of the final budget -------------------------------------------------------
    h << "<" << hx << ">At the full budget (mean over repetitions)</" << hx
      << ">\n<table><tr><th>configuration</th>"
         "<th>integrator</th><th>time (s)</th><th>spp</th><th>relMSE</th><th>MAE</th>"
         "<th>relMSE, 0.1% trimmed</th><th>mean ratio</th><th>invalid samples</th><th>NaN/Inf "
         "values</th></tr>\n";
    for (const ConfigResult &c : s.results) {
        h << "<tr><td>" << html_escape(c.config.label());
        if (!c.error.empty())
            h << " <em>(failed)</em>";
        else if (c.runs.size() != planned)
            h << fmt::format(" <em>(incomplete: {} of {} runs{})</em>", c.runs.size(), planned,
                             c.mean_per_snapshot.empty()
                                 ? std::string()
                                 : "; budget " +
                                       budget_text(c.mean_per_snapshot.back().budget,
                                                   c.mean_per_snapshot.back().budget_spp));
        h << "</td><td>" << html_escape(c.integrator) << "</td>";
        if (c.mean_per_snapshot.empty()) {
            for (int i = 0; i < 8; ++i) h << "<td class=\"n\">&ndash;</td>";
            h << "</tr>\n";
            continue;
        }
        const RunMetrics &m = c.mean_per_snapshot.back();
        h << "<td class=\"n\">" << num(m.seconds) << "</td><td class=\"n\">" << num(m.spp)
          << "</td><td class=\"n\">" << num(m.rel_mse) << "</td><td class=\"n\">" << num(m.mae)
          << "</td><td class=\"n\">" << num(m.rel_mse_trimmed) << "</td><td class=\"n\">"
          << num(m.mean_ratio) << "</td><td class=\"n\">" << m.invalid_samples
          << "</td><td class=\"n\">" << m.nonfinite << "</td></tr>\n";
    }
    h << "</table>\n";

    // --- Integrator statistics (only when some configuration reports any) --------------------
    const std::vector<std::string> names = stat_names(s.results);
    if (!names.empty()) {
        h << "<" << hx << ">Integrator statistics (mean over repetitions, full budget)</" << hx
          << ">\n<table class=\"stats\"><tr><th>statistic</th>";
        for (const ConfigResult &c : s.results)
            h << "<th>" << html_escape(c.config.label()) << "</th>";
        h << "</tr>\n";
        for (const std::string &n : names) {
            h << "<tr><td><code>" << html_escape(n) << "</code></td>";
            for (const ConfigResult &c : s.results) {
                const StatList empty;
                const StatList &st =
                    c.mean_per_snapshot.empty() ? empty : c.mean_per_snapshot.back().stats;
                const auto it = std::find_if(st.begin(), st.end(),
                                             [&](const auto &p) { return p.first == n; });
                h << "<td class=\"n\">" << (it == st.end() ? "&ndash;" : stat_num(it->second))
                  << "</td>";
            }
            h << "</tr>\n";
        }
        h << "</table>\n";
    }

    // --- Convergence plots ---------------------------------------------------------------
    std::vector<PlotSeries> rel, mae;
    bool any_point = false;
    for (const ConfigResult &c : s.results) {
        PlotSeries a{c.config.label(), {}}, b{c.config.label(), {}};
        for (const RunMetrics &m : c.mean_per_snapshot) {
            a.points.emplace_back(m.seconds, m.rel_mse);
            b.points.emplace_back(m.seconds, m.mae);
            any_point = true;
        }
        rel.push_back(std::move(a));
        mae.push_back(std::move(b));
    }
    if (any_point)
        h << "<" << hx << ">Error versus time</" << hx << ">\n<div class=\"grid\">"
          << svg_loglog_plot("relative MSE vs time", "wall time (s)", "relMSE", rel)
          << svg_loglog_plot("MAE vs time", "wall time (s)", "MAE", mae) << "</div>\n";
    if (s.reference_crop_png.empty()) {
        h << "</section>\n";
        return;
    }

    // --- Crops -----------------------------------------------------------------------------
    h << "<" << hx << ">Crops (pixels [" << s.crop_x << ", " << s.crop_x + s.crop_w << ") x ["
      << s.crop_y << ", " << s.crop_y + s.crop_h
      << "), the window of largest error; hover to zoom)</" << hx << ">\n<div class=\"grid\">";
    h << "<figure><div class=\"crop\"><img src=\"" << html_escape(s.reference_crop_png)
      << "\" alt=\"reference crop\"></div><figcaption>reference</figcaption></figure>";
    for (const ConfigResult &c : s.results)
        if (!c.crop_png.empty())
            h << "<figure><div class=\"crop\"><img src=\"" << html_escape(c.crop_png)
              << "\" alt=\"" << html_escape(c.config.label()) << " crop\"></div><figcaption>"
              << html_escape(c.config.label()) << "</figcaption></figure>";
    h << "</div>\n";

    // --- Full images and error maps ------------------------------------------------------
    h << "<" << hx << ">Images and error maps</" << hx
      << ">\n<p>Error maps: per-pixel relative squared error "
         "(averaged over RGB), log10 scale from 1e"
      << num(rep.error_log10_min) << " (dark) to 1e" << num(rep.error_log10_max)
      << " (yellow); magenta marks NaN/Inf.</p>"
      << colour_bar(rep.error_log10_min, rep.error_log10_max, "viridis-" + s.slug)
      << "\n<div class=\"grid\"><figure><img class=\"full\" src=\""
      << html_escape(s.reference_png) << "\" alt=\"reference\"><figcaption>reference"
      << "</figcaption></figure>";
    for (const ConfigResult &c : s.results) {
        if (c.image_run < 0) continue;
        const RunMetrics &m = c.runs[size_t(c.image_run)];
        h << "<figure><img class=\"full\" src=\"" << html_escape(c.image_png) << "\" alt=\""
          << html_escape(c.config.label()) << "\"><img class=\"full\" src=\""
          << html_escape(c.error_png) << "\" alt=\"" << html_escape(c.config.label())
          << " error\"><figcaption>" << html_escape(c.config.label()) << " (repetition 0"
          << (c.runs.size() == planned ? std::string()
                                       : ", budget " + budget_text(m.budget, m.budget_spp))
          << "): " << num(m.spp) << " spp, relMSE " << num(m.rel_mse) << "; <a href=\""
          << html_escape(c.image_exr) << "\">EXR</a></figcaption></figure>";
    }
    h << "</div>\n</section>\n";
}

} // namespace

std::string report_html(const CompareReport &rep) {
    const bool multi = rep.scenes.size() > 1;
    const std::string title =
        rep.scenes.size() == 1 ? rep.scenes[0].scene : fmt::format("{} scenes", rep.scenes.size());
    std::ostringstream h;
    h << "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">"
      << "<title>speculum compare: " << html_escape(title) << "</title><style>" << k_css
      << "</style></head><body>\n";
    h << "<h1>Equal-time comparison: " << html_escape(title) << "</h1>\n";
    if (rep.interrupted)
        h << "<p class=\"warn\" id=\"report-incomplete\">Incomplete report: the comparison was "
             "interrupted after "
          << rep.runs_done() << " of " << rep.runs_planned()
          << " runs. It shows the runs that completed; the render under way was "
             "discarded.</p>\n";
    h << "<p>Budget per render: " << budget_text(rep.time, rep.spp)
      << (rep.time > 0 && rep.spp > 0 ? ", whichever comes first" : "") << "; " << rep.repeat
      << " repetition(s), threads " << (rep.threads > 0 ? std::to_string(rep.threads) : "all")
      << ". The curves come from " << rep.snapshots
      << " separate renders per repetition with budgets t<sub>k</sub> = T&middot;k/"
      << rep.snapshots
      << (rep.spp > 0 ? fmt::format(" and S&middot;k/{} samples per pixel", rep.snapshots)
                      : std::string())
      << "; each point is the mean over repetitions. relMSE = mean of (x &minus; ref)&sup2; / "
         "(ref&sup2; + "
      << num(k_rel_mse_eps)
      << ") over pixels and RGB; MAE = mean |x &minus; ref|; mean ratio = luminance of the mean "
         "colour / the reference's. Numbers also in <a href=\"results.json\">results.json</a> "
         "and <a href=\"results.csv\">results.csv</a>.</p>\n";
    if (!rep.skipped.empty()) {
        h << "<p class=\"warn\">Configurations left out:";
        for (const std::string &sk : rep.skipped) h << "<br><code>" << html_escape(sk) << "</code>";
        h << "</p>\n";
    }

    // --- Index of the scenes: status and relMSE at the full budget per configuration --------
    if (multi) {
        std::vector<std::string> labels;
        for (const IntegratorConfig &c : rep.configs) labels.push_back(c.label());
        h << "<h2>Scenes</h2>\n<table class=\"index\"><tr><th>scene</th><th>status</th>";
        for (const std::string &l : labels) h << "<th>relMSE: " << html_escape(l) << "</th>";
        h << "</tr>\n";
        for (const SceneResult &s : rep.scenes) {
            h << "<tr><td><a href=\"#scene-" << html_escape(s.slug) << "\">"
              << html_escape(s.label) << "</a></td><td>" << html_escape(scene_status(rep, s))
              << "</td>";
            for (size_t i = 0; i < labels.size(); ++i) {
                h << "<td class=\"n\">";
                if (i < s.results.size() && !s.results[i].mean_per_snapshot.empty())
                    h << num(s.results[i].mean_per_snapshot.back().rel_mse);
                else
                    h << "&ndash;";
                h << "</td>";
            }
            h << "</tr>\n";
        }
        h << "</table>\n";
    }
    for (const SceneResult &s : rep.scenes) scene_section(h, rep, s, multi);
    h << "<p id=\"report-status\" data-status=\"pending\">report-pending</p>\n<script>"
      << k_script << "</script>\n</body></html>\n";
    return h.str();
}

} // namespace speculum
