#include "app/checkpoint.hpp"

#include <fstream>
#include <iterator>
#include <stdexcept>

#include "app/output.hpp"

namespace ipsph {

namespace fs = std::filesystem;

namespace {
constexpr const char* format_tag = "ipsph-checkpoint-1";
}

fs::path checkpoint_path(const fs::path& folder) { return folder / "checkpoint.cbor"; }

void write_checkpoint(const fs::path& folder, nlohmann::json state) {
  state["format"] = format_tag;
  const std::vector<std::uint8_t> bytes = nlohmann::json::to_cbor(state);
  write_file_atomic(checkpoint_path(folder), std::string(bytes.begin(), bytes.end()));
}

nlohmann::json read_checkpoint(const fs::path& folder) {
  const fs::path path = checkpoint_path(folder);
  std::ifstream in(path, std::ios::binary);
  if (!in) throw std::invalid_argument("cannot resume: no checkpoint '" + path.string() + "'");
  const std::vector<std::uint8_t> bytes((std::istreambuf_iterator<char>(in)),
                                        std::istreambuf_iterator<char>());
  nlohmann::json state = nlohmann::json::from_cbor(bytes, true, false);
  if (state.is_discarded() || !state.is_object() || state.value("format", "") != format_tag)
    throw std::invalid_argument("cannot resume: '" + path.string() +
                                "' is not an ipsph checkpoint (" + format_tag + ")");
  return state;
}

nlohmann::json options_to_json(const RunOptions& o) {
  return {{"scene_path", fs::absolute(o.scene_path).string()},
          {"solver", o.solver},
          {"end_time", o.end_time},
          {"dt", o.dt},
          {"overrides", o.overrides},
          {"write_frames", o.write_frames},
          {"wall_time_budget", o.wall_time_budget},
          {"checkpoint_every", o.checkpoint_every},
          {"track_energy", o.track_energy}};
}

RunOptions options_from_json(const nlohmann::json& saved, RunOptions o) {
  o.scene_path = saved.at("scene_path").get<std::string>();
  o.solver = saved.at("solver").get<std::string>();
  o.end_time = saved.at("end_time").get<double>();
  o.dt = saved.at("dt").get<double>();
  o.overrides = saved.at("overrides").get<std::vector<std::string>>();
  o.write_frames = saved.at("write_frames").get<bool>();
  o.wall_time_budget = saved.at("wall_time_budget").get<double>();
  o.checkpoint_every = saved.at("checkpoint_every").get<double>();
  o.track_energy = saved.at("track_energy").get<bool>();
  return o;
}

}  // namespace ipsph
