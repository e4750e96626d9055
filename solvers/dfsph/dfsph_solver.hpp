#pragma once
// The divergence-free SPH solver (solvers/dfsph/time_step_dfsph.hpp) behind the Solver interface.

#include <memory>

#include "solvers/solver.hpp"

namespace ipsph {

template <int Dim>
std::unique_ptr<Solver<Dim>> make_dfsph_solver(World<Dim>& world, const Scene& scene,
                                               double fixed_dt);

}  // namespace ipsph
