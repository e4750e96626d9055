#pragma once
// The WCSPH baseline (solvers/wcsph/time_step_wcsph.hpp) behind the Solver interface.

#include <memory>

#include "solvers/solver.hpp"

namespace ipsph {

template <int Dim>
std::unique_ptr<Solver<Dim>> make_wcsph_solver(World<Dim>& world, const Scene& scene, double fixed_dt);

}  // namespace ipsph
