#include "optim/inline_regions.hpp"

// GCC compiles `#pragma omp parallel` into a call of libgomp's GOMP_parallel(fn, data,
// threads, flags). That is how Debian's CHOLMOD opens its regions: several per supernode in
// its supernodal factorization, each guarded by an `if` on the supernode's size. A region
// with a team of one, which is what an `if` that fails or a run of one thread gives, still
// costs about 1.25 us in libgomp: the team's set-up, and a FUTEX_WAKE system call at its end
// barrier, made whether or not anyone waits. Measured by strace on the real-water dam break
// (800 particles, one thread): 122 000 futex calls in 100 steps, 96 % of them from
// cholmod_super_numeric: 12-16 % of that run's wall time (docs/performance.md).
//
// This file defines GOMP_parallel in the program itself, so the dynamic linker binds the
// calls of CHOLMOD and the BLAS to it (the executable comes first in the lookup order), and
// so do the program's own regions when GCC compiles them. It forwards to the next definition:
// libgomp's, or in the clang build libomp's GOMP compatibility entry, which the libraries
// would have bound to before. The exception is a thread where an InlineParallelRegions scope
// is alive and that is not a thread of a team of several (omp_get_num_threads() == 1). There
// the region's body is called directly: omp_get_num_threads() is 1 and omp_get_thread_num()
// is 0 inside it, so a static loop takes the whole range, and worksharing constructs,
// barriers and criticals bind to the enclosing team of one. That is what a team of one
// computes, in the same order. (CHOLMOD and OpenBLAS import only GOMP_parallel and omp_*
// queries from the runtime.)

#include <dlfcn.h>
#include <omp.h>

#include <cstdio>

namespace {

thread_local bool inline_now = false;
thread_local long inline_count = 0;

using ParallelFunction = void (*)(void (*)(void*), void*, unsigned, unsigned);

ParallelFunction next_parallel() {
  static const ParallelFunction next = [] {
    void* symbol = dlvsym(RTLD_NEXT, "GOMP_parallel", "GOMP_4.0");
    if (!symbol) symbol = dlsym(RTLD_NEXT, "GOMP_parallel");
    if (!symbol)
      std::fprintf(stderr, "ipsph: no OpenMP runtime defines GOMP_parallel after the program: "
                           "every parallel region runs on one thread\n");
    return reinterpret_cast<ParallelFunction>(symbol);
  }();
  return next;
}

}  // namespace

extern "C" void GOMP_parallel(void (*body)(void*), void* data, unsigned threads, unsigned flags) {
  const ParallelFunction next = inline_now ? nullptr : next_parallel();
  if (!next) {
    // Inline, or (never seen) no OpenMP runtime after this program: a team of one here.
    ++inline_count;
    body(data);
    return;
  }
  next(body, data, threads, flags);
}

namespace ipsph {

InlineParallelRegions::InlineParallelRegions() : previous_(inline_now) {
  // Only outside a team of several threads: in one, a body run directly would see the outer
  // team's thread count and number and do only its share of a loop (libgomp would have made
  // the nested region a team of one).
  if (omp_get_num_threads() == 1) inline_now = true;
}

InlineParallelRegions::~InlineParallelRegions() { inline_now = previous_; }

bool InlineParallelRegions::active() { return inline_now; }

long InlineParallelRegions::count() { return inline_count; }

}  // namespace ipsph
