#pragma once
// Parallel loops over an index range, on a fixed number of threads.
//
// Normally this is oneTBB: a `tbb::task_arena` of the requested size running
// `tbb::parallel_for`. In ThreadSanitizer builds (SPECULUM_TSAN, defined by CMake when
// SPECULUM_SANITIZE contains "thread") the same loop runs on plain std::thread workers that pull
// indices from an atomic counter and are joined before the loop returns. The distribution's
// oneTBB is not built with -fsanitize=thread, so TSan cannot see how TBB hands the loop body to
// its workers and waits for them; thread creation and join it sees, so every race it reports
// there is between two iterations (or an iteration and unsynchronised code outside the loop).
//
// Contract (both implementations):
// - body(i) is called exactly once for every i in [begin, end), in no particular order and on
//   up to `threads()` threads, the calling thread included; iterations must not depend on
//   each other's order or on which thread runs them.
// - Everything the caller did before the loop happens before every iteration, and every
//   iteration happens before the loop returns.
// - If an iteration throws, iterations not yet started may be skipped, the loop waits for the
//   running ones and rethrows the first exception on the calling thread.

#include <cstdint>
#include <utility>

#if !defined(SPECULUM_TSAN)
#if defined(__SANITIZE_THREAD__)
#define SPECULUM_TSAN 1
#elif defined(__has_feature)
#if __has_feature(thread_sanitizer)
#define SPECULUM_TSAN 1
#endif
#endif
#endif

#ifdef SPECULUM_TSAN
#include <algorithm>
#include <atomic>
#include <exception>
#include <mutex>
#include <thread>
#include <vector>
#else
#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>
#endif

namespace speculum {

/// A fixed number of threads for parallel loops (TBB's `task_arena`). Reuse one across the
/// passes of a render: with TBB its workers stay attached between loops.
class ThreadArena {
public:
    /// `threads` <= 0: all the machine's hardware threads (TBB's default concurrency).
    explicit ThreadArena(int threads);
    ThreadArena(const ThreadArena &) = delete;
    ThreadArena &operator=(const ThreadArena &) = delete;

    /// The number of threads loops run on (>= 1), the caller included.
    int threads() const { return m_threads; }

    /// Calls body(i) for every i in [begin, end) (see the contract at the top of this file).
    /// `body` is called through a reference, never copied. Requires end < 2^64 - threads().
    template <typename F>
    void parallel_for(uint64_t begin, uint64_t end, F &&body);

private:
    int m_threads;
#ifndef SPECULUM_TSAN
    tbb::task_arena m_arena;
#endif
};

/// One parallel loop on its own `ThreadArena(threads)`.
template <typename F>
void parallel_for(int threads, uint64_t begin, uint64_t end, F &&body) {
    ThreadArena arena(threads);
    arena.parallel_for(begin, end, std::forward<F>(body));
}

// --- Implementation ---------------------------------------------------------------------------

#ifndef SPECULUM_TSAN

inline ThreadArena::ThreadArena(int threads)
    : m_threads(threads > 0 ? threads : tbb::this_task_arena::max_concurrency()),
      m_arena(m_threads) {}

template <typename F>
void ThreadArena::parallel_for(uint64_t begin, uint64_t end, F &&body) {
    if (begin >= end) return;
    m_arena.execute([&] { tbb::parallel_for(begin, end, [&](uint64_t i) { body(i); }); });
}

#else

inline ThreadArena::ThreadArena(int threads)
    : m_threads(threads > 0 ? threads : std::max(1, int(std::thread::hardware_concurrency()))) {}

template <typename F>
void ThreadArena::parallel_for(uint64_t begin, uint64_t end, F &&body) {
    if (begin >= end) return;
    // No more threads than iterations; the caller is one of them.
    const int helpers = int(std::min<uint64_t>(uint64_t(m_threads), end - begin)) - 1;
    std::atomic<uint64_t> next{begin};
    std::atomic<bool> failed{false};
    std::mutex error_mutex;
    std::exception_ptr error;
    auto fail = [&] {
        const std::lock_guard<std::mutex> lock(error_mutex);
        if (!error) error = std::current_exception();
        failed.store(true, std::memory_order_relaxed);
    };
    auto run = [&] {
        try {
            while (!failed.load(std::memory_order_relaxed)) {
                const uint64_t i = next.fetch_add(1, std::memory_order_relaxed);
                if (i >= end) break;
                body(i);
            }
        } catch (...) {
            fail();
        }
    };
    std::vector<std::thread> workers;
    workers.reserve(size_t(helpers));
    try {
        for (int k = 0; k < helpers; ++k) workers.emplace_back(run);
    } catch (...) { // could not start a thread: stop the others, then rethrow
        fail();
    }
    run();
    for (std::thread &t : workers) t.join();
    if (error) std::rethrow_exception(error);
}

#endif

} // namespace speculum
