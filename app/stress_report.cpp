#include "app/stress_report.hpp"

#include <fcntl.h>
#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <map>
#include <sstream>
#include <stdexcept>
#include <thread>

#include "app/output.hpp"

extern char** environ;

namespace ipsph {

namespace fs = std::filesystem;

const std::vector<double>* SteppedColumns::column(const std::string& name) const {
  for (std::size_t c = 0; c < names.size(); ++c)
    if (names[c] == name) return &values[c];
  return nullptr;
}

namespace {

std::vector<std::string> split_commas(const std::string& line) {
  std::vector<std::string> fields;
  std::stringstream in(line);
  std::string field;
  while (std::getline(in, field, ',')) fields.push_back(field);
  return fields;
}

double parse_value(const std::string& text, const fs::path& path, int line) {
  if (text == "nan") return std::nan("");
  if (text == "inf") return INFINITY;
  if (text == "-inf") return -INFINITY;
  std::size_t used = 0;
  double value = 0;
  try {
    value = std::stod(text, &used);
  } catch (const std::exception&) {
    used = 0;
  }
  if (used != text.size() || text.empty())
    throw std::runtime_error(path.string() + ":" + std::to_string(line) + ": not a number '" +
                             text + "'");
  return value;
}

}  // namespace

SteppedColumns read_steps_csv(const fs::path& path) {
  SteppedColumns table;
  std::ifstream in(path);
  std::string line;
  if (!in || !std::getline(in, line)) return table;
  table.names = split_commas(line);
  table.values.assign(table.names.size(), {});
  for (int number = 2; std::getline(in, line); ++number) {
    const std::vector<std::string> fields = split_commas(line);
    if (fields.size() != table.names.size())
      throw std::runtime_error(path.string() + ":" + std::to_string(number) + ": " +
                               std::to_string(fields.size()) + " values for " +
                               std::to_string(table.names.size()) + " columns");
    for (std::size_t c = 0; c < fields.size(); ++c)
      table.values[c].push_back(parse_value(fields[c], path, number));
  }
  return table;
}

std::string stress_outcome(const StressResult& r) {
  return r.violation.empty() ? r.status : "VIOLATION";
}

namespace {

std::string g4(double x) {
  if (std::isnan(x)) return "nan";
  char buffer[32];
  std::snprintf(buffer, sizeof buffer, "%.4g", x);
  return buffer;
}

/// A CSV field: quoted, inner quotes doubled, line breaks as spaces.
std::string quoted(std::string text) {
  std::string out = "\"";
  for (char ch : text) {
    if (ch == '"')
      out += "\"\"";
    else
      out += (ch == '\n' || ch == '\r') ? ' ' : ch;
  }
  return out + "\"";
}

std::string stability_csv(const std::vector<StressResult>& results) {
  std::string text =
      "solver,case,group,bulk_modulus,step,status,outcome,exit_code,finite,penetrations,"
      "max_compression,mean_compression,energy_increase,energy_increase_rel,energy_margin,energy_"
      "violations,"
      "newton_mean,newton_max,cap_hits,steps,simulated_time,end_time,wall_time_s,violation,"
      "message\n";
  for (const StressResult& r : results) {
    const StressCase& c = r.c;
    text += c.solver + "," + c.name + "," + c.group + "," + g4(c.bulk_modulus) + "," + g4(c.step) +
            "," + r.status + "," + stress_outcome(r) + "," + std::to_string(r.exit_code) + "," +
            (r.finite ? "true" : "false") + "," + std::to_string(r.penetrations) + "," +
            g4(r.max_compression) + "," + g4(r.mean_compression) + "," + g4(r.energy_increase) +
            "," + g4(r.energy_increase_rel) + "," + g4(r.energy_margin) + "," +
            std::to_string(r.energy_violations) + "," + g4(r.newton_mean) + "," + g4(r.newton_max) +
            "," + std::to_string(r.cap_hits) + "," + std::to_string(r.steps) + "," +
            g4(r.simulated_time) + "," + g4(r.end_time) + "," + g4(r.wall_time) + "," +
            quoted(r.violation) + "," + quoted(r.message) + "\n";
  }
  return text;
}

/// Per solver: the grid (rows kappa, columns h: outcome and max compression) and the
/// extreme scenes' table.
std::string solver_section(const std::string& solver, const std::vector<StressResult>& results) {
  std::map<double, std::map<double, const StressResult*>> grid;
  int cases = 0, kept = 0;
  std::string extreme;
  for (const StressResult& r : results) {
    if (r.c.solver != solver) continue;
    ++cases;
    if (r.violation.empty()) ++kept;
    if (r.c.group == "matrix") grid[r.c.bulk_modulus][r.c.step] = &r;
    if (r.c.group != "extreme") continue;
    extreme += "| " + r.c.name + " | " + stress_outcome(r) + " | " + (r.finite ? "yes" : "no") +
               " | " + std::to_string(r.penetrations) + " | " + g4(100 * r.max_compression) +
               " | " + g4(100 * r.mean_compression) + " | " + g4(r.energy_increase_rel) + " | " +
               g4(r.newton_mean) + " / " + g4(r.newton_max) + " | " + std::to_string(r.cap_hits) +
               " | " + g4(r.simulated_time) + " / " + g4(r.end_time) + " | " + g4(r.wall_time) +
               " |\n";
  }
  std::string text = "## " + solver + "\n\n" + std::to_string(kept) + " of " +
                     std::to_string(cases) + " cases keep the contract.\n\n";
  if (!grid.empty()) {
    text += "| κ (Pa) \\ h (s) |";
    for (const auto& [h, cell] : grid.begin()->second) text += " " + g4(h) + " |";
    text += "\n|---|";
    for (std::size_t k = 0; k < grid.begin()->second.size(); ++k) text += "---|";
    text += "\n";
    for (const auto& [kappa, row] : grid) {
      text += "| " + g4(kappa) + " |";
      for (const auto& [h, r] : row)
        text += " " + stress_outcome(*r) + ", " + g4(100 * r->max_compression) + " % |";
      text += "\n";
    }
  }
  text +=
      "\n| scene | outcome | finite | penetrations | max compr. % | mean compr. % | "
      "energy increase (rel.) | Newton mean / max | cap hits | t / end (s) | wall (s) |\n"
      "|---|---|---|---|---|---|---|---|---|---|---|\n" +
      extreme + "\n";
  return text;
}

std::string stability_md(const std::vector<StressResult>& results, bool quick, double wall) {
  std::vector<std::string> solvers;
  for (const StressResult& r : results)
    if (std::find(solvers.begin(), solvers.end(), r.c.solver) == solvers.end())
      solvers.push_back(r.c.solver);
  std::string text =
      std::string("# ipsph stress") + (quick ? " --quick" : "") + "\n\n" +
      std::to_string(results.size()) + " cases in " + g4(wall) +
      " s. Grid cells: outcome, max compression. Definitions: docs/stability.md.\n\n";
  for (const std::string& s : solvers) text += solver_section(s, results);
  std::string broken;
  for (const StressResult& r : results)
    if (!r.violation.empty())
      broken += "- " + r.c.solver + " " + r.c.name + ": " + r.violation + "\n";
  text += broken.empty() ? "Every case keeps the contract.\n" : "Contract violations:\n\n" + broken;
  return text;
}

/// /usr/bin/python3 app/plot_stress.py CSV PNG; empty on success, else what went wrong.
std::string plot_stress(const fs::path& csv, const fs::path& png) {
  const std::string python = "/usr/bin/python3";
  const std::string script = std::string(IPSPH_SOURCE_DIR) + "/app/plot_stress.py";
  if (::access(python.c_str(), X_OK) != 0) return python + " is not available";
  const fs::path log = png.parent_path() / "stability_plot.log";
  const ChildEnd end = run_child({python, script, csv.string(), png.string()}, log, 120);
  if (end.exit_code != 0) return script + " failed (see " + log.string() + ")";
  fs::remove(log);
  return "";
}

}  // namespace

ChildEnd run_child(const std::vector<std::string>& argv, const fs::path& log, double timeout) {
  posix_spawn_file_actions_t actions;
  posix_spawn_file_actions_init(&actions);
  posix_spawn_file_actions_addopen(&actions, STDOUT_FILENO, log.c_str(),
                                   O_WRONLY | O_CREAT | O_TRUNC, 0644);
  posix_spawn_file_actions_adddup2(&actions, STDOUT_FILENO, STDERR_FILENO);
  std::vector<char*> args;
  for (const std::string& a : argv) args.push_back(const_cast<char*>(a.c_str()));
  args.push_back(nullptr);
  pid_t pid = 0;
  const int spawned = posix_spawn(&pid, argv[0].c_str(), &actions, nullptr, args.data(), environ);
  posix_spawn_file_actions_destroy(&actions);
  if (spawned != 0)
    throw std::runtime_error("cannot start " + argv[0] + ": " + std::strerror(spawned));
  ChildEnd end;
  const auto start = std::chrono::steady_clock::now();
  int status = 0;
  while (waitpid(pid, &status, WNOHANG) == 0) {
    if (std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count() > timeout) {
      kill(pid, SIGKILL);
      waitpid(pid, &status, 0);
      end.timed_out = true;
      return end;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  if (WIFEXITED(status)) end.exit_code = WEXITSTATUS(status);
  if (WIFSIGNALED(status)) end.signal = WTERMSIG(status);
  return end;
}

void write_stress_report(const fs::path& out, const std::vector<StressResult>& results, bool quick,
                         double wall, bool plot) {
  write_file_atomic(out / "stability.csv", stability_csv(results));
  write_file_atomic(out / "stability.md", stability_md(results, quick, wall));
  if (!plot) return;
  const std::string problem = plot_stress(out / "stability.csv", out / "stability.png");
  if (!problem.empty()) std::fprintf(stderr, "warning: no stability.png: %s\n", problem.c_str());
}

}  // namespace ipsph
