#pragma once
// Running a program as a child process with a time limit: exit status or terminating signal, and
// its stdout and stderr together. Used by the command-line tests, which run the real binary.

#include <chrono>
#include <filesystem>
#include <string>
#include <sys/types.h>
#include <vector>

namespace speculum::test {

struct ProcessResult {
    /// Exit status if the program exited, else -1.
    int status = -1;
    /// The signal that ended the program (0 if it exited).
    int signal = 0;
    /// Whether the program was killed because it ran past the time limit.
    bool timed_out = false;
    /// Standard output and standard error, interleaved.
    std::string output;
};

/// Runs `program` with `args` in the working directory `cwd` (empty: the current one) and waits
/// at most `timeout`; a program still running then is killed (SIGKILL) and reported timed out.
ProcessResult run_process(const std::filesystem::path &program, const std::vector<std::string> &args,
                          std::chrono::duration<double> timeout,
                          const std::filesystem::path &cwd = {});

/// Starts `program` in the background with output to `log_file`; returns its pid.
pid_t start_process(const std::filesystem::path &program, const std::vector<std::string> &args,
                    const std::filesystem::path &log_file);

} // namespace speculum::test
