#pragma once
// The run loop's view of an explicit solver's step (solvers/solver.hpp).

#include "solvers/solver.hpp"
#include "solvers/sph_step/explicit_terms.hpp"

namespace ipsph {

/// The common figures of the step that ended at time t_end; a non-finite state fails the run.
inline StepResult step_result(const ExplicitStepStats& s, double t_end) {
  StepResult r;
  r.finite = s.finite;
  r.max_density_error = s.max_density_error;
  r.mean_density_error = s.mean_density_error;
  r.max_speed = s.max_speed;
  r.penetrations = s.penetrations;
  if (!s.finite) {
    r.failed = true;
    r.message = "non-finite particle state at t = " + std::to_string(t_end) + " s";
  }
  return r;
}

}  // namespace ipsph
