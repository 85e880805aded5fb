// core/distributed.h without MPI (SPECULUM_MPI off): one rank, the collectives are no-ops.
#include "speculum/core/distributed.h"

#include <cstdio>
#include <cstdlib>

namespace speculum::dist {

bool compiled_with_mpi() { return false; }
void init(int &, char **&) {
    // Started by mpirun without MPI support: every process would render the whole image alone.
    const char *n = std::getenv("OMPI_COMM_WORLD_SIZE");
    if (!n) n = std::getenv("PMI_SIZE");
    if (n && std::atoi(n) > 1)
        std::fprintf(stderr, "warning: this speculum was built without MPI (SPECULUM_MPI=OFF): "
                             "each of the %s processes renders the whole image on its own\n",
                     n);
}
void finalize() {}
void abort_job(int code) { std::_Exit(code); }
int rank() { return 0; }
int size() { return 1; }
void set_cancel_flag(const std::atomic<bool> *) {}
void set_failure_timeout(double) {}
void barrier() {}
void allreduce_sum(double *, size_t) {}
void broadcast(double *, size_t, int) {}
std::vector<std::vector<uint8_t>> allgather(const std::vector<uint8_t> &mine) { return {mine}; }
void post_partial(const Image &, double, double) {}
void expect_partials(int, int) {}
bool poll_partials(std::vector<Partial> &) { return false; }
void end_partials(std::vector<Partial> &) {}

} // namespace speculum::dist
