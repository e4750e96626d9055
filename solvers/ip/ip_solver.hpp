#pragma once
// The IP solver (docs/design.md §1-2): one implicit Euler step = one minimization of the
// incremental potential by projected Newton (or NLopt's L-BFGS, for comparison), after a
// split implicit viscosity solve.

#include <memory>

#include "solvers/solver.hpp"

namespace ipsph {

template <int Dim>
std::unique_ptr<Solver<Dim>> make_ip_solver(World<Dim>& world, const Scene& scene, double dt);

}  // namespace ipsph
