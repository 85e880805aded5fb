#include "speculum/core/progress.h"

#include <fmt/format.h>

#include <cstdio>
#include <unistd.h>

namespace speculum {

namespace {
std::string format_time(double s) {
    if (!(s >= 0) || s > 1e7) return "--";
    const int t = int(s + 0.5);
    if (t >= 3600) return fmt::format("{}h{:02}m", t / 3600, (t / 60) % 60);
    if (t >= 60) return fmt::format("{}m{:02}s", t / 60, t % 60);
    return fmt::format("{:.1f}s", s);
}
std::string format_rate(double r) {
    if (r >= 1e9) return fmt::format("{:.2f}G", r / 1e9);
    if (r >= 1e6) return fmt::format("{:.2f}M", r / 1e6);
    if (r >= 1e3) return fmt::format("{:.1f}k", r / 1e3);
    return fmt::format("{:.0f}", r);
}
} // namespace

ProgressReporter::ProgressReporter(std::string label, uint64_t total, std::string unit,
                                   double time_limit, bool enabled)
    : m_label(std::move(label)), m_unit(std::move(unit)), m_total(total), m_time_limit(time_limit),
      m_enabled(enabled), m_tty(isatty(STDERR_FILENO) != 0),
      m_start(std::chrono::steady_clock::now()), m_last_print(m_start) {}

ProgressReporter::~ProgressReporter() {
    if (!m_finished) finish();
}

double ProgressReporter::elapsed() const {
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - m_start).count();
}

void ProgressReporter::add(uint64_t done) {
    std::lock_guard lock(m_mutex);
    m_done += done;
    const auto now = std::chrono::steady_clock::now();
    const double since = std::chrono::duration<double>(now - m_last_print).count();
    if (since < (m_tty ? 0.25 : 10.0)) return;
    m_last_print = now;
    print(false);
}

void ProgressReporter::finish() {
    std::lock_guard lock(m_mutex);
    if (m_finished) return;
    m_finished = true;
    print(true);
}

void ProgressReporter::print(bool final) {
    if (!m_enabled) return;
    const double t = elapsed();
    double frac = m_total > 0 ? double(m_done) / double(m_total) : 0;
    if (m_time_limit > 0) frac = std::max(frac, std::min(1.0, t / m_time_limit));
    frac = std::min(frac, 1.0);
    const double rate = t > 0 ? double(m_done) / t : 0;
    const double eta = frac > 0 ? t * (1 - frac) / frac : -1;
    const std::string stats = fmt::format("{:5.1f}%  {} elapsed, ETA {}, {} {}/s", frac * 100,
                                          format_time(t), final ? "0s" : format_time(eta),
                                          format_rate(rate), m_unit);
    if (m_tty) {
        const int width = 30, filled = int(frac * width + 0.5);
        std::string bar(size_t(filled), '#');
        bar.append(size_t(width - filled), ' ');
        std::fprintf(stderr, "\r%s [%s] %s\033[K%s", m_label.c_str(), bar.c_str(), stats.c_str(),
                     final ? "\n" : "");
    } else {
        std::fprintf(stderr, "%s: %s\n", m_label.c_str(), stats.c_str());
    }
    std::fflush(stderr);
}

} // namespace speculum
