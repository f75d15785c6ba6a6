// The box core's boot: the configuration (checked once, by the loader of
// src/config) mapped onto every stage's parameters and state, one function
// a stage.
#include <algorithm>
#include <cmath>
#include <vector>

#include "wtp/box/core.hpp"

namespace wtp {

BoxCore::BoxCore() : link{C4gLink(C4gLinkParams{})}, pendant{PendantMonitor(PendantParams{}, 0)} {}

namespace {

// Largest speed of the points the safety stage watches (flange, P, TCP and
// tool.monitored_points) at joints q moving at dq: the playback plans with it.
double point_speed_cb(const void* ctx, const Joints& q, const Joints& dq) {
  const CellParams& p = *static_cast<const CellParams*>(ctx);
  Mat6 J;
  const Pose f = kin::jacobian_flange(p.ik.kin, q, J);
  const Vec6 tw = J * dq;
  const Vec3 v = tw.head<3>(), w = tw.tail<3>();
  auto at = [&](const Vec3& r_flange) { return (v + w.cross(f.R * r_flange)).norm(); };
  double m = std::max({v.norm(), at(p.watched.flange_T_tcp.p), at(p.watched.flange_T_P.p)});
  for (int i = 0; i < p.watched.monitored_count; ++i) m = std::max(m, at(p.watched.monitored_flange_m[size_t(i)]));
  return m;
}

control::ToolFrames tool_frames(const Config& cfg) {
  control::ToolFrames f;
  f.flange_to_sensor = cfg.robot.flange_to_sensor.pose();
  f.grasp = cfg.tool.grasp.pose();
  f.tcp = cfg.tool.tcp.pose();
  return f;
}

void init_sense(const Config& cfg, const AdcFormat& fmt, SenseParams& p, SenseStage& s) {
  p.fmt = fmt;
  p.adc.saturation_v = cfg.sensor.saturation_v;
  p.adc.stuck_enabled = cfg.sensor.stuck.enabled;
  p.adc.stuck_window_samples = std::max(1, int(std::lround(cfg.sensor.stuck.window_s * 10000.0)));
  p.adc.stuck_tolerance_counts = uint32_t(cfg.sensor.stuck.tolerance_counts);
  p.adc.bands = sense::rail_bands(p.fmt, p.adc.saturation_v);  // the rail rule in counts
  p.health.limits << cfg.sensor.limits.force, cfg.sensor.limits.torque;
  p.health.missing_limit = cfg.sensor.missing_limit;
  p.C_inv = cfg.sensor.calibration.matrix_inv;
  s.wrench.C = cfg.sensor.calibration.matrix;
  s.wrench.tool.mass_kg = cfg.tool.mass;
  s.wrench.tool.com_S_m = cfg.tool.com;
  s.wrench.tool.r_SP_S_m = cfg.tool.grasp.xyz;
  s.wrench.tool.R_SP = rpy_to_R(cfg.tool.grasp.rpy);
  s.wrench.deadband_force_n = cfg.sensor.deadband.force;
  s.wrench.deadband_torque_nm = cfg.sensor.deadband.torque;
  s.bias.configure(sense::bias_window_cycles(cfg.sensor.bias_window_s), cfg.sensor.bias_auto, cfg.sensor.bias_v);
  const DriftConfig& d = cfg.sensor.drift;
  sense::DriftParams dp;
  dp.enabled = d.enabled;
  dp.window_s = d.window;
  dp.rate_force_nps = d.rate_force;
  dp.rate_torque_nmps = d.rate_torque;
  dp.total_force_n = d.total_force;
  dp.total_torque_nm = d.total_torque;
  dp.load_force_n = d.load_force;
  dp.load_torque_nm = d.load_torque;
  dp.noise_force_n = d.noise_force;
  dp.noise_torque_nm = d.noise_torque;
  s.drift.configure(dp);
}

// The virtual tool the operator feels (eqs 6-9, friction from the loader's coefficients).
void init_virtual_tool(const Config& cfg, const CellParams& cell, control::AdmittanceParams& a) {
  a.mass_kg = cfg.virtual_tool.mass;
  a.inertia_P_kgm2 = cfg.virtual_tool.inertia;
  a.com_P_m = cfg.virtual_tool.com;
  a.gravity = cfg.virtual_tool.gravity;
  a.friction = control::make_friction(cfg.virtual_tool.friction_spec());
  a.damping_rot_nmsprad = cfg.virtual_tool.damping.rotational;
  a.frames = tool_frames(cfg);
  // The virtual tool's own governor keeps 2 % below the hard limit, so the
  // governor on the references (which must respect joint accelerations)
  // rarely has to act.
  a.max_tcp_speed_mps = 0.98 * cfg.safety.max_tcp_speed;
  // The containment of the virtual tool holds at 90 % of the limit, so that
  // the arm's tracking (inverse kinematics bounds) keeps the references sent
  // within safety.max_penetration; the fault is above 102 %.
  a.max_penetration_m = 0.9 * cfg.safety.max_penetration;
  a.monitored_count = cell.watched.monitored_count;
  for (int i = 0; i < a.monitored_count; ++i) a.monitored_P_m[size_t(i)] = cfg.tool.monitored_points[size_t(i)];
}

// The guidance modes (config/keys.md): names, free axes, frames, scales and
// speed limits as the loader checked them.
void init_modes(const Config& cfg, guidance::ModeSet& set) {
  set.count = std::min(int(cfg.guidance.modes.size()), guidance::kMaxModes);
  for (int i = 0; i < set.count; ++i) {
    const GuidanceModeConfig& m = cfg.guidance.modes[size_t(i)];
    guidance::Mode& g = set.mode[size_t(i)];
    g.name.fill('\0');
    m.name.copy(g.name.data(), std::min(m.name.size(), size_t(guidance::kModeNameChars - 1)));
    g.free = 0;
    for (int k = 0; k < guidance::kAxes; ++k)
      if (m.free[size_t(k)]) g.free = guidance::AxisMask(g.free | (1u << k));
    g.frame = m.tool_frame ? guidance::ModeFrame::tool : guidance::ModeFrame::world;
    g.scale = m.scale;
    g.max_speed_mps = std::min(m.max_speed, cfg.safety.max_tcp_speed);
    g.joint_space = m.joint_space;
    g.joint_inertia = m.joint_inertia;
    g.joint_damping = m.joint_damping;
  }
}

// The edges of guiding (config/keys.md safety.edges): the zones configured, the stop lines the arm's
// (board/robot.md "Edges"): a joint's 1 deg inside where the inverse kinematics stops it.
void init_edges(const Config& cfg, const CellParams& cell, guidance::EdgeParams& e) {
  const EdgesConfig& c = cfg.safety.edges;
  constexpr double kDeg = kPi / 180.0;
  e.joint_zone_rad = c.joint_deg * kDeg;
  e.joint_stop_rad = cell.ik.limit_margin_rad + 1.0 * kDeg;
  e.reach_zone_m = c.reach_m;
  e.shoulder_zone_m = c.shoulder_m;
  e.wrist_zone_rad = c.wrist_deg * kDeg;
  e.stiffness_npm = c.stiffness;
  e.damping_nspm = c.damping;
  guidance::edge_geometry(cell.ik.kin, e);
}

void init_motion(const Config& cfg, const CellParams& cell, const BoxOptions& opt, MotionParams& p, MotionStage& s) {
  guidance::CycleParams& g = p.guide;
  init_virtual_tool(cfg, cell, g.adm);
  g.walls = cell.walls;
  init_modes(cfg, g.modes);
  g.ik = cell.ik;
  g.stability = control::make_stability(cfg.virtual_tool.stability, double(exec::kMajorNs) * 1e-9);
  g.flange_T_P = cell.watched.flange_T_P;
  init_edges(cfg, cell, g.edges);
  g.max_tcp_speed_mps = cfg.safety.max_tcp_speed;
  g.stop_time_s = cfg.safety.stop_time_s;
  g.exact_reference = opt.exact_reference;
  control::ExactToolParams x;
  x.mass_kg = cfg.virtual_tool.mass;
  x.inertia_P_kgm2 = cfg.virtual_tool.inertia.asDiagonal();
  x.com_P_m = cfg.virtual_tool.com;
  x.gravity = cfg.virtual_tool.gravity;
  x.friction = g.adm.friction;
  x.damping_rot_nmsprad = cfg.virtual_tool.damping.rotational;
  guidance::init(g, x, s.guide);
  p.defaults.move = cfg.program.move_linear ? MoveType::linear : MoveType::joint;
  p.contact_force_n = cfg.program.contact_force;
  p.contact_torque_nm = cfg.program.contact_torque;
  p.force.search_m = cfg.program.force_search;
  p.max_tcp_speed_mps = cfg.safety.max_tcp_speed;
  p.C_inv = cfg.sensor.calibration.matrix_inv;
}

// Production playback (config/program.md): the trajectory generator's limits
// and buffers (allocated here, once).
bool init_playback(const Config& cfg, const CellParams& cell, PlaybackStage& s, std::string* err) {
  const TrajParams tp = playback_traj_params(cfg, cell);
  TrajError te = TrajError::none;
  if (!s.traj.configure(tp, &te)) {
    if (err) *err = std::string("program: ") + traj_error_text(te);
    return false;
  }
  s.override_pct = 100.0 * s.traj.override_factor();
  return true;
}

void init_safety(const Config& cfg, SafetyParams& p) {
  p.stop_time_s = cfg.safety.stop_time_s;
  p.max_joint_decel = cfg.safety.max_joint_decel;
  p.bias_time_s = cfg.sensor.bias_window_s;
  p.auto_bias = cfg.sensor.bias_auto;
  p.max_tcp_speed_mps = cfg.safety.max_tcp_speed;
  p.max_penetration_m = cfg.safety.max_penetration;
  p.overrun_limit = cfg.exec.overrun_limit;
  // exec.overrun_fault: `auto` is a fault here (the virtual clock, the tests);
  // `wtp run` resolves it against the real-time set-up before the executive starts.
  p.overrun_fault = cfg.exec.overrun_fault != ExecConfig::OverrunFault::never;
}

void init_pendant(const Config& cfg, PendantStage& s) {
  PendantParams pp;
  pp.timeout_ns = int64_t(cfg.can.pendant_timeout_ms) * 1000000;
  pp.disagree_ns = int64_t(cfg.can.channel_disagree_ms) * 1000000;
  s.monitor = PendantMonitor(pp, 0);
}

void init_diag(const Config& cfg, DiagStage& s) {
  DiagParams dp;
  dp.node_id = uint8_t(cfg.can.node_id);
  dp.heartbeat_ns = int64_t(cfg.can.heartbeat_ms) * 1000000;
  dp.diag_ns = int64_t(cfg.can.diag_period_ms) * 1000000;
  dp.torque_cob_id = uint32_t(cfg.can.torque_cob_id);
  dp.slot_cob_id = uint32_t(cfg.can.slot_cob_id);
  dp.bus_cob_id = uint32_t(cfg.can.bus_cob_id);
  dp.tool_cob_id = uint32_t(cfg.can.tool_cob_id);
  s.sched = DiagScheduler(dp);
  canopen::SlaveParams sp;
  sp.diag = dp;
  sp.auto_start = cfg.can.auto_start;
  sp.sdo_timeout_ns = int64_t(cfg.can.sdo_timeout_ms) * 1000000;
  sp.config.virtual_mass_kg = cfg.virtual_tool.mass;
  sp.config.damping_translational_nspm = cfg.virtual_tool.damping.translational;
  sp.config.damping_rotational_nmsprad = cfg.virtual_tool.damping.rotational;
  sp.config.max_tcp_speed_mps = cfg.safety.max_tcp_speed;
  sp.config.max_penetration_m = cfg.safety.max_penetration;
  sp.config.wall_count = int(cfg.walls.size());
  s.slave.init(sp);
}

void init_link(const Config& cfg, const CellParams& cell, LinkStage& s) {
  C4gLinkParams lp;
  lp.velocity_scale = cfg.c4g.velocity_scale;
  lp.timing.missed_limit = cfg.c4g.missed_limit;
  lp.timing.margin_ns = int64_t(cfg.c4g.jitter_tolerance_us) * 1000;
  lp.restart_quiet_ns = int64_t(cfg.c4g.restart_after_ms) * 1000000;
  // c4g.stall_fault: `auto` is a fault here (the virtual clock, the tests);
  // `wtp run` resolves it against the real-time set-up before the executive starts.
  lp.count_stalls = cfg.c4g.stall_fault == C4gConfig::StallFault::never;
  lp.q_min_rad = cell.limits.q_min_rad;
  lp.q_max_rad = cell.limits.q_max_rad;
  lp.dq_max_rad_s = cell.limits.dq_max_radps;
  s.link = C4gLink(lp);
}

}  // namespace

// The robot, the frames of the tool, the walls, the joint limits. The loader
// holds the lists to their array sizes (tool.monitored_points, walls).
void cell_params(const Config& cfg, CellParams& p) {
  const control::ToolFrames frames = tool_frames(cfg);
  p.flange_T_S = frames.flange_to_sensor;
  p.watched.flange_T_P = p.flange_T_S * frames.grasp;
  p.watched.flange_T_tcp = p.watched.flange_T_P * frames.tcp;
  p.watched.monitored_count = std::min(int(cfg.tool.monitored_points.size()), control::kMaxMonitored);
  for (int i = 0; i < p.watched.monitored_count; ++i)
    p.watched.monitored_flange_m[size_t(i)] =
        p.watched.flange_T_P.p + p.watched.flange_T_P.R * cfg.tool.monitored_points[size_t(i)];
  p.walls.count = std::min(int(cfg.walls.size()), control::kMaxWalls);
  p.wall_names.clear();
  for (const WallConfig& w : cfg.walls) p.wall_names.push_back(w.name);
  for (int i = 0; i < p.walls.count; ++i) {
    const WallConfig& w = cfg.walls[size_t(i)];
    p.walls.wall[size_t(i)] = control::Wall{w.point, w.normal.normalized(), w.stiffness, w.damping, w.max_force};
  }
  p.limits.q_min_rad = p.ik.kin.q_min_rad;
  p.limits.q_max_rad = p.ik.kin.q_max_rad;
  p.limits.dq_max_radps = p.ik.kin.dq_max_radps;
  p.ik.limit_margin_rad = std::max(p.ik.limit_margin_rad, cfg.safety.joint_margin_deg * kPi / 180.0);
}

TrajParams playback_traj_params(const Config& cfg, const CellParams& cell) {
  TrajParams tp;
  tp.kin = cell.ik.kin;
  tp.max_speed_radps = cell.limits.dq_max_radps;
  tp.max_accel_radps2 = cell.ik.kin.ddq_max_radps2;
  tp.max_jerk_radps3 = kDefaultJerkPerAccel_1ps * cell.ik.kin.ddq_max_radps2;
  tp.fraction = cfg.program.playback_speed;
  tp.max_point_speed_mps = cfg.safety.max_tcp_speed;
  tp.point_speed = &point_speed_cb;
  tp.point_speed_ctx = &cell;
  tp.flange_T_tcp = cell.watched.flange_T_tcp;
  tp.default_blend_m = cfg.program.blend;
  tp.tolerance_m = cfg.program.playback_tolerance_m;
  // Every planned motion stays within the walls (config/program.md "Walls").
  tp.walls = plan_walls_of(cell.walls, cell.watched, kPlanDepthShare * cfg.safety.max_penetration);
  return tp;
}

bool box_init(BoxCore& c, const Config& cfg, const AdcFormat& fmt, const BoxOptions& opt, std::string* err) {
  BoxParams& p = c.p;
  p.opt = opt;
  cell_params(cfg, p.cell);
  init_sense(cfg, fmt, p.sense, c.sense);
  init_motion(cfg, p.cell, opt, p.motion, c.motion);
  if (!init_playback(cfg, p.cell, c.motion.play, err)) return false;
  init_safety(cfg, p.safety);
  init_pendant(cfg, c.pendant);
  init_diag(cfg, c.diag);
  init_link(cfg, p.cell, c.link);
  c.teach.recorder.configure(1.0 / cfg.program.record_rate_hz);
  return true;
}

namespace {

// `FILE:LINE:COL: points[i]: what (got X)` at the point's place in its file (`program: ...` without one).
std::string point_error(const Program& prog, int i, const std::string& what, const std::string& got) {
  Diagnostic d;
  d.file = prog.source;
  d.path = "points[" + std::to_string(i) + "]";
  d.what = what;
  d.got = got;
  if (i >= 0 && size_t(i) < prog.points.size()) d.mark = prog.points[size_t(i)].mark;
  if (d.file.empty() || d.mark.line <= 0) return "program: " + d.path + ": " + what + " (got " + got + ")";
  return d.str();
}

std::string fmt_joints_deg(const Joints& q) {
  std::string s = "[";
  for (int k = 0; k < 6; ++k) s += (k ? ", " : "") + fmt_num(std::round(q[k] * 1800.0 / kPi) / 10.0);
  return s + "] deg";
}

}  // namespace

bool box_load_program(BoxCore& c, const Program& prog, std::string* err) {
  auto fail = [&](const std::string& m) {
    if (err) *err = m;
    return false;
  };
  Trajectory& traj = c.motion.play.traj;
  if (prog.points.size() > size_t(kMaxProgramPoints)) return fail("program: more than 256 points");
  const std::vector<MotionPoint> pts = motion_points_of(prog, c.p.motion.defaults);
  for (size_t i = 0; i < pts.size(); ++i)
    if (!within_limits(pts[i].joints, c.p.cell.limits.q_min_rad, c.p.cell.limits.q_max_rad))
      return fail(point_error(prog, int(i), "outside the joint limits", "joints " + fmt_joints_deg(pts[i].joints)));
  TrajError e = TrajError::none;
  int bad = -1;
  if (!traj.load(pts.data(), int(pts.size()), &e, &bad)) return fail(point_error(prog, bad, traj_error_text(e), "its fields"));
  // Every motion between two points is planned once here (the first one, from
  // wherever the robot is at `play`, only then): a linear move that cannot be
  // played, a point or a motion that goes too far behind a wall is refused
  // before anything starts.
  if (!pts.empty() && !traj.validate(pts[0].joints, &e, &bad)) {
    traj.load(nullptr, 0);
    if (e == TrajError::wall) {
      const MotionRefusalText t = wall_refusal_text(traj.wall_hit(), c.p.cell.wall_names);
      return fail(point_error(prog, bad, t.what, t.got));
    }
    const bool lin = bad >= 0 && pts[size_t(bad)].move == MoveType::linear;
    return fail(point_error(prog, bad, traj_error_text(e), lin ? "move: linear" : "move: joint"));
  }
  c.bus.motion.program_loaded = traj.point_count() > 0;
  return true;
}

void box_set_time_origin(BoxCore& c, int64_t t0_ns) {
  c.log.t0_set = true;
  c.log.t0_ns = t0_ns;
}

}  // namespace wtp
