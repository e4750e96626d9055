#include "app/thread_policy.hpp"

#include <sched.h>
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <sstream>
#include <thread>

namespace ipsph {

namespace {

const char* const wait_policy_variable = "OMP_WAIT_POLICY";
const char* const spin_count_variable = "GOMP_SPINCOUNT";
const char* const thread_limit_variable = "OMP_THREAD_LIMIT";
const char* const tunables_variable = "GLIBC_TUNABLES";

nlohmann::json variable_or_null(const char* name) {
  const char* value = std::getenv(name);
  return value ? nlohmann::json(value) : nlohmann::json(nullptr);
}

std::optional<CpuTicks> read_cpu_ticks() {
  std::ifstream in("/proc/stat");
  std::string line;
  if (!std::getline(in, line)) return std::nullopt;
  return parse_cpu_ticks(line);
}

int affinity_cores() {
  cpu_set_t set;
  if (sched_getaffinity(0, sizeof set, &set) == 0) return std::max(1, CPU_COUNT(&set));
  return std::max(1L, sysconf(_SC_NPROCESSORS_ONLN));
}

std::string& recorded_choice() {
  static std::string choice;
  return choice;
}

}  // namespace

std::string tunables_with_huge_pages(const char* user) {
  const std::string huge_pages = "glibc.malloc.hugetlb=1";
  if (user == nullptr || *user == '\0') return huge_pages;
  const std::string tunables = user;
  // The user's own choice of the tunable stands; any other tunable keeps its value beside ours.
  if (tunables.find("glibc.malloc.hugetlb=") != std::string::npos) return tunables;
  return tunables + ":" + huge_pages;
}

void restart_with_runtime_defaults(char** argv) {
  if (std::getenv(wait_policy_variable) || std::getenv(spin_count_variable)) return;
  const std::string cores = std::to_string(affinity_cores());
  const std::string tunables = tunables_with_huge_pages(std::getenv(tunables_variable));
  if (setenv(wait_policy_variable, "passive", 1) != 0 ||
      setenv(thread_limit_variable, cores.c_str(), 0) != 0 ||
      setenv(tunables_variable, tunables.c_str(), 1) != 0)
    return;
  execv("/proc/self/exe", argv);
  // The exec failed (no /proc): this process keeps the libraries' defaults; say so honestly.
  unsetenv(wait_policy_variable);
}

nlohmann::json omp_wait_settings() {
  return {{wait_policy_variable, variable_or_null(wait_policy_variable)},
          {spin_count_variable, variable_or_null(spin_count_variable)}};
}

nlohmann::json runtime_environment() {
  return {{thread_limit_variable, variable_or_null(thread_limit_variable)},
          {tunables_variable, variable_or_null(tunables_variable)}};
}

std::optional<CpuTicks> parse_cpu_ticks(const std::string& proc_stat_text) {
  std::istringstream in(proc_stat_text);
  std::string label;
  unsigned long long field[8] = {};
  if (!(in >> label) || label != "cpu") return std::nullopt;
  for (unsigned long long& f : field)
    if (!(in >> f)) return std::nullopt;
  // user nice system idle iowait irq softirq steal
  CpuTicks ticks;
  ticks.busy = field[0] + field[2] + field[5] + field[6] + field[7];
  for (unsigned long long f : field) ticks.total += f;
  return ticks;
}

int threads_for_load(int cores, double busy_elsewhere) {
  if (cores < 1) return 1;
  if (!std::isfinite(busy_elsewhere) || busy_elsewhere < 0) return cores;
  // A core counts as taken once 15 % of it is busy: a busy loop sharing its core with niced
  // compiles showed as 0.27 to 0.8 busy, and a thread too many cost up to 1.9 times one
  // thread's time where one too few costs at most a factor 2 at large sizes on an idle
  // machine (docs/performance.md, "Threads").
  const double left = std::floor(static_cast<double>(cores) - busy_elsewhere + 0.15);
  return static_cast<int>(std::clamp(left, 1.0, static_cast<double>(cores)));
}

int default_thread_count(std::string& why, double sample_seconds) {
  const int cores = affinity_cores();
  const std::optional<CpuTicks> before = read_cpu_ticks();
  std::this_thread::sleep_for(std::chrono::duration<double>(sample_seconds));
  const std::optional<CpuTicks> after = read_cpu_ticks();
  const long online = std::max(1L, sysconf(_SC_NPROCESSORS_ONLN));
  if (!before || !after || after->total <= before->total) {
    why = "all " + std::to_string(cores) + " cores (no /proc/stat)";
    return cores;
  }
  // Busy cores over the whole machine, scaled from the online CPUs /proc/stat counts.
  const double busy = static_cast<double>(online) *
                      static_cast<double>(after->busy - before->busy) /
                      static_cast<double>(after->total - before->total);
  const int threads = threads_for_load(cores, busy);
  char text[120];
  std::snprintf(text, sizeof text, "load: %.2f of %d cores busy with un-niced work elsewhere", busy,
                static_cast<int>(online));
  why = text;
  return threads;
}

int threads_for_size(const SizeEstimate& size, std::string& why) {
  const double pairs = size.neighbour_pairs;
  if (!(pairs > 0) || pairs >= one_thread_below_pairs) return -1;
  char text[160];
  std::snprintf(text, sizeof text, "size: %.0f fluid particles, %.0f neighbour pairs, below %.0f: one thread",
                size.fluid, pairs, one_thread_below_pairs);
  why = text;
  return 1;
}

void note_thread_choice(const std::string& why) { recorded_choice() = why; }
const std::string& thread_choice() { return recorded_choice(); }

}  // namespace ipsph
