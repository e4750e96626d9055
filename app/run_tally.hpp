#pragma once
// What the step loop keeps count of: the time, the step statistics of summary.json, how the
// run ended and the output times reached; saved whole in a checkpoint.

#include <algorithm>
#include <cmath>
#include <limits>
#include <nlohmann/json.hpp>
#include <string>

#include "solvers/solver.hpp"

namespace ipsph {

struct RunTally {
  double t = 0;
  double dt_min = std::numeric_limits<double>::infinity(), dt_max = 0;
  double max_error = 0, mean_error_sum = 0;
  long steps = 0, penetrations = 0;
  long cap_hits = 0;                 // steps that ended at the solver's iteration cap
  double worst_cap_compression = 0;  // the largest compression of those steps
  long steps_cut = 0;                // steps the solver wanted longer than the output interval
  double dt_requested_max = 0;       // the longest step the solver proposed
  std::string status = "ok", message;
  bool finite = true;
  int frame = 0;  // output times reached after t = 0

  /// A step's figures; unknown (NaN) ones of a failed step are left out of the tallies.
  void add_step(double dt, const StepResult& r) {
    ++steps;
    dt_min = std::min(dt_min, dt);
    dt_max = std::max(dt_max, dt);
    if (std::isfinite(r.max_density_error)) max_error = std::max(max_error, r.max_density_error);
    if (std::isfinite(r.mean_density_error)) mean_error_sum += r.mean_density_error;
    penetrations += r.penetrations;
    if (r.cap_hit) {
      ++cap_hits;
      if (std::isfinite(r.max_density_error))
        worst_cap_compression = std::max(worst_cap_compression, r.max_density_error);
    }
  }
  void stop(std::string why_status, std::string why) {
    status = std::move(why_status);
    message = std::move(why);
  }

  nlohmann::json to_json() const {
    return {{"t", t},
            {"dt_min", dt_min},
            {"dt_max", dt_max},
            {"max_error", max_error},
            {"mean_error_sum", mean_error_sum},
            {"steps", steps},
            {"penetrations", penetrations},
            {"cap_hits", cap_hits},
            {"worst_cap_compression", worst_cap_compression},
            {"steps_cut", steps_cut},
            {"dt_requested_max", dt_requested_max},
            {"status", status},
            {"message", message},
            {"finite", finite},
            {"frame", frame}};
  }
  void from_json(const nlohmann::json& j) {
    t = j.at("t"), dt_min = j.at("dt_min"), dt_max = j.at("dt_max");
    max_error = j.at("max_error"), mean_error_sum = j.at("mean_error_sum");
    steps = j.at("steps"), penetrations = j.at("penetrations");
    cap_hits = j.at("cap_hits"), worst_cap_compression = j.at("worst_cap_compression");
    steps_cut = j.at("steps_cut"), dt_requested_max = j.at("dt_requested_max");
    status = j.at("status"), message = j.at("message");
    finite = j.at("finite"), frame = j.at("frame");
  }
};

}  // namespace ipsph
