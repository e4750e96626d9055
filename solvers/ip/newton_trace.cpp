#include "solvers/ip/newton_trace.hpp"

#include <algorithm>
#include <cstdio>
#include <iterator>

namespace ipsph {

namespace {

/// |a \ b| for sorted ranges.
template <class A, class B>
long count_difference(A a_begin, A a_end, B b_begin, B b_end) {
  long count = 0;
  while (a_begin != a_end) {
    if (b_begin == b_end || *a_begin < *b_begin) {
      ++count;
      ++a_begin;
    } else if (*b_begin < *a_begin) {
      ++b_begin;
    } else {
      ++a_begin;
      ++b_begin;
    }
  }
  return count;
}

/// What limited the accepted step length.
const char* limiter(const NewtonIteration& it) {
  if (it.alpha == 0) return "no_decrease";
  if (it.backtracks > 0) return "backtracking";
  if (it.reversal_step) return "reversal";
  if (it.extrapolation_step) return "extrapolation";
  if (it.feasible_alpha < 1) return "barrier";
  return "none";
}

}  // namespace

IterateChange IterateChangeCounter::next(const std::vector<int>& row_owner, const NeighborList& neighbors) {
  IterateChange c;
  std::vector<int> owners = row_owner;
  std::sort(owners.begin(), owners.end());
  c.active_rows = static_cast<int>(owners.size());
  if (has_previous_) {
    c.rows_entered = static_cast<int>(count_difference(owners.begin(), owners.end(), owners_.begin(), owners_.end()));
    c.rows_left = static_cast<int>(count_difference(owners_.begin(), owners_.end(), owners.begin(), owners.end()));
    if (neighbors.size() == neighbors_.size()) {
      for (int i = 0; i < neighbors.size(); ++i) {
        const auto a = neighbors.index.begin() + neighbors.offset[i];
        const auto a_end = neighbors.index.begin() + neighbors.offset[i + 1];
        const auto b = neighbors_.index.begin() + neighbors_.offset[i];
        const auto b_end = neighbors_.index.begin() + neighbors_.offset[i + 1];
        c.pairs_appeared += count_difference(a, a_end, b, b_end);
        c.pairs_vanished += count_difference(b, b_end, a, a_end);
      }
      c.pairs_appeared /= 2;  // each pair is listed by both particles
      c.pairs_vanished /= 2;
    }
  }
  owners_ = std::move(owners);
  neighbors_ = neighbors;
  has_previous_ = true;
  return c;
}

std::string newton_trace_csv(const std::vector<NewtonTraceRow>& rows) {
  std::string out =
      "step,time,dt,iteration,energy_before,energy_decrease,step_velocity,feasible_alpha,alpha,"
      "backtracks,limited_by,small_step,stop_accepted,active_rows,rows_entered,rows_left,"
      "pairs_appeared,pairs_vanished\n";
  char line[512];
  for (const NewtonTraceRow& r : rows) {
    const NewtonIteration& it = r.iteration;
    std::snprintf(line, sizeof line, "%ld,%.9g,%.9g,%d,%.17g,%.6e,%.6e,%.6g,%.6g,%d,%s,%d,%d,%d,%d,%d,%ld,%ld\n",
                  r.step, r.time, r.dt, it.iteration, it.energy_before, it.energy_before - it.energy_after,
                  it.step_norm / r.dt, it.feasible_alpha, it.alpha, it.backtracks, limiter(it), it.small ? 1 : 0,
                  it.stop_accepted ? 1 : 0, r.change.active_rows, r.change.rows_entered, r.change.rows_left,
                  r.change.pairs_appeared, r.change.pairs_vanished);
    out += line;
  }
  return out;
}

}  // namespace ipsph
