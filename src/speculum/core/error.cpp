#include "speculum/core/error.h"
#include "speculum/core/log.h"

#include <atomic>
#include <cstdio>
#include <cstdlib>
#include <mutex>

namespace speculum {

std::string SourceLocation::str() const {
    if (file.empty()) return {};
    if (line <= 0) return file;
    if (column <= 0) return fmt::format("{}:{}", file, line);
    return fmt::format("{}:{}:{}", file, line, column);
}

SceneError::SceneError(const SourceLocation &loc, const std::string &message)
    : std::runtime_error(loc.known() ? loc.str() + ": " + message : message), m_location(loc),
      m_message(message) {}

void check_failed(const char *expr, const char *file, int line) {
    std::fprintf(stderr, "internal error: check '%s' failed at %s:%d\n", expr, file, line);
    std::abort();
}

namespace {
std::atomic<LogLevel> g_level{LogLevel::Info};
std::atomic<size_t> g_warnings{0};
std::mutex g_log_mutex;
} // namespace

void set_log_level(LogLevel level) { g_level = level; }
LogLevel log_level() { return g_level; }
size_t warning_count() { return g_warnings; }
void reset_warning_count() { g_warnings = 0; }

void log_message(LogLevel level, const std::string &msg) {
    if (level == LogLevel::Warn) ++g_warnings;
    if (level < g_level.load()) return;
    static const char *prefix[] = {"debug: ", "", "warning: ", "error: "};
    std::lock_guard lock(g_log_mutex);
    std::fprintf(stderr, "%s%s\n", prefix[int(level)], msg.c_str());
}

} // namespace speculum
