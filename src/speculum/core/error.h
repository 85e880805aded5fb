#pragma once
// Errors. User and scene errors are `SceneError`s carrying the source location; they are caught
// once, in app/, which prints them and exits non-zero. `SPECULUM_CHECK` guards cheap invariants
// in every build.

#include <fmt/format.h>

#include <stdexcept>
#include <string>

namespace speculum {

/// Where a value came from: a file and a 1-based line and column (0 = unknown).
struct SourceLocation {
    std::string file;
    int line = 0;
    int column = 0;

    bool known() const { return !file.empty(); }
    /// "file:line:column" (parts that are unknown are left out).
    std::string str() const;
};

/// Bad input: the message is prefixed with "file:line:column: " when the location is known.
class SceneError : public std::runtime_error {
public:
    SceneError(const SourceLocation &loc, const std::string &message);
    explicit SceneError(const std::string &message) : SceneError(SourceLocation{}, message) {}
    const SourceLocation &location() const { return m_location; }
    const std::string &bare_message() const { return m_message; }

private:
    SourceLocation m_location;
    std::string m_message;
};

template <typename... Args>
[[noreturn]] void throw_scene_error(const SourceLocation &loc, fmt::format_string<Args...> f,
                                    Args &&...args) {
    throw SceneError(loc, fmt::format(f, std::forward<Args>(args)...));
}

[[noreturn]] void check_failed(const char *expr, const char *file, int line);

} // namespace speculum

#define SPECULUM_CHECK(expr)                                                                       \
    do {                                                                                           \
        if (!(expr)) ::speculum::check_failed(#expr, __FILE__, __LINE__);                          \
    } while (0)
