#include "optim/lbfgs_nlopt.hpp"

#include <nlopt.h>

#include <cmath>
#include <stdexcept>

namespace ipsph {

namespace {

struct Context {
  Problem* problem;
  Eigen::VectorXd x, gradient;
  int evaluations = 0;
};

double objective(unsigned n, const double* x, double* grad, void* data) {
  auto* c = static_cast<Context*>(data);
  ++c->evaluations;
  c->x = Eigen::Map<const Eigen::VectorXd>(x, n);
  const double e = c->problem->value(c->x);
  if (!std::isfinite(e)) {
    if (grad) Eigen::Map<Eigen::VectorXd>(grad, n).setZero();
    return HUGE_VAL;
  }
  if (grad) {
    c->problem->gradient(c->x, c->gradient);
    Eigen::Map<Eigen::VectorXd>(grad, n) = c->gradient;
  }
  return e;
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

}  // namespace

LbfgsReport minimize_lbfgs(Problem& problem, Eigen::VectorXd& x, const LbfgsSettings& settings) {
  const unsigned n = static_cast<unsigned>(x.size());
  nlopt_opt opt = nlopt_create(NLOPT_LD_LBFGS, n);
  if (!opt) throw std::runtime_error("NLopt: cannot create an L-BFGS optimizer");
  Context context{&problem, x, Eigen::VectorXd()};
  nlopt_set_min_objective(opt, objective, &context);
  nlopt_set_xtol_abs1(opt, settings.step_tolerance);
  nlopt_set_maxeval(opt, settings.max_evaluations);
  nlopt_set_vector_storage(opt, static_cast<unsigned>(settings.memory));
  double energy = 0;
  const nlopt_result result = nlopt_optimize(opt, x.data(), &energy);
  nlopt_destroy(opt);
  LbfgsReport report;
  report.evaluations = context.evaluations;
  report.final_energy = energy;
  report.result = result_name(result);
  // A round-off-limited stop is a converged minimum to machine precision for L-BFGS.
  report.converged = result > 0 || result == NLOPT_ROUNDOFF_LIMITED;
  if (!std::isfinite(energy)) report.converged = false;
  return report;
}

}  // namespace ipsph
