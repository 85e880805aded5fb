#pragma once
// Progress reporting: a bar with ETA and rate on a terminal, plain periodic lines otherwise.

#include <chrono>
#include <cstdint>
#include <mutex>
#include <string>

namespace speculum {

class ProgressReporter {
public:
    /// `total` work units (e.g. samples); `unit` names them in the rate ("samples/s").
    /// `time_limit` > 0 makes the bar track elapsed time against the budget instead.
    ProgressReporter(std::string label, uint64_t total, std::string unit, double time_limit = 0,
                     bool enabled = true);
    ~ProgressReporter();
    /// Adds finished work (thread-safe; prints at most a few times per second).
    void add(uint64_t done);
    /// Prints the final line.
    void finish();
    double elapsed() const;

private:
    void print(bool final);

    std::string m_label, m_unit;
    uint64_t m_total, m_done = 0;
    double m_time_limit;
    bool m_enabled, m_tty, m_finished = false;
    std::chrono::steady_clock::time_point m_start, m_last_print;
    std::mutex m_mutex;
};

} // namespace speculum
