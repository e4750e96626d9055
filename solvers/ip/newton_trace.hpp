#pragma once
// Diagnostics of the IP solver's Newton iterations (scene field solvers.ip.trace_newton):
// one row per iteration with the line search's outcome (optim's NewtonIteration) and what
// changed on the energy side between iterates: the bulk rows that entered or left the
// active set, and the neighbour pairs that appeared or vanished. Written as newton_trace.csv.

#include <string>
#include <vector>

#include "optim/projected_newton.hpp"
#include "sph/neighbor_search.hpp"

namespace ipsph {

/// How the energy side changed between two consecutive Newton linearization points.
struct IterateChange {
  int active_rows = 0, rows_entered = 0, rows_left = 0;
  long pairs_appeared = 0, pairs_vanished = 0;
};

/// Counts the changes from one linearization point to the next within a time step.
class IterateChangeCounter {
 public:
  /// Forgets the previous iterate (a new step begins).
  void reset() { has_previous_ = false; }
  /// Compares the rows' owners (sorted) and the fluid neighbour lists with the previous call's.
  IterateChange next(const std::vector<int>& row_owner, const NeighborList& neighbors);

 private:
  bool has_previous_ = false;
  std::vector<int> owners_;
  NeighborList neighbors_;
};

struct NewtonTraceRow {
  long step = 0;
  double time = 0, dt = 0;
  NewtonIteration iteration;
  IterateChange change;
};

/// The CSV text of a trace (header + one line per row).
std::string newton_trace_csv(const std::vector<NewtonTraceRow>& rows);

}  // namespace ipsph
