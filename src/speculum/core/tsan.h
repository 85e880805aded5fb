#pragma once
// Happens-before annotations for ThreadSanitizer builds (SPECULUM_SANITIZE=thread, the tsan
// preset). The distribution's oneTBB is not built with -fsanitize=thread, so TSan cannot see the
// synchronisation by which tbb::parallel_for hands its iterations to worker threads (fork) and
// waits for them (join): every read of the scene by a worker and every use of the results after
// the loop would be reported as a race. `ForkJoin` restates those two edges explicitly. Real
// races between iterations stay visible, since iterations are not ordered with each other.
// In other builds everything here compiles to nothing.

#if defined(__SANITIZE_THREAD__)
#define SPECULUM_TSAN 1
#elif defined(__has_feature)
#if __has_feature(thread_sanitizer)
#define SPECULUM_TSAN 1
#endif
#endif

#ifdef SPECULUM_TSAN
extern "C" void __tsan_acquire(void *addr);
extern "C" void __tsan_release(void *addr);
#endif

namespace speculum {

/// The fork and join edges of parallel loops. Call `fork()` on the calling thread before the
/// loop, create a `ForkJoin::Iteration` first thing in the loop body (it acquires the fork edge
/// and releases the join edge when it goes out of scope, early returns included) and call
/// `join()` after the loop has returned. The two sync addresses are global, not members, so that
/// an iteration acquires before it reads anything of the caller's (even the lambda's captured
/// reference); iterations only release the join address and only acquire the fork address, so
/// no edge is created between iterations.
class ForkJoin {
public:
    void fork() { release(&s_fork); }
    void join() { acquire(&s_join); }

    class Iteration {
    public:
        Iteration() { acquire(&s_fork); }
        ~Iteration() { release(&s_join); }
        Iteration(const Iteration &) = delete;
        Iteration &operator=(const Iteration &) = delete;
    };

private:
#ifdef SPECULUM_TSAN
    static void acquire(void *p) { __tsan_acquire(p); }
    static void release(void *p) { __tsan_release(p); }
#else
    static void acquire(void *) {}
    static void release(void *) {}
#endif
    static inline char s_fork = 0, s_join = 0;
};

} // namespace speculum
