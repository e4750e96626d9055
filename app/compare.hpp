#pragma once
// `ipsph compare`: a work-precision sweep. Each solver is run over its own accuracy knob on one
// scene — the IP solver over the time step h and the Newton density tolerance ε_ρ, WCSPH over
// its CFL factor at two stiffnesses — and every run's error is set against its wall time
// (docs/results.md, DESIGN §6). The definitions of the sweep, the columns and the reference
// error are in docs/results.md ("How the comparison is made").

#include <filesystem>
#include <limits>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "scenes/scene.hpp"

namespace ipsph {

struct CompareOptions {
  std::string scene_path;
  std::string out_dir = "compare";
  std::vector<std::string> solvers = {"ip", "wcsph"};
  std::vector<double> dts;             // IP steps in s; empty: default_ip_steps
  std::vector<double> cfls;            // WCSPH CFL factors; empty: 0.1, 0.2, 0.4
  std::vector<double> tolerances;      // IP density tolerances; empty: scene's, 10 x scene's
  std::vector<std::string> overrides;  // --set a.b=value, applied to every run
  int threads = 0;                     // 0: OpenMP default (the same for every run)
  bool quiet = false;                  // no progress, no final table
  double budget = 600;                 // wall-time budget of each run, s (0: none)
  double reference_dt = 0;             // > 0: an extra IP reference run at this step
  bool plot = true;                    // call app/plot_compare.py for compare.png
};

/// What the default sweep is derived from (all SI).
struct SweepInputs {
  int dimension = 2;
  int particles = 0;
  double spacing = 0;          // s
  double support_radius = 0;   // r_s
  double rest_density = 1000;  // rho0
  double bulk_modulus = 0;     // the scene's kappa
  double sound_speed = 0;      // c = sqrt(kappa / rho0)
  double max_speed = 0;        // v_max: max(fastest initial particle, sqrt(2 |g| H))
  double wcsph_cfl = 0.4;      // the scene's solvers.wcsph.cfl
  double wcsph_cfl_dt = 0;     // wcsph_cfl * r_s / (c + v_max)
  double output_interval = 0.01;
  double end_time = 0;
  double density_tolerance = 1e-3;  // the scene's solvers.ip.density_tolerance
};

/// Reads the sweep inputs of a parsed scene. v_max is the largest initial particle speed or
/// the free-fall speed sqrt(2 |g| H) over the fluid's extent H along gravity (plus one
/// spacing), whichever is larger: sqrt(2 g H_column) for a dam break, the initial speed for
/// a drop. Builds the particles to measure them.
SweepInputs sweep_inputs(const Scene& scene);

/// One run of the sweep.
struct PlannedRun {
  std::string name;       // folder under DIR/runs/, unique in the sweep
  std::string solver;     // "ip" or "wcsph"
  std::string series;     // curve of the work-precision diagram, e.g. "ip, tol 0.001"
  std::string stiffness;  // "scene" (the scene's kappa) or "10 v_max" (artificial c)
  double dt = 0;          // IP: the fixed step; WCSPH: 0 (CFL step)
  double cfl = std::numeric_limits<double>::quiet_NaN();                // WCSPH's lambda
  double density_tolerance = std::numeric_limits<double>::quiet_NaN();  // IP's eps_rho
  double sound_speed = 0;   // m/s, the c the run's stiffness corresponds to
  double bulk_modulus = 0;  // Pa, rho0 c^2 (the scene's kappa, or WCSPH's effective one)
  bool reference = false;   // the run the reference_position_rms columns are measured against
  std::vector<std::string> overrides;  // the run's own --set (after the user's)
};

/// The default IP steps: a geometric sweep of at most 5 steps, at least a factor 2 apart,
/// from the WCSPH CFL step up to the output interval (the largest step the run loop takes).
/// If that span exceeds 3^4 = 81 (real stiffness), the 5 steps are the output interval
/// divided by 1, 3, 9, 27, 81. Each step is rounded to 3 significant digits; ascending.
std::vector<double> default_ip_steps(double wcsph_cfl_dt, double output_interval);

/// The runs of a compare, in the order they are run: the IP runs of the first tolerance at
/// every step (ascending), then of each further tolerance at the middle step and the next
/// larger one, then WCSPH by stiffness and ascending CFL factor. The reference is the IP
/// run at the smallest step and the first tolerance, or, with options.reference_dt > 0 (or
/// when "ip" is not among the solvers), an extra IP run at that step (default: the smallest
/// sweep step), placed first. WCSPH runs at the scene's kappa (sound_speed 0) and at
/// c = 10 v_max, unless that is within 1 % of the scene's c or v_max = 0. Throws
/// std::invalid_argument on an unknown solver or a non-positive knob.
std::vector<PlannedRun> plan_compare(const SweepInputs& inputs, const CompareOptions& options);

/// One output frame read back from a .vtu file: positions (3 per particle, z = 0 in 2D) and
/// the persistent particle ids.
struct ParticleFrame {
  double time = 0;
  std::vector<int> id;
  std::vector<double> position;  // 3 * N
  int size() const { return static_cast<int>(id.size()); }
};

/// Decodes standard base64 (RFC 4648, '=' padding, whitespace ignored). Throws
/// std::runtime_error on a character outside the alphabet.
std::vector<unsigned char> base64_decode(const std::string& text);

/// Parses a .vtu document as app/output.cpp writes it (inline binary arrays, UInt32 or
/// UInt64 header): the "Points" and "id" arrays and the "TimeValue" field. Throws
/// std::runtime_error naming `what` (the file) if an array is missing or malformed.
ParticleFrame parse_vtu_frame(const std::string& document, const std::string& what = "vtu");
ParticleFrame read_vtu_frame(const std::filesystem::path& file);

/// Every frame of a run folder, in time order, as listed by its particles.pvd. Empty if the
/// folder has no particles.pvd.
std::vector<ParticleFrame> read_frame_series(const std::filesystem::path& run_folder);

/// sqrt(mean_i |x_i - y_i|^2) over the particles of a, each matched by id with the particle
/// of b. Throws std::invalid_argument if the two frames do not hold the same ids.
double position_rms(const ParticleFrame& a, const ParticleFrame& b);

/// The error of a run against the reference run.
struct ReferenceError {
  double end = std::numeric_limits<double>::quiet_NaN();     // position RMS at end_time, m
  double frames = std::numeric_limits<double>::quiet_NaN();  // over all frames with t > 0, m
  int frames_used = 0;
};

/// Position RMS against the reference: `end` compares the frames at end_time (NaN unless both
/// series reach it); `frames` is sqrt(mean over the frames k with t_k > 0 present in both
/// series of rms_k^2), frames matched by time within time_tolerance.
ReferenceError reference_error(const std::vector<ParticleFrame>& run,
                               const std::vector<ParticleFrame>& reference, double end_time,
                               double time_tolerance);

/// A finished run: the plan, its summary.json (empty object if the run threw before writing
/// one; then status "failed" with the exception's message is set in it) and its reference
/// error.
struct CompareResult {
  PlannedRun run;
  nlohmann::json summary = nlohmann::json::object();
  ReferenceError reference;
};

/// A table cell: text, or a number (NaN printed as nan), or empty.
struct CompareCell {
  enum Kind { empty, text, number } kind = empty;
  std::string value;
  double number_value = 0;
  static CompareCell of_text(std::string s) { return {text, std::move(s), 0}; }
  static CompareCell of_number(double x) { return {number, {}, x}; }
};

/// One row per run; columns as docs/results.md lists them (fixed ones, every scene metric
/// found in any summary, the reference errors, message).
struct CompareTable {
  std::vector<std::string> columns;
  std::vector<std::vector<CompareCell>> rows;
  int column(const std::string& name) const;  // index, or -1
};

CompareTable make_compare_table(const std::vector<CompareResult>& results, double spacing);

/// Whether lower is better in this column (errors, compression): the columns where the best
/// run of each solver is marked.
bool is_error_column(const std::string& name);

/// For each cell, whether it is the best (lowest finite) value of an error column among the
/// status-"ok" rows of its solver (the reference row excluded from the reference_* columns).
std::vector<std::vector<bool>> best_cells(const CompareTable& table);

/// compare.csv: a header line, then one line per run; numbers at full precision, text quoted
/// when it holds a comma, a quote or a line break.
std::string compare_csv(const CompareTable& table);

/// The table in Markdown (numbers to 3 significant digits, the best of each solver in bold,
/// the message column left out).
std::string markdown_table(const CompareTable& table);

/// compare.md: a header describing the scene and the sweep, the table, the legend, the figure
/// and the messages of the runs that did not finish.
std::string compare_markdown(const CompareTable& table, const SweepInputs& inputs,
                             const CompareOptions& options, const std::string& scene_name,
                             const std::vector<CompareResult>& results);

/// The final table on stdout: name, status, step, wall time, steps, Newton iterations and the
/// error columns, aligned as plain text.
std::string text_table(const CompareTable& table);

/// Runs /usr/bin/python3 app/plot_compare.py CSV PNG (the script found through
/// IPSPH_SOURCE_DIR); returns an empty string on success, else what went wrong.
std::string plot_compare(const std::filesystem::path& csv, const std::filesystem::path& png);

/// The whole command: plans, runs each run into DIR/runs/<name>/, measures the reference
/// errors, writes DIR/compare.csv, DIR/compare.md and DIR/compare.png. Returns the exit
/// status: 0 when the sweep completed (runs that failed or went over budget are results, and
/// a failed plot is a warning), 2 on bad input (thrown as SceneError / invalid_argument
/// before any run). `results_out`, if given, receives the results.
int run_compare(const CompareOptions& options, std::vector<CompareResult>* results_out = nullptr);

}  // namespace ipsph
