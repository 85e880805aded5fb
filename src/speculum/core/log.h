#pragma once
// Logging to stderr. Warnings are counted so tests and the app can report them.

#include <fmt/format.h>

#include <string>

namespace speculum {

enum class LogLevel { Debug, Info, Warn, Error };

void log_message(LogLevel level, const std::string &msg);
void set_log_level(LogLevel level);
LogLevel log_level();
/// Number of warnings printed since start (or since the last reset).
size_t warning_count();
void reset_warning_count();

template <typename... Args> void log_info(fmt::format_string<Args...> f, Args &&...args) {
    log_message(LogLevel::Info, fmt::format(f, std::forward<Args>(args)...));
}
template <typename... Args> void log_warn(fmt::format_string<Args...> f, Args &&...args) {
    log_message(LogLevel::Warn, fmt::format(f, std::forward<Args>(args)...));
}
template <typename... Args> void log_debug(fmt::format_string<Args...> f, Args &&...args) {
    if (log_level() <= LogLevel::Debug)
        log_message(LogLevel::Debug, fmt::format(f, std::forward<Args>(args)...));
}

} // namespace speculum
