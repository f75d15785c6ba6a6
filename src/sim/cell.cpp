#include "wtp/sim/cell.hpp"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <climits>
#include <memory>

#include "wtp/can/can.hpp"
#include "wtp/sim/contact.hpp"

namespace wtp {

// ------------------------------------------------------------ C4G faults

ScenarioC4gPort::ScenarioC4gPort(C4gPort& inner, const Scenario& sc, int64_t origin_ns)
    : inner_(inner), sc_(sc), origin_ns_(origin_ns), now_ns_(origin_ns) {}

bool ScenarioC4gPort::wait_readable(int64_t deadline_ns) {
  if (held_n_ > 0) return held_[0].arrival_ns <= deadline_ns || inner_.wait_readable(deadline_ns);
  return inner_.wait_readable(deadline_ns);
}

int ScenarioC4gPort::receive(C4gDatagram& out) {
  for (;;) {
    // A held (late) packet whose time has come goes first, in order.
    if (held_n_ > 0 && held_[0].arrival_ns <= now_ns_) {
      out = held_[0];
      for (int i = 1; i < held_n_; ++i) held_[size_t(i - 1)] = held_[size_t(i)];
      --held_n_;
      return 1;
    }
    const int r = inner_.receive(tmp_);
    if (r <= 0) return r;
    const double t = double(tmp_.arrival_ns - origin_ns_) * 1e-9;
    bool drop = false, reorder = false;
    int64_t delay_ns = 0;
    for (const FaultInjection& f : sc_.faults) {
      if (!fault_active(f, t)) continue;
      if (f.kind == FaultKind::c4g_drop) drop = true;
      if (f.kind == FaultKind::c4g_late) delay_ns = std::max<int64_t>(delay_ns, f.delay_us * 1000);
      if (f.kind == FaultKind::c4g_reorder) reorder = true;
    }
    if (drop) {
      ++dropped_;
      continue;
    }
    if (swap_have_) {
      // Reordered: this packet first, the one held for it right behind (at this one's arrival).
      if (held_n_ < kHeld) {
        held_[size_t(held_n_)] = swap_;
        held_[size_t(held_n_)].arrival_ns = tmp_.arrival_ns;
        ++held_n_;
        ++reordered_;
      } else {
        ++dropped_;
      }
      swap_have_ = false;
      out = tmp_;
      return 1;
    }
    if (reorder && held_n_ == 0 && delay_ns == 0) {
      swap_ = tmp_;  // waits for its successor
      swap_have_ = true;
      continue;
    }
    if (delay_ns > 0 || held_n_ > 0) {
      // Late packets keep their order: nothing overtakes a held one.
      if (held_n_ >= kHeld) {  // more late packets than we hold: the oldest is lost
        for (int i = 1; i < held_n_; ++i) held_[size_t(i - 1)] = held_[size_t(i)];
        --held_n_;
        ++dropped_;
      }
      C4gDatagram& h = held_[size_t(held_n_++)];
      const int64_t prev = held_n_ > 1 ? held_[size_t(held_n_ - 2)].arrival_ns : INT64_MIN;
      h = tmp_;
      h.arrival_ns = std::max(tmp_.arrival_ns + delay_ns, prev);
      if (delay_ns > 0) ++delayed_;
      continue;
    }
    out = tmp_;
    return 1;
  }
}

// ------------------------------------------------------------ the cell

bool SimCell::init(const Config& cfg, const C4gSimConfig& c4g, const Scenario& sc, uint64_t seed,
                   const SimCellOptions& opt, std::string* err) {
  sc_ = &sc;
  node_id_ = uint8_t(cfg.can.node_id);
  flange_T_S_ = cfg.robot.flange_to_sensor.pose();
  flange_T_P_ = flange_T_S_ * cfg.tool.grasp.pose();
  flange_T_tcp_ = flange_T_P_ * cfg.tool.tcp.pose();
  have_contact_prev_ = false;
  contact_normal_n_ = 0.0;
  hand_.reset();
  have_J_prev_ = false;
  simulate_pendant_ = opt.simulate_pendant;
  real_c4g_ = opt.real_c4g;
  origin_ns_ = real_c4g_ ? opt.origin_ns : 0;
  q_init_ = sc.initial_joints;

  SimSensorParams sp;
  sp.C = cfg.sensor.calibration.matrix;
  // The real tool: the scenario's true_tool when given (README "Tool identification").
  sp.tool.mass_kg = sc.true_tool.given ? sc.true_tool.mass : cfg.tool.mass;
  sp.tool.com_S_m = sc.true_tool.given ? sc.true_tool.com : cfg.tool.com;
  sp.tool.r_SP_S_m = cfg.tool.grasp.xyz;
  sp.tool.R_SP = rpy_to_R(cfg.tool.grasp.rpy);
  sp.noise_force_n = sc.noise.force;
  sp.noise_torque_nm = sc.noise.torque;
  // A real gauge never reads 0 V unloaded: a fixed offset that the bias removes.
  sp.gauge_offset_v << 0.12, -0.08, 0.05, -0.11, 0.07, 0.03;
  sp.seed = seed;
  if (!sensor_.configure(sp, err)) return false;

  if (real_c4g_ == nullptr) {
    C4gSimConfig cc = c4g;
    for (int i = 0; i < 6; ++i) cc.initial_q_rad[size_t(i)] = sc.initial_joints[i];
    // The controller starts kHandshakeNs before t = 0; its drives come on at drive_on_at.
    cc.drive_on_delay_s = sc.drive_on_at + double(kHandshakeNs) * 1e-9;
    ctrl_ = std::make_unique<C4gSimController>(cc);
    sim_port_ = std::make_unique<C4gSimPort>(*ctrl_, 2000000, -kHandshakeNs);
    port_ = std::make_unique<ScenarioC4gPort>(*sim_port_, sc, 0);
    next_pendant_ns_ = -kHandshakeNs;
  } else {
    tap_port_ = std::make_unique<C4gTapPort>(*real_c4g_, tap_);
    port_ = std::make_unique<ScenarioC4gPort>(*tap_port_, sc, origin_ns_);
    next_pendant_ns_ = origin_ns_;
  }
  joints_fn_ = &SimCell::default_joints;
  joints_ctx_ = this;
  return true;
}

bool SimCell::default_joints(void* ctx, Joints& q) {
  const SimCell& c = *static_cast<const SimCell*>(ctx);
  if (c.ctrl_) {
    const std::array<double, 6>& qa = c.ctrl_->q_rad();
    for (int i = 0; i < 6; ++i) q[i] = qa[size_t(i)];
    return true;
  }
  if (!c.tap_.has_joints()) return false;
  for (int i = 0; i < 6; ++i) q[i] = c.tap_.joints()[size_t(i)];
  return true;
}

BoxPorts SimCell::ports() {
  BoxPorts p;
  p.sensor = &sensor_;
  p.c4g = port_.get();
  p.can = &bus_.box();
  return p;
}

void SimCell::apply_faults(double t) {
  // Sensor and slot faults switch at their window edges.
  uint8_t stuck = 0, sat = 0;
  bool disc = false;
  Vec6 drift = Vec6::Zero();
  for (size_t i = 0; i < sc_->faults.size(); ++i) {
    const FaultInjection& f = sc_->faults[i];
    const bool on = fault_active(f, t);
    // A drift grows at its rate over [t, t + duration) and keeps its offset afterwards.
    if (f.kind == FaultKind::sensor_drift && t >= f.t) drift += f.rate * std::min(t - f.t, f.duration);
    if (on && f.kind == FaultKind::sensor_stuck && f.channel >= 0) stuck |= uint8_t(1u << f.channel);
    if (on && f.kind == FaultKind::sensor_saturate && f.channel >= 0) sat |= uint8_t(1u << f.channel);
    if (on && f.kind == FaultKind::sensor_disconnect) disc = true;
    if (f.kind == FaultKind::slot_overrun && injector_ != nullptr && i < fault_on_.size() && on != fault_on_[i])
      injector_->inject_overrun(f.slot.c_str(), f.extra_us * 1000, on);
    // The drives off (the robot brakes where it is), on again at the end: the simulated controller only.
    if (f.kind == FaultKind::c4g_drive_off && ctrl_ && i < fault_on_.size() && on != fault_on_[i])
      ctrl_->set_drives_off(on);
    if (i < fault_on_.size()) fault_on_[i] = on;
  }
  for (int ch = 0; ch < 6; ++ch) {
    sensor_.set_stuck(ch, (stuck >> ch) & 1);
    sensor_.set_saturate(ch, (sat >> ch) & 1, true);
  }
  // A pulled cable: the stream stops (no scans), which the box sees as sensor_read.
  sensor_.set_disconnect(disc, false);
  sensor_.set_drift(drift);
}

void SimCell::pendant_frame(double t) {
  bool silent = false, bad_crc = false;
  for (const FaultInjection& f : sc_->faults) {
    if (!fault_active(f, t)) continue;
    if (f.kind == FaultKind::pendant_silence) silent = true;
    if (f.kind == FaultKind::pendant_bad_crc) bad_crc = true;
  }
  if (silent) return;
  PendantFrame pf;
  const Enable e = enabling_at(*sc_, t);
  pf.chan_a = pf.chan_b = enable_code(e);
  // A press holds the button down for 30 ms (three frames): one rising edge.
  for (const PendantPress& p : sc_->pendant)
    if (t >= p.t && t < p.t + 0.03) pf.buttons |= button_bit(p.button);
  counter_ = uint8_t((counter_ + 1) & 0x0F);
  pf.counter = counter_;
  bus_.pendant().send(encode_pendant(pf, bad_crc));
}

// The hand's force on P from the robot's actual motion at q: velocity and
// acceleration of the simulated controller's servo (a_P = J ddq + dJ dq, dJ
// by differencing over the minor frame); with a real controller only its
// positions are known, so velocity and acceleration are differenced.
Vec3 SimCell::hand_step(double t, const Joints& q) {
  Mat6 J;
  const Pose P = kin::jacobian(kin_, q, flange_T_P_, J);
  Joints dq = Joints::Zero(), ddq = Joints::Zero();
  const double dt = t - t_hand_prev_;
  if (ctrl_) {
    for (int i = 0; i < 6; ++i) {
      dq[i] = ctrl_->dq_rad_s()[size_t(i)];
      ddq[i] = ctrl_->ddq_rad_s2()[size_t(i)];
    }
  } else if (have_J_prev_ && dt > 0.0) {
    dq = (q - q_hand_prev_) / dt;
  }
  const Vec3 v = J.topRows<3>() * dq;
  Vec3 a = J.topRows<3>() * ddq;
  if (have_J_prev_ && dt > 0.0) a += (J.topRows<3>() - J_prev_.topRows<3>()) * dq / dt;
  J_prev_ = J;
  q_hand_prev_ = q;
  t_hand_prev_ = t;
  have_J_prev_ = true;
  const HandSpec& h = sc_->hand;
  return hand_.step(h, t, h.grip_t >= 0.0 && t >= h.grip_t, P.p, v, a);
}

// The surfaces' force on the TCP at q (config/scenario.md "Surfaces") as a
// wrench at P, world frame [force; torque about P]: it then reaches the
// gauges as the operator's wrench does. The TCP's velocity is the servo's
// (J dq), or differenced from the positions of a real controller.
Vec6 SimCell::contact_step(double t, const Joints& q) {
  Mat6 J;
  const Pose tcp = kin::jacobian(kin_, q, flange_T_tcp_, J);
  Joints dq = Joints::Zero();
  if (ctrl_) {
    for (int i = 0; i < 6; ++i) dq[i] = ctrl_->dq_rad_s()[size_t(i)];
  } else if (have_contact_prev_ && t > t_contact_prev_) {
    dq = (q - q_contact_prev_) / (t - t_contact_prev_);
  }
  q_contact_prev_ = q;
  t_contact_prev_ = t;
  have_contact_prev_ = true;
  const sim::ContactForce c = sim::surface_contact(sc_->surfaces, tcp.p, J.topRows<3>() * dq);
  contact_normal_n_ = c.normal_n;
  const Vec3 p_P = (tcp * flange_T_tcp_.inverse() * flange_T_P_).p;
  Vec6 w;
  w << c.f_world_n, (tcp.p - p_P).cross(c.f_world_n);
  return w;
}

void SimCell::advance_to(int64_t t_ns) {
  const double t = double(t_ns - origin_ns_) * 1e-9;
  if (sim_port_) sim_port_->set_now_ns(t_ns);
  port_->set_now_ns(t_ns);
  apply_faults(t);
  // A hand closes the loop through the servo: the controller's dynamics are
  // brought to every minor frame (not only to its packets), so the hand
  // feels the arm's motion at 10 kHz.
  const bool hand = sc_->hand.enabled;
  const bool touch = !sc_->surfaces.empty();
  if ((hand || touch) && sim_port_) sim_port_->advance_dynamics_to(t_ns);

  // Sensor physics at the robot's actual pose. The joints change at the
  // controller's 2 ms packets only: the sensor's orientation is recomputed
  // when they do. Until a real controller has reported its joints the
  // scenario's initial joints stand in.
  Joints q = q_init_;
  if (!joints_fn_(joints_ctx_, q)) q = q_init_;
  if (!have_S_ || q != q_S_) {
    R_S_ = kin::fk(kin_, q, flange_T_S_).R;
    q_S_ = q;
    have_S_ = true;
  }
  Vec6 w = t >= 0 ? operator_wrench_at(*sc_, t) : Vec6::Zero();
  if (hand && t >= 0) w.head<3>() += hand_step(t, q);
  if (touch) w += contact_step(t, q);
  SimSensorInputs in;
  in.f_h_world_n = w.head<3>();
  in.tau_h_world_nm = w.tail<3>();
  in.R_S = R_S_;
  sensor_.advance(t, in);

  // Enabling device / pendant: one frame every 10 ms.
  if (simulate_pendant_) {
    while (t_ns >= next_pendant_ns_) {
      pendant_frame(std::max(0.0, double(next_pendant_ns_ - origin_ns_) * 1e-9));
      next_pendant_ns_ += 10000000;
    }
  }
  // What the box sends on the bus.
  CanFrame f[16];
  int n;
  while ((n = bus_.pendant().receive(f, 16)) > 0) {
    for (int i = 0; i < n; ++i) {
      if (f[i].id == kHeartbeatCanBase + node_id_) ++heartbeats_;
      else if (f[i].id == kEmcyCanBase + node_id_) ++emcy_;
      else ++diag_;
    }
  }
}

}  // namespace wtp
