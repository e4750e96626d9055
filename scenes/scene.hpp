#pragma once
// The scene: everything a run needs, parsed from JSON (see docs/scenes.md). Vectors have the
// scene's dimension (2 or 3); the simulation converts them to fixed-size vectors.

#include <map>
#include <optional>
#include <string>
#include <vector>

#include "sph/world.hpp"

namespace ipsph {

struct FluidMaterial {
  double rest_density = 1000.0;  // kg/m^3
  double bulk_modulus = 2.2e9;   // Pa (kappa)
  double viscosity = 0.0;        // kinematic, m^2/s (0: no viscosity term)
};

struct FluidBlock {
  std::string shape = "box";           // "box" or "sphere" (a disk in 2D)
  std::vector<double> min, max;        // box
  std::vector<double> center;          // sphere
  double radius = 0;                   // sphere
  std::vector<double> velocity;        // initial velocity (default 0)
  std::vector<double> velocity_gradient;  // optional Dim*Dim row-major L: v = velocity + L (x - center)
};

struct ColliderSpec {
  std::string type;                     // "box", "sphere", "half_space"
  std::vector<double> min, max;         // box container
  std::vector<double> center;           // sphere obstacle
  double radius = 0;
  std::vector<double> normal, point;    // half-space
  std::vector<double> velocity;         // prescribed velocity (default 0)
  bool boundary_samples = true;         // sample ghost particles for the density
};

struct IpSettings {
  double dt = 0.002;                   // fixed step, s
  std::string hessian = "gauss_newton";  // "gauss_newton" or "projected"
  std::string linear = "schur";        // "schur" or "full"
  std::string start_point = "inertial";  // Newton's start: "inertial" x^n + h v^n or "prediction" x^n + h v^n + h^2 g
  std::string minimizer = "newton";    // "newton" (projected Newton) or "lbfgs" (NLopt, comparison)
  bool compression_only = true;        // clamp (J - 1) at 0 from above
  double active_margin = 0.01;         // keep the Gauss-Newton term for J < 1 + margin
  bool boundary_energy = true;         // boundary samples carry the bulk energy too
  bool monotone_active_set = true;     // a bulk row, once in a step's Hessian, stays for the step
  double neighbor_skin = 0;            // Verlet-list skin as a fraction of r_s (0: exact lists)
  double velocity_tolerance = 0.01;    // fraction of max(h|g|, characteristic speed)
  double density_tolerance = 1e-3;     // eps_rho: the step changes no density by more than this
  int max_iterations = 100;
  std::string on_max_iterations = "continue";  // "continue" or "fail"
  double barrier_distance = 0;         // d_hat, m (0: spacing / 2)
  double barrier_stiffness = 0;        // kappa_b (0: mass / h^2)
  double max_displacement = 0;         // cap on |v| h / r_s (0: none) -> reduces the step
  double numerical_viscosity = 0;     // m^2/s added to fluid.viscosity for the IP solver's viscosity solve
};

struct ValidationSpec {
  std::string type;            // "", "martin_moyce", "elliptical_drop", "hydrostatic"
  double column_width = 0;     // martin_moyce: a
  double column_height = 0;    // martin_moyce: n^2 a
  std::string data_file;       // reference CSV; default from type, searched in ../shared/data etc.
};

struct Scene {
  std::string file;            // where it was read from (for messages)
  std::string name;
  int dimension = 2;
  double particle_spacing = 0;         // s, m
  std::string kernel = "cubic_spline";
  double support_radius_factor = 2.0;  // r_s = factor * s
  FluidMaterial fluid;
  std::vector<double> gravity;         // default zero
  double end_time = 1.0;
  double output_interval = 0.01;
  std::vector<FluidBlock> blocks;
  std::vector<ColliderSpec> colliders;
  WcsphSettings wcsph;
  IpSettings ip;
  ValidationSpec validation;
  int reorder_interval = 0;           // steps between space-filling-curve reorders (0: at start only)
};

}  // namespace ipsph
