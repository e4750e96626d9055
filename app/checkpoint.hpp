#pragma once
// Restart files (docs/design.md §5): `ipsph run --checkpoint-every T` writes OUT/checkpoint.cbor
// atomically, every T simulated seconds; `ipsph run --resume OUT` continues from it. The file
// is CBOR (binary JSON: doubles stored exactly) holding everything the continuation needs:
// the run's options, the particles in their current order, the solver's own state, the
// metrics history, the rows of steps.csv and the frames written so far.

#include <filesystem>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "app/run.hpp"
#include "sph/types.hpp"

namespace ipsph {

/// OUT/checkpoint.cbor.
std::filesystem::path checkpoint_path(const std::filesystem::path& folder);

/// Writes `state` as CBOR atomically (write_file_atomic) with a format tag.
void write_checkpoint(const std::filesystem::path& folder, nlohmann::json state);

/// Reads a checkpoint; throws std::invalid_argument naming the file if it is missing, not
/// CBOR or of another format (bad input: nothing has run).
nlohmann::json read_checkpoint(const std::filesystem::path& folder);

/// The options a continuation needs (scene, solver, overrides, times, output switches).
nlohmann::json options_to_json(const RunOptions& options);
/// `options` with the saved fields replaced by those of `saved`.
RunOptions options_from_json(const nlohmann::json& saved, RunOptions options);

/// Dim by N points as a flat column-major list, and back (throws unless it has Dim * n values).
template <int Dim>
nlohmann::json points_to_json(const Points<Dim>& points) {
  return std::vector<double>(points.data(), points.data() + points.size());
}
template <int Dim>
Points<Dim> points_from_json(const nlohmann::json& value, int n) {
  const std::vector<double> flat = value.get<std::vector<double>>();
  if (static_cast<long>(flat.size()) != static_cast<long>(Dim) * n)
    throw std::invalid_argument("checkpoint: a point array has " + std::to_string(flat.size()) +
                                " values for " + std::to_string(n) + " points");
  Points<Dim> points(Dim, n);
  for (std::size_t k = 0; k < flat.size(); ++k) points.data()[k] = flat[k];
  return points;
}

}  // namespace ipsph
