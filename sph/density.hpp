#pragma once
// SPH density with boundary samples:
//   rho_i = sum_j m W(x_i - x_j) + sum_b rest_density V_b W(x_i - x_b),
// the first sum including the particle itself (j = i).

#include <vector>

#include "sph/kernel.hpp"
#include "sph/neighbor_search.hpp"
#include "sph/particles.hpp"

namespace ipsph {

template <int Dim>
void compute_density(const Kernel<Dim>& kernel, const Points<Dim>& x, double mass,
                     const NeighborList& fluid_neighbors, const BoundarySamples<Dim>& boundary,
                     const NeighborList* boundary_neighbors, double rest_density,
                     std::vector<double>& density) {
  const int n = static_cast<int>(x.cols());
  density.resize(n);
  const double self = mass * kernel.radial(0.0).value;
#pragma omp parallel for schedule(static)
  for (int i = 0; i < n; ++i) {
    double rho = self;
    fluid_neighbors.for_each(i, [&](int j) { rho += mass * kernel.value(x.col(i) - x.col(j)); });
    if (boundary_neighbors) {
      boundary_neighbors->for_each(i, [&](int b) {
        rho += rest_density * boundary.volume[b] * kernel.value(x.col(i) - boundary.position.col(b));
      });
    }
    density[i] = rho;
  }
}

/// compute_density, and with it the radial slope W'(r)/r of every listed pair, the factor of
/// grad W(r) = (W'(r)/r) r (r = x_i - x_j, or x_i - x_b for a boundary pair; 0 at r = 0, as
/// Kernel::gradient), from the same kernel evaluation: fluid_slope is aligned with
/// fluid_neighbors.index and boundary_slope with boundary_neighbors->index. The densities are
/// compute_density's bit for bit, and slope times r is Kernel::gradient's vector bit for bit.
template <int Dim>
void compute_density_and_slopes(const Kernel<Dim>& kernel, const Points<Dim>& x, double mass,
                                const NeighborList& fluid_neighbors, const BoundarySamples<Dim>& boundary,
                                const NeighborList* boundary_neighbors, double rest_density,
                                std::vector<double>& density, std::vector<double>& fluid_slope,
                                std::vector<double>& boundary_slope) {
  const int n = static_cast<int>(x.cols());
  density.resize(n);
  fluid_slope.resize(fluid_neighbors.index.size());
  boundary_slope.resize(boundary_neighbors ? boundary_neighbors->index.size() : 0);
  const double self = mass * kernel.radial(0.0).value;
  auto slope = [](const KernelRadial& k, double length) { return length <= 0.0 ? 0.0 : k.first / length; };
#pragma omp parallel for schedule(static)
  for (int i = 0; i < n; ++i) {
    double rho = self;
    for (int q = fluid_neighbors.offset[i]; q < fluid_neighbors.offset[i + 1]; ++q) {
      const Vec<Dim> r = x.col(i) - x.col(fluid_neighbors.index[q]);
      const double length = r.norm();
      const KernelRadial k = kernel.radial(length);
      rho += mass * k.value;
      fluid_slope[q] = slope(k, length);
    }
    if (boundary_neighbors) {
      for (int q = boundary_neighbors->offset[i]; q < boundary_neighbors->offset[i + 1]; ++q) {
        const int b = boundary_neighbors->index[q];
        const Vec<Dim> r = x.col(i) - boundary.position.col(b);
        const double length = r.norm();
        const KernelRadial k = kernel.radial(length);
        rho += rest_density * boundary.volume[b] * k.value;
        boundary_slope[q] = slope(k, length);
      }
    }
    density[i] = rho;
  }
}

/// Shepard (kernel-weighted) average of a per-particle field over the fluid around each
/// particle, the particle included: out_i = sum_j W_ij q_j / sum_j W_ij.
template <int Dim>
void kernel_average(const Kernel<Dim>& kernel, const Points<Dim>& x,
                    const NeighborList& fluid_neighbors, const std::vector<double>& q,
                    std::vector<double>& out) {
  const int n = static_cast<int>(x.cols());
  out.resize(n);
  const double self = kernel.radial(0.0).value;
#pragma omp parallel for schedule(static)
  for (int i = 0; i < n; ++i) {
    double weighted = self * q[i], weight = self;
    fluid_neighbors.for_each(i, [&](int j) {
      const double w = kernel.value(x.col(i) - x.col(j));
      weighted += w * q[j];
      weight += w;
    });
    out[i] = weighted / weight;
  }
}

/// Compression rho / rho0 - 1 clamped at 0 (max and mean over the particles).
inline void density_error(const std::vector<double>& density, double rest_density, double& max,
                          double& mean) {
  max = 0;
  mean = 0;
  for (double rho : density) {
    const double e = std::max(0.0, rho / rest_density - 1.0);
    max = std::max(max, e);
    mean += e;
  }
  if (!density.empty()) mean /= static_cast<double>(density.size());
}

}  // namespace ipsph
