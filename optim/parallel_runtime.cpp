#include "optim/parallel_runtime.hpp"

#include <mpi.h>

#include <HYPRE_utilities.h>
#include <cstdlib>
#include <stdexcept>

namespace ipsph {

namespace {
bool started_here = false;
bool finalized_here = false;

bool under_launcher() {
  return std::getenv("OMPI_COMM_WORLD_SIZE") != nullptr || std::getenv("PMI_SIZE") != nullptr;
}
}  // namespace

void ensure_parallel_runtime() {
  if (started_here && !finalized_here) return;
  int running = 0;
  MPI_Initialized(&running);
  if (!running) {
    if (finalized_here) throw std::runtime_error("MPI was already finalized");
    // A singleton without mpirun: Open MPI's isolated singleton skips the run-time daemon it
    // would otherwise fork (0.35 s instead of 1 s to start, measured), which one process does
    // not need. A value the user set wins.
    if (!under_launcher()) setenv("OMPI_MCA_ess_singleton_isolated", "1", 0);
    int provided = 0;
    if (MPI_Init_thread(nullptr, nullptr, MPI_THREAD_FUNNELED, &provided) != MPI_SUCCESS)
      throw std::runtime_error("MPI_Init_thread failed");
  }
  HYPRE_Init();
  started_here = true;
  std::atexit(finalize_parallel_runtime);
}

void finalize_parallel_runtime() {
  if (!started_here || finalized_here) return;
  finalized_here = true;
  HYPRE_Finalize();
  int finalized = 0;
  MPI_Finalized(&finalized);
  if (!finalized) MPI_Finalize();
}

ParallelRuntime::ParallelRuntime() {
  if (under_launcher()) ensure_parallel_runtime();
}

}  // namespace ipsph
