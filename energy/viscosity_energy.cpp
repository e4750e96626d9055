#include "energy/viscosity_energy.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>

namespace ipsph {

namespace {

/// The pair coefficient k of D (header) for a fluid particle and a partner of mass
/// `partner_mass` at separation r, with the pair's direction r_hat: its block of K is
/// k r_hat r_hat^T (0 and a zero direction for coincident points).
template <int Dim>
class PairCoefficient {
 public:
  PairCoefficient(const World<Dim>& world, double viscosity)
      : world_(world),
        eps2_(0.01 * 0.25 * world.support_radius() * world.support_radius()),
        factor_(2.0 * (Dim + 2) * viscosity * world.fluid.mass / world.rest_density) {}
  double operator()(const Vec<Dim>& r, double partner_mass, Vec<Dim>& dir) const {
    const double len = r.norm();
    if (len <= 0) return dir.setZero(), 0.0;
    dir = r / len;
    return -factor_ * partner_mass * world_.kernel.radial(len).first * len / (len * len + eps2_);
  }

 private:
  const World<Dim>& world_;
  double eps2_, factor_;
};

}  // namespace

template <int Dim>
Eigen::SparseMatrix<double> ViscosityEnergy<Dim>::matrix(const ParticleState<Dim>& state) const {
  const World<Dim>& world = state.world();
  const int n = state.size();
  const double m = world.fluid.mass, rho0 = world.rest_density;
  const Points<Dim>& x = state.position;
  const PairCoefficient<Dim> pair(world, viscosity_);
  auto block = [&](const Vec<Dim>& r, double partner_mass) -> Mat<Dim> {
    Vec<Dim> dir;
    const double k = pair(r, partner_mass, dir);
    return k * dir * dir.transpose();
  };
  // Written straight into compressed columns (K is symmetric, so column block i holds the
  // blocks of row block i): block column i has the blocks of i and of its neighbours, in
  // index order (neighbour lists are sorted; i is merged in).
  const NeighborList& near = state.fluid_neighbors;
  Eigen::SparseMatrix<double> K(Dim * n, Dim * n);
  K.resizeNonZeros(static_cast<long>(Dim) * Dim * (n + static_cast<long>(near.index.size())));
  int* outer = K.outerIndexPtr();
  outer[0] = 0;
  for (int i = 0; i < n; ++i)
    for (int c = 0; c < Dim; ++c) outer[Dim * i + c + 1] = outer[Dim * i + c] + Dim * (near.count(i) + 1);
#pragma omp parallel for schedule(static)
  for (int i = 0; i < n; ++i) {
    // Each pair once from each side: +k on (i,i) and -k on (i,j).
    Mat<Dim> self = Mat<Dim>::Zero();
    int slot = 0, self_slot = -1;
    auto put = [&](int j, const Mat<Dim>& value) {
      for (int c = 0; c < Dim; ++c)
        for (int r = 0; r < Dim; ++r) {
          const int p = outer[Dim * i + c] + Dim * slot + r;
          K.innerIndexPtr()[p] = Dim * j + r;
          K.valuePtr()[p] = value(r, c);
        }
      ++slot;
    };
    near.for_each(i, [&](int j) {
      if (self_slot < 0 && j > i) self_slot = slot++;
      const Mat<Dim> b = block(Vec<Dim>(x.col(i) - x.col(j)), m);
      self += b;
      put(j, Mat<Dim>(-b));
    });
    if (state.has_boundary())
      state.boundary_neighbors.for_each(i, [&](int b) {
        self += block(Vec<Dim>(x.col(i) - state.boundary().position.col(b)), rho0 * world.boundary.volume[b]);
      });
    if (self_slot < 0) self_slot = slot;
    slot = self_slot;
    put(i, self);
  }
  return K;
}

namespace {

/// M + h K as an operator on the pairs of the state: for each particle its neighbours' pair
/// coefficients k_ij and directions (in the order of its neighbour list, each pair seen from
/// both sides) and its boundary block sum_b k_ib r_hat r_hat^T. The same entries as
/// matrix(state), without the sparse matrix: one pass over the pairs builds it, one applies it.
template <int Dim>
struct ViscousOperator {
  double mass = 0, dt = 0;
  const NeighborList* near = nullptr;
  std::vector<double> coefficient;   // k_ij, by neighbour-list slot
  std::vector<Vec<Dim>> direction;   // r_hat_ij
  std::vector<Mat<Dim>> wall;        // sum_b k_ib r_hat r_hat^T, by particle
  Eigen::VectorXd diagonal;          // of M + h K

  /// y = (M + h K) v.
  void apply(const Eigen::VectorXd& v, Eigen::VectorXd& y) const {
    const int n = near->size();
#pragma omp parallel for schedule(static)
    for (int i = 0; i < n; ++i) {
      const Vec<Dim> vi = v.template segment<Dim>(Dim * i);
      Vec<Dim> force = wall[i] * vi;
      for (int q = near->offset[i]; q < near->offset[i + 1]; ++q) {
        const Vec<Dim>& d = direction[q];
        force += (coefficient[q] * d.dot(vi - v.template segment<Dim>(Dim * near->index[q]))) * d;
      }
      y.template segment<Dim>(Dim * i) = mass * vi + dt * force;
    }
  }
};

}  // namespace

template <int Dim>
int ViscosityEnergy<Dim>::implicit_update(const ParticleState<Dim>& state, double dt,
                                          Points<Dim>& velocity) const {
  const World<Dim>& world = state.world();
  const int n = state.size();
  const double m = world.fluid.mass, rho0 = world.rest_density;
  const Points<Dim>& x = state.position;
  const PairCoefficient<Dim> pair(world, viscosity_);  // as matrix(state)'s
  ViscousOperator<Dim> A;
  A.mass = m, A.dt = dt, A.near = &state.fluid_neighbors;
  const NeighborList& near = state.fluid_neighbors;
  A.coefficient.resize(near.index.size());
  A.direction.resize(near.index.size());
  A.wall.assign(n, Mat<Dim>::Zero());
  A.diagonal.resize(Dim * n);
#pragma omp parallel for schedule(static)
  for (int i = 0; i < n; ++i) {
    Mat<Dim> self = Mat<Dim>::Zero();
    for (int q = near.offset[i]; q < near.offset[i + 1]; ++q) {
      A.coefficient[q] = pair(Vec<Dim>(x.col(i) - x.col(near.index[q])), m, A.direction[q]);
      self += A.coefficient[q] * A.direction[q] * A.direction[q].transpose();
    }
    if (state.has_boundary())
      state.boundary_neighbors.for_each(i, [&](int b) {
        Vec<Dim> dir;
        const double k = pair(Vec<Dim>(x.col(i) - state.boundary().position.col(b)), rho0 * world.boundary.volume[b], dir);
        A.wall[i] += k * dir * dir.transpose();
      });
    self += A.wall[i];
    for (int c = 0; c < Dim; ++c) A.diagonal[Dim * i + c] = m + dt * self(c, c);
  }
  // Conjugate gradients with the diagonal as preconditioner, from v^n, to a residual of 1e-10
  // of |M v^n| (what Eigen's ConjugateGradient did on the assembled matrix).
  Eigen::Map<Eigen::VectorXd> v(velocity.data(), velocity.size());
  const Eigen::VectorXd rhs = m * v;
  const double threshold = std::max(1e-20 * rhs.squaredNorm(), std::numeric_limits<double>::min());
  const int max_iterations = 2 * Dim * n;
  Eigen::VectorXd r(rhs.size()), q(rhs.size());
  A.apply(v, q);
  r = rhs - q;
  int iterations = 0;
  if (r.squaredNorm() > threshold) {
    Eigen::VectorXd z = r.cwiseQuotient(A.diagonal), p = z;
    double rz = r.dot(z);
    while (iterations < max_iterations) {
      A.apply(p, q);
      const double alpha = rz / p.dot(q);
      v += alpha * p;
      r -= alpha * q;
      ++iterations;
      if (r.squaredNorm() < threshold) break;
      z = r.cwiseQuotient(A.diagonal);
      const double rz_next = r.dot(z);
      p = z + (rz_next / rz) * p;
      rz = rz_next;
    }
  }
  if (!(r.squaredNorm() < threshold || rhs.squaredNorm() == 0) || !v.allFinite())
    throw std::runtime_error("the implicit viscosity solve (conjugate gradients) did not converge: " +
                             std::to_string(iterations) + " iterations, relative residual " +
                             std::to_string(std::sqrt(r.squaredNorm() / rhs.squaredNorm())));
  return iterations;
}

template class ViscosityEnergy<2>;
template class ViscosityEnergy<3>;

}  // namespace ipsph
