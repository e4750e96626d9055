#include "optim/lbfgs_nlopt.hpp"

#include <nlopt.h>

#include <cmath>
#include <exception>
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

struct Context {
  Problem* problem;
  nlopt_opt opt;
  Eigen::VectorXd x, gradient;
  int evaluations = 0;
  std::string error;
};

double evaluate(Context& c, unsigned n, const double* x, double* grad) {
  c.x = Eigen::Map<const Eigen::VectorXd>(x, n);
  const double e = c.problem->value(c.x);
  if (!std::isfinite(e)) {
    if (grad) Eigen::Map<Eigen::VectorXd>(grad, n).setZero();
    return HUGE_VAL;
  }
  if (grad) {
    c.problem->gradient(c.x, c.gradient);
    Eigen::Map<Eigen::VectorXd>(grad, n) = c.gradient;
  }
  return e;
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
  const NloptHandle opt(NLOPT_LD_LBFGS, n);
  Context context{&problem, opt.get(), x, Eigen::VectorXd(), 0, std::string()};
  nlopt_set_min_objective(opt.get(), objective, &context);
  nlopt_set_xtol_abs1(opt.get(), settings.step_tolerance);
  nlopt_set_maxeval(opt.get(), settings.max_evaluations);
  nlopt_set_vector_storage(opt.get(), static_cast<unsigned>(settings.memory));
  double energy = 0;
  const nlopt_result result = nlopt_optimize(opt.get(), x.data(), &energy);
  LbfgsReport report;
  report.evaluations = context.evaluations;
  report.final_energy = energy;
  report.result = result_name(result);
  report.error = context.error;
  // A round-off-limited stop is a converged minimum to machine precision for L-BFGS.
  report.converged = (result > 0 || result == NLOPT_ROUNDOFF_LIMITED) && report.error.empty();
  if (!std::isfinite(energy)) report.converged = false;
  return report;
}

}  // namespace ipsph
