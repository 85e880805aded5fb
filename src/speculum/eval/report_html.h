#pragma once
// The self-contained HTML page of a `speculum compare` report: inline CSS, inline SVG plots of
// relative MSE and MAE versus time on log-log axes, images referenced as PNG files beside the
// page. An inline script marks the page once it has loaded: the element #report-status gets
// data-status="ok" and the text "report-ok images=N plots=M" when every <img> decoded
// (naturalWidth > 0) and every plot <svg> exists, else data-status="fail" naming the missing
// images (the browser test reads this).

#include "speculum/eval/compare.h"

#include <string>

namespace speculum {

/// The page as text.
std::string report_html(const CompareReport &report);

/// An SVG line plot with log10 axes (decade grid lines). Series: label and (x, y) points;
/// points with non-positive or non-finite coordinates are left out.
struct PlotSeries {
    std::string label;
    std::vector<std::pair<double, double>> points;
};
std::string svg_loglog_plot(const std::string &title, const std::string &x_label,
                            const std::string &y_label, const std::vector<PlotSeries> &series);

/// Escapes &, <, >, " and ' for HTML text and attributes.
std::string html_escape(const std::string &s);

} // namespace speculum
