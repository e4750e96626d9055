#include "app/compare_progress.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

#include "app/text_format.hpp"

namespace ipsph {

namespace {

const double unknown = std::numeric_limits<double>::quiet_NaN();

// A redrawn line at most 5 times a second; a plain line every 5 s.
constexpr double terminal_interval = 0.2, plain_interval = 5.0;

}  // namespace

SweepEta::SweepEta(const std::vector<PlannedRun>& plan, double budget)
    : seconds_(plan.size(), -1.0), budget_(budget) {
  for (const PlannedRun& r : plan) {
    work_.push_back(std::max(r.work, 1.0));
    solver_.push_back(r.registry_solver);
  }
}

void SweepEta::finished(int run, double seconds) {
  if (run >= 0 && run < static_cast<int>(seconds_.size())) seconds_[run] = std::max(seconds, 0.0);
}

double SweepEta::rate(const std::string& solver, double running_rate,
                      const std::string& running_solver) const {
  double same_s = 0, same_w = 0, all_s = 0, all_w = 0;
  for (std::size_t k = 0; k < seconds_.size(); ++k) {
    if (seconds_[k] < 0) continue;
    all_s += seconds_[k];
    all_w += work_[k];
    if (solver_[k] == solver) {
      same_s += seconds_[k];
      same_w += work_[k];
    }
  }
  if (same_w > 0) return same_s / same_w;
  // A solver's first run says more about its next runs than other solvers' runs do.
  if (solver == running_solver && !std::isnan(running_rate)) return running_rate;
  return all_w > 0 ? all_s / all_w : running_rate;
}

double SweepEta::remaining(int run, double fraction, double seconds) const {
  const int n = static_cast<int>(work_.size());
  if (run < 0 || run >= n) return 0;
  fraction = std::clamp(fraction, 0.0, 1.0);
  const double own_rate =
      fraction > 0.02 && seconds > 0 ? seconds / (fraction * work_[run]) : unknown;
  auto cap = [&](double t) { return budget_ > 0 ? std::min(t, budget_) : t; };
  // The running run: its own pace once it has one, else that of finished runs.
  double current = std::isnan(own_rate)
                       ? rate(solver_[run], unknown, solver_[run]) * work_[run] * (1 - fraction)
                       : seconds * (1 - fraction) / fraction;
  if (budget_ > 0) current = std::min(current, std::max(budget_ - seconds, 0.0));
  double total = current;
  for (int k = run + 1; k < n; ++k)
    total += cap(rate(solver_[k], own_rate, solver_[run]) * work_[k]);
  return total;
}

std::string duration_for_people(double seconds) {
  if (!std::isfinite(seconds)) return "?";
  const long s = std::lround(std::max(seconds, 0.0));
  if (s < 60) return std::to_string(s) + " s";
  if (s < 3600) return text::format("%ld min %02ld s", s / 60, s % 60);
  return text::format("%ld h %02ld min", s / 3600, (s % 3600) / 60);
}

SweepProgress::SweepProgress(const std::vector<PlannedRun>& plan, double budget, bool enabled,
                             bool terminal, std::FILE* out)
    : eta_(plan, budget),
      enabled_(enabled),
      terminal_(terminal),
      out_(out),
      start_(Clock::now()),
      run_start_(start_) {
  for (const PlannedRun& r : plan) names_.push_back(r.name);
}

double SweepProgress::since(Clock::time_point t) const {
  return std::chrono::duration<double>(Clock::now() - t).count();
}

std::string SweepProgress::line() const {
  const int n = static_cast<int>(names_.size());
  const std::string name = index_ < n ? names_[index_] : std::string();
  const double left = eta_.remaining(index_, fraction_, since(run_start_));
  return text::format("run %d of %d: ", index_ + 1, n) + name +
         text::format(" (%.0f%%), elapsed ", 100 * fraction_) + duration_for_people(since(start_)) +
         ", ETA " +
         (std::isnan(left) ? std::string("after the first run") : duration_for_people(left));
}

void SweepProgress::show(bool force) {
  if (!enabled_) return;
  const double now = since(start_);
  if (!force && now - last_shown_ < (terminal_ ? terminal_interval : plain_interval)) return;
  last_shown_ = now;
  if (terminal_)
    std::fprintf(out_, "\r\033[K%s", line().c_str());
  else
    std::fprintf(out_, "%s\n", line().c_str());
  std::fflush(out_);
}

void SweepProgress::start_run(int index) {
  index_ = index;
  fraction_ = 0;
  run_start_ = Clock::now();
  show(terminal_);  // a log gets its next plain line on schedule
}

void SweepProgress::step(double t, double end_time) {
  fraction_ = end_time > 0 ? std::clamp(t / end_time, 0.0, 1.0) : 0.0;
  show(false);
}

void SweepProgress::finish_run(const std::string& text) {
  eta_.finished(index_, since(run_start_));
  if (!enabled_) return;
  std::fprintf(out_, "%srun %d of %d done: %s\n", terminal_ ? "\r\033[K" : "", index_ + 1,
               static_cast<int>(names_.size()), text.c_str());
  std::fflush(out_);
}

void SweepProgress::done() {
  if (enabled_ && terminal_) std::fprintf(out_, "\r\033[K");
}

}  // namespace ipsph
