#pragma once
// How many OpenMP threads ipsph runs and how they wait, when the user does not say. By default
// libgomp lets a thread that reaches the end of a parallel region spin for about 300 000
// iterations before it sleeps. On a machine whose other cores are busy that spinning takes the
// core from the thread that still has work, and every region waits for a scheduler time
// slice: the real-water dam break at 1 ms ran 12 to 20 times slower on two threads than on one
// (docs/performance.md, "Threads"). Sleeping at once (OMP_WAIT_POLICY=passive) removed that;
// what was left (two threads up to 2 times slower than one under a heavy un-niced load) is
// why the default thread count also leaves out the cores other processes keep busy.

#include <nlohmann/json.hpp>
#include <optional>
#include <string>

#include "scenes/scene_size.hpp"

namespace ipsph {

/// libgomp reads OMP_WAIT_POLICY, GOMP_SPINCOUNT and OMP_THREAD_LIMIT, and glibc's malloc reads
/// GLIBC_TUNABLES, when they are loaded, before main, so a setenv in main is too late. When
/// neither wait variable is set, this sets the run-time defaults below (each only if the user
/// did not set it) and executes the program again (/proc/self/exe, the same arguments; once,
/// as the wait policy is then set):
///  - OMP_WAIT_POLICY=passive: a thread that ends a region sleeps at once instead of spinning;
///  - OMP_THREAD_LIMIT = the cores of the affinity mask: a library's own num_threads clause
///    (CHOLMOD asks for 4) cannot put more threads than cores on the machine;
///  - GLIBC_TUNABLES=glibc.malloc.hugetlb=1: malloc asks for transparent huge pages, so the
///    factor of a large CHOLMOD factorization takes 2 MiB pages (fewer page faults and TLB
///    misses; 5.7 -> 4.0-4.7 s on a 10^5-particle IP step, docs/performance.md "Threads"),
///    added to the user's own tunables unless they set this one (tunables_with_huge_pages).
/// It returns only when the user set a wait variable, or when the exec failed (the run then
/// goes on under the libraries' defaults, which the summary reports).
void restart_with_runtime_defaults(char** argv);
/// GLIBC_TUNABLES for the restart from the user's value (null or empty: unset): theirs with
/// glibc.malloc.hugetlb=1 added, unless they set glibc.malloc.hugetlb themselves.
std::string tunables_with_huge_pages(const char* user);

/// The settings this process was started with, for summary.json: OMP_WAIT_POLICY and
/// GOMP_SPINCOUNT as libgomp read them (null when unset: libgomp's default).
nlohmann::json omp_wait_settings();
/// OMP_THREAD_LIMIT and GLIBC_TUNABLES as this process was started with (null when unset).
nlohmann::json runtime_environment();

/// Busy and total ticks of /proc/stat's first line ("cpu user nice system idle iowait irq
/// softirq steal ..."). Busy is user + system + irq + softirq + steal: niced work is left out,
/// as the scheduler gives it a small share beside ours (nice 10: a tenth).
struct CpuTicks {
  unsigned long long busy = 0, total = 0;
};
std::optional<CpuTicks> parse_cpu_ticks(const std::string& proc_stat_text);

/// The thread count for `cores` usable cores of which other processes keep `busy_elsewhere`
/// busy: the cores left, a core counting as taken once more than 15 % of it is busy; at
/// least 1 and at most `cores`.
int threads_for_load(int cores, double busy_elsewhere);

/// Below this many neighbour pairs (the scene size estimate's, fluid and boundary samples) the
/// default is one thread, whatever the load. A second thread made the 2D dam break slower at 800
/// particles (19 000 pairs: IP 1.08x, WCSPH 1.35x, DFSPH 1.34x the one-thread time on an idle
/// 2-core machine), was level for IP at 3 200 (57 000 pairs) and faster for WCSPH there, and
/// faster for IP and WCSPH on the 1 024-particle 3D dam break (510 000 pairs, its walls
/// dense with samples) (docs/performance.md, "Threads").
inline constexpr double one_thread_below_pairs = 30000;
/// The default for a scene of the given size estimate, or -1 where the size does not decide
/// (then default_thread_count does; also for an estimate of nothing, size unknown). `why`
/// receives the reason.
int threads_for_size(const SizeEstimate& size, std::string& why);

/// The default thread count when neither --threads nor OMP_NUM_THREADS says: threads_for_load
/// over the cores of the affinity mask, with the busy cores sampled from /proc/stat over
/// `sample_seconds` while this process sleeps. `why` receives how it was chosen.
int default_thread_count(std::string& why, double sample_seconds = 0.2);

/// How the run's thread count was chosen ("--threads", "OMP_NUM_THREADS", or the load seen),
/// recorded by main and written to summary.json; empty when nothing was recorded.
void note_thread_choice(const std::string& why);
const std::string& thread_choice();

}  // namespace ipsph
