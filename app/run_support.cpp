#include "app/run_support.hpp"

#include <sys/resource.h>
#include <unistd.h>

#include <cstdio>
#include <cstring>

namespace ipsph {

namespace fs = std::filesystem;

Progress::Progress(bool enabled, double plain_interval)
    : enabled_(enabled), terminal_(isatty(STDERR_FILENO) != 0), interval_(plain_interval) {}

void Progress::update(double t, double end, long steps, double wall, double newton_iterations) {
  if (!enabled_) return;
  if (wall - last_ < (terminal_ ? 0.2 : interval_)) return;
  last_ = wall;
  const double eta = t > 0 ? wall * (end - t) / t : 0.0;
  char newton[48] = "";
  if (newton_iterations >= 0)
    std::snprintf(newton, sizeof newton, "   newton %.0f", newton_iterations);
  std::fprintf(stderr, "%s  t = %.4f / %.4f s   steps %ld%s   wall %.1f s   ETA %.1f s%s",
               terminal_ ? "\r" : "", t, end, steps, newton, wall, eta, terminal_ ? "   " : "\n");
  std::fflush(stderr);
  written_ = true;
}

void Progress::done() {
  if (enabled_ && terminal_ && written_) std::fprintf(stderr, "\n");
}

namespace {

volatile std::sig_atomic_t received_signal = 0;

extern "C" void on_interrupt(int signal_number) {
  if (received_signal != 0) {
    // A second signal: the user insists. End now, as without the guard.
    std::signal(signal_number, SIG_DFL);
    std::raise(signal_number);
    return;
  }
  received_signal = signal_number;
}

}  // namespace

InterruptGuard::InterruptGuard() {
  struct sigaction action;
  std::memset(&action, 0, sizeof action);
  action.sa_handler = on_interrupt;
  sigemptyset(&action.sa_mask);
  action.sa_flags = SA_RESTART;  // writes in progress are not cut by EINTR
  sigaction(SIGINT, &action, &old_int_);
  sigaction(SIGTERM, &action, &old_term_);
}

InterruptGuard::~InterruptGuard() {
  sigaction(SIGINT, &old_int_, nullptr);
  sigaction(SIGTERM, &old_term_, nullptr);
}

int InterruptGuard::signal_received() { return received_signal; }
void InterruptGuard::reset() { received_signal = 0; }

namespace {

/// `name` or a temp file of it (name.tmp.<pid>, see write_file_atomic).
bool is_output_name(const std::string& file, const std::string& name) {
  return file == name || file.rfind(name + ".tmp.", 0) == 0;
}

bool is_frame_name(const std::string& file) {
  return file.rfind("frame_", 0) == 0 && file.find(".vtu") != std::string::npos;
}

void remove_matching(const fs::path& folder, const fs::path& prefix, bool frames,
                     std::vector<std::string>& removed) {
  static const char* const names[] = {"summary.json", "steps.csv", "particles.pvd",
                                      "checkpoint.cbor"};
  std::error_code ec;
  if (!fs::is_directory(folder, ec)) return;
  for (const fs::directory_entry& entry : fs::directory_iterator(folder, ec)) {
    if (!entry.is_regular_file(ec)) continue;
    const std::string file = entry.path().filename().string();
    bool ours = frames && is_frame_name(file);
    for (const char* name : names) ours = ours || (!frames && is_output_name(file, name));
    if (ours && fs::remove(entry.path(), ec)) removed.push_back((prefix / file).string());
  }
}

}  // namespace

std::vector<std::string> clear_run_outputs(const fs::path& folder) {
  std::vector<std::string> removed;
  remove_matching(folder, "", false, removed);
  remove_matching(folder / "frames", "frames", true, removed);
  std::error_code ec;
  if (fs::is_directory(folder / "frames", ec) && fs::is_empty(folder / "frames", ec))
    fs::remove(folder / "frames", ec);
  return removed;
}

double peak_memory_mib() {
  struct rusage usage;
  if (getrusage(RUSAGE_SELF, &usage) != 0) return 0;
  return static_cast<double>(usage.ru_maxrss) / 1024.0;  // ru_maxrss is in KiB on Linux
}

}  // namespace ipsph
