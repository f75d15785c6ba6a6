#include "wtp/app/reduce_cmd.hpp"

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <iostream>
#include <memory>

#include "wtp/app/export_cmd.hpp"
#include "wtp/box/core.hpp"
#include "wtp/config/config.hpp"
#include "wtp/files/files.hpp"
#include "wtp/program/reduce.hpp"

namespace wtp {

namespace {

int invalid(const std::string& file, const std::string& what) {
  std::cerr << escape_one_line(file) << ":1:1: " << escape_one_line(what) << "\n";
  return 2;
}

// --tolerance as metres: a finite number > 0 (false: not one).
bool parse_tolerance(const std::string& s, double& out) {
  char* end = nullptr;
  const double v = std::strtod(s.c_str(), &end);
  if (s.empty() || end == nullptr || *end != '\0' || !std::isfinite(v) || !(v > 0.0)) return false;
  out = v;
  return true;
}

bool load_inputs(const ReduceOptions& o, Config& cfg, Program& prog, Diagnostics& diag) {
  if (!o.config.empty() && !load_config(o.config, cfg, diag)) return false;
  if (o.config.empty()) return load_program(o.program, prog, diag);
  const Pose tool = flange_T_tcp(cfg);  // every point's tcp/quat the FK of its joints with it
  return load_program(o.program, prog, diag, &tool);
}

}  // namespace

int cmd_reduce(const ReduceOptions& o) {
  Config cfg;  // the built-in defaults unless --config
  Diagnostics diag;
  Program prog;
  if (!load_inputs(o, cfg, prog, diag)) {
    diag.print(std::cerr);
    return 2;
  }
  ReduceParams rp;
  rp.tolerance_m = cfg.program.path_tolerance;
  if (!o.tolerance.empty() && !parse_tolerance(o.tolerance, rp.tolerance_m))
    return invalid(o.program, "--tolerance: the path tolerance must be a number of metres > 0 (got " + o.tolerance + ")");
  if (prog.path.size() < 2)
    return invalid(o.program, "path: the program holds no continuous recording to reduce (got " +
                                  std::to_string(prog.path.size()) + " path samples)");
  const std::vector<OutputSpec> outs{OutputSpec{o.out, "--out", o.force, ""}};
  std::vector<InputRef> inputs{{o.program, "--program"}};
  if (!o.config.empty()) inputs.push_back({o.config, "--config"});
  if (!check_outputs(outs, inputs, diag, false)) {
    diag.print(std::cerr);
    return 2;
  }
  auto cell = std::make_unique<CellParams>();
  cell_params(cfg, *cell);
  TrajParams tp = playback_traj_params(cfg, *cell);
  std::string err;
  if (o.config.empty() && !taught_tool(tp.kin, prog.path, "path", tp.flange_T_tcp, &err)) return invalid(o.program, err);
  rp.max_speed_mps = cfg.program.playback_speed * cfg.safety.max_tcp_speed;
  rp.max_points = int(kMaxProgramFilePoints) - int(prog.points.size());
  if (!prog.points.empty()) rp.not_before_s = prog.points.back().t_s;
  ReduceResult r;
  if (rp.max_points < 2) return invalid(o.program, "points: the program is full (got " + std::to_string(prog.points.size()) + " points)");
  if (!reduce_path(prog.path, rp, tp, r)) return invalid(o.program, "path: no significant points: " + r.error);
  const size_t first = prog.points.size();
  prog.points.insert(prog.points.end(), r.points.begin(), r.points.end());
  std::vector<OutputLock> locks;
  if (!check_outputs(outs, inputs, diag) || !lock_outputs(outs, locks, diag)) {
    diag.print(std::cerr);
    return 2;
  }
  remove_stale_temporaries(o.out);
  if (!write_file_atomic(o.out, serialize_program(prog), &err))
    return invalid(o.out, "--out: cannot write the file (got " + err + ")");
  std::printf("%zu path samples -> points[%zu..%zu] (%zu points), every sample within %.3f mm of their playback "
              "(tolerance %.3f mm), %.2f s at 100 %%\n",
              prog.path.size(), first, prog.points.size() - 1, r.points.size(), 1e3 * r.worst_m, 1e3 * rp.tolerance_m,
              r.played_s);
  return 0;
}

}  // namespace wtp
