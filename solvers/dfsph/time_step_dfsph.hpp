#pragma once
// Divergence-free SPH (DFSPH): Bender & Koschier, "Divergence-free smoothed particle
// hydrodynamics", SCA 2015, and "Divergence-free SPH for incompressible and viscous fluids",
// IEEE TVCG 23(3), 2017; the reference implementation is SPlisHSPlasH's TimeStepDFSPH.
//
// A step from x^n, v^n (docs/solver.md, section DFSPH):
//  1. neighbours and densities rho_i at x^n, and the factors alpha_i below;
//  2. divergence solve: v is corrected until the mean predicted compression rate
//     max(D rho_i / Dt, 0) / rho0 times h is below max_divergence_error;
//  3. non-pressure forces (gravity, Monaghan's artificial and Morris's laminar viscosity, the
//     terms WCSPH uses), v* = v + h a;
//  4. constant-density solve: v* is corrected until the mean predicted compression
//     max(rho*_i / rho0 - 1, 0), rho*_i = rho_i + h D rho_i / Dt, is below max_density_error;
//  5. the approach to any collider face that would end closer than s/4 is removed (a contact:
//     the samples alone let a particle short of neighbours reach the wall, time_step_dfsph.cpp);
//  6. x^{n+1} = x^n + h v^{n+1} (optionally XSPH-smoothed); a step whose positions end above
//     max_density_error is undone and taken as two halves (recursively, at most 16 pieces).
// Both solves are Jacobi iterations on a per-particle stiffness kappa_i >= 0 that only add
// where a particle is predicted compressed, warm-started with what the previous step's
// iterations added (as the reference implementation does). The pressure acceleration is symmetric,
//   a_i = - sum_j V_j (kappa_i + kappa_j) grad W_ij - sum_b V_b (kappa_i + kappa_b) grad W_ib,
// V = m / rho0, kappa_b of a boundary sample (Akinci et al. 2012) extrapolated from the fluid
// around it, kappa_b = sum_i w_ib kappa_i + G_b (Shepard weights w_ib = W_ib / sum_i W_ib and
// the hydrostatic part G_b = sum_i w_ib g . (x_b - x_i) >= 0, applied with gravity; Adami et
// al. 2012, Band et al. 2018; time_step_dfsph.cpp says why). kappa_i = rho0 p_i /
// rho_i^2. DFSPH has no equation of state: the pressure it writes (frames, metrics) is the
// kernel average (Shepard: sum_j W_ij q_j / sum_j W_ij over the fluid around i, i included) of
// q_i = rho_i^2 kappa_bar_i / rho0, kappa_bar the mean over the report interval (the steps
// since the last evaluate()) of both solves' kappa weighted by the step (each is a pressure
// impulse: the mean is what balances gravity in a still tank, where one step's kappa swings
// with the warm start); q is 0 where no solve acted.
// alpha_i is the diagonal of that Jacobi system, samples included (without what kappa_i does
// to a neighbour through a sample both see):
//   1 / alpha_i = (g_f + g_b + g_e) . (g_f + g_b) + sum_j |V_j grad W_ij|^2,
//   g_f = sum_j V_j grad W_ij, g_b = sum_b V_b grad W_ib, g_e = sum_b w_ib V_b grad W_ib.

#include <limits>
#include <nlohmann/json.hpp>
#include <vector>

#include "scenes/scene.hpp"  // DfsphSettings: the scene's section solvers.dfsph
#include "solvers/sph_step/explicit_terms.hpp"
#include "solvers/sph_step/neighborhood.hpp"
#include "sph/world.hpp"

namespace ipsph {

/// The density errors are those of the positions after the step (recomputed from them).
struct DfsphStepStats : ExplicitStepStats {
  double predicted_density_error = 0;  // where the constant-density solve stopped
  double divergence_error = 0;         // where the divergence solve stopped
  int pressure_iterations = 0, divergence_iterations = 0;
  bool pressure_cap_hit = false, divergence_cap_hit = false;
  int density_corrections = 0;  // re-solves after the density check of the new positions
  int wall_contacts = 0;        // particles whose approach to a wall the step removed
  int substeps = 1;             // the step was taken in this many pieces ...
  int rejected = 0;             // ... after this many attempts above the tolerance
};

template <int Dim>
class TimeStepDfsph {
 public:
  /// step_cap bounds the step where the CFL condition does not (the scene's output interval).
  TimeStepDfsph(World<Dim>& world, const DfsphSettings& settings, double step_cap);

  /// h = cfl s / max_i |v_i + h' a_i| (a: the last step's non-pressure acceleration, h' its
  /// step), at most max_dt; after a step that had to be halved, at most its last piece, the
  /// limit growing by half of itself per step.
  double stable_dt();

  /// Advances the world by dt from simulated time t (colliders at t + dt at the end), in
  /// halves (recursively, up to 2^max_halvings pieces) where a whole step ends above the
  /// tolerance.
  DfsphStepStats step(double t, double dt);

  /// Density of the current state and the mean pressure since the previous call, kernel-
  /// averaged over the fluid around each particle (see above); particle_pressure, if given,
  /// receives the per-particle value before the average.
  void evaluate(std::vector<double>& density, std::vector<double>& pressure,
                std::vector<double>* particle_pressure = nullptr);

  double sound_speed() const { return sound_speed_; }

  /// What the next step depends on beyond the world's particles (warm starts, the pressure
  /// average, the CFL and step-limit history), for a checkpoint: load_state on a stepper built
  /// for the same scene, with the world restored, continues bit for bit.
  nlohmann::json save_state() const;
  void load_state(const nlohmann::json& state);

 private:
  /// Which of the two solves an iteration serves.
  enum class Solve { divergence, density };

  /// What a rejected attempt restores.
  struct Saved {
    Points<Dim> position, velocity, acceleration;
    std::vector<double> kappa_divergence, pressure_warm, impulse;
    double impulse_time, last_dt;
  };
  static constexpr int max_halvings = 4;

  Saved save() const;
  void restore(const Saved& saved);
  DfsphStepStats advance(double t, double dt, int halvings);
  DfsphStepStats attempt(double t, double dt);
  void prepare(double t);
  void compute_factors();
  void weigh_samples();
  void compute_alpha();
  void follow_reordering();
  double residuals(Solve solve, double dt, std::vector<double>& residual) const;
  std::vector<double> warm_started(Solve solve, double dt, const std::vector<double>& stored,
                                   double factor);
  int iterate(Solve solve, double dt, std::vector<double>& kappa, double tolerance,
              int min_iterations, int max_iterations, double& error, bool& cap_hit);
  void apply(const std::vector<double>& delta_kappa, double dt);
  void add_non_pressure(double dt);
  int keep_off_walls(double t, double dt);
  bool move(double t, double dt, DfsphStepStats& stats);
  void move_and_check(double t, double dt, DfsphStepStats& stats);

  World<Dim>& world_;
  DfsphSettings settings_;
  double max_dt_ = 0, sound_speed_ = 0;
  // The lists of the step's start (now_) and of the positions it reaches (next_).
  Neighborhood<Dim> first_, second_;
  Neighborhood<Dim>* now_ = &first_;
  Neighborhood<Dim>* next_ = &second_;
  int deficient_below_ = 0;  // fewer neighbours: no divergence correction (free surface)
  // The neighbour lists and densities of the positions after the last step, reused by the
  // next step when it starts from them.
  Points<Dim> prepared_position_;
  bool prepared_ = false;
  std::vector<double> density_, next_density_;
  std::vector<double> density_offset_;  // rho(x^{n+1}) - rho*, from the step's checks
  std::vector<Vec<Dim>> fluid_gradient_, boundary_gradient_;  // V grad W per neighbour pair
  std::vector<Vec<Dim>> boundary_velocity_;                   // per fluid-sample pair
  std::vector<double> boundary_share_;  // w_ib = W_ib / sum_i W_ib, per fluid-sample pair
  std::vector<double> pair_sum_;        // sum_j |V_j grad W_ij|^2, per particle
  std::vector<double> sample_gravity_;  // G_b, per sample
  std::vector<double> sample_kappa_;    // scratch of apply(): the samples' kappa
  std::vector<double> alpha_;
  // Per particle, in the order of `ids_` (the run loop may reorder the particles).
  std::vector<int> ids_;
  std::vector<double> kappa_;             // of the last constant-density solve, in full
  std::vector<double> pressure_warm_;     // what its iterations added: the next warm start
  std::vector<double> kappa_divergence_;  // what the divergence iterations added, times h
  Points<Dim> acceleration_;              // non-pressure, for the CFL estimate
  std::vector<double> impulse_;  // sum over the steps since evaluate() of (kappa + kappa_v) h
  double impulse_time_ = 0;
  double last_dt_ = 0, time_ = 0;
  double step_limit_ = std::numeric_limits<double>::infinity();  // after halved steps
};

}  // namespace ipsph
