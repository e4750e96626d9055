#pragma once
// Bulk (incompressibility) energy, docs/design.md §1:
//   Psi = sum_i V0 (kappa / 2) e_i^2,   e_i = J_i - 1 (or min(J_i - 1, 0), compression only),
//   plus the same for boundary samples near the fluid (see BulkSettings::boundary_energy),
//   J_i = rho0 / rho_i with the SPH density of sph/density.hpp (boundary samples included).
// Derivatives, with dJ_i = -(rho0 / rho_i^2) d rho_i and the slope a_i = dPsi_i/drho_i =
// -kappa V e_i rho0 / rho_i^2:
//   grad Psi_i = V0 kappa e_i dJ_i = a_i d rho_i,
//   hess Psi_i = V0 kappa [(chi_i + 2 e_i / J_i) dJ_i dJ_i^T - e_i (rho0 / rho_i^2) d2 rho_i],
// chi_i = 1 where e_i is active. d2 rho_i is a sum of pair blocks [A -A; -A A] with
// A = m hess W(x_i - x_j) (and A = rho0 V_b hess W for a boundary sample, on (i, i) only).
// Projection (HessianMode::projected): the rank-one coefficient clamped at >= 0 and each pair
// block projected in closed form (eigenvalues W'' along r_hat and W'/r across it).
// Gauss-Newton: V0 kappa dJ_i dJ_i^T only. Both keep the rank-one term for particles just
// outside the active set (J_i < 1 + margin), so Newton does not chatter on the active set.

#include <vector>

#include "energy/energy_term.hpp"

namespace ipsph {

struct BulkSettings {
  double bulk_modulus = 2.2e9;   // kappa, Pa
  bool compression_only = true;  // e = min(J - 1, 0)
  double active_margin = 0.01;   // rank-one term also for J < 1 + margin
  // The rows the PSD models add where e is inactive (J >= 1) carry a fraction of the rank-one
  // curvature of a compressed row: model_row_weight within the active margin, and
  // monotone_row_weight beyond it, where only the monotone active set holds them. That
  // curvature is not in the energy: at full weight it damps Newton's steps on those particles
  // so much that a small step stops 10-22 tolerances from the minimizer; at 0.05 / 0.01 the
  // rows still stop the chatter, and the stop is within 0.4-3.0 tolerances (docs/solver.md,
  // "Stop quality"). The linearized bulk model keeps its rows at full weight
  // (energy/linearized_bulk_energy.cpp).
  double model_row_weight = 0.05;
  double monotone_row_weight = 0.01;
  // Boundary samples carry the same energy, V_b (kappa / 2) e_b^2 with rho_b from the fluid
  // and the samples around them. Without it a wall pushes with a_k only instead of the pair
  // form (a_k + a_b) of fluid-fluid neighbours: half the force of pressure mirroring, so the
  // layer at the wall compresses twice as much (measured: floor force 0.49 of the weight).
  bool boundary_energy = true;
  // A monotone active set within one time step: once a particle's row is in the Hessian it
  // stays until the step ends, whatever its J, which stops Newton from cycling on particles
  // that flip between compressed and free (docs/solver.md).
  bool monotone_active_set = false;
  // The rows' structure kept within a time step (0: off, each Hessian has the structure of its
  // own active rows and exact neighbour lists). Above 0 the Hessian's rows are those of a
  // pattern grown within the step: every row the step has needed, rows of particles and samples
  // within pattern_margin of the active margin (J < 1 + active_margin + pattern_margin), each
  // with the pairs within r_s (1 + pattern_skin) at the time it grew, plus every pair it has
  // had. A pattern row that is not active has weight 0, and a pair beyond r_s carries
  // grad W = 0, so the Hessian is the same matrix; only its structure stays, and with it the
  // symbolic analysis of the linear solve (docs/performance.md, "A pattern kept within a step").
  // The linearized bulk model (energy/linearized_bulk_energy.cpp) emits its own rows, without it.
  double pattern_skin = 0;
  double pattern_margin = 0;
  // The pattern's rows only, each with the pairs of the state's own lists (with pattern_skin 0;
  // the pcg path's, which has no symbolic analysis to keep): a particle within pattern_margin
  // of the active margin, or active earlier in the step, keeps a row of weight 0, which the
  // rows switched on along a step may take (optim/row_activation.hpp).
  bool pattern_rows = false;
};

template <int Dim>
class BulkEnergy : public EnergyTerm<Dim> {
 public:
  explicit BulkEnergy(const BulkSettings& settings) : settings_(settings) {}
  std::string name() const override { return "bulk"; }
  const BulkSettings& settings() const { return settings_; }

  void begin_step(const StepStart<Dim>& step) override;
  double value(const ParticleState<Dim>& state) const override;
  void add_gradient(const ParticleState<Dim>& state, Eigen::VectorXd& gradient) const override;
  /// add_gradient from the rows dJ/dx that the last add_hessian wrote into `hessian` at this
  /// state: dPsi/dx = sum over rows of V kappa e_k dJ_k/dx, a product with R instead of the pair
  /// loop. False, nothing added, where a particle or sample with energy has no row there.
  bool add_gradient_from_rows(const ParticleState<Dim>& state, const StructuredHessian& hessian,
                              Eigen::VectorXd& gradient) const;
  void add_hessian(const ParticleState<Dim>& state, double weight, HessianMode mode,
                   StructuredHessian& hessian) override;

  /// e_i for a density.
  double strain(double density, double rest_density) const {
    const double e = rest_density / density - 1.0;
    return settings_.compression_only ? std::min(e, 0.0) : e;
  }
  /// Pressure kappa (1 - J) of the energy (0 where the clamp is off).
  double pressure(double density, double rest_density) const {
    return -settings_.bulk_modulus * strain(density, rest_density);
  }
  /// The rows dJ/dx (Dim N columns) of the given particles, then of the given boundary samples
  /// (J_b = rho0 / rho_b with the sample densities of the state), at the state's positions.
  static Eigen::SparseMatrix<double, Eigen::RowMajor> volume_ratio_rows(
      const ParticleState<Dim>& state, const std::vector<int>& particles, const std::vector<int>& samples);
  /// The same on given lists: row r of the particles has the columns of `fluid` row r (a
  /// superset of the particle's fluid neighbours, ascending), row r of the samples those of
  /// `sample_fluid` row r (a superset of the sample's fluid neighbours). Pairs beyond r_s get
  /// grad W = 0: the values of the exact lists, with more (zero) entries.
  static Eigen::SparseMatrix<double, Eigen::RowMajor> volume_ratio_rows(
      const ParticleState<Dim>& state, const std::vector<int>& particles, const NeighborList& fluid,
      const std::vector<int>& samples, const NeighborList& sample_fluid);
  /// The rows this energy wrote into the last Hessian (at `state`) whose strain is inactive
  /// (J >= 1, compression only) but which the step p (Dim N) compresses past `threshold` to
  /// first order, J + dJ.p < 1 - threshold: each enters as its compressed energy would,
  /// ½ h² V kappa (J - 1 + dJ.p)², in place of the model row it had (docs/solver.md, "Rows
  /// switched on along the step").
  void activations(const ParticleState<Dim>& state, const StructuredHessian& hessian,
                   const Eigen::VectorXd& p, double threshold, std::vector<RowActivation>& out) const;
  /// How often the rows' pattern grew (pattern_rows or pattern_skin > 0), over the energy's life.
  long pattern_growths() const { return pattern_growths_; }

  /// weight * dPsi/drho = -weight kappa V e rho0 / rho^2 of a particle or sample of rest
  /// volume `volume` at `density` (the one place this coefficient is formed).
  double slope(double density, double rest_density, double volume, double weight = 1.0) const {
    return -weight * (volume * settings_.bulk_modulus) * strain(density, rest_density) *
           rest_density / (density * density);
  }

 private:
  /// The rows of the Gauss-Newton part: which particles and samples carry one, and their
  /// rank-one coefficients (in units of V kappa).
  struct ActiveRows {
    std::vector<int> particles, samples;
    std::vector<double> particle_coefficient, sample_coefficient;  // per particle, per sample (0: none)
  };
  double rank_one_coefficient(double J, double e, bool sticky, HessianMode mode) const;
  ActiveRows active_rows(const ParticleState<Dim>& state, HessianMode mode) const;
  void add_rows(const ParticleState<Dim>& state, double weight, const ActiveRows& active,
                StructuredHessian& hessian) const;
  void add_pair_blocks(const ParticleState<Dim>& state, double weight, bool project,
                       StructuredHessian& hessian) const;
  void add_lumped_pair_blocks(const ParticleState<Dim>& state, double weight,
                              StructuredHessian& hessian) const;
  bool samples_carry_energy(const ParticleState<Dim>& state) const;
  /// weight * dPsi/drho of every particle (pair coefficients of the gradient and Hessian).
  std::vector<double> particle_slopes(const ParticleState<Dim>& state, double weight) const;
  /// The same for the samples (empty when samples carry no energy; 0 without fluid nearby).
  std::vector<double> sample_slopes(const ParticleState<Dim>& state, double weight) const;

  /// The pattern keeps pairs of its own (pattern_skin > 0); else, with pattern_rows, its rows
  /// only, each with the state's own lists.
  bool pattern_keeps_pairs() const { return settings_.pattern_skin > 0; }
  /// The rows of the step's pattern (pattern_rows or pattern_skin > 0), in the Hessian's order:
  /// particles, then samples, each ascending, with their columns (none with pattern_skin 0).
  struct RowPattern {
    std::vector<int> particles, samples;
    NeighborList fluid, sample_fluid;  // row r: the columns (fluid particles) of row r
    bool valid = false;
  };
  bool pattern_covers(const ParticleState<Dim>& state, const ActiveRows& active) const;
  void grow_pattern(const ParticleState<Dim>& state, const ActiveRows& active);

  BulkSettings settings_;
  // Where the last add_hessian put its rows (first row, count) and its weight h².
  int first_row_ = 0, row_count_ = 0;
  double hessian_weight_ = 0;
  std::vector<char> sticky_;  // per particle: its row stays for the rest of the step
  RowPattern pattern_;
  long pattern_growths_ = 0;
};

}  // namespace ipsph
