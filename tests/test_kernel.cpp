// Tests of sph/kernel.hpp: the cubic spline (Monaghan 1992) and Wendland C2 (Wendland 1995)
// kernels in 2D and 3D — normalisation, derivatives against finite differences, symmetry,
// compact support, positivity and smoothness.

#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <stdexcept>
#include <string>

#include "sph/kernel.hpp"
#include "sph/sampling.hpp"

namespace ipsph {
namespace {

template <int D, KernelType K>
struct KernelCase {
  static constexpr int dim = D;
  static constexpr KernelType type = K;
};

using KernelCases = ::testing::Types<
    KernelCase<2, KernelType::cubic_spline>, KernelCase<3, KernelType::cubic_spline>,
    KernelCase<2, KernelType::wendland_c2>, KernelCase<3, KernelType::wendland_c2>>;

struct KernelCaseName {
  template <class T>
  static std::string GetName(int) {
    return std::string(to_string(T::type)) + "_" + std::to_string(T::dim) + "d";
  }
};

template <class T>
class KernelTest : public ::testing::Test {
 protected:
  static constexpr int Dim = T::dim;
  // A support radius that is not 1, so that every power of r_s in the normalisation counts.
  static constexpr double support_radius = 0.07;
  Kernel<Dim> kernel{T::type, support_radius};
  // Scales of value, gradient and Hessian: W(0) = sigma (both kernels have 1 at q = 0).
  double value_scale() const { return kernel.radial(0.0).value; }
  double gradient_scale() const { return value_scale() / support_radius; }
  double hessian_scale() const { return value_scale() / (support_radius * support_radius); }

  /// A random point at distance q r_s with q uniform in [q_lo, q_hi], avoiding the cubic
  /// spline's joint q = 0.5 (its third derivative jumps there, which spoils a
  /// finite-difference Hessian within one step of it).
  Vec<Dim> random_point(std::mt19937& rng, double q_lo, double q_hi) const {
    std::normal_distribution<double> normal;
    std::uniform_real_distribution<double> uniform(q_lo, q_hi);
    while (true) {
      Vec<Dim> dir;
      for (int d = 0; d < Dim; ++d) dir[d] = normal(rng);
      if (dir.norm() < 1e-3) continue;
      const double q = uniform(rng);
      if (std::abs(q - 0.5) < 1e-3) continue;
      return dir.normalized() * q * support_radius;
    }
  }

  /// s^d sum_k W(offset + k s) over the lattice k in Z^d.
  double lattice_sum(double spacing, const Vec<Dim>& offset) const {
    const int reach = static_cast<int>(std::ceil(support_radius / spacing)) + 1;
    Eigen::Matrix<int, Dim, 1> k = Eigen::Matrix<int, Dim, 1>::Constant(-reach);
    double sum = 0;
    while (true) {
      sum += kernel.value(offset + k.template cast<double>() * spacing);
      int d = 0;
      for (; d < Dim; ++d) {
        if (++k[d] <= reach) break;
        k[d] = -reach;
      }
      if (d == Dim) break;
    }
    return sum * std::pow(spacing, Dim);
  }
};

TYPED_TEST_SUITE(KernelTest, KernelCases, KernelCaseName);

TYPED_TEST(KernelTest, LatticeSumAtDefaultSpacingIsNearOne) {
  // At the default spacing s = r_s / 2 the cubic spline is normalised on the lattice to
  // 9e-4 (2D) and 3e-5 (3D). Wendland C2 is much wider than its lattice at r_s = 2 s: the
  // sum is 3.8 % (2D) and 3.4 % (3D) too large there and comes within 1.5e-3 only at
  // s = r_s / 4 (Dehnen & Aly 2012 recommend more neighbours for Wendland kernels). The
  // solvers do not depend on it: build_world calibrates the mass with lattice_kernel_sum.
  const double s = 0.5 * TestFixture::support_radius;
  const double sum = this->lattice_sum(s, Vec<TestFixture::Dim>::Zero());
  if (TypeParam::type == KernelType::cubic_spline) {
    EXPECT_NEAR(sum, 1.0, 1e-3);
  } else {
    EXPECT_GT(sum, 1.02);
    EXPECT_LT(sum, 1.05);
    EXPECT_NEAR(
        this->lattice_sum(0.25 * TestFixture::support_radius, Vec<TestFixture::Dim>::Zero()), 1.0,
        1.5e-3);
  }
  // lattice_kernel_sum (used for the mass calibration) is the same sum without s^d.
  EXPECT_NEAR(lattice_kernel_sum(this->kernel, s) * std::pow(s, TestFixture::Dim), sum, 1e-12);
}

TYPED_TEST(KernelTest, IntegralIsOne) {
  // A fine lattice (midpoint rule, r_s / 40) integrates the C2 kernels to ~1e-8; the
  // lattice is shifted by a random offset so that the origin is not a node.
  constexpr int Dim = TestFixture::Dim;
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  const double s = TestFixture::support_radius / 40;
  Vec<Dim> offset;
  for (int d = 0; d < Dim; ++d) offset[d] = unit(rng) * s;
  EXPECT_NEAR(this->lattice_sum(s, offset), 1.0, 1e-4);
  EXPECT_NEAR(this->lattice_sum(s, Vec<Dim>::Zero()), 1.0, 1e-4);
}

TYPED_TEST(KernelTest, GradientMatchesFiniteDifferencesOfValue) {
  constexpr int Dim = TestFixture::Dim;
  std::mt19937 rng(11);
  const double eps = 1e-6 * TestFixture::support_radius;
  for (int trial = 0; trial < 200; ++trial) {
    const Vec<Dim> x = this->random_point(rng, 0.05, 0.95);
    const Vec<Dim> grad = this->kernel.gradient(x);
    // Never pass on a zero gradient: |W'| >= 1.5e-2 sigma / r_s on q in [0.05, 0.95].
    ASSERT_GT(grad.norm(), 1e-3 * this->gradient_scale())
        << "q = " << x.norm() / TestFixture::support_radius;
    Vec<Dim> fd;
    for (int d = 0; d < Dim; ++d) {
      const Vec<Dim> e = Vec<Dim>::Unit(d) * eps;
      fd[d] = (this->kernel.value(x + e) - this->kernel.value(x - e)) / (2 * eps);
    }
    EXPECT_LE((fd - grad).norm(), 1e-6 * grad.norm())
        << "q = " << x.norm() / TestFixture::support_radius << " grad " << grad.transpose()
        << " fd " << fd.transpose();
  }
}

TYPED_TEST(KernelTest, HessianMatchesFiniteDifferencesOfGradient) {
  constexpr int Dim = TestFixture::Dim;
  std::mt19937 rng(13);
  const double eps = 1e-6 * TestFixture::support_radius;
  for (int trial = 0; trial < 200; ++trial) {
    const Vec<Dim> x = this->random_point(rng, 0.05, 0.95);
    const Mat<Dim> hess = this->kernel.hessian(x);
    ASSERT_GT(hess.norm(), 1e-3 * this->hessian_scale());
    EXPECT_LE((hess - hess.transpose()).norm(), 1e-14 * hess.norm());
    Mat<Dim> fd;
    for (int d = 0; d < Dim; ++d) {
      const Vec<Dim> e = Vec<Dim>::Unit(d) * eps;
      fd.col(d) = (this->kernel.gradient(x + e) - this->kernel.gradient(x - e)) / (2 * eps);
    }
    EXPECT_LE((fd - hess).norm(), 1e-6 * hess.norm())
        << "q = " << x.norm() / TestFixture::support_radius << "\nhess\n"
        << hess << "\nfd\n"
        << fd;
  }
}

TYPED_TEST(KernelTest, RadialDerivativesMatchFiniteDifferences) {
  // W' and W'' of radial() against central differences in r, over the whole support
  // (except the cubic's joint, where W''' jumps).
  const double r_s = TestFixture::support_radius, eps = 1e-6 * r_s;
  for (int k = 1; k < 100; ++k) {
    const double q = (k + 0.37) / 101.0;
    const double r = q * r_s;
    const KernelRadial w = this->kernel.radial(r);
    const double first =
        (this->kernel.radial(r + eps).value - this->kernel.radial(r - eps).value) / (2 * eps);
    const double second =
        (this->kernel.radial(r + eps).first - this->kernel.radial(r - eps).first) / (2 * eps);
    EXPECT_NEAR(first, w.first, 1e-6 * this->gradient_scale()) << "q = " << q;
    EXPECT_NEAR(second, w.second, 1e-6 * this->hessian_scale()) << "q = " << q;
    EXPECT_LT(w.first, 0.0) << "the kernels decrease monotonically, q = " << q;
  }
}

TYPED_TEST(KernelTest, SymmetricValueOddGradientEvenHessian) {
  constexpr int Dim = TestFixture::Dim;
  std::mt19937 rng(17);
  for (int trial = 0; trial < 100; ++trial) {
    const Vec<Dim> x = this->random_point(rng, 0.0, 1.2);
    EXPECT_EQ(this->kernel.value(x), this->kernel.value(-x));
    EXPECT_EQ(this->kernel.gradient(x), (-this->kernel.gradient(-x)).eval());
    EXPECT_EQ(this->kernel.hessian(x), this->kernel.hessian(-x));
    // Radial: the gradient points towards the origin (W decreases with r).
    if (x.norm() < TestFixture::support_radius) {
      EXPECT_LT(this->kernel.gradient(x).dot(x), 0.0);
    }
  }
}

TYPED_TEST(KernelTest, CompactSupport) {
  constexpr int Dim = TestFixture::Dim;
  const double r_s = TestFixture::support_radius;
  std::mt19937 rng(19);
  std::normal_distribution<double> normal;
  for (int trial = 0; trial < 100; ++trial) {
    Vec<Dim> dir;
    for (int d = 0; d < Dim; ++d) dir[d] = normal(rng);
    dir.normalize();
    // At r = r_s exactly and beyond it, everything is exactly zero.
    for (double q : {1.0, 1.0 + 1e-12, 1.1, 2.0, 10.0}) {
      const Vec<Dim> x = dir * q * r_s;
      if (x.norm() < r_s) continue;  // rounding of dir * r_s may fall inside
      EXPECT_EQ(this->kernel.value(x), 0.0);
      EXPECT_EQ(this->kernel.gradient(x), Vec<Dim>::Zero());
      EXPECT_EQ(this->kernel.hessian(x), Mat<Dim>::Zero());
    }
  }
  const KernelRadial at = this->kernel.radial(r_s);
  EXPECT_EQ(at.value, 0.0);
  EXPECT_EQ(at.first, 0.0);
  EXPECT_EQ(at.second, 0.0);
  // Approaching r_s from inside, W, W' and W'' all vanish (the kernels are C2 at the edge).
  const KernelRadial inside = this->kernel.radial(r_s * (1 - 1e-9));
  EXPECT_NEAR(inside.value, 0.0, 1e-12 * this->value_scale());
  EXPECT_NEAR(inside.first, 0.0, 1e-8 * this->gradient_scale());
  EXPECT_NEAR(inside.second, 0.0, 1e-6 * this->hessian_scale());
  EXPECT_GT(this->kernel.radial(r_s * 0.99).value, 0.0);
}

TYPED_TEST(KernelTest, NonNegative) {
  const double r_s = TestFixture::support_radius;
  for (int k = 0; k <= 3000; ++k) {
    const double r = 1.5 * r_s * k / 3000.0;
    const double w = this->kernel.radial(r).value;
    EXPECT_GE(w, 0.0) << "r / r_s = " << r / r_s;
    if (r < r_s) {
      EXPECT_GT(w, 0.0) << "r / r_s = " << r / r_s;
    }
  }
}

TYPED_TEST(KernelTest, SmoothAtTheOrigin) {
  // grad W(0) = 0 and hess W(0) = W''(0) I, and the Hessian is continuous there (W'/r -> W''(0)).
  constexpr int Dim = TestFixture::Dim;
  const Vec<Dim> zero = Vec<Dim>::Zero();
  EXPECT_EQ(this->kernel.gradient(zero), zero);
  const double second = this->kernel.radial(0.0).second;
  EXPECT_LT(second, 0.0);
  EXPECT_EQ(this->kernel.hessian(zero), (second * Mat<Dim>::Identity()).eval());
  // Both kernels are only C2 at the origin (W''' (0) != 0), so the Hessian deviates from
  // W''(0) I linearly in q: by 36 q (cubic) and 120 q (Wendland) in units of sigma / r_s^2.
  Vec<Dim> tiny = Vec<Dim>::Constant(1e-7 * TestFixture::support_radius);
  EXPECT_LE((this->kernel.hessian(tiny) - second * Mat<Dim>::Identity()).norm(),
            1e-4 * this->hessian_scale());
  EXPECT_LE(this->kernel.gradient(tiny).norm(), 1e-5 * this->gradient_scale());
}

template <int Dim>
void check_cubic_joint() {
  // The two cubic pieces meet at q = 1/2 with matching W, W' and W'' (the spline is C2).
  const double r_s = 0.07;
  const Kernel<Dim> kernel(KernelType::cubic_spline, r_s);
  const double sigma = kernel.radial(0.0).value;
  const KernelRadial below = kernel.radial(0.5 * r_s * (1 - 1e-12));
  const KernelRadial above = kernel.radial(0.5 * r_s * (1 + 1e-12));
  EXPECT_NEAR(below.value, above.value, 1e-10 * sigma);
  EXPECT_NEAR(below.first, above.first, 1e-10 * sigma / r_s);
  EXPECT_NEAR(below.second, above.second, 1e-10 * sigma / (r_s * r_s));
  // And the values there are the textbook ones: W = sigma/4, W' = -3/2 sigma/r_s, W'' = 6
  // sigma/r_s^2.
  EXPECT_NEAR(below.value, 0.25 * sigma, 1e-10 * sigma);
  EXPECT_NEAR(below.first, -1.5 * sigma / r_s, 1e-10 * sigma / r_s);
  EXPECT_NEAR(below.second, 6.0 * sigma / (r_s * r_s), 1e-9 * sigma / (r_s * r_s));
  // The normalisation constants of Monaghan (1992) with h = r_s / 2: 10 / (7 pi h^2) in 2D
  // and 1 / (pi h^3) in 3D.
  const double pi = 3.14159265358979323846, h = 0.5 * r_s;
  EXPECT_NEAR(sigma, Dim == 2 ? 10.0 / (7 * pi * h * h) : 1.0 / (pi * h * h * h), 1e-12 * sigma);
}

TEST(KernelCubicSpline, ContinuousAtTheJoint2D) { check_cubic_joint<2>(); }
TEST(KernelCubicSpline, ContinuousAtTheJoint3D) { check_cubic_joint<3>(); }

TEST(KernelType, FromAndToString) {
  EXPECT_EQ(kernel_type_from_string("cubic_spline"), KernelType::cubic_spline);
  EXPECT_EQ(kernel_type_from_string("wendland_c2"), KernelType::wendland_c2);
  EXPECT_STREQ(to_string(KernelType::wendland_c2), "wendland_c2");
  EXPECT_THROW(kernel_type_from_string("gaussian"), std::invalid_argument);
  const Kernel<2> kernel(KernelType::wendland_c2, 0.3);
  EXPECT_EQ(kernel.type(), KernelType::wendland_c2);
  EXPECT_EQ(kernel.support_radius(), 0.3);
}

}  // namespace
}  // namespace ipsph
