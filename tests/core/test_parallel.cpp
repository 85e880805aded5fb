// Parallel loops (core/parallel.h): each index once, the thread budget, the fork/join ordering
// and exceptions. In the tsan preset these run on the std::thread implementation, so TSan checks
// its happens-before edges too (ResultsVisibleAfterLoop fails there if the join edge is missing).
#include "speculum/core/parallel.h"

#include <gtest/gtest.h>

#include <atomic>
#include <mutex>
#include <set>
#include <stdexcept>
#include <thread>
#include <vector>

using namespace speculum;

TEST(Parallel, EveryIndexExactlyOnce) {
    for (int threads : {1, 2, 3, 8}) {
        const uint64_t begin = 5, end = 1005;
        std::vector<std::atomic<int>> calls(end);
        parallel_for(threads, begin, end, [&](uint64_t i) { calls[i].fetch_add(1); });
        for (uint64_t i = 0; i < end; ++i)
            EXPECT_EQ(calls[i].load(), i < begin ? 0 : 1) << "index " << i << ", " << threads;
    }
}

TEST(Parallel, EmptyRangeCallsNothing) {
    int calls = 0;
    parallel_for(4, 7, 7, [&](uint64_t) { ++calls; });
    parallel_for(4, 9, 3, [&](uint64_t) { ++calls; });
    EXPECT_EQ(calls, 0);
}

TEST(Parallel, OneThreadRunsOnTheCaller) {
    const std::thread::id caller = std::this_thread::get_id();
    std::vector<char> on_caller(200, 0);
    parallel_for(1, 0, on_caller.size(),
                 [&](uint64_t i) { on_caller[i] = std::this_thread::get_id() == caller; });
    for (size_t i = 0; i < on_caller.size(); ++i) EXPECT_TRUE(on_caller[i]) << i;
}

TEST(Parallel, NeverMoreThreadsThanRequested) {
    ThreadArena arena(2);
    EXPECT_EQ(arena.threads(), 2);
    std::mutex m;
    std::set<std::thread::id> ids;
    arena.parallel_for(0, 2000, [&](uint64_t) {
        const std::lock_guard<std::mutex> lock(m);
        ids.insert(std::this_thread::get_id());
    });
    EXPECT_GE(ids.size(), 1u);
    EXPECT_LE(ids.size(), 2u);
}

TEST(Parallel, DefaultUsesAtLeastOneThread) {
    EXPECT_GE(ThreadArena(0).threads(), 1);
    EXPECT_GE(ThreadArena(-3).threads(), 1);
}

TEST(Parallel, ResultsVisibleAfterLoop) {
    // Plain (non-atomic) writes to distinct elements, read by the caller after the loop; the
    // input was written by the caller before it. Repeated on one arena, as the render passes do.
    ThreadArena arena(4);
    std::vector<uint64_t> in(5000), out(in.size());
    for (int pass = 0; pass < 3; ++pass) {
        for (size_t i = 0; i < in.size(); ++i) in[i] = i * 3 + pass;
        arena.parallel_for(0, in.size(), [&](uint64_t i) { out[i] = in[i] * in[i]; });
        for (size_t i = 0; i < in.size(); ++i) ASSERT_EQ(out[i], in[i] * in[i]) << i;
    }
}

TEST(Parallel, ExceptionReachesTheCaller) {
    ThreadArena arena(3);
    std::atomic<int> calls{0};
    EXPECT_THROW(arena.parallel_for(0, 1000,
                                    [&](uint64_t i) {
                                        calls.fetch_add(1);
                                        if (i == 37) throw std::runtime_error("iteration 37");
                                    }),
                 std::runtime_error);
    EXPECT_GE(calls.load(), 1);
    EXPECT_LE(calls.load(), 1000);
    // The arena still works afterwards.
    std::atomic<uint64_t> sum{0};
    arena.parallel_for(0, 100, [&](uint64_t i) { sum += i; });
    EXPECT_EQ(sum.load(), 4950u);
}
