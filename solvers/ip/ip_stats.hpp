#pragma once
// What the IP solver accumulates over a run from its Newton reports, and writes to
// summary.json.

#include <cmath>
#include <cstdio>
#include <string>
#include <vector>
#include <limits>
#include <nlohmann/json.hpp>
#include <vector>

#include "optim/projected_newton.hpp"
#include "solvers/ip/energy_check.hpp"

namespace ipsph {

struct IpStats {
  long steps = 0;   // steps asked for (IpSolver::step)
  long solves = 0;  // accepted Newton solves: one per step, more where steps were halved
  long iterations_total = 0;
  int iterations_max = 0;  // of a step asked for, its halves' and discarded solves' included
  long backtracks = 0;
  long curvature_jumps = 0;  // line searches started at the probed parabola's minimizer
  long reversal_steps = 0;   // line searches started at a reversal's secant step
  long extrapolation_steps = 0;  // ... at a repeat's secant step, beyond the full step
  long curvature_step_steps = 0;  // steps that ran with the curvature step (auto: chosen)
  int line_search_failures = 0;
  // Newton directions solved again with bulk rows switched on, those rows, and directions
  // whose switched-on step did not descend (NewtonSettings::predict_activations).
  long activated_directions = 0, activated_rows = 0, activation_fallbacks = 0;
  int cap_hits = 0;  // accepted solves that ended at the cap
  // Solves discarded at the cap and taken again as two halves (solvers.ip.step_cuts), their
  // iterations (also in iterations_total: they were spent) and the shortest half taken.
  long discarded_solves = 0, discarded_iterations = 0;
  double shortest_half = std::numeric_limits<double>::infinity();
  int analyses = 0, orderings = 0, carried_orderings = 0, nested_dissection_orderings = 0;
  long presolve_iterations = 0;  // hybrid bulk model: Newton iterations on the linearized model
  int presolve_fallbacks = 0;    // ... steps whose linearized solution the nonlinear E rejected
  long viscosity_iterations = 0;
  long cg_iterations = 0;  // the pcg linear solve's (optim/pcg_step.hpp)
  int cg_unconverged = 0;
  // Numeric factorizations, and the Schur path's solves on an earlier one (optim/linear_solver.hpp).
  long factorizations = 0, reused_solves = 0, reuse_cg_iterations = 0, reuse_fallbacks = 0;
  // The pcg path's AMG setups, and its solves on a hierarchy kept from an earlier one.
  long amg_setups = 0, amg_reused_solves = 0;
  // ... and its solves with rows switched on (NewtonStepSolver::solve_switched), their CG iterations.
  long switched_solves = 0, switched_cg_iterations = 0;
  double viscosity_s = 0;
  double hessian_s = 0, line_search_s = 0, factorization_s = 0, solve_s = 0, analysis_s = 0;
  double min_boundary_distance = std::numeric_limits<double>::infinity();
  // The energy check (solvers/ip/energy_check.hpp).
  long energy_checked = 0, energy_unchecked = 0, energy_violations = 0;
  double worst_energy_margin = std::numeric_limits<double>::infinity();
  double worst_margin_over_tolerance = std::numeric_limits<double>::infinity();
  double max_total_energy_increase = -std::numeric_limits<double>::infinity();

  void add(const StepEnergy& e) {
    if (!e.checked()) {
      ++energy_unchecked;
      return;
    }
    ++energy_checked;
    if (e.violated()) ++energy_violations;
    worst_energy_margin = std::min(worst_energy_margin, e.margin);
    if (e.tolerance > 0) worst_margin_over_tolerance = std::min(worst_margin_over_tolerance, e.margin / e.tolerance);
    max_total_energy_increase = std::max(max_total_energy_increase, e.total_change);
  }

  /// Adds an accepted Newton solve's report (a step's, or a half's).
  void add(const NewtonReport& report) {
    ++solves;
    if (report.hit_cap) ++cap_hits;
    add_work(report);
  }

  /// A solve that ended at the cap and is taken again as two halves of length `half`: its work
  /// counts, the solve itself does not (neither as a solve nor as a cap hit).
  void discard(const NewtonReport& report, double half) {
    add_work(report);
    ++discarded_solves;
    discarded_iterations += report.iterations;
    shortest_half = std::min(shortest_half, half);
  }

  /// A solve's work: its iterations, line searches, linear solves and times.
  void add_work(const NewtonReport& report) {
    iterations_total += report.iterations;
    backtracks += report.backtracks;
    curvature_jumps += report.curvature_jumps;
    reversal_steps += report.reversal_steps;
    extrapolation_steps += report.extrapolation_steps;
    line_search_failures += report.line_search_failures;
    activated_directions += report.activated_directions;
    activated_rows += report.activated_rows;
    activation_fallbacks += report.activation_fallbacks;
    hessian_s += report.hessian_s;
    line_search_s += report.line_search_s;
    factorization_s += report.linear.factorization_s;
    solve_s += report.linear.solve_s;
    analyses += report.linear.analyses;
    orderings += report.linear.orderings;
    carried_orderings += report.linear.carried_orderings;
    nested_dissection_orderings += report.linear.nested_dissection_orderings;
    analysis_s += report.linear.analysis_s;
    cg_iterations += report.linear.cg_iterations;
    cg_unconverged += report.linear.cg_unconverged;
    factorizations += report.linear.factorizations;
    reused_solves += report.linear.reused_solves;
    reuse_cg_iterations += report.linear.reuse_cg_iterations;
    reuse_fallbacks += report.linear.reuse_fallbacks;
    amg_setups += report.linear.amg_setups;
    amg_reused_solves += report.linear.amg_reused_solves;
    switched_solves += report.linear.switched_solves;
    switched_cg_iterations += report.linear.switched_cg_iterations;
  }

  /// A double as text that std::stod reads back exactly, infinities included.
  static std::string exact_text(double v) {
    char text[32];
    std::snprintf(text, sizeof text, "%.17g", v);
    return text;
  }

  /// Every counter, for a checkpoint (from_json restores them exactly).
  nlohmann::json to_json() const {
    return {
        {"steps", steps},
        {"solves", solves},
        {"iterations_total", iterations_total},
        {"iterations_max", iterations_max},
        {"backtracks", backtracks},
        {"curvature_jumps", curvature_jumps},
        {"reversal_steps", reversal_steps},
        {"extrapolation_steps", extrapolation_steps},
        {"curvature_step_steps", curvature_step_steps},
        {"line_search_failures", line_search_failures},
        {"activations", {activated_directions, activated_rows, activation_fallbacks}},
        {"cap_hits", cap_hits},
        {"halved", {discarded_solves, discarded_iterations}},
        {"shortest_half", exact_text(shortest_half)},
        {"analyses", analyses},
        {"orderings", {orderings, carried_orderings, nested_dissection_orderings}},
        {"presolve", {presolve_iterations, presolve_fallbacks}},
        {"viscosity_iterations", viscosity_iterations},
        {"cg_iterations", cg_iterations},
        {"cg_unconverged", cg_unconverged},
        {"factor_reuse", {factorizations, reused_solves, reuse_cg_iterations, reuse_fallbacks}},
        {"amg_reuse", {amg_setups, amg_reused_solves}},
        {"switched_solves", {switched_solves, switched_cg_iterations}},
        {"seconds", {viscosity_s, hessian_s, line_search_s, factorization_s, solve_s, analysis_s}},
        {"min_boundary_distance", std::isfinite(min_boundary_distance)
                                      ? nlohmann::json(min_boundary_distance)
                                      : nlohmann::json(nullptr)},
        {"energy_counts", {energy_checked, energy_unchecked, energy_violations}},
        // The extremes start at +-inf (nothing checked yet): kept as text so they round-trip.
        {"energy_extremes", {exact_text(worst_energy_margin), exact_text(worst_margin_over_tolerance),
                             exact_text(max_total_energy_increase)}}};
  }
  void from_json(const nlohmann::json& j) {
    steps = j.at("steps");
    solves = j.value("solves", steps);  // absent in older checkpoints, which had no halves
    iterations_total = j.at("iterations_total");
    iterations_max = j.at("iterations_max");
    backtracks = j.at("backtracks");
    curvature_jumps = j.value("curvature_jumps", 0L);
    reversal_steps = j.value("reversal_steps", 0L);  // absent in older checkpoints
    extrapolation_steps = j.value("extrapolation_steps", 0L);  // ... as this one
    curvature_step_steps = j.value("curvature_step_steps", 0L);  // absent in older checkpoints
    line_search_failures = j.at("line_search_failures");
    const std::vector<long> a = j.value("activations", std::vector<long>{0, 0, 0});  // absent in older checkpoints
    activated_directions = a.at(0), activated_rows = a.at(1), activation_fallbacks = a.at(2);
    cap_hits = j.at("cap_hits");
    const std::vector<long> halved = j.value("halved", std::vector<long>{0, 0});  // absent in older checkpoints
    discarded_solves = halved.at(0), discarded_iterations = halved.at(1);
    shortest_half = std::stod(j.value("shortest_half", std::string("inf")));
    analyses = j.at("analyses");
    // Absent in older checkpoints, and without its third count before METIS orderings.
    const std::vector<int> o = j.value("orderings", std::vector<int>{0, 0});
    orderings = o.at(0), carried_orderings = o.at(1);
    nested_dissection_orderings = o.size() > 2 ? o.at(2) : 0;
    const std::vector<long> presolve = j.value("presolve", std::vector<long>{0, 0});
    presolve_iterations = presolve.at(0), presolve_fallbacks = static_cast<int>(presolve.at(1));
    viscosity_iterations = j.at("viscosity_iterations");
    cg_iterations = j.value("cg_iterations", 0L);  // absent in older checkpoints
    cg_unconverged = j.value("cg_unconverged", 0);
    const std::vector<long> reuse = j.value("factor_reuse", std::vector<long>{0, 0, 0, 0});  // absent in older checkpoints
    factorizations = reuse.at(0), reused_solves = reuse.at(1);
    reuse_cg_iterations = reuse.at(2), reuse_fallbacks = reuse.at(3);
    const std::vector<long> amg = j.value("amg_reuse", std::vector<long>{0, 0});  // absent in older checkpoints
    amg_setups = amg.at(0), amg_reused_solves = amg.at(1);
    const std::vector<long> switched = j.value("switched_solves", std::vector<long>{0, 0});  // absent in older checkpoints
    switched_solves = switched.at(0), switched_cg_iterations = switched.at(1);
    const std::vector<double> s = j.at("seconds");
    viscosity_s = s.at(0), hessian_s = s.at(1), line_search_s = s.at(2);
    factorization_s = s.at(3), solve_s = s.at(4), analysis_s = s.at(5);
    const nlohmann::json& d = j.at("min_boundary_distance");
    min_boundary_distance = d.is_null() ? std::numeric_limits<double>::infinity() : d.get<double>();
    const std::vector<long> counts = j.at("energy_counts");
    energy_checked = counts.at(0), energy_unchecked = counts.at(1), energy_violations = counts.at(2);
    const std::vector<std::string> extremes = j.at("energy_extremes");
    worst_energy_margin = std::stod(extremes.at(0));
    worst_margin_over_tolerance = std::stod(extremes.at(1));
    max_total_energy_increase = std::stod(extremes.at(2));
  }

  /// The run-level figures, as summary.json has them.
  void write(nlohmann::json& summary) const {
    summary["newton_iterations_total"] = iterations_total;
    summary["newton_iterations_max"] = iterations_max;
    summary["newton_iterations_mean"] = steps ? static_cast<double>(iterations_total) / steps : 0.0;
    summary["line_search_backtracks"] = backtracks;
    summary["line_search_curvature_jumps"] = curvature_jumps;
    summary["line_search_reversal_steps"] = reversal_steps;
    summary["line_search_extrapolation_steps"] = extrapolation_steps;
    summary["curvature_step_steps"] = curvature_step_steps;
    summary["line_search_failures"] = line_search_failures;
    summary["activations"] = {{"directions", activated_directions},
                              {"rows", activated_rows},
                              {"fallbacks", activation_fallbacks}};
    summary["halved_steps"] = {{"discarded_solves", discarded_solves},
                               {"accepted_solves", solves},
                               {"capped_solves", cap_hits},
                               {"discarded_iterations", discarded_iterations},
                               {"shortest_dt", std::isfinite(shortest_half) ? nlohmann::json(shortest_half)
                                                                           : nlohmann::json(nullptr)}};
    summary["min_boundary_distance"] =
        std::isfinite(min_boundary_distance) ? nlohmann::json(min_boundary_distance) : nlohmann::json(nullptr);
    summary["symbolic_analyses"] = analyses;
    summary["fresh_orderings"] = orderings;
    summary["carried_orderings"] = carried_orderings;
    summary["nested_dissection_orderings"] = nested_dissection_orderings;
    summary["presolve_iterations"] = presolve_iterations;
    summary["presolve_fallbacks"] = presolve_fallbacks;
    auto finite_or_null = [](double v) { return std::isfinite(v) ? nlohmann::json(v) : nlohmann::json(nullptr); };
    summary["energy_check"] = {{"checked_steps", energy_checked},
                               {"unchecked_steps", energy_unchecked},
                               {"violations", energy_violations},
                               {"worst_margin", finite_or_null(worst_energy_margin)},
                               {"worst_margin_over_tolerance", finite_or_null(worst_margin_over_tolerance)},
                               {"max_total_energy_increase", finite_or_null(max_total_energy_increase)}};
  }
};

}  // namespace ipsph
