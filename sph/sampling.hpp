#pragma once
// Sampling: fluid blocks on a lattice, rest-state calibration, and boundary samples.
//
// Rest state (docs/design.md §2a): the particle mass is calibrated so that an interior particle of the
// lattice has exactly the rest density, and walls are sampled as the continuation of the fluid
// lattice with sample volume equal to the particle rest volume. A fluid particle beside a
// flat wall then sees a complete lattice and has exactly the rest density too (Akinci et al.
// 2012 volumes from the boundary's own kernel sum were 13 % too large there in a prototype).

#include <cmath>
#include <vector>

#include "sph/colliders.hpp"
#include "sph/kernel.hpp"
#include "sph/types.hpp"

namespace ipsph {

/// Sum of W over an infinite square/cubic lattice of spacing s, evaluated at a lattice node
/// (self term included): an interior particle's density per unit mass.
template <int Dim>
double lattice_kernel_sum(const Kernel<Dim>& kernel, double spacing) {
  const int reach = static_cast<int>(std::ceil(kernel.support_radius() / spacing)) + 1;
  double sum = 0;
  Eigen::Matrix<int, Dim, 1> k = Eigen::Matrix<int, Dim, 1>::Constant(-reach);
  while (true) {
    sum += kernel.value(k.template cast<double>() * spacing);
    int d = 0;
    for (; d < Dim; ++d) {
      if (++k[d] <= reach) break;
      k[d] = -reach;
    }
    if (d == Dim) break;
  }
  return sum;
}

/// Lattice points (min + (k + 1/2) s) inside the box [min, max].
template <int Dim>
std::vector<Vec<Dim>> sample_box(const Vec<Dim>& min, const Vec<Dim>& max, double spacing) {
  std::vector<Vec<Dim>> points;
  Eigen::Matrix<int, Dim, 1> count;
  for (int d = 0; d < Dim; ++d)
    count[d] = static_cast<int>(std::floor((max[d] - min[d]) / spacing + 1e-9));
  if ((count.array() <= 0).any()) return points;
  Eigen::Matrix<int, Dim, 1> k = Eigen::Matrix<int, Dim, 1>::Zero();
  while (true) {
    points.push_back(min + (k.template cast<double>().array() + 0.5).matrix() * spacing);
    int d = 0;
    for (; d < Dim; ++d) {
      if (++k[d] < count[d]) break;
      k[d] = 0;
    }
    if (d == Dim) break;
  }
  return points;
}

/// Lattice points inside a ball, on the lattice center + (k + 1/2) s (symmetric about center).
template <int Dim>
std::vector<Vec<Dim>> sample_ball(const Vec<Dim>& center, double radius, double spacing) {
  std::vector<Vec<Dim>> points;
  const Vec<Dim> lo = center - Vec<Dim>::Constant(radius + spacing);
  const Vec<Dim> hi = center + Vec<Dim>::Constant(radius + spacing);
  Vec<Dim> start = center;
  for (int d = 0; d < Dim; ++d)
    start[d] = center[d] + spacing * (0.5 + std::floor((lo[d] - center[d]) / spacing));
  for (const Vec<Dim>& p : sample_box<Dim>(start - Vec<Dim>::Constant(0.5 * spacing), hi, spacing))
    if ((p - center).norm() <= radius) points.push_back(p);
  return points;
}

/// Boundary samples of a box container [min, max]: `layers` lattice layers outside every wall
/// (corners included), continuing the lattice min + (k + 1/2) s of the fluid inside.
template <int Dim>
std::vector<Vec<Dim>> sample_box_container(const Vec<Dim>& min, const Vec<Dim>& max,
                                           double spacing, int layers) {
  std::vector<std::vector<double>> axis(Dim);
  for (int d = 0; d < Dim; ++d) {
    for (int k = layers - 1; k >= 0; --k) axis[d].push_back(min[d] - (k + 0.5) * spacing);
    const int inside = static_cast<int>(std::floor((max[d] - min[d]) / spacing + 1e-9));
    for (int k = 0; k < inside; ++k) axis[d].push_back(min[d] + (k + 0.5) * spacing);
    for (int k = 0; k < layers; ++k) axis[d].push_back(max[d] + (k + 0.5) * spacing);
  }
  std::vector<Vec<Dim>> points;
  Eigen::Matrix<int, Dim, 1> k = Eigen::Matrix<int, Dim, 1>::Zero();
  while (true) {
    Vec<Dim> p;
    bool interior = true;
    for (int d = 0; d < Dim; ++d) {
      p[d] = axis[d][k[d]];
      interior = interior && p[d] > min[d] && p[d] < max[d];
    }
    if (!interior) points.push_back(p);
    int d = 0;
    for (; d < Dim; ++d) {
      if (++k[d] < static_cast<int>(axis[d].size())) break;
      k[d] = 0;
    }
    if (d == Dim) break;
  }
  return points;
}

/// Boundary samples inside a sphere obstacle: shells at radius R - (k + 1/2) s, each sampled
/// at spacing about s (a circle in 2D, a Fibonacci sphere in 3D).
template <int Dim>
std::vector<Vec<Dim>> sample_sphere_obstacle(const Vec<Dim>& center, double radius,
                                             double spacing, int layers) {
  std::vector<Vec<Dim>> points;
  const double pi = 3.14159265358979323846;
  for (int k = 0; k < layers; ++k) {
    const double r = radius - (k + 0.5) * spacing;
    if (r <= 0) break;
    if constexpr (Dim == 2) {
      const int n = std::max(1, static_cast<int>(std::lround(2 * pi * r / spacing)));
      for (int i = 0; i < n; ++i) {
        const double a = 2 * pi * (i + 0.5 * (k % 2)) / n;
        points.push_back(center + r * Vec<Dim>(std::cos(a), std::sin(a)));
      }
    } else {
      const int n = std::max(1, static_cast<int>(std::lround(4 * pi * r * r / (spacing * spacing))));
      const double golden = pi * (3.0 - std::sqrt(5.0));
      for (int i = 0; i < n; ++i) {
        const double z = 1.0 - 2.0 * (i + 0.5) / n;
        const double rho = std::sqrt(std::max(0.0, 1.0 - z * z));
        const double a = golden * i;
        points.push_back(center + r * Vec<Dim>(rho * std::cos(a), rho * std::sin(a), z));
      }
    }
  }
  return points;
}

/// Boundary samples below a half-space (normal n through point), within the box [lo, hi]:
/// a lattice aligned with the plane, `layers` deep.
template <int Dim>
std::vector<Vec<Dim>> sample_half_space(const Vec<Dim>& normal, const Vec<Dim>& point,
                                        const Vec<Dim>& lo, const Vec<Dim>& hi, double spacing,
                                        int layers) {
  // Orthonormal tangent basis of the plane.
  Mat<Dim> basis;
  basis.col(0) = normal.normalized();
  if constexpr (Dim == 2) {
    basis.col(1) = Vec<Dim>(-basis(1, 0), basis(0, 0));
  } else {
    Vec<Dim> a = std::abs(basis(0, 0)) < 0.9 ? Vec<Dim>::UnitX() : Vec<Dim>::UnitY();
    basis.col(1) = (a - a.dot(basis.col(0)) * basis.col(0)).normalized();
    basis.col(2) = basis.col(0).cross(basis.col(1));
  }
  const double reach = (hi - lo).norm();
  const int n = static_cast<int>(std::ceil(reach / spacing));
  std::vector<Vec<Dim>> points;
  Eigen::Matrix<int, Dim, 1> k = Eigen::Matrix<int, Dim, 1>::Zero();
  k[0] = 0;
  for (int d = 1; d < Dim; ++d) k[d] = -n;
  while (true) {
    Vec<Dim> p = point - (k[0] + 0.5) * spacing * basis.col(0);
    for (int d = 1; d < Dim; ++d) p += (k[d] + 0.5) * spacing * basis.col(d);
    if (((p - lo).array() >= 0).all() && ((hi - p).array() >= 0).all()) points.push_back(p);
    int d = 0;
    for (; d < Dim; ++d) {
      const int top = d == 0 ? layers - 1 : n;
      if (++k[d] <= top) break;
      k[d] = d == 0 ? 0 : -n;
    }
    if (d == Dim) break;
  }
  return points;
}

}  // namespace ipsph
