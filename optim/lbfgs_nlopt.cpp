#include "optim/lbfgs_nlopt.hpp"

#include <nlopt.h>

#include <algorithm>
#include <cmath>
#include <exception>
#include <limits>
#include <stdexcept>

namespace ipsph {

namespace {

/// Owns an nlopt_opt: destroyed on every path out, exceptions included.
class NloptHandle {
 public:
  NloptHandle(nlopt_algorithm algorithm, unsigned n) : opt_(nlopt_create(algorithm, n)) {
    if (!opt_) throw std::runtime_error("NLopt: cannot create an L-BFGS optimizer");
  }
  ~NloptHandle() { nlopt_destroy(opt_); }
  NloptHandle(const NloptHandle&) = delete;
  NloptHandle& operator=(const NloptHandle&) = delete;
  nlopt_opt get() const { return opt_; }

 private:
  nlopt_opt opt_;
};

/// NLopt works on y = d .* (x - origin) and f = (E - E_origin) / energy_scale, with
/// d = sqrt(diag H) / sigma (or 1 / sigma) and energy_scale = sigma^2, sigma = max|grad E / d|
/// at the start: unit curvature per coordinate (a unit step along -grad f is a Jacobi step)
/// and a unit largest partial derivative, so that Luksan's absolute gradient stop
/// (max|grad f| <= 1e-8) means a reduction by 1e-8, whatever the units of E.
struct Scaling {
  Eigen::VectorXd origin, d;
  double energy_origin = 0, energy_scale = 1;
};

struct Context {
  Problem* problem = nullptr;
  nlopt_opt opt = nullptr;
  const Scaling* scaling = nullptr;
  Eigen::VectorXd x, gradient;
  Eigen::VectorXd best_x;  // the lowest feasible point evaluated
  double best_energy = std::numeric_limits<double>::infinity();
  int evaluations = 0;
  std::string error;
};

double evaluate(Context& c, unsigned n, const double* y, double* grad) {
  const Scaling& s = *c.scaling;
  c.x = s.origin + Eigen::Map<const Eigen::VectorXd>(y, n).cwiseQuotient(s.d);
  const double e = c.problem->value(c.x);
  if (!std::isfinite(e)) {
    if (grad) Eigen::Map<Eigen::VectorXd>(grad, n).setZero();
    return HUGE_VAL;
  }
  if (e < c.best_energy) {
    c.best_energy = e;
    c.best_x = c.x;
  }
  if (grad) {
    c.problem->gradient(c.x, c.gradient);
    Eigen::Map<Eigen::VectorXd>(grad, n) = c.gradient.cwiseQuotient(s.d) / s.energy_scale;
  }
  return (e - s.energy_origin) / s.energy_scale;
}

// The C callback: nothing may propagate out of it.
double objective(unsigned n, const double* x, double* grad, void* data) {
  auto* c = static_cast<Context*>(data);
  ++c->evaluations;
  try {
    return evaluate(*c, n, x, grad);
  } catch (const std::exception& e) {
    c->error = e.what();
  } catch (...) {
    c->error = "unknown exception in the objective";
  }
  nlopt_force_stop(c->opt);
  if (grad) Eigen::Map<Eigen::VectorXd>(grad, n).setZero();
  return HUGE_VAL;
}

/// Runs f, a call of the problem outside NLopt; what it throws lands in c.error (false).
template <class F>
bool guarded(Context& c, F f) {
  try {
    f();
    return true;
  } catch (const std::exception& e) {
    c.error = e.what();
  } catch (...) {
    c.error = "unknown exception in the problem";
  }
  return false;
}

const char* result_name(nlopt_result r) {
  switch (r) {
    case NLOPT_SUCCESS: return "success";
    case NLOPT_STOPVAL_REACHED: return "stopval_reached";
    case NLOPT_FTOL_REACHED: return "ftol_reached";
    case NLOPT_XTOL_REACHED: return "xtol_reached";
    case NLOPT_MAXEVAL_REACHED: return "maxeval_reached";
    case NLOPT_MAXTIME_REACHED: return "maxtime_reached";
    case NLOPT_FAILURE: return "failure";
    case NLOPT_INVALID_ARGS: return "invalid_args";
    case NLOPT_OUT_OF_MEMORY: return "out_of_memory";
    case NLOPT_ROUNDOFF_LIMITED: return "roundoff_limited";
    case NLOPT_FORCED_STOP: return "forced_stop";
    default: break;
  }
  return "unknown";
}

/// diag(H) = diag of the blocks + sum_k w_k R_kj^2 + the extra's diagonal.
Eigen::VectorXd hessian_diagonal(const StructuredHessian& h) {
  const int b = h.block_size;
  Eigen::VectorXd d(h.size());
  for (int j = 0; j < h.size(); ++j) d[j] = h.blocks(j % b, j);
  for (int k = 0; k < h.rows.outerSize(); ++k)
    for (Eigen::SparseMatrix<double, Eigen::RowMajor>::InnerIterator it(h.rows, k); it; ++it)
      d[it.col()] += h.weights[k] * it.value() * it.value();
  for (const Eigen::Triplet<double>& t : h.extra)
    if (t.row() == t.col()) d[t.row()] += t.value();
  return d;
}

/// The scaling at the start point x (E(x) finite), with max|grad E| there.
Scaling scaling_at(Problem& problem, const Eigen::VectorXd& x, bool precondition,
                   double& gradient_norm) {
  Scaling s;
  s.origin = x;
  s.energy_origin = problem.value(x);
  Eigen::VectorXd root_diagonal = Eigen::VectorXd::Ones(x.size());
  if (precondition) {
    StructuredHessian h;
    problem.hessian(x, h);
    const Eigen::VectorXd diagonal = hessian_diagonal(h);
    const double floor = 1e-12 * std::max(diagonal.maxCoeff(), 0.0);
    for (Eigen::Index i = 0; i < x.size(); ++i)
      root_diagonal[i] = std::sqrt(std::max(diagonal[i], floor));
    if (!(root_diagonal.minCoeff() > 0) || !root_diagonal.allFinite()) root_diagonal.setOnes();
  }
  Eigen::VectorXd g;
  problem.gradient(x, g);
  gradient_norm = g.lpNorm<Eigen::Infinity>();
  double sigma = g.cwiseQuotient(root_diagonal).lpNorm<Eigen::Infinity>();
  if (!(sigma > 0) || !std::isfinite(sigma)) sigma = 1;
  s.d = root_diagonal / sigma;
  s.energy_scale = sigma * sigma;
  return s;
}

/// One NLopt run of at most `evaluations` from the scaling's origin; the best point lands in
/// c.best_x.
nlopt_result run_round(Context& c, const Scaling& s, const LbfgsSettings& settings,
                       int evaluations) {
  const unsigned n = static_cast<unsigned>(s.origin.size());
  const NloptHandle opt(NLOPT_LD_LBFGS, n);
  c.opt = opt.get();
  nlopt_set_min_objective(opt.get(), objective, &c);
  // xtol_abs per coordinate in y = d x: step_tolerance in x, none with the caller's test (a
  // restarted L-BFGS takes tiny first steps: an xtol stop would end rounds after ~10 evaluations).
  const Eigen::VectorXd xtol = (settings.accept ? 0.0 : settings.step_tolerance) * s.d;
  nlopt_set_xtol_abs(opt.get(), xtol.data());
  nlopt_set_maxeval(opt.get(), evaluations);
  nlopt_set_vector_storage(opt.get(), static_cast<unsigned>(settings.memory));
  std::vector<double> y(n, 0.0);
  double f = 0;
  return nlopt_optimize(opt.get(), y.data(), &f);
}

}  // namespace

LbfgsReport minimize_lbfgs(Problem& problem, Eigen::VectorXd& x, const LbfgsSettings& settings) {
  LbfgsReport report;
  Context c;
  c.problem = &problem;
  c.best_x = x;
  c.best_energy = problem.value(x);
  if (!std::isfinite(c.best_energy))
    throw std::invalid_argument("L-BFGS: the start point is infeasible");
  const bool rounds = static_cast<bool>(settings.accept);
  const int round_size = rounds && settings.round_evaluations > 0 ? settings.round_evaluations
                                                                  : settings.max_evaluations;
  nlopt_result result = NLOPT_SUCCESS;
  bool accepted = false;
  while (c.evaluations < settings.max_evaluations && c.error.empty()) {
    const double energy_before = c.best_energy;
    double gradient_norm = 0;
    Scaling s;
    if (!guarded(c,
                 [&] { s = scaling_at(problem, c.best_x, settings.precondition, gradient_norm); }))
      break;
    if (report.rounds == 0) report.start_gradient = gradient_norm;
    c.scaling = &s;
    result =
        run_round(c, s, settings, std::min(round_size, settings.max_evaluations - c.evaluations));
    ++report.rounds;
    if (!c.error.empty()) break;
    accepted =
        rounds ? settings.accept(c.best_x) : (result > 0 || result == NLOPT_ROUNDOFF_LIMITED);
    // Done when the test holds, after one round without a test, or after a round without decrease.
    if (accepted || !rounds || !(c.best_energy < energy_before)) break;
  }
  x = c.best_x;
  guarded(c, [&] {
    Eigen::VectorXd g;
    problem.gradient(x, g);
    report.final_gradient = g.lpNorm<Eigen::Infinity>();
  });
  report.evaluations = c.evaluations;
  report.final_energy = c.best_energy;
  report.result = result_name(result);
  report.error = c.error;
  report.converged = accepted && report.error.empty() && std::isfinite(report.final_energy);
  return report;
}

}  // namespace ipsph
