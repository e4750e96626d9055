// ipsph_bench's main: the run-time defaults `ipsph` itself starts with (app/thread_policy.hpp:
// passive OpenMP waits, no team beyond the usable cores, huge pages for large factors), so that
// a benchmark measures what a user's run gets. Without them the 10^5-unknown Schur
// factorization took 10.9 s of wall time for 2.3 s of CPU on 2 cores (CHOLMOD's teams of 4
// spinning), against 2.3 s with them.
#include <benchmark/benchmark.h>

#include "app/thread_policy.hpp"

int main(int argc, char** argv) {
  ipsph::restart_with_runtime_defaults(argv);  // first: it may execute the program again
  benchmark::Initialize(&argc, argv);
  if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 1;
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
