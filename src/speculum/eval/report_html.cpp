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
std::string colour_bar(double lo, double hi) {
    std::ostringstream s;
    s << "<svg class=\"colourbar\" width=\"340\" height=\"40\" "
         "xmlns=\"http://www.w3.org/2000/svg\">"
      << "<defs><linearGradient id=\"viridis\">";
    for (int i = 0; i <= 16; ++i) {
        const Spectrum c = viridis(i / 16.0);
        s << fmt::format("<stop offset=\"{:.4f}\" stop-color=\"rgb({},{},{})\"/>", i / 16.0,
                         int(std::lround(c.r * 255)), int(std::lround(c.g * 255)),
                         int(std::lround(c.b * 255)));
    }
    s << "</linearGradient></defs><rect x=\"20\" y=\"4\" width=\"300\" height=\"16\" "
         "fill=\"url(#viridis)\"/>";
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

std::string report_html(const CompareReport &rep) {
    std::ostringstream h;
    h << "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">"
      << "<title>speculum compare: " << html_escape(rep.scene) << "</title><style>" << k_css
      << "</style></head><body>\n";
    h << "<h1>Equal-time comparison: " << html_escape(rep.scene) << "</h1>\n";
    h << "<p>Reference <code>" << html_escape(rep.reference) << "</code> (" << rep.width << "x"
      << rep.height
      << "). Budget per render: " << (rep.time > 0 ? num(rep.time) + " s" : std::string())
      << (rep.time > 0 && rep.spp > 0 ? " or " : "")
      << (rep.spp > 0 ? std::to_string(rep.spp) + " spp" : std::string())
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
    if (!rep.reference_made_by.empty())
        h << "<p>The reference was rendered for this report with "
          << html_escape(rep.reference_made_by) << ".</p>\n";
    if (!rep.fallbacks.empty()) {
        h << "<p class=\"warn\">Warning: these plugins of the scene are not implemented and loaded "
             "as "
             "fallbacks, so every configuration renders a different scene than the file "
             "describes:";
        for (const std::string &f : rep.fallbacks) h << " <code>" << html_escape(f) << "</code>";
        h << "</p>\n";
    }

    // --- Table of the final budget -------------------------------------------------------
    h << "<h2>At the full budget (mean over repetitions)</h2>\n<table><tr><th>configuration</th>"
         "<th>integrator</th><th>time (s)</th><th>spp</th><th>relMSE</th><th>MAE</th>"
         "<th>relMSE, 0.1% trimmed</th><th>mean ratio</th><th>invalid samples</th><th>NaN/Inf "
         "values</th></tr>\n";
    for (const ConfigResult &c : rep.results) {
        const RunMetrics &m = c.mean_per_snapshot.back();
        h << "<tr><td>" << html_escape(c.config.label()) << "</td><td>" << html_escape(c.integrator)
          << "</td><td class=\"n\">" << num(m.seconds) << "</td><td class=\"n\">" << num(m.spp)
          << "</td><td class=\"n\">" << num(m.rel_mse) << "</td><td class=\"n\">" << num(m.mae)
          << "</td><td class=\"n\">" << num(m.rel_mse_trimmed) << "</td><td class=\"n\">"
          << num(m.mean_ratio) << "</td><td class=\"n\">" << m.invalid_samples
          << "</td><td class=\"n\">" << m.nonfinite << "</td></tr>\n";
    }
    h << "</table>\n";

    // --- Integrator statistics (only when some configuration reports any) --------------------
    const std::vector<std::string> names = stat_names(rep);
    if (!names.empty()) {
        h << "<h2>Integrator statistics (mean over repetitions, full budget)</h2>\n"
             "<table class=\"stats\"><tr><th>statistic</th>";
        for (const ConfigResult &c : rep.results)
            h << "<th>" << html_escape(c.config.label()) << "</th>";
        h << "</tr>\n";
        for (const std::string &n : names) {
            h << "<tr><td><code>" << html_escape(n) << "</code></td>";
            for (const ConfigResult &c : rep.results) {
                const StatList &st = c.mean_per_snapshot.back().stats;
                const auto it = std::find_if(st.begin(), st.end(),
                                             [&](const auto &p) { return p.first == n; });
                h << "<td class=\"n\">" << (it == st.end() ? "&ndash;" : num(it->second))
                  << "</td>";
            }
            h << "</tr>\n";
        }
        h << "</table>\n";
    }

    // --- Convergence plots ---------------------------------------------------------------
    std::vector<PlotSeries> rel, mae;
    for (const ConfigResult &c : rep.results) {
        PlotSeries a{c.config.label(), {}}, b{c.config.label(), {}};
        for (const RunMetrics &m : c.mean_per_snapshot) {
            a.points.emplace_back(m.seconds, m.rel_mse);
            b.points.emplace_back(m.seconds, m.mae);
        }
        rel.push_back(std::move(a));
        mae.push_back(std::move(b));
    }
    h << "<h2>Error versus time</h2>\n<div class=\"grid\">"
      << svg_loglog_plot("relative MSE vs time", "wall time (s)", "relMSE", rel)
      << svg_loglog_plot("MAE vs time", "wall time (s)", "MAE", mae) << "</div>\n";

    // --- Crops -----------------------------------------------------------------------------
    h << "<h2>Crops (pixels [" << rep.crop_x << ", " << rep.crop_x + rep.crop_w << ") x ["
      << rep.crop_y << ", " << rep.crop_y + rep.crop_h
      << "), the window of largest error; hover to zoom)</h2>\n<div class=\"grid\">";
    h << "<figure><div class=\"crop\"><img src=\"" << html_escape(rep.reference_crop_png)
      << "\" alt=\"reference crop\"></div><figcaption>reference</figcaption></figure>";
    for (const ConfigResult &c : rep.results)
        h << "<figure><div class=\"crop\"><img src=\"" << html_escape(c.crop_png) << "\" alt=\""
          << html_escape(c.config.label()) << " crop\"></div><figcaption>"
          << html_escape(c.config.label()) << "</figcaption></figure>";
    h << "</div>\n";

    // --- Full images and error maps ------------------------------------------------------
    h << "<h2>Images and error maps</h2>\n<p>Error maps: per-pixel relative squared error "
         "(averaged over RGB), log10 scale from 1e"
      << num(rep.error_log10_min) << " (dark) to 1e" << num(rep.error_log10_max)
      << " (yellow); magenta marks NaN/Inf.</p>"
      << colour_bar(rep.error_log10_min, rep.error_log10_max)
      << "\n<div class=\"grid\"><figure><img class=\"full\" src=\""
      << html_escape(rep.reference_png) << "\" alt=\"reference\"><figcaption>reference"
      << "</figcaption></figure>";
    for (const ConfigResult &c : rep.results) {
        const RunMetrics &m = c.runs[size_t(rep.snapshots - 1)];
        h << "<figure><img class=\"full\" src=\"" << html_escape(c.image_png) << "\" alt=\""
          << html_escape(c.config.label()) << "\"><img class=\"full\" src=\""
          << html_escape(c.error_png) << "\" alt=\"" << html_escape(c.config.label())
          << " error\"><figcaption>" << html_escape(c.config.label())
          << " (repetition 0): " << num(m.spp) << " spp, relMSE " << num(m.rel_mse)
          << "; <a href=\"" << html_escape(c.image_exr) << "\">EXR</a></figcaption></figure>";
    }
    h << "</div>\n<p id=\"report-status\" data-status=\"pending\">report-pending</p>\n<script>"
      << k_script << "</script>\n</body></html>\n";
    return h.str();
}

} // namespace speculum
