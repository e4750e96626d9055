#pragma once
// The solvers `ipsph compare --solvers` knows: each name maps to a solver of the registry
// (solvers/solver.hpp), the scene overrides that make it a variant, and the sweep its runs
// follow. Adding a variant is one line of the table in compare_solvers.cpp.

#include <string>
#include <vector>

namespace ipsph {

/// How a solver's runs are swept (docs/results.md, "How the comparison is made").
enum class SweepKind {
  ip,     // the fixed step h × the Newton density tolerance
  wcsph,  // the CFL factor at the scene's stiffness and at c = 10 v_max
  dfsph,  // the CFL factor × the density tolerance (--dfsph-tolerances)
  single  // one run at the scene's settings: a registry solver with no sweep of its own
};

struct SolverVariant {
  std::string name;                    // as --solvers spells it
  std::string registry_name;           // the solver of solver_names() it runs
  std::vector<std::string> overrides;  // --set applied to each of its runs (after the user's)
  SweepKind sweep = SweepKind::single;
};

/// The variants of the table, in the order `--help` lists them.
const std::vector<SolverVariant>& solver_variants();

/// The variant a --solvers name means: an entry of the table, else a solver of the registry
/// (swept as SweepKind::single). Throws std::invalid_argument for a name that is neither, or
/// whose registry solver this build does not have, listing the names it knows.
SolverVariant solver_variant(const std::string& name);

/// Every name solver_variant accepts in this build, comma-separated.
std::string known_compare_solvers();

}  // namespace ipsph
