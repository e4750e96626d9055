#pragma once
// Common types for particle data, written once for 2D and 3D (template parameter Dim).

#include <Eigen/Dense>
#include <cstdint>
#include <vector>

namespace ipsph {

template <int Dim>
using Vec = Eigen::Matrix<double, Dim, 1>;
template <int Dim>
using Mat = Eigen::Matrix<double, Dim, Dim>;
/// Dim by N matrix of particle positions (or velocities): column i is particle i.
template <int Dim>
using Points = Eigen::Matrix<double, Dim, Eigen::Dynamic>;

}  // namespace ipsph
