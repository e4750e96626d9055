#pragma once
// SPH smoothing kernels with value, gradient and Hessian, in 2D and 3D.
//
// Both kernels are written in terms of q = r / support_radius, support radius r_s (W = 0 for
// r >= r_s). Radial derivatives W'(r), W''(r) give gradient and Hessian:
//   grad W = W'(r) r_hat,   hess W = W''(r) r_hat r_hat^T + W'(r)/r (I - r_hat r_hat^T).
// At r = 0 the gradient is 0 and the Hessian is W''(0) I (both kernels are C2 there; W'''(0) != 0).

#include <cmath>
#include <stdexcept>
#include <string>

#include "sph/types.hpp"

namespace ipsph {

enum class KernelType { cubic_spline, wendland_c2 };

inline KernelType kernel_type_from_string(const std::string& name) {
  if (name == "cubic_spline") return KernelType::cubic_spline;
  if (name == "wendland_c2") return KernelType::wendland_c2;
  throw std::invalid_argument("unknown kernel '" + name + "' (expected cubic_spline or wendland_c2)");
}
inline const char* to_string(KernelType type) {
  return type == KernelType::cubic_spline ? "cubic_spline" : "wendland_c2";
}

/// Radial kernel value and derivatives at one distance.
struct KernelRadial {
  double value = 0, first = 0, second = 0;  // W, dW/dr, d2W/dr2
};

template <int Dim>
class Kernel {
 public:
  Kernel(KernelType type, double support_radius)
      : type_(type), support_radius_(support_radius), inverse_support_(1.0 / support_radius) {
    const double pi = 3.14159265358979323846;
    const double r_s = support_radius;
    if (type == KernelType::cubic_spline) {
      // Monaghan 1992 cubic spline on q in [0, 1] (support 2 smoothing lengths = r_s).
      // sigma from normalisation: 2D 40/(7 pi r_s^2), 3D 8/(pi r_s^3).
      normalisation_ = Dim == 2 ? 40.0 / (7.0 * pi * r_s * r_s) : 8.0 / (pi * r_s * r_s * r_s);
    } else {
      // Wendland 1995 C2: (1-q)^4 (1+4q); 2D 7/(pi r_s^2), 3D 21/(2 pi r_s^3) (Dehnen & Aly 2012).
      normalisation_ = Dim == 2 ? 7.0 / (pi * r_s * r_s) : 21.0 / (2.0 * pi * r_s * r_s * r_s);
    }
  }

  KernelType type() const { return type_; }
  double support_radius() const { return support_radius_; }

  /// W(r), W'(r), W''(r) for a distance r >= 0.
  KernelRadial radial(double r) const {
    KernelRadial k;
    const double q = r / support_radius_;
    if (q >= 1.0) return k;
    const double inv = inverse_support_;  // 1 / r_s, the same number, not divided again per pair
    if (type_ == KernelType::cubic_spline) {
      if (q <= 0.5) {
        k.value = 6.0 * (q * q * q - q * q) + 1.0;
        k.first = (18.0 * q * q - 12.0 * q) * inv;
        k.second = (36.0 * q - 12.0) * inv * inv;
      } else {
        const double t = 1.0 - q;
        k.value = 2.0 * t * t * t;
        k.first = -6.0 * t * t * inv;
        k.second = 12.0 * t * inv * inv;
      }
    } else {
      const double t = 1.0 - q;
      const double t3 = t * t * t;
      k.value = t3 * t * (1.0 + 4.0 * q);
      k.first = -20.0 * q * t3 * inv;
      k.second = 20.0 * t * t * (4.0 * q - 1.0) * inv * inv;
    }
    k.value *= normalisation_;
    k.first *= normalisation_;
    k.second *= normalisation_;
    return k;
  }

  double value(const Vec<Dim>& r) const { return radial(r.norm()).value; }

  Vec<Dim> gradient(const Vec<Dim>& r) const {
    const double len = r.norm();
    if (len <= 0.0) return Vec<Dim>::Zero();
    return (radial(len).first / len) * r;
  }

  Mat<Dim> hessian(const Vec<Dim>& r) const {
    const double len = r.norm();
    const KernelRadial k = radial(len);
    if (len <= 1e-12 * support_radius_) return k.second * Mat<Dim>::Identity();
    const Vec<Dim> dir = r / len;
    const Mat<Dim> along = dir * dir.transpose();
    return k.second * along + (k.first / len) * (Mat<Dim>::Identity() - along);
  }

 private:
  KernelType type_;
  double support_radius_;
  double inverse_support_;
  double normalisation_ = 0;
};

}  // namespace ipsph
