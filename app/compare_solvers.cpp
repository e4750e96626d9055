#include "app/compare_solvers.hpp"

#include <algorithm>
#include <stdexcept>

#include "solvers/solver.hpp"

namespace ipsph {

const std::vector<SolverVariant>& solver_variants() {
  static const std::vector<SolverVariant> table = {
      {"ip", "ip", {}, SweepKind::ip},
      {"ip-lbfgs", "ip", {"solvers.ip.minimizer=lbfgs"}, SweepKind::ip},
      {"ip-linearized", "ip", {"solvers.ip.bulk_model=linearized"}, SweepKind::ip},
      {"ip-hybrid", "ip", {"solvers.ip.bulk_model=hybrid"}, SweepKind::ip},
      {"wcsph", "wcsph", {}, SweepKind::wcsph},
      {"dfsph", "dfsph", {}, SweepKind::dfsph},
  };
  return table;
}

namespace {

bool in_registry(const std::string& name) {
  const std::vector<std::string> names = solver_names();
  return std::find(names.begin(), names.end(), name) != names.end();
}

}  // namespace

std::string known_compare_solvers() {
  std::vector<std::string> known;
  for (const SolverVariant& v : solver_variants())
    if (in_registry(v.registry_name)) known.push_back(v.name);
  for (const std::string& name : solver_names())
    if (std::find(known.begin(), known.end(), name) == known.end()) known.push_back(name);
  std::string text;
  for (const std::string& name : known) text += (text.empty() ? "" : ", ") + name;
  return text;
}

SolverVariant solver_variant(const std::string& name) {
  for (const SolverVariant& v : solver_variants()) {
    if (v.name != name) continue;
    if (!in_registry(v.registry_name))
      throw std::invalid_argument(
          "--solvers: '" + name + "' runs the solver '" + v.registry_name +
          "', which this build does not have (known: " + known_compare_solvers() + ")");
    return v;
  }
  if (in_registry(name)) return {name, name, {}, SweepKind::single};
  throw std::invalid_argument("--solvers: unknown solver '" + name +
                              "' (known: " + known_compare_solvers() + ")");
}

}  // namespace ipsph
