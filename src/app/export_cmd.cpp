#include "wtp/app/export_cmd.hpp"

#include <cmath>
#include <cstdio>
#include <iostream>

#include "wtp/config/config.hpp"
#include "wtp/files/files.hpp"
#include "wtp/kin/kin.hpp"
#include "wtp/program/pdl2.hpp"
#include "wtp/program/program_file.hpp"
#include "wtp/program/motion.hpp"

namespace wtp {

namespace {

/// One line whatever the names and values it quotes hold (control characters escaped).
int invalid(const std::string& file, const std::string& what) {
  std::cerr << escape_one_line(file) << ":1:1: " << escape_one_line(what) << "\n";
  return 2;
}

}  // namespace

/// The flange -> TCP transform the program was taught with: every point holds its joints and the
/// TCP pose computed from them, so flange^-1 * TCP is the same for all of them.
bool taught_tool(const kin::KinParams& kp, const std::vector<ProgramPoint>& pts, const char* key, Pose& tool,
                 std::string* err) {
  for (size_t i = 0; i < pts.size(); ++i) {
    const ProgramPoint& p = pts[i];
    const Pose F = kin::fk_flange(kp, p.joints);
    const Pose X{p.tcp, p.quat.normalized().toRotationMatrix()};
    const Pose T = F.inverse() * X;
    if (i == 0) {
      tool = T;
      continue;
    }
    const double dp = (T.p - tool.p).norm(), dr = rotation_angle(tool.R.transpose() * T.R);
    if (dp > 1e-6 || dr > 1e-6) {
      char got[96];
      std::snprintf(got, sizeof got, "%.3f mm, %.4f deg from %s[0]'s", 1000.0 * dp, dr * 180.0 / kPi, key);
      if (err)
        *err = std::string(key) + "[" + std::to_string(i) + "].tcp: the TCP is not where the joints and the tool of " + key +
               "[0] put it (got " + got + ")";
      return false;
    }
  }
  return true;
}

int cmd_export(const ExportOptions& o) {
  if (o.format != "pdl2")
    return invalid(o.program, "--format: unknown export format, pdl2 is the one there is (got " + o.format + ")");
  Config cfg;  // the built-in defaults unless --config
  Diagnostics diag;
  if (!o.config.empty() && !load_config(o.config, cfg, diag)) {
    diag.print(std::cerr);
    return 2;
  }
  Pdl2Options opt;
  Program prog;
  if (!o.config.empty()) {
    // The configured tool: every point's tcp/quat must be the FK of its joints with it.
    opt.flange_T_tcp = flange_T_tcp(cfg);
    if (!load_program(o.program, prog, diag, &opt.flange_T_tcp)) {
      diag.print(std::cerr);
      return 2;
    }
  } else if (!load_program(o.program, prog, diag)) {
    diag.print(std::cerr);
    return 2;
  }
  // The output, checked like every output (nothing created yet: no probe file).
  const std::vector<OutputSpec> outs{OutputSpec{o.out, "--out", o.force, ""}};
  std::vector<InputRef> inputs{{o.program, "--program"}};
  if (!o.config.empty()) inputs.push_back({o.config, "--config"});
  if (!o.out.empty() && !check_outputs(outs, inputs, diag, false)) {
    diag.print(std::cerr);
    return 2;
  }
  opt.name = o.name.empty() ? pdl2_name_from_path(o.program) : o.name;
  opt.default_blend_m = cfg.program.blend;
  opt.default_speed_mps = cfg.program.playback_speed * cfg.safety.max_tcp_speed;
  std::string err;
  if (o.config.empty() && !prog.points.empty() && !taught_tool(opt.kin, prog.points, "points", opt.flange_T_tcp, &err))
    return invalid(o.program, err);
  opt.origin.push_back("Taught with the wtp walk-through box; exported from " + o.program);
  opt.origin.push_back("robot " + prog.robot + (prog.created.empty() ? "" : ", created " + prog.created));
  if (!o.config.empty()) opt.origin.push_back("defaults and tool of " + o.config);
  MotionDefaults md;
  md.move = cfg.program.move_linear ? MoveType::linear : MoveType::joint;
  const std::string text = export_pdl2(motion_points_of(prog, md), opt, &err);
  if (text.empty()) return invalid(o.program, err);
  if (o.out.empty()) {
    std::cout << text;
    std::cout.flush();
    return std::cout ? 0 : 2;
  }
  // Every check has passed (the program exported in memory): the output is checked
  // again with its probe file, locked, and only then written.
  std::vector<OutputLock> locks;
  if (!check_outputs(outs, inputs, diag) || !lock_outputs(outs, locks, diag)) {
    diag.print(std::cerr);
    return 2;
  }
  remove_stale_temporaries(o.out);
  if (!write_file_atomic(o.out, text, &err)) return invalid(o.out, "--out: cannot write the file (got " + err + ")");
  return 0;
}

}  // namespace wtp
