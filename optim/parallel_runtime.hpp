#pragma once
// MPI and hypre for the iterative Newton step (optim/pcg_step.hpp). Debian's hypre is an MPI
// build, so MPI must be running before the first hypre call, and be finalized once at exit.
//
// A plain single-process run needs no mpirun: MPI starts as a singleton. It starts on first
// use, not at program start, because a singleton MPI_Init costs 0.3-1 s of wall time (measured
// on Open MPI 4.1), which every run on the direct path (and every test process) would pay for
// nothing. Under a launcher (mpirun sets OMPI_COMM_WORLD_SIZE or PMI_SIZE) it starts at once.
// No MPI header leaks from here: the direct path stays free of it.

namespace ipsph {

/// Starts MPI (thread level funneled: OpenMP threads inside hypre, MPI calls from one thread)
/// and hypre if they are not running. Idempotent. Throws std::runtime_error if MPI cannot start.
void ensure_parallel_runtime();

/// Finalizes hypre and MPI if this process started them. Idempotent; also registered with
/// std::atexit by the first start, for executables without a ParallelRuntime.
void finalize_parallel_runtime();

/// The executables' RAII owner (app/main.cpp, the test main): starts the runtime at once under
/// a launcher, finalizes it at scope exit.
class ParallelRuntime {
 public:
  ParallelRuntime();
  ~ParallelRuntime() { finalize_parallel_runtime(); }
  ParallelRuntime(const ParallelRuntime&) = delete;
  ParallelRuntime& operator=(const ParallelRuntime&) = delete;
};

}  // namespace ipsph
