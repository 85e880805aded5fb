#pragma once
// Distributed rendering (issue 11): one render across the ranks of an MPI job
// (`mpirun -n N speculum render ...`). This header is the whole interface; MPI itself stays in
// core/distributed_mpi.cpp, compiled only with the CMake option SPECULUM_MPI (otherwise
// core/distributed_serial.cpp: one rank, every collective a no-op), so no other file includes
// <mpi.h> and the single-process build has no MPI dependency.
//
// How the integrators use it (details in the drivers):
//   - path, bdpt, ptracer (integrator.cpp, splat_driver.cpp): passes are dealt round-robin,
//     pass p to rank p mod N. A sample is a function of (seed, pixel, sample index) only, so the
//     N-rank render draws exactly the samples of the 1-rank render; the film sums, splat sums
//     and sample counts are summed over the ranks at the end (allreduce_sum). The images agree
//     up to floating-point summation order (and bit for bit with N = 1).
//   - pssmlt, mlt, erpt and their manifold variants (markov_driver.cpp): every rank draws its
//     share of the bootstrap samples with its own stream (rank_seed), the luminance sums and
//     counts are summed (so b uses all ranks' samples) and the candidate seeds gathered in rank
//     order, so every rank selects the same start states; work unit u of run_markov_chains runs
//     on rank u mod N; the splat sums and step counts are summed at the end. Same image in
//     expectation as one process, with another random stream (the bootstrap's).
//   - Every rank ends with the same summed image; only rank 0 writes it (app/main.cpp).
//
// Collectives are deterministic (sums at rank 0 in rank order, then broadcast): a fixed seed
// gives the same image bit for bit for a fixed rank and thread count. All calls come from the
// thread that called init(), except the partial-image progress thread of distributed_mpi.cpp
// (MPI_THREAD_MULTIPLE).
//
// Fault handling (Open MPI 4.1 has no ULFM: when a rank dies, mpirun sends SIGTERM to the other
// ranks and SIGKILL one second later; a communicator cannot survive it). Two layers:
//   1. Periodic partial images: between passes (rounds for the Markov chains) every
//      `reduce interval` seconds each rank posts its image so far and its weight (samples) to
//      rank 0 with a non-blocking send (post_partial); rank 0 has a receive posted for every
//      rank at all times, so it never waits for one, and keeps the latest of every rank
//      (poll_partials; a partial is one or two intervals old, as a send progresses when its
//      sender next calls MPI), combines them with its own and writes the output file atomically
//      (temporary + rename). So the file on disk is always a valid image of all ranks' work up
//      to the last exchange, even if rank 0 is SIGKILLed.
//   2. The collectives poll (MPI_Test) instead of blocking. Once the render is cancelled (the
//      SIGTERM of mpirun, or Ctrl-C) every rank's progress thread tells its peers that it is
//      alive, and a collective waits at most `failure_timeout` seconds for a rank that did not:
//      such a rank is reported dead by throwing RankFailure, which names it (ranks that are
//      alive but slow to finish their block are waited for); rank 0 then writes its last combined image once more and exits non-zero
//      within mpirun's one-second grace period.

#include <atomic>
#include <cstddef>
#include <cstdint>
#include <stdexcept>
#include <string>
#include <vector>

namespace speculum {

class Image;

namespace dist {

/// A collective that could not complete because ranks did not take part (they died).
class RankFailure : public std::runtime_error {
public:
    RankFailure(const std::string &what, std::vector<int> ranks)
        : std::runtime_error(what), m_ranks(std::move(ranks)) {}
    const std::vector<int> &ranks() const { return m_ranks; }

private:
    std::vector<int> m_ranks;
};

/// Whether this build has MPI (SPECULUM_MPI).
bool compiled_with_mpi();

/// Joins the MPI job if the process was started by an MPI launcher (mpirun sets
/// OMPI_COMM_WORLD_SIZE, PMI_SIZE or PMIX_RANK); otherwise, and in builds without MPI, the
/// process is rank 0 of 1 and nothing is initialised. Call once, first thing in main().
void init(int &argc, char **&argv);
/// Leaves the MPI job (MPI_Finalize) after a normal end; a no-op without init().
void finalize();
/// Ends the whole job at once (MPI_Abort), e.g. after a rank failure; else std::_Exit.
[[noreturn]] void abort_job(int code);

/// This process's rank and the job's rank count (0 and 1 without MPI).
int rank();
int size();
inline bool is_root() { return rank() == 0; }
inline bool distributed() { return size() > 1; }

/// The cancel flag the collectives watch (see the file comment); null: never time out.
void set_cancel_flag(const std::atomic<bool> *cancel);
/// Seconds a collective waits for missing ranks once cancelled (default 0.4).
void set_failure_timeout(double seconds);

/// Waits until every rank has arrived.
void barrier();
/// Element-wise sum over the ranks, the result on every rank; summed at rank 0 in rank order
/// (deterministic). Counts (integers below 2^53) go through it exactly as doubles.
void allreduce_sum(double *data, size_t n);
inline void allreduce_sum(std::vector<double> &v) { allreduce_sum(v.data(), v.size()); }
/// Sum of one value over the ranks.
double sum(double x);
uint64_t sum(uint64_t x);
/// `data` of rank `root` copied to every rank.
void broadcast(double *data, size_t n, int root = 0);
/// Every rank's bytes, in rank order, on every rank.
std::vector<std::vector<uint8_t>> allgather(const std::vector<uint8_t> &mine);

/// A rank's seed for a per-rank random stream: `seed` itself on rank 0 (so one rank renders
/// exactly as a single process), a hash of (seed, rank) on the others.
uint64_t rank_seed(uint64_t seed, int rank);
inline uint64_t rank_seed(uint64_t seed) { return rank_seed(seed, rank()); }

/// The share [begin, end) of `count` items of rank `r`: contiguous, sizes differing by <= 1.
std::pair<uint64_t, uint64_t> share(uint64_t count, int r);

// --- Partial images (fault handling, layer 1) -------------------------------------------------

/// A rank's latest image and its weight (samples, steps: what it averages over).
struct Partial {
    int rank = 0;
    double weight = 0;
    double seconds = 0;
    int width = 0, height = 0;
    std::vector<float> rgb;
};

/// Non-root ranks: sends `img` (its rgb channels) and `weight` to rank 0 without blocking; if
/// the previous one is still in flight this one is dropped (rank 0 keeps the older one).
void post_partial(const Image &img, double weight, double seconds);
/// Rank 0: prepares to receive partial images of `width` x `height` pixels (call before the
/// render, on every rank; a no-op on the others).
void expect_partials(int width, int height);
/// Rank 0: receives the partials that have arrived, keeping the latest of every rank (index =
/// rank; weight 0 = none yet). Returns whether something new arrived.
bool poll_partials(std::vector<Partial> &latest);
/// The end of the exchange: non-root ranks post a final marker (and wait for their sends),
/// rank 0 drains partials until every rank's marker has arrived. Call on every rank after the
/// render, before the final barrier.
void end_partials(std::vector<Partial> &latest);
/// The weighted mean of `own` (weight `own_weight`) and the partials of the other ranks: an
/// image of all ranks' work (each rank's image is an unbiased estimate with `weight` samples).
Image combine_partials(const Image &own, double own_weight, const std::vector<Partial> &others);

} // namespace dist
} // namespace speculum
