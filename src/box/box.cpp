#include "wtp/box.hpp"

#include "wtp/control_brake.hpp"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <ctime>
#include <cstdio>
#include <cstdlib>

namespace wtp {

// Slot table: name, period (100 us minor frames), phase, budget (us).
// Every 500 Hz slot runs in minor 0, right after the C4G packet arrived, so
// the reply leaves inside the same minor frame. diag_tx runs in the middle of
// the major frame, away from the control slots; its scheduler sends each
// frame at its own period (heartbeat 100 ms, diagnostics 20-100 ms), so a
// call sends one or two frames.
constexpr exec::Slot<Box> kBoxSlots[kBoxSlotCount] = {
    {{"adc_sample", 1, 0, 5}, &Box::slot_adc_sample},
    {{"ft_filter", 1, 0, 4}, &Box::slot_ft_filter},
    {{"pendant_rx", 1, 0, 10}, &Box::slot_pendant_rx},
    {{"c4g_receive", 20, 0, 15}, &Box::slot_c4g_receive},
    {{"wrench", 20, 0, 6}, &Box::slot_wrench},
    {{"admittance", 20, 0, 25}, &Box::slot_admittance},
    {{"safety", 20, 0, 8}, &Box::slot_safety},
    {{"c4g_send", 20, 0, 15}, &Box::slot_c4g_send},
    {{"record", 20, 0, 6}, &Box::slot_record},
    {{"diag_tx", 20, 10, 40}, &Box::slot_diag_tx},
};
static_assert(exec::table_ok(kBoxSlots), "box slot table");

namespace {

/// Deceleration (m/s^2) the box plans with in front of the hard containment:
/// well within what the Smart SiX's joint accelerations give at the flange.
constexpr double kWallBrake_mps2 = 2.5;

Vec3 point_velocity(const Vec3& v_origin, const Vec3& w, const Vec3& r_offset) { return v_origin + w.cross(r_offset); }

bool within(const Joints& q, const Joints& lo, const Joints& hi) {
  for (int i = 0; i < 6; ++i)
    if (!(q[i] >= lo[i] - 1e-9 && q[i] <= hi[i] + 1e-9)) return false;
  return true;
}

double point_speed_cb(const void* ctx, const Joints& q, const Joints& dq) {
  const Box& b = *static_cast<const Box*>(ctx);
  Mat6 J;
  const Pose f = kin::jacobian_flange(b.kin_params(), q, J);
  const Vec6 tw = J * dq;
  const Vec3 v = tw.head<3>(), w = tw.tail<3>();
  const Vec3 tcp_off = f.R * b.flange_T_tcp().p;
  return std::max(v.norm(), point_velocity(v, w, tcp_off).norm());
}

}  // namespace

Box::Box() : pendant_(PendantParams{}, 0), link_(C4gLinkParams{}), exact_(control::ExactToolParams{}) {}

bool Box::init(const Config& cfg, const BoxPorts& ports, const BoxSinks& sinks, const BoxOptions& opt,
               std::string* err) {
  auto fail = [&](const std::string& m) {
    if (err) *err = m;
    return false;
  };
  if (!ports.sensor || !ports.c4g || !ports.can) return fail("box: a port is missing");
  ports_ = ports;
  sinks_ = sinks;
  opt_ = opt;
  fmt_ = ports.sensor->format();

  // ---- sensing
  adc_params_.saturation_v = cfg.sensor.saturation_v;
  adc_params_.stuck_enabled = cfg.sensor.stuck.enabled;
  adc_params_.stuck_window_samples = std::max(1, int(std::lround(cfg.sensor.stuck.window_s * 10000.0)));
  adc_params_.stuck_tolerance_counts = uint32_t(cfg.sensor.stuck.tolerance_counts);
  wrench_params_.C = cfg.sensor.calibration.matrix;
  wrench_params_.tool.mass_kg = cfg.tool.mass;
  wrench_params_.tool.com_S_m = cfg.tool.com;
  wrench_params_.tool.r_SP_S_m = cfg.tool.grasp.xyz;
  wrench_params_.tool.R_SP = rpy_to_R(cfg.tool.grasp.rpy);
  wrench_params_.deadband_force_n = cfg.sensor.deadband.force;
  wrench_params_.deadband_torque_nm = cfg.sensor.deadband.torque;
  health_params_.limits << cfg.sensor.limits.force, cfg.sensor.limits.torque;
  health_params_.missing_limit = cfg.sensor.missing_limit;
  C_inv_ = cfg.sensor.calibration.matrix_inv;
  bias_cycles_ = sense::bias_window_cycles(cfg.sensor.bias_window_s);
  bias_auto_ = cfg.sensor.bias_auto;
  if (!bias_auto_) bias_.set_explicit(cfg.sensor.bias_v);

  // ---- frames
  control::ToolFrames frames;
  frames.flange_to_sensor = cfg.robot.flange_to_sensor.pose();
  frames.grasp = cfg.tool.grasp.pose();
  frames.tcp = cfg.tool.tcp.pose();
  flange_T_S_ = frames.flange_to_sensor;
  flange_T_P_ = flange_T_S_ * frames.grasp;
  flange_T_tcp_ = flange_T_P_ * frames.tcp;

  // ---- virtual tool
  adm_params_.mass_kg = cfg.virtual_tool.mass;
  adm_params_.inertia_P_kgm2 = cfg.virtual_tool.inertia;
  adm_params_.com_P_m = cfg.virtual_tool.com;
  adm_params_.gravity = cfg.virtual_tool.gravity;
  control::FrictionSpec fs;
  fs.damping_translational_nspm = cfg.virtual_tool.damping.translational;
  fs.has_variable = cfg.virtual_tool.variable_damping.enabled;
  fs.d_min_nspm = cfg.virtual_tool.variable_damping.d_min;
  fs.d_max_nspm = cfg.virtual_tool.variable_damping.d_max;
  fs.v_min_mps = cfg.virtual_tool.variable_damping.v_min;
  fs.v_max_mps = cfg.virtual_tool.variable_damping.v_max;
  fs.fit = cfg.virtual_tool.variable_damping.fit == FrictionFit::v_max ? control::FrictionFit::v_max
                                                                        : control::FrictionFit::v_min;
  fs.has_speed_limit = cfg.virtual_tool.speed_limit.enabled;
  fs.v_safe_mps = cfg.virtual_tool.speed_limit.v_safe;
  fs.d_safe_nspm = cfg.virtual_tool.speed_limit.d_safe;
  fs.dv_safe_mps = cfg.virtual_tool.speed_limit.dv_safe;
  if (const char* e = control::friction_spec_error(fs)) return fail(std::string("virtual_tool: ") + e);
  adm_params_.friction = control::make_friction(fs);
  adm_params_.damping_rot_nmsprad = cfg.virtual_tool.damping.rotational;
  adm_params_.frames = frames;
  // The virtual tool's own governor keeps 2 % below the hard limit, so the
  // governor on the references (which must respect joint accelerations)
  // rarely has to act.
  adm_params_.max_tcp_speed_mps = 0.98 * cfg.safety.max_tcp_speed;
  // The containment of the virtual tool holds at 90 % of the limit, so that
  // the arm's tracking (inverse kinematics bounds) keeps the references sent
  // within safety.max_penetration; the fault is above 102 %.
  adm_params_.max_penetration_m = 0.9 * cfg.safety.max_penetration;
  max_pen_cfg_ = cfg.safety.max_penetration;
  if (cfg.tool.monitored_points.size() > size_t(control::kMaxMonitored))
    return fail("tool.monitored_points: at most 8 points");
  monitored_count_ = int(cfg.tool.monitored_points.size());
  adm_params_.monitored_count = monitored_count_;
  for (int i = 0; i < monitored_count_; ++i) {
    adm_params_.monitored_P_m[i] = cfg.tool.monitored_points[size_t(i)];
    monitored_flange_[i] = flange_T_P_.p + flange_T_P_.R * cfg.tool.monitored_points[size_t(i)];
  }
  if (cfg.walls.size() > size_t(control::kMaxWalls)) return fail("walls: at most 8 walls");
  walls_.count = int(cfg.walls.size());
  for (int i = 0; i < walls_.count; ++i) {
    const WallConfig& w = cfg.walls[size_t(i)];
    walls_.wall[i] = control::Wall{w.point, w.normal.normalized(), w.stiffness, w.damping, w.max_force};
  }
  exact_params_.mass_kg = cfg.virtual_tool.mass;
  exact_params_.inertia_P_kgm2 = cfg.virtual_tool.inertia.asDiagonal();
  exact_params_.com_P_m = cfg.virtual_tool.com;
  exact_params_.gravity = cfg.virtual_tool.gravity;
  exact_params_.friction = adm_params_.friction;
  exact_params_.damping_rot_nmsprad = cfg.virtual_tool.damping.rotational;
  exact_ = control::VirtualToolExact(exact_params_);

  // ---- kinematics, limits
  q_min_ = ik_params_.kin.q_min_rad;
  q_max_ = ik_params_.kin.q_max_rad;
  dq_max_ = ik_params_.kin.dq_max_radps;
  ik_params_.limit_margin_rad = std::max(ik_params_.limit_margin_rad, cfg.safety.joint_margin_deg * kPi / 180.0);

  // ---- safety
  safety_params_.stop_time_s = cfg.safety.stop_time_s;
  safety_params_.max_joint_decel = cfg.safety.max_joint_decel;
  safety_params_.bias_time_s = cfg.sensor.bias_window_s;
  safety_params_.auto_bias = cfg.sensor.bias_auto;
  safety_params_.max_tcp_speed_mps = cfg.safety.max_tcp_speed;
  safety_params_.max_penetration_m = cfg.safety.max_penetration;
  safety_params_.overrun_limit = cfg.exec.overrun_limit;

  // ---- pendant, diagnostics
  PendantParams pp;
  pp.timeout_ns = int64_t(cfg.can.pendant_timeout_ms) * 1000000;
  pp.disagree_ns = int64_t(cfg.can.channel_disagree_ms) * 1000000;
  pendant_ = PendantMonitor(pp, 0);
  DiagParams dp;
  node_id_ = uint8_t(cfg.can.node_id);
  dp.node_id = node_id_;
  dp.heartbeat_ns = int64_t(cfg.can.heartbeat_ms) * 1000000;
  dp.diag_ns = int64_t(cfg.can.diag_period_ms) * 1000000;
  diag_ = DiagScheduler(dp);

  // ---- C4G link
  C4gLinkParams lp;
  lp.velocity_scale = cfg.c4g.velocity_scale;
  lp.timing.missed_limit = cfg.c4g.missed_limit;
  lp.q_min_rad = q_min_;
  lp.q_max_rad = q_max_;
  lp.dq_max_rad_s = dq_max_;
  link_ = C4gLink(lp);

  // ---- playback / recording
  playback_params_.max_speed_rad_s = dq_max_;
  playback_params_.max_accel_rad_s2 = ik_params_.kin.ddq_max_radps2;
  playback_params_.max_point_speed_mps = cfg.safety.max_tcp_speed;
  playback_params_.fraction = cfg.program.playback_speed;
  playback_params_.point_speed = &point_speed_cb;
  playback_params_.point_speed_ctx = this;
  record_period_s_ = 1.0 / cfg.program.record_rate_hz;
  return true;
}

bool Box::load_program(const Program& p, std::string* err) {
  static Joints pts[kMaxProgramPoints];
  if (p.points.size() > size_t(kMaxProgramPoints)) {
    if (err) *err = "program: more than 256 points";
    return false;
  }
  for (size_t i = 0; i < p.points.size(); ++i) {
    pts[i] = p.points[i].joints;
    if (!within(pts[i], q_min_, q_max_)) {
      if (err) *err = "program: point " + std::to_string(i) + " is outside the joint limits";
      return false;
    }
  }
  if (!playback_.load(pts, int(p.points.size()))) {
    if (err) *err = "program: points are not finite";
    return false;
  }
  return true;
}

double Box::time_s(int64_t t_ns) {
  if (!t0_set_) {
    t0_set_ = true;
    t0_ns_ = t_ns;
  }
  return double(t_ns - t0_ns_) * 1e-9;
}

bool Box::wait_c4g(int64_t deadline_ns, int64_t& arrival_ns) {
  // Newest datagram wins; older ones still in the socket are handled by
  // c4g_receive as stale (answered, not trusted for timing).
  const int n = ports_.c4g->receive(pending_buf_, int(sizeof pending_buf_), deadline_ns);
  if (n <= 0) return false;
  pending_len_ = n;
  timespec ts;
  clock_gettime(CLOCK_MONOTONIC, &ts);
  pending_arrival_ns_ = int64_t(ts.tv_sec) * 1000000000 + ts.tv_nsec;
  arrival_ns = pending_arrival_ns_;
  return true;
}

// ------------------------------------------------------------------ 10 kHz

void Box::slot_adc_sample(Box& b, const exec::SlotTick&) {
  b.scan_status_ = SensorStatus::ok;
  b.n_scans_ = b.ports_.sensor->read_scans(b.scans_.data(), sense::kMaxScansPerSlot, b.scan_status_);
  if (b.n_scans_ < 0) b.n_scans_ = 0;
  sense::adc_slot_step(b.scans_.data(), b.n_scans_, b.scan_status_, b.fmt_, b.adc_params_, b.adc_);
}

void Box::slot_ft_filter(Box& b, const exec::SlotTick&) {
  if (b.scan_status_ == SensorStatus::ok) sense::ft_filter_step(b.scans_.data(), b.n_scans_, b.fmt_, b.filt_);
}

void Box::slot_pendant_rx(Box& b, const exec::SlotTick& t) {
  CanFrame f[8];
  const int n = b.ports_.can->receive(f, 8);
  for (int i = 0; i < n; ++i)
    if (f[i].id == kPendantCanId) b.pendant_.on_frame(f[i], t.t_ns);
}

// ------------------------------------------------------------------ 500 Hz

void Box::slot_c4g_receive(Box& b, const exec::SlotTick& t) {
  b.reply_due_ = false;
  auto handle = [&](const uint8_t* buf, int len, int64_t at_ns) {
    // Every cycle packet gets its own reply: one that came before this one in
    // the same frame is answered now, with the references being sent.
    if (b.reply_due_) {
      Box::reply_now(b, at_ns);
      b.reply_due_ = false;
    }
    int rl = 0;
    const C4gEvent ev = b.link_.on_datagram(buf, len, at_ns, b.tx_buf_, rl);
    if (ev == C4gEvent::cycle) {
      b.reply_due_ = true;  // answered by c4g_send with this cycle's references
      b.last_rx_ns_ = at_ns;
    } else if (rl > 0) {
      b.ports_.c4g->send(b.tx_buf_, rl);  // handshake, stale or bad packets: answer at once
    }
  };
  if (b.pending_len_ > 0) {
    handle(b.pending_buf_, b.pending_len_, b.pending_arrival_ns_);
    b.pending_len_ = 0;
  }
  // Everything else that is there now (the simulated controller, or packets
  // queued behind the one that woke us). Deadline in the past: no waiting.
  for (int k = 0; k < 8; ++k) {
    const int n = b.ports_.c4g->receive(b.rx_buf_, int(sizeof b.rx_buf_), b.opt_.c4g_event_paced ? 0 : t.t_ns);
    if (n <= 0) break;
    handle(b.rx_buf_, n, t.t_ns);
  }
  b.link_.poll(t.t_ns);
}

void Box::slot_wrench(Box& b, const exec::SlotTick&) {
  // Sensor orientation from the robot's actual joints (the reference until
  // the C4G has reported them).
  const Joints& q = b.link_.has_actual() ? b.link_.actual().q_rad : b.q_cmd_;
  const Pose S = kin::fk(b.ik_params_.kin, q, b.flange_T_S_);
  const sense::AdcFrameFlags fl = sense::adc_take_frame(b.adc_);

  // Auto bias while the safety supervisor holds its window open (hands off).
  if (b.safety_out_.take_bias) {
    if (!b.bias_window_open_) {
      b.bias_.start(b.bias_cycles_);
      b.bias_window_open_ = true;
      b.bias_done_ = false;
    }
    if (b.bias_.running() && b.bias_.step(b.filt_.volts, S.R, b.C_inv_, b.wrench_params_.tool)) b.bias_done_ = true;
  } else {
    if (b.bias_window_open_ && b.bias_.running()) {
      // Window closed by the supervisor before the estimate completed: finish on this sample.
      if (b.bias_.step(b.filt_.volts, S.R, b.C_inv_, b.wrench_params_.tool)) b.bias_done_ = true;
    }
    if (!b.bias_.running()) b.bias_window_open_ = false;
  }

  sense::WrenchInputs in;
  in.volts = b.filt_.volts;
  in.bias_v = b.bias_.bias_v();
  in.R_S = S.R;
  sense::wrench_step(in, b.wrench_params_, b.wrench_out_);
  sense::HealthInputs h;
  h.adc = fl;
  h.volts = b.filt_.volts;
  h.wrench_S = b.wrench_out_.wrench_S;
  h.wrench_finite = b.wrench_out_.finite;
  b.sensor_faults_ = sense::sensor_health(h, b.health_params_);
  // Before the bias no operator wrench is trusted.
  if (!b.bias_.valid() || b.safety_out_.biasing) {
    b.wrench_out_.f_h_n.setZero();
    b.wrench_out_.tau_h_nm.setZero();
  }
}

void Box::slot_admittance(Box& b, const exec::SlotTick& t) {
  const double dt = t.dt_s;
  const BoxState st = b.safety_out_.state;  // state decided in the previous cycle
  if (!b.have_cmd_) {
    if (!b.link_.has_actual()) return;  // nothing to move before the C4G reported its joints
    b.q_cmd_ = b.link_.actual().q_rad;
    b.dq_cmd_.setZero();
    b.have_cmd_ = true;
    kin::ik_reset(b.ik_, b.q_cmd_);
  }
  b.non_finite_ = false;
  b.ik_failed_ = false;
  b.joint_limit_ = !within(b.q_cmd_, b.q_min_, b.q_max_);
  b.q_cand_ = b.q_cmd_;
  b.dq_cand_.setZero();

  bool reanchor = false;
  if (st == BoxState::guiding) {
    control::AdmittanceInputs in;
    in.force_w_n = b.wrench_out_.f_h_n;
    in.torque_w_nm = b.wrench_out_.tau_h_nm;
    in.enable = true;
    in.walls = b.walls_;
    if (!b.adm_.initialised) control::admittance_reset_to(b.adm_params_, kin::fk_flange(b.ik_params_.kin, b.q_cmd_), b.adm_);
    // Brake in front of the hard containment so the arm can stop in time.
    Vec3 pts[2 + control::kMaxMonitored];
    int np = 0;
    pts[np++] = b.adm_params_.frames.tcp.p;
    pts[np++] = control::flange_offset_P(b.adm_params_.frames);
    for (int i = 0; i < b.monitored_count_; ++i) pts[np++] = b.adm_params_.monitored_P_m[i];
    control::brake_into_walls(b.walls_, b.adm_params_.max_penetration_m, kWallBrake_mps2, dt, b.adm_.r_P_m,
                              b.adm_.q_P.toRotationMatrix(), pts, np, b.adm_.v_P_mps, b.adm_.w_P_radps,
                              b.safety_params_.stop_time_s);
    control::admittance_step(b.adm_params_, in, b.adm_, b.adm_out_, dt);
    b.non_finite_ = b.adm_out_.non_finite;
    // Exact nonlinear model on the same operator and wall wrench (reference).
    if (b.opt_.exact_reference) {
      if (!b.exact_active_) {
        control::ExactToolState xs;
        xs.r_P_m = b.adm_out_.P.p;
        xs.q_P = b.adm_out_.q_P;
        xs.v_P_mps = b.adm_out_.v_P_mps;
        xs.w_P_radps = b.adm_out_.w_P_radps;
        b.exact_.reset(xs);
        b.exact_active_ = true;
      } else {
        control::ExactToolInputs xi;
        xi.force_w_n = in.force_w_n;
        xi.torque_w_nm = in.torque_w_nm;
        xi.wall_force_w_n = b.adm_out_.wall_force_w_n;
        xi.wall_torque_w_nm = (b.adm_out_.tcp_m - b.adm_out_.P.p).cross(b.adm_out_.wall_force_w_n);
        b.exact_.step(xi, dt);
      }
    }
    kin::IkInputs ki;
    ki.q_prev_rad = b.q_cmd_;
    ki.dq_prev_radps = b.dq_cmd_;
    ki.target = b.adm_out_.flange;
    ki.twist << b.adm_out_.v_flange_mps, b.adm_out_.w_flange_radps;
    ki.has_target = true;
    ki.dt_s = dt;
    kin::ik_step(b.ik_params_, ki, b.ik_, b.ik_out_);
    b.q_cand_ = b.ik_out_.q_ref_rad;
    b.dq_cand_ = b.ik_out_.dq_ref_radps;
    b.ik_failed_ = b.ik_out_.status == kin::IkStatus::no_solution;
    b.joint_limit_ = b.ik_out_.status == kin::IkStatus::joint_limit;
    b.non_finite_ = b.non_finite_ || b.ik_out_.status == kin::IkStatus::non_finite;
    reanchor = b.ik_out_.err_p_m > 1e-5 || b.ik_out_.err_r_rad > 1e-4;
  } else {
    b.adm_.initialised = false;
    b.exact_active_ = false;
    if (st == BoxState::playback) {
      if (!b.playback_started_) {
        b.playback_.start(b.playback_params_, b.q_cmd_);
        b.playback_started_ = true;
        b.playback_done_ = false;
      }
      const PlaybackSample s = b.playback_.step(b.playback_params_, dt);
      b.q_cand_ = s.q;
      b.dq_cand_ = s.dq;
      b.playback_done_ = s.done;
      b.playback_segment_ = s.segment;
    }
  }
  if (st != BoxState::playback) {
    b.playback_started_ = false;
    b.playback_segment_ = -1;
    if (b.playback_.active()) b.playback_.cancel();
  }
  if (!all_finite(b.q_cand_) || !all_finite(b.dq_cand_)) {
    b.non_finite_ = true;
    b.q_cand_ = b.q_cmd_;
    b.dq_cand_.setZero();
  }
  // Speeds and wall depths of the candidate references (what safety judges).
  auto measure = [&b](const Joints& q, const Joints& dq, double& vmax, double& depth, Pose& f) {
    Mat6 J;
    f = kin::jacobian_flange(b.ik_params_.kin, q, J);
    const Vec6 tw = J * dq;
    const Vec3 v = tw.head<3>(), w = tw.tail<3>();
    b.cand_twist_ = tw;  // kept for the record slot when these become the references
    const Vec3 tcp = f.p + f.R * b.flange_T_tcp_.p;
    const Vec3 p = f.p + f.R * b.flange_T_P_.p;
    vmax = std::max({v.norm(), point_velocity(v, w, tcp - f.p).norm(), point_velocity(v, w, p - f.p).norm()});
    depth = 0.0;
    for (int k = 0; k < b.walls_.count; ++k)
      depth = std::max({depth, control::wall_depth(b.walls_.wall[k], tcp), control::wall_depth(b.walls_.wall[k], f.p)});
    for (int i = 0; i < b.monitored_count_; ++i) {
      const Vec3 r = f.R * b.monitored_flange_[i];
      vmax = std::max(vmax, point_velocity(v, w, r).norm());
      for (int k = 0; k < b.walls_.count; ++k) depth = std::max(depth, control::wall_depth(b.walls_.wall[k], f.p + r));
    }
  };
  double vmax = 0, depth = 0;
  Pose f;
  measure(b.q_cand_, b.dq_cand_, vmax, depth, f);
  // Hard speed governor on the references themselves: whatever the arm's
  // tracking of the virtual tool did (an IK catching up after a bound), the
  // Cartesian speed of P, flange and TCP sent to the robot stays at the limit.
  const double vlim = b.safety_params_.max_tcp_speed_mps;
  double k = 1.0;
  if (vmax > vlim && vmax > 0) {
    k = vlim / vmax * (1.0 - 1e-9);
    Joints want = b.dq_cand_ * k;
    // Keep every joint within its acceleration (and position envelope) while
    // slowing down: the governed vector goes through the same joint bounds as
    // the inverse kinematics' own output.
    Joints lo_p, hi_p, lo, hi;
    kin::joint_bounds(b.ik_params_, b.q_cmd_, b.dq_cmd_, dt, lo_p, hi_p, lo, hi);
    kin::bound_into(b.dq_cmd_, lo, hi, 0x3f, want);
    b.dq_cand_ = want;
    b.q_cand_ = b.q_cmd_ + b.dq_cand_ * dt;
    measure(b.q_cand_, b.dq_cand_, vmax, depth, f);
    reanchor = reanchor || st == BoxState::guiding;
  }
  if (reanchor) {
    // The arm could not follow the virtual tool exactly (joint limit, speed
    // bound near a singularity, the governor above): the tool's pose becomes
    // the arm's; its velocity stays its own (scaled like the references), so
    // a position correction never turns into a lasting velocity.
    const Pose P = f * b.flange_T_P_;
    b.adm_.r_P_m = P.p;
    b.adm_.q_P = Quat(P.R).normalized();
    b.adm_.v_P_mps *= k;
    b.adm_.w_P_radps *= k;
  }
  b.cand_max_point_speed_ = vmax;
  b.cand_max_depth_ = depth;
  b.cand_flange_ = f;
  b.cand_q_ = b.q_cand_;
  b.cand_dq_ = b.dq_cand_;
  b.cand_valid_ = true;
}

void Box::slot_safety(Box& b, const exec::SlotTick& t) {
  const PendantReading pr = b.pendant_.sample(t.t_ns);
  b.pendant_reading_ = pr;
  uint8_t edges = pr.rising;
  const bool shutting = b.shutdown_req_.load(std::memory_order_relaxed);
  if (shutting && !b.shutdown_stop_sent_) {
    edges |= uint8_t(1u << unsigned(Button::stop));  // an orderly stop, as the pendant's stop button
    b.shutdown_stop_sent_ = true;
  }

  SafetyInputs in;
  in.enable = shutting ? Enable::released : pr.enable;
  in.button_edges = edges;
  in.pendant_lost = pr.lost;
  in.pendant_invalid = pr.invalid;
  const C4gLinkStatus& ls = b.link_.status();
  // After our own exit request the controller leaving open mode is no fault.
  in.c4g_link_ok = (ls.phase == C4gPhase::cycle && !ls.link_lost && b.link_.has_actual()) || b.shutdown_done_;
  in.c4g_drive_on = ls.drive_on;
  in.c4g_following_error = ls.following_error;
  in.sensor_faults = b.sensor_faults_;
  in.bias_done = b.bias_done_;
  in.max_point_speed_mps = b.cand_max_point_speed_;
  in.max_penetration_m = b.cand_max_depth_;
  in.joint_limit = b.joint_limit_;
  in.ik_failed = b.ik_failed_;
  int streak = 0, slot = -1;
  if (b.exec_ != nullptr) {
    for (size_t i = 0; i < b.exec_->size(); ++i) {
      // The longest run since the previous cycle: a burst of a 10 kHz slot
      // that ended before this read still counts.
      const int s = int(b.exec_->take_peak_streak(i));
      if (s > streak) { streak = s; slot = int(i); }
    }
  }
  in.overrun_streak = streak;
  in.overrun_slot = slot;
  in.non_finite = b.non_finite_;
  in.program_loaded = b.playback_.point_count() > 0;
  in.program_done = b.playback_done_;
  in.q_ref_rad = b.q_cmd_;
  in.dq_ref_rad = b.dq_cmd_;
  in.q_actual_rad = b.link_.has_actual() ? b.link_.actual().q_rad : b.q_cmd_;
  // Until the C4G has reported its joints the box stays in boot: there is
  // nothing to hold yet and nothing is sent but the controller's own position.
  if (b.have_cmd_) safety_step(b.safety_params_, in, b.safety_, b.safety_out_, t.dt_s);

  const SafetyOutputs& o = b.safety_out_;
  if (o.new_faults) {
    b.emcy_pending_ |= o.new_faults;
    for (int i = 0; i < kFaultCount; ++i)
      if (o.new_faults & (FaultMask(1) << i)) b.emcy_detail_[size_t(i)] = o.detail[size_t(i)];
    for (int i = 0; i < kFaultCount; ++i)
      if (o.new_faults & (FaultMask(1) << i)) ++b.sum_.fault_entries;
  }
  if (o.reset_accepted) b.emcy_reset_ = true;
  b.sum_.faults_seen |= o.faults_active;

  // The references to send: the motion of this cycle only while motion is allowed.
  Joints q = b.q_cmd_, dq = Joints::Zero();
  if (b.have_cmd_) {
    if (o.motion_allowed && (o.state == BoxState::guiding || o.state == BoxState::playback)) {
      q = b.q_cand_;
      dq = b.dq_cand_;
    } else {
      q = o.q_cmd_rad;
      dq = o.dq_cmd_rad;
    }
  }
  // Last line: never a non-finite or out-of-limit value to the robot.
  bool ok = all_finite(q) && all_finite(dq);
  for (int i = 0; ok && i < 6; ++i) ok = std::fabs(dq[i]) <= b.dq_max_[i] * 1.0001;
  if (ok && b.have_cmd_) ok = within(q, b.q_min_, b.q_max_) || !within(b.q_cmd_, b.q_min_, b.q_max_);
  if (!ok) {
    b.non_finite_ = true;  // reported to the supervisor next cycle
    q = b.q_cmd_;
    dq.setZero();
  }
  if (b.have_cmd_) {
    b.q_cmd_ = q;
    b.dq_cmd_ = dq;
  }
  if (shutting && b.shutdown_stop_sent_ && o.state != BoxState::stopping && o.state != BoxState::guiding &&
      o.state != BoxState::playback) {
    if (++b.shutdown_cycles_ >= 2) {
      b.link_.request_exit();
      b.shutdown_done_ = true;
    }
  }
  b.recorder_step(b.time_s(t.t_ns), edges);
}

void Box::recorder_step(double t_s, uint8_t edges) {
  const BoxState st = safety_out_.state;
  if (st != BoxState::guiding && st != BoxState::ready) return;
  auto make = [&]() {
    RecordedPoint p;
    p.t_s = t_s;
    p.q = q_cmd_;
    const Pose tcp = kin::fk(ik_params_.kin, q_cmd_, flange_T_tcp_);
    p.tcp = tcp.p;
    p.quat = Quat(tcp.R).normalized();
    return p;
  };
  auto push = [&](ProgramEvent::Kind k, const RecordedPoint& p) {
    ProgramEvent e;
    e.kind = k;
    e.pt = p;
    if (sinks_.program) sinks_.program(sinks_.program_ctx, e);
  };
  if (edges & (1u << unsigned(Button::record_point))) {
    const RecordedPoint p = make();
    ++points_;
    ++sum_.points_taught;
    playback_.append(p.q);  // taught points can be played back at once
    push(ProgramEvent::point, p);
  }
  if (edges & (1u << unsigned(Button::record_toggle))) {
    recording_ = !recording_;
    push(recording_ ? ProgramEvent::path_start : ProgramEvent::path_stop, make());
    next_path_s_ = t_s;
  }
  if (recording_ && st == BoxState::guiding && t_s + 1e-9 >= next_path_s_) {
    push(ProgramEvent::path_sample, make());
    ++sum_.path_samples;
    next_path_s_ += record_period_s_;
    if (next_path_s_ < t_s) next_path_s_ = t_s + record_period_s_;
  }
}

void Box::reply_now(Box& b, int64_t t_ns) {
  if (b.have_cmd_) {
    if (!b.link_.set_references(b.q_cmd_, b.dq_cmd_)) b.non_finite_ = true;
  } else {
    b.link_.hold_actual();
  }
  int len = 0;
  if (b.link_.rebuild_reply(b.tx_buf_, len) && len > 0) {
    b.ports_.c4g->send(b.tx_buf_, len);
    b.link_.on_sent(b.last_rx_ns_, t_ns);
  }
}

void Box::slot_c4g_send(Box& b, const exec::SlotTick& t) {
  if (!b.reply_due_) return;
  reply_now(b, t.t_ns);
  b.reply_due_ = false;
}

void Box::compute_reference_kinematics() {
  Vec6 tw;
  if (cand_valid_ && q_cmd_ == cand_q_ && dq_cmd_ == cand_dq_) {
    // The references sent are this cycle's candidate: the admittance slot
    // already has their forward kinematics and twist.
    ref_flange_ = cand_flange_;
    tw = cand_twist_;
  } else {
    Mat6 J;
    ref_flange_ = kin::jacobian_flange(ik_params_.kin, q_cmd_, J);
    tw = J * dq_cmd_;
  }
  cand_valid_ = false;
  ref_v_flange_ = tw.head<3>();
  ref_w_ = tw.tail<3>();
  ref_tcp_ = ref_flange_ * flange_T_tcp_;
  ref_P_ = ref_flange_ * flange_T_P_;
  ref_v_tcp_ = point_velocity(ref_v_flange_, ref_w_, ref_tcp_.p - ref_flange_.p);
  ref_v_P_ = point_velocity(ref_v_flange_, ref_w_, ref_P_.p - ref_flange_.p);
  double depth = 0.0;
  for (int k = 0; k < walls_.count; ++k) {
    depth = std::max(depth, control::wall_depth(walls_.wall[k], ref_tcp_.p));
    depth = std::max(depth, control::wall_depth(walls_.wall[k], ref_flange_.p));
  }
  ref_max_depth_ = depth;
}

void Box::slot_record(Box& b, const exec::SlotTick& t) {
  CycleRecord& r = b.rec_;
  r.t = b.time_s(t.t_ns);
  const SafetyOutputs& o = b.safety_out_;
  r.state = o.state;
  r.fault = o.fault;
  r.enable = b.pendant_reading_.enable;
  for (int i = 0; i < 3; ++i) {
    r.fh[i] = b.wrench_out_.f_h_n[i];
    r.th[i] = b.wrench_out_.tau_h_nm[i];
  }
  b.compute_reference_kinematics();
  const bool guiding = o.state == BoxState::guiding && b.adm_.initialised;
  // The virtual tool's state at P: the filters while guiding, else the frame at the references.
  Vec3 p = b.ref_P_.p, v = b.ref_v_P_, w = b.ref_w_, fw = Vec3::Zero();
  Quat q(b.ref_P_.R);
  double damping = control::friction_damping(b.adm_params_.friction, b.ref_v_P_.norm());
  double mu = 0.0, gov = 1.0;
  if (guiding) {
    p = b.adm_.r_P_m;
    q = b.adm_.q_P;
    v = b.adm_.v_P_mps;
    w = b.adm_.w_P_radps;
    fw = b.adm_out_.wall_force_w_n;
    damping = b.adm_out_.damping_nspm;
    gov = b.adm_out_.governor_scale;
  }
  for (int k = 0; k < b.walls_.count; ++k) mu = std::max(mu, control::wall_depth(b.walls_.wall[k], b.ref_tcp_.p));
  q.normalize();
  for (int i = 0; i < 3; ++i) {
    r.fw[i] = fw[i];
    r.p[i] = p[i];
    r.v[i] = v[i];
    r.w[i] = w[i];
    r.tcp[i] = b.ref_tcp_.p[i];
    r.tcp_v[i] = b.ref_v_tcp_[i];
  }
  r.q[0] = q.w(); r.q[1] = q.x(); r.q[2] = q.y(); r.q[3] = q.z();
  r.tcp_speed = b.ref_v_tcp_.norm();
  r.flange_speed = b.ref_v_flange_.norm();
  r.damping = damping;
  r.wall_mu = mu;
  r.gov_scale = gov;
  const Joints qa = b.link_.has_actual() ? b.link_.actual().q_rad : Joints::Zero();
  for (int i = 0; i < 6; ++i) {
    r.qref[i] = b.q_cmd_[i];
    r.dqref[i] = b.dq_cmd_[i];
    r.qact[i] = qa[i];
    r.volts[i] = b.filt_.volts[i];
  }
  if (b.exact_active_) {
    const control::ExactToolState& xs = b.exact_.state();
    for (int i = 0; i < 3; ++i) r.xp[i] = xs.r_P_m[i];
    r.exact_err = (xs.r_P_m - p).norm();
    r.exact_err_rot = xs.q_P.angularDistance(q);
  } else {
    for (int i = 0; i < 3; ++i) r.xp[i] = p[i];
    r.exact_err = 0;
    r.exact_err_rot = 0;
  }
  r.faults = o.faults_latched;
  const C4gLinkStatus& ls = b.link_.status();
  r.c4g_missed = uint32_t(ls.n.missed);
  r.c4g_late = uint32_t(ls.n.late);
  r.recording = b.recording_ ? 1 : 0;
  r.points = uint16_t(std::min<uint32_t>(b.points_, 65535));
  r.segment = int16_t(b.playback_segment_);

  BoxSummary& s = b.sum_;
  ++s.cycles;
  ++s.state_cycles[size_t(o.state) % kBoxStateCount];
  s.max_tcp_speed_mps = std::max(s.max_tcp_speed_mps, r.tcp_speed);
  s.max_flange_speed_mps = std::max(s.max_flange_speed_mps, r.flange_speed);
  s.max_p_speed_mps = std::max(s.max_p_speed_mps, b.ref_v_P_.norm());
  s.max_penetration_m = std::max(s.max_penetration_m, b.ref_max_depth_);
  s.max_wall_mu_m = std::max(s.max_wall_mu_m, mu);
  s.max_exact_err_m = std::max(s.max_exact_err_m, r.exact_err);
  s.c4g_missed = r.c4g_missed;
  s.c4g_late = r.c4g_late;
  if (r.t >= -1e-9 && b.sinks_.record && !b.sinks_.record(b.sinks_.record_ctx, r)) ++s.ring_full;
}

void Box::fill_diag(DiagSnapshot& d) const {
  const SafetyOutputs& o = safety_out_;
  d.state = o.state;
  d.fault = o.fault;
  d.enable = pendant_reading_.enable;
  d.motion_allowed = o.motion_allowed;
  d.hold = o.hold;
  d.stopping = o.stopping;
  d.biasing = o.biasing;
  d.program_loaded = playback_.point_count() > 0;
  d.recording = recording_;
  d.faults_active = o.faults_active;
  d.faults_latched = o.faults_latched;
  d.tcp_speed_mps = rec_.tcp_speed;
  d.flange_speed_mps = rec_.flange_speed;
  d.wall_mu_m = rec_.wall_mu;
  d.damping_nspm = rec_.damping;
  d.fh_n = wrench_out_.f_h_n;
  d.th_nm = wrench_out_.tau_h_nm;
  d.wall_force_n = adm_out_.wall_force_w_n.norm();
  if (exec_ != nullptr) {
    d.slot_count = int(std::min<size_t>(exec_->size(), size_t(kDiagMaxSlots)));
    for (int i = 0; i < d.slot_count; ++i) {
      const exec::SlotStats& st = exec_->stats(size_t(i));
      d.slots[size_t(i)].max_exec_us = double(st.max_ns) * 1e-3;
      d.slots[size_t(i)].budget_us = kBoxSlots[i].spec.budget_us;
      d.slots[size_t(i)].overruns = uint32_t(st.overruns);
    }
  }
  const C4gLinkStatus& ls = link_.status();
  d.c4g.rx_packets = uint32_t(ls.n.cycle);
  d.c4g.missed = uint32_t(ls.n.missed);
  d.c4g.late = uint32_t(ls.n.late);
  d.c4g.seq_errors = uint32_t(ls.n.repeated_seq + ls.n.old_seq + ls.n.seq_lost);
  d.can = ports_.can->status();
  d.emcy_new = emcy_pending_;
  d.emcy_detail = emcy_detail_;
  d.emcy_reset = emcy_reset_;
  d.shutting_down = shutdown_done_;
}

void Box::slot_diag_tx(Box& b, const exec::SlotTick& t) {
  DiagSnapshot d;
  b.fill_diag(d);
  CanFrame frames[DiagScheduler::kMaxFramesPerStep];
  const int n = b.diag_.step(t.t_ns, d, frames, DiagScheduler::kMaxFramesPerStep);
  for (int i = 0; i < n; ++i) b.ports_.can->send(frames[i]);
  b.emcy_pending_ = 0;
  b.emcy_reset_ = false;
}

}  // namespace wtp
