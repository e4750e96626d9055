// The solver registry: one factory per name.
#include "solvers/solver.hpp"

#include <functional>
#include <stdexcept>
#include <utility>

#include "solvers/dfsph/dfsph_solver.hpp"
#include "solvers/ip/ip_solver.hpp"
#include "solvers/wcsph/wcsph_solver.hpp"

namespace ipsph {

namespace {

template <int Dim>
using Factory = std::function<std::unique_ptr<Solver<Dim>>(World<Dim>&, const Scene&, double)>;

template <int Dim>
const std::vector<std::pair<std::string, Factory<Dim>>>& registry() {
  static const std::vector<std::pair<std::string, Factory<Dim>>> entries = {
      {"ip", [](World<Dim>& w, const Scene& s, double dt) { return make_ip_solver<Dim>(w, s, dt); }},
      {"wcsph", [](World<Dim>& w, const Scene& s, double dt) { return make_wcsph_solver<Dim>(w, s, dt); }},
      {"dfsph", [](World<Dim>& w, const Scene& s, double dt) { return make_dfsph_solver<Dim>(w, s, dt); }},
  };
  return entries;
}

}  // namespace

std::vector<std::string> solver_names() {
  std::vector<std::string> names;
  for (const auto& entry : registry<2>()) names.push_back(entry.first);
  return names;
}

template <int Dim>
std::unique_ptr<Solver<Dim>> make_solver(const std::string& name, World<Dim>& world,
                                         const Scene& scene, double dt_override) {
  std::string known;
  for (const auto& entry : registry<Dim>()) {
    if (entry.first == name) return entry.second(world, scene, dt_override);
    known += (known.empty() ? "" : ", ") + entry.first;
  }
  throw std::invalid_argument("unknown solver '" + name + "' (expected one of: " + known + ")");
}

template std::unique_ptr<Solver<2>> make_solver(const std::string&, World<2>&, const Scene&, double);
template std::unique_ptr<Solver<3>> make_solver(const std::string&, World<3>&, const Scene&, double);

}  // namespace ipsph
