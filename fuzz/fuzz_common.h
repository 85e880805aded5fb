#pragma once
// Shared helpers for the libFuzzer targets: the input is written to a file (the readers take
// paths), and SceneErrors are the expected outcome of bad input; anything else (a crash, a
// sanitizer report, another exception type escaping) is a bug.

#include "speculum/core/error.h"
#include "speculum/core/log.h"

#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <string>
#include <unistd.h>

namespace speculum::fuzz {

/// Writes the input to a per-process temporary file with the given extension; returns its path.
inline std::filesystem::path input_file(const uint8_t *data, size_t size, const char *ext) {
    static const std::filesystem::path path = std::filesystem::temp_directory_path() /
        ("speculum-fuzz-" + std::to_string(getpid()) + ext);
    FILE *f = std::fopen(path.c_str(), "wb");
    if (f) {
        std::fwrite(data, 1, size, f);
        std::fclose(f);
    }
    return path;
}

/// Runs `fn`, accepting SceneError (bad input, reported) as a normal outcome.
template <typename Fn> void expect_clean(Fn &&fn) {
    static bool quiet = (set_log_level(LogLevel::Error), true);
    (void)quiet;
    try {
        fn();
    } catch (const SceneError &) {
    }
}

} // namespace speculum::fuzz
