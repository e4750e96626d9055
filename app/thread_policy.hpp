#pragma once
// How ipsph's OpenMP threads wait. By default libgomp lets a thread that reaches the end of a
// parallel region spin for about 300 000 iterations before it sleeps. On a machine whose other
// cores are busy that spinning takes the core from the thread that still has work (and from
// the other process), and every region waits for a scheduler time slice: the real-water dam
// break at 1 ms ran 12 to 20 times slower on two threads than on one (docs/performance.md,
// "Threads"). Sleeping at once (OMP_WAIT_POLICY=passive) costs a wake-up per region instead
// and made two threads no slower than one, busy or not.

#include <nlohmann/json.hpp>

namespace ipsph {

/// libgomp reads OMP_WAIT_POLICY and GOMP_SPINCOUNT when it is loaded, before main, so a
/// setenv in main is too late: when neither is set, this sets OMP_WAIT_POLICY=passive and
/// executes the program again (/proc/self/exe, the same arguments; once, as the variable is
/// then set). It returns only when the user set either variable, or when the exec failed (the
/// run then goes on under libgomp's default, which the summary reports).
void use_passive_wait_unless_set(char** argv);

/// The wait settings this process was started with, for summary.json: OMP_WAIT_POLICY and
/// GOMP_SPINCOUNT as libgomp read them (null when unset: libgomp's default).
nlohmann::json omp_wait_settings();

}  // namespace ipsph
