#pragma once
// Analytic colliders: box container (fluid inside), sphere obstacle (fluid outside) and
// half-space (fluid on the side the normal points to). Each collider is a set of "faces",
// each with a distance d(x) > 0 on the fluid side, its gradient and Hessian, and the largest
// step along a direction that keeps d > 0 (closed form). Colliders may move with a
// prescribed constant velocity: their geometry at time t is shifted by velocity * t.

#include <cmath>
#include <limits>
#include <string>

#include "sph/types.hpp"

namespace ipsph {

enum class ColliderType { box_container, sphere, half_space };

inline const char* to_string(ColliderType type) {
  switch (type) {
    case ColliderType::box_container: return "box";
    case ColliderType::sphere: return "sphere";
    case ColliderType::half_space: return "half_space";
  }
  return "?";
}

template <int Dim>
struct Collider {
  ColliderType type = ColliderType::box_container;
  Vec<Dim> min = Vec<Dim>::Zero(), max = Vec<Dim>::Zero();  // box container
  Vec<Dim> center = Vec<Dim>::Zero();                        // sphere
  double radius = 0;                                         // sphere
  Vec<Dim> normal = Vec<Dim>::UnitX(), point = Vec<Dim>::Zero();  // half-space
  Vec<Dim> velocity = Vec<Dim>::Zero();

  int face_count() const { return type == ColliderType::box_container ? 2 * Dim : 1; }

  /// Distance from p to face f at time t (positive on the fluid side); grad and hess optional.
  double distance(int f, const Vec<Dim>& p, double t, Vec<Dim>* grad = nullptr,
                  Mat<Dim>* hess = nullptr) const {
    const Vec<Dim> shift = velocity * t;
    if (hess) hess->setZero();
    switch (type) {
      case ColliderType::box_container: {
        const int axis = f / 2;
        const bool lower = (f % 2) == 0;
        if (grad) {
          grad->setZero();
          (*grad)[axis] = lower ? 1.0 : -1.0;
        }
        return lower ? p[axis] - (min[axis] + shift[axis]) : (max[axis] + shift[axis]) - p[axis];
      }
      case ColliderType::sphere: {
        const Vec<Dim> r = p - (center + shift);
        const double len = r.norm();
        if (len > 0) {
          const Vec<Dim> dir = r / len;
          if (grad) *grad = dir;
          if (hess) *hess = (Mat<Dim>::Identity() - dir * dir.transpose()) / len;
        } else if (grad) {
          *grad = Vec<Dim>::UnitX();
        }
        return len - radius;
      }
      case ColliderType::half_space: {
        if (grad) *grad = normal;
        return normal.dot(p - (point + shift));
      }
    }
    return 0;
  }

  /// Smallest distance over all faces.
  double distance(const Vec<Dim>& p, double t) const {
    double d = std::numeric_limits<double>::infinity();
    for (int f = 0; f < face_count(); ++f) d = std::min(d, distance(f, p, t));
    return d;
  }

  /// Largest alpha >= 0 such that distance(p + s dp) > 0 for all s in [0, alpha) (inf if none
  /// limits it), for a point p that is inside (distance > 0) at time t.
  double max_step(const Vec<Dim>& p, const Vec<Dim>& dp, double t) const {
    const double inf = std::numeric_limits<double>::infinity();
    double alpha = inf;
    if (type == ColliderType::sphere) {
      // |r + s dp| = R: a s^2 + 2 b s + c = 0 with c = |r|^2 - R^2 > 0; first positive root.
      const Vec<Dim> r = p - (center + velocity * t);
      const double a = dp.squaredNorm(), b = r.dot(dp), c = r.squaredNorm() - radius * radius;
      if (a <= 0 || b >= 0) return inf;
      const double disc = b * b - a * c;
      if (disc < 0) return inf;
      // Smaller root, written to avoid cancellation: s = c / (-b + sqrt(disc)).
      return c / (-b + std::sqrt(disc));
    }
    for (int f = 0; f < face_count(); ++f) {
      Vec<Dim> grad = Vec<Dim>::Zero();
      const double d = distance(f, p, t, &grad);
      const double rate = grad.dot(dp);
      if (rate < 0) alpha = std::min(alpha, d / -rate);
    }
    return alpha;
  }
};

}  // namespace ipsph
