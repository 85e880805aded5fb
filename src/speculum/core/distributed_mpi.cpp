// core/distributed.h over MPI (built with the CMake option SPECULUM_MPI; see the header for the
// design). Every operation is point-to-point with rank 0 (sums in rank order at rank 0, then
// sends back), polled with MPI_Test so that a cancelled render can give up on dead ranks and
// name them (RankFailure) instead of blocking until mpirun's SIGKILL.
#include "speculum/core/distributed.h"
#include "speculum/image/image.h"

#include <fmt/format.h>
#include <mpi.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <mutex>
#include <thread>

namespace speculum::dist {

namespace {

bool g_active = false; // MPI_Init was called by init()
int g_rank = 0, g_size = 1;
const std::atomic<bool> *g_cancel = nullptr;
double g_failure_timeout = 0.4;

enum Tag : int { TagSize = 11, TagData = 12, TagPartial = 21, TagAlive = 31 };
// Largest message (bytes): MPI counts are ints.
constexpr size_t MaxMessage = size_t(1) << 30;

void check(int rc, const char *what) {
    if (rc == MPI_SUCCESS) return;
    char msg[MPI_MAX_ERROR_STRING];
    int len = 0;
    MPI_Error_string(rc, msg, &len);
    throw RankFailure(fmt::format("MPI {} failed: {}", what, std::string(msg, size_t(len))), {});
}

// Liveness after a cancel: once the cancel flag is set, the progress thread of every rank tells
// the ranks that may wait for it (rank 0: all; the others: rank 0) that it is alive and
// finishing (TagAlive). A wait gives up on a peer only if no such word came from it: a rank
// that is merely slow to finish its block (Ctrl-C on a heavy scene) is waited for.
std::vector<char> g_peer_alive; // main thread only

bool peer_alive(int peer) {
    if (g_peer_alive.size() < size_t(g_size)) g_peer_alive.assign(size_t(g_size), 0);
    if (g_peer_alive[size_t(peer)]) return true;
    int flag = 0;
    MPI_Status st;
    MPI_Iprobe(peer, TagAlive, MPI_COMM_WORLD, &flag, &st);
    if (!flag) return false;
    char c = 0;
    MPI_Recv(&c, 1, MPI_BYTE, peer, TagAlive, MPI_COMM_WORLD, MPI_STATUS_IGNORE);
    g_peer_alive[size_t(peer)] = 1;
    return true;
}

/// Polls `req` until it completes. Once the cancel flag is set, gives up after the failure
/// timeout, unless `peer` said it is alive (see above), and throws RankFailure naming it.
void wait(MPI_Request &req, int peer, const char *what) {
    using clock = std::chrono::steady_clock;
    clock::time_point deadline{};
    bool have_deadline = false;
    int spins = 0;
    for (;;) {
        int flag = 0;
        check(MPI_Test(&req, &flag, MPI_STATUS_IGNORE), what);
        if (flag) return;
        if (g_cancel && g_cancel->load()) {
            if (!have_deadline) {
                deadline = clock::now() + std::chrono::duration_cast<clock::duration>(
                                              std::chrono::duration<double>(g_failure_timeout));
                have_deadline = true;
            } else if (clock::now() > deadline && !peer_alive(peer)) {
                throw RankFailure(fmt::format("rank {} did not take part in the {} (it died)",
                                              peer, what),
                                  {peer});
            }
        }
        if (++spins < 200)
            std::this_thread::yield();
        else
            std::this_thread::sleep_for(std::chrono::microseconds(200));
    }
}

void send_bytes(const void *p, size_t n, int dest, int tag, const char *what) {
    const char *c = static_cast<const char *>(p);
    do {
        const size_t m = std::min(n, MaxMessage);
        MPI_Request req;
        check(MPI_Isend(c, int(m), MPI_BYTE, dest, tag, MPI_COMM_WORLD, &req), what);
        wait(req, dest, what);
        c += m;
        n -= m;
    } while (n > 0);
}

void recv_bytes(void *p, size_t n, int src, int tag, const char *what) {
    char *c = static_cast<char *>(p);
    do {
        const size_t m = std::min(n, MaxMessage);
        MPI_Request req;
        check(MPI_Irecv(c, int(m), MPI_BYTE, src, tag, MPI_COMM_WORLD, &req), what);
        wait(req, src, what);
        c += m;
        n -= m;
    } while (n > 0);
}

// --- Partials ---------------------------------------------------------------------------------
struct PartialHeader {
    double weight, seconds;
    int32_t width, height; // width < 0: the end marker
};
std::vector<char> g_partial_buf, g_marker_buf;
MPI_Request g_partial_req = MPI_REQUEST_NULL;

/// Rank 0: one receive posted per rank, always (so rank 0 never blocks on a partial image: a
/// message completes whenever its sender next makes MPI progress), re-posted after each.
struct Inbox {
    std::vector<char> buf;
    MPI_Request req = MPI_REQUEST_NULL;
    bool ended = false;
};
std::vector<Inbox> g_inbox;
std::vector<Partial> g_latest; // rank 0: the latest partial of every rank

// The progress thread (with MPI_THREAD_MULTIPLE): a partial image is several shared-memory or
// TCP fragments, which move only while the sender and rank 0 are inside MPI calls; this thread
// tests the partial-image requests every few milliseconds so they complete while both render.
// It and the main thread share the partial-image state under g_mutex; the collectives (main
// thread only) use other requests.
std::mutex g_mutex;
std::thread g_progress;
std::atomic<bool> g_stop{false};
bool g_multiple = false;

void post_inbox(int r) {
    Inbox &in = g_inbox[size_t(r)];
    check(MPI_Irecv(in.buf.data(), int(in.buf.size()), MPI_BYTE, r, TagPartial, MPI_COMM_WORLD,
                    &in.req),
          "partial receive");
}

/// Tests every posted receive once; stores what completed. Returns whether anything did.
bool test_inbox(std::vector<Partial> &latest) {
    bool any = false;
    if (latest.size() < size_t(g_size)) latest.resize(size_t(g_size));
    for (int r = 1; r < int(g_inbox.size()); ++r) {
        Inbox &in = g_inbox[size_t(r)];
        if (in.ended || in.req == MPI_REQUEST_NULL) continue;
        int flag = 0;
        MPI_Status st;
        check(MPI_Test(&in.req, &flag, &st), "partial receive");
        if (!flag) continue;
        any = true;
        int count = 0;
        MPI_Get_count(&st, MPI_BYTE, &count);
        PartialHeader h{};
        if (size_t(count) >= sizeof h) std::memcpy(&h, in.buf.data(), sizeof h);
        if (h.width < 0) {
            in.ended = true;
            continue;
        }
        const size_t floats = size_t(h.width) * size_t(h.height) * 3;
        if (size_t(count) >= sizeof h + floats * sizeof(float)) {
            Partial &p = latest[size_t(r)];
            p.rank = r;
            p.weight = h.weight;
            p.seconds = h.seconds;
            p.width = h.width;
            p.height = h.height;
            p.rgb.resize(floats);
            std::memcpy(p.rgb.data(), in.buf.data() + sizeof h, floats * sizeof(float));
        }
        post_inbox(r);
    }
    return any;
}

void progress_loop() {
    static const char alive = 1;
    std::vector<MPI_Request> alive_reqs;
    while (!g_stop.load()) {
        if (alive_reqs.empty() && g_cancel && g_cancel->load()) {
            for (int r = 0; r < g_size; ++r)
                if (r != g_rank && (g_rank == 0 || r == 0)) {
                    alive_reqs.emplace_back();
                    MPI_Isend(&alive, 1, MPI_BYTE, r, TagAlive, MPI_COMM_WORLD, &alive_reqs.back());
                }
        }
        if (!alive_reqs.empty()) {
            int flag = 0;
            MPI_Testall(int(alive_reqs.size()), alive_reqs.data(), &flag, MPI_STATUSES_IGNORE);
        }
        {
            std::lock_guard<std::mutex> lock(g_mutex);
            try {
                if (g_rank == 0) {
                    if (!g_inbox.empty()) test_inbox(g_latest);
                } else if (g_partial_req != MPI_REQUEST_NULL) {
                    int flag = 0;
                    MPI_Test(&g_partial_req, &flag, MPI_STATUS_IGNORE);
                }
            } catch (const std::exception &) {
            }
        }
        std::this_thread::sleep_for(std::chrono::milliseconds(5));
    }
}

void stop_progress() {
    if (!g_progress.joinable()) return;
    g_stop = true;
    g_progress.join();
}

} // namespace

bool compiled_with_mpi() { return true; }

void init(int &argc, char **&argv) {
    // Only under an MPI launcher: a plain `speculum render` stays a single process and never
    // touches MPI (no singleton start-up).
    if (!std::getenv("OMPI_COMM_WORLD_SIZE") && !std::getenv("PMI_SIZE") &&
        !std::getenv("PMIX_RANK"))
        return;
    // Open MPI's shared-memory transport reads large messages straight from the sender's
    // memory (CMA); a sender that died mid-message then fails the receiver inside the library.
    // Copy-in/copy-out instead: a message from a dead rank stays incomplete, which the polled
    // waits turn into a RankFailure naming it. (A setting given to mpirun takes precedence.)
    setenv("OMPI_MCA_btl_vader_single_copy_mechanism", "none", 0);
    int provided = 0;
    if (MPI_Init_thread(&argc, &argv, MPI_THREAD_MULTIPLE, &provided) != MPI_SUCCESS) {
        std::fprintf(stderr, "error: MPI_Init failed\n");
        std::exit(1);
    }
    g_active = true;
    MPI_Comm_set_errhandler(MPI_COMM_WORLD, MPI_ERRORS_RETURN);
    MPI_Comm_rank(MPI_COMM_WORLD, &g_rank);
    MPI_Comm_size(MPI_COMM_WORLD, &g_size);
    g_multiple = provided >= MPI_THREAD_MULTIPLE;
    if (g_multiple && g_size > 1) g_progress = std::thread(progress_loop);
}

void finalize() {
    if (!g_active) return;
    g_active = false;
    stop_progress();
    MPI_Finalize();
}

void abort_job(int code) {
    // mpirun ends the other ranks when one exits non-zero (or dies); MPI_Abort is not needed
    // and could block on the dead rank.
    std::fflush(nullptr);
    std::_Exit(code);
}

int rank() { return g_rank; }
int size() { return g_size; }
void set_cancel_flag(const std::atomic<bool> *cancel) { g_cancel = cancel; }
void set_failure_timeout(double seconds) { g_failure_timeout = seconds; }

void allreduce_sum(double *data, size_t n) {
    if (g_size <= 1 || n == 0) return;
    const size_t bytes = n * sizeof(double);
    if (g_rank == 0) {
        std::vector<double> tmp(n);
        for (int r = 1; r < g_size; ++r) {
            recv_bytes(tmp.data(), bytes, r, TagData, "reduction");
            for (size_t i = 0; i < n; ++i) data[i] += tmp[i];
        }
        for (int r = 1; r < g_size; ++r) send_bytes(data, bytes, r, TagData, "reduction");
    } else {
        send_bytes(data, bytes, 0, TagData, "reduction");
        recv_bytes(data, bytes, 0, TagData, "reduction");
    }
}

void barrier() {
    double x = 0;
    allreduce_sum(&x, 1);
}

void broadcast(double *data, size_t n, int root) {
    if (g_size <= 1 || n == 0) return;
    if (g_rank == root) {
        for (int r = 0; r < g_size; ++r)
            if (r != root) send_bytes(data, n * sizeof(double), r, TagData, "broadcast");
    } else {
        recv_bytes(data, n * sizeof(double), root, TagData, "broadcast");
    }
}

std::vector<std::vector<uint8_t>> allgather(const std::vector<uint8_t> &mine) {
    if (g_size <= 1) return {mine};
    std::vector<std::vector<uint8_t>> all(static_cast<size_t>(g_size));
    if (g_rank == 0) {
        all[0] = mine;
        for (int r = 1; r < g_size; ++r) {
            uint64_t n = 0;
            recv_bytes(&n, sizeof n, r, TagSize, "gather");
            all[size_t(r)].resize(n);
            if (n) recv_bytes(all[size_t(r)].data(), n, r, TagData, "gather");
        }
        for (int r = 1; r < g_size; ++r)
            for (int k = 0; k < g_size; ++k) {
                const uint64_t n = all[size_t(k)].size();
                send_bytes(&n, sizeof n, r, TagSize, "gather");
                if (n) send_bytes(all[size_t(k)].data(), n, r, TagData, "gather");
            }
    } else {
        const uint64_t n = mine.size();
        send_bytes(&n, sizeof n, 0, TagSize, "gather");
        if (n) send_bytes(mine.data(), n, 0, TagData, "gather");
        for (int k = 0; k < g_size; ++k) {
            uint64_t m = 0;
            recv_bytes(&m, sizeof m, 0, TagSize, "gather");
            all[size_t(k)].resize(m);
            if (m) recv_bytes(all[size_t(k)].data(), m, 0, TagData, "gather");
        }
    }
    return all;
}

void post_partial(const Image &img, double weight, double seconds) {
    if (g_size <= 1 || g_rank == 0) return;
    std::lock_guard<std::mutex> lock(g_mutex);
    if (g_partial_req != MPI_REQUEST_NULL) {
        int flag = 0;
        check(MPI_Test(&g_partial_req, &flag, MPI_STATUS_IGNORE), "partial send");
        if (!flag) return; // the previous one is still in flight
    }
    const PartialHeader h{weight, seconds, img.width(), img.height()};
    const size_t floats = size_t(img.width()) * img.height() * 3;
    g_partial_buf.resize(sizeof h + floats * sizeof(float));
    std::memcpy(g_partial_buf.data(), &h, sizeof h);
    float *d = reinterpret_cast<float *>(g_partial_buf.data() + sizeof h);
    for (int y = 0; y < img.height(); ++y)
        for (int x = 0; x < img.width(); ++x)
            for (int c = 0; c < 3; ++c) *d++ = img.at(x, y, std::min(c, img.channels() - 1));
    if (g_partial_buf.size() > MaxMessage) return; // too large for one message: none
    check(MPI_Isend(g_partial_buf.data(), int(g_partial_buf.size()), MPI_BYTE, 0, TagPartial,
                    MPI_COMM_WORLD, &g_partial_req),
          "partial send");
}

void expect_partials(int width, int height) {
    if (g_size <= 1 || g_rank != 0) return;
    std::lock_guard<std::mutex> lock(g_mutex);
    g_inbox.assign(size_t(g_size), Inbox{});
    for (int r = 1; r < g_size; ++r) {
        g_inbox[size_t(r)].buf.resize(sizeof(PartialHeader) +
                                      size_t(width) * size_t(height) * 3 * sizeof(float));
        post_inbox(r);
    }
}

bool poll_partials(std::vector<Partial> &latest) {
    if (g_size <= 1 || g_rank != 0) return false;
    std::lock_guard<std::mutex> lock(g_mutex);
    test_inbox(g_latest);
    bool changed = false;
    if (latest.size() < g_latest.size()) latest.resize(g_latest.size());
    for (size_t r = 1; r < g_latest.size(); ++r)
        if (g_latest[r].weight > 0 && (g_latest[r].weight != latest[r].weight ||
                                       g_latest[r].seconds != latest[r].seconds)) {
            latest[r] = g_latest[r];
            changed = true;
        }
    return changed;
}

void end_partials(std::vector<Partial> &latest) {
    if (g_size <= 1) return;
    // From here on single-threaded: both threads must not test the same request.
    stop_progress();
    if (g_rank != 0) {
        const PartialHeader h{-1, 0, -1, -1};
        g_marker_buf.assign(reinterpret_cast<const char *>(&h),
                            reinterpret_cast<const char *>(&h) + sizeof h);
        MPI_Request req;
        check(MPI_Isend(g_marker_buf.data(), int(g_marker_buf.size()), MPI_BYTE, 0, TagPartial,
                        MPI_COMM_WORLD, &req),
              "partial end");
        if (g_partial_req != MPI_REQUEST_NULL) wait(g_partial_req, 0, "partial-image exchange");
        wait(req, 0, "partial-image exchange");
        return;
    }
    using clock = std::chrono::steady_clock;
    clock::time_point deadline{};
    bool have_deadline = false;
    for (;;) {
        test_inbox(g_latest);
        std::vector<int> missing;
        for (int r = 1; r < int(g_inbox.size()); ++r)
            if (!g_inbox[size_t(r)].ended) missing.push_back(r);
        // (Once the deadline has passed, ranks that said they are alive are waited for.)
        if (have_deadline && clock::now() > deadline)
            std::erase_if(missing, [](int r) { return peer_alive(r); });
        if (missing.empty() && g_inbox.size() > 1 &&
            std::any_of(g_inbox.begin() + 1, g_inbox.end(),
                        [](const Inbox &in) { return !in.ended; })) {
            std::this_thread::sleep_for(std::chrono::microseconds(200));
            continue;
        }
        if (missing.empty()) break;
        if (g_cancel && g_cancel->load()) {
            if (!have_deadline) {
                deadline = clock::now() + std::chrono::duration_cast<clock::duration>(
                                              std::chrono::duration<double>(g_failure_timeout));
                have_deadline = true;
            } else if (clock::now() > deadline) {
                std::string names;
                for (int r : missing) names += (names.empty() ? "" : ", ") + std::to_string(r);
                throw RankFailure(fmt::format("rank(s) {} did not end the partial-image exchange "
                                              "(died or hang)",
                                              names),
                                  missing);
            }
        }
        std::this_thread::sleep_for(std::chrono::microseconds(200));
    }
    g_inbox.clear();
    if (latest.size() < g_latest.size()) latest.resize(g_latest.size());
    for (size_t r = 1; r < g_latest.size(); ++r)
        if (g_latest[r].weight > 0) latest[r] = g_latest[r];
}

} // namespace speculum::dist
