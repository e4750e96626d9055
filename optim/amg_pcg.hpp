#pragma once
// Conjugate gradients preconditioned by algebraic multigrid (hypre's BoomerAMG, one V-cycle
// per CG iteration) for a sparse SPD matrix: the solver of the iterative Newton step
// (optim/pcg_step.hpp). hypre's objects live only inside one call (RAII in amg_pcg.cpp).
//
// One MPI rank owns every row today; a distributed run would hand each rank its block of rows
// (the IJ interface already takes row ranges).

#include <Eigen/Sparse>
#include <vector>

namespace ipsph {

struct AmgPcgSettings {
  double absolute_tolerance = 0;  // stop at |b - A x|_2 <= this (> 0)
  int max_iterations = 500;
  // BoomerAMG's strength of connection: on the plain HMIS hierarchy 0.8 measured 11-14 CG
  // iterations per solve on the 12 800-particle dam break, 0.25 (hypre's 2D default) 60-140,
  // 0.5 22-27; with aggressive coarsening 0.5 took 72 against 35 at 0.8 on the 2D scaling
  // state at 99 681 particles (docs/performance.md, "Iterative path").
  double strong_threshold = 0.8;
  // Levels of aggressive coarsening at the top of the hierarchy (hypre's AggNumLevels, >= 0).
  // 1 cut the operator complexity from 3.5-3.9 to 1.4-1.5 and the time per CG iteration about
  // 3x on the 2D scaling states at 10^4-10^5 rows; CG then takes from 2 fewer to 8 more
  // iterations per solve in 2D (12 more in 3D). 0 is the plain HMIS hierarchy.
  int aggressive_levels = 1;
};

struct AmgPcgReport {
  int iterations = 0;
  bool converged = false;
  double residual_norm = 0;  // |b - A x|_2 at the end
  double setup_s = 0;        // copying A into hypre and the AMG hierarchy
  double solve_s = 0;        // the CG iterations
  std::vector<int> level_rows;  // rows of each level of the AMG hierarchy, finest first
};

/// Solves A x = b; x holds the start on entry (a warm start), the result on return. A is
/// symmetric in full storage (column-major: by symmetry its columns are its rows). Not
/// converging within max_iterations is reported, not thrown; a hypre failure throws
/// std::runtime_error.
AmgPcgReport solve_amg_pcg(const Eigen::SparseMatrix<double>& A, const Eigen::VectorXd& b,
                           Eigen::VectorXd& x, const AmgPcgSettings& settings);

}  // namespace ipsph
