#include "optim/parallel_runtime.hpp"

#include <mpi.h>

#include <HYPRE_utilities.h>
#include <cstdlib>
#include <stdexcept>

#if defined(__has_feature)
#if __has_feature(address_sanitizer)
#define IPSPH_LEAK_SANITIZER 1
#endif
#endif
#if defined(__SANITIZE_ADDRESS__) && !defined(IPSPH_LEAK_SANITIZER)
#define IPSPH_LEAK_SANITIZER 1
#endif
#ifdef IPSPH_LEAK_SANITIZER
#include <sanitizer/lsan_interface.h>

/// The sanitizer's defaults for every binary that links this file (ipsph and the tests; the
/// environment's ASAN_OPTIONS still wins). Open MPI's plug-ins keep dynamic TLS and are
/// unloaded when MPI ends; LeakSanitizer's exit-time scan of the dynamic TLS it tracked then
/// reads unloaded blocks and dies ("Tracer caught signal 11"), which happened on every run of
/// RunLinearSolve.PcgFollowsTheCholmodRunOnTheWaterDamBreak after an unrelated change moved the
/// binary's layout. Without tracking __tls_get_addr the scan skips those blocks.
extern "C" const char* __asan_default_options() { return "intercept_tls_get_addr=0"; }
#endif

namespace ipsph {

namespace {
bool started_here = false;
bool finalized_here = false;

/// Open MPI keeps (and never frees) what its start and end allocate, partly in plug-ins it
/// unloads, so no suppression can name them: in sanitized builds (the clang test build) the
/// leak checker ignores the allocations made while MPI starts and ends, and nothing else.
class LeakCheckPause {
 public:
#ifdef IPSPH_LEAK_SANITIZER
  LeakCheckPause() { __lsan_disable(); }
  ~LeakCheckPause() { __lsan_enable(); }
#else
  LeakCheckPause() {}
#endif
  LeakCheckPause(const LeakCheckPause&) = delete;
  LeakCheckPause& operator=(const LeakCheckPause&) = delete;
};

bool under_launcher() {
  return std::getenv("OMPI_COMM_WORLD_SIZE") != nullptr || std::getenv("PMI_SIZE") != nullptr;
}
}  // namespace

void ensure_parallel_runtime() {
  if (started_here && !finalized_here) return;
  const LeakCheckPause pause;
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
  const LeakCheckPause pause;
  HYPRE_Finalize();
  int finalized = 0;
  MPI_Finalized(&finalized);
  if (!finalized) MPI_Finalize();
}

ParallelRuntime::ParallelRuntime() {
  if (under_launcher()) ensure_parallel_runtime();
}

}  // namespace ipsph
