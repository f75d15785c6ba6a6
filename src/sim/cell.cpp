#include "wtp/sim_cell.hpp"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <memory>

#include "wtp/can.hpp"

namespace wtp {

// ------------------------------------------------------------ C4G faults

ScenarioC4gPort::ScenarioC4gPort(C4gSimPort& inner, const Scenario& sc, double t_offset_s)
    : inner_(inner), sc_(sc), t_offset_s_(t_offset_s) {}

int ScenarioC4gPort::receive(uint8_t* buf, int cap, int64_t deadline_ns) {
  for (;;) {
    // A held (late) packet whose time has come goes first, in order.
    if (held_n_ > 0 && held_[0].at_ns <= deadline_ns) {
      const int n = std::min(held_[0].len, cap);
      std::memcpy(buf, held_[0].b.data(), size_t(n));
      for (int i = 1; i < held_n_; ++i) held_[size_t(i - 1)] = held_[size_t(i)];
      --held_n_;
      return n;
    }
    const int n = inner_.receive(tmp_, int(sizeof tmp_), deadline_ns);
    if (n <= 0) return n;
    const double t = double(inner_.last_rx_ns()) * 1e-9 + t_offset_s_;
    bool drop = false;
    int64_t delay_ns = 0;
    for (const FaultInjection& f : sc_.faults) {
      if (!fault_active(f, t)) continue;
      if (f.kind == FaultKind::c4g_drop) drop = true;
      if (f.kind == FaultKind::c4g_late) delay_ns = std::max<int64_t>(delay_ns, f.delay_us * 1000);
    }
    if (drop) {
      ++dropped_;
      continue;
    }
    if (delay_ns > 0 || held_n_ > 0) {
      // Late packets keep their order: nothing overtakes a held one.
      if (held_n_ >= kHeld) {  // more late packets than we hold: the oldest is lost
        for (int i = 1; i < held_n_; ++i) held_[size_t(i - 1)] = held_[size_t(i)];
        --held_n_;
        ++dropped_;
      }
      Held& h = held_[size_t(held_n_++)];
      h.at_ns = std::max(inner_.last_rx_ns() + delay_ns, held_n_ > 1 ? held_[size_t(held_n_ - 2)].at_ns : 0);
      h.len = n;
      std::memcpy(h.b.data(), tmp_, size_t(n));
      if (delay_ns > 0) ++delayed_;
      continue;
    }
    const int m = std::min(n, cap);
    std::memcpy(buf, tmp_, size_t(m));
    return m;
  }
}

// ------------------------------------------------------------ the cell

bool SimCell::init(const Config& cfg, const C4gSimConfig& c4g, const Scenario& sc, uint64_t seed, std::string* err) {
  sc_ = &sc;
  node_id_ = uint8_t(cfg.can.node_id);
  flange_T_S_ = cfg.robot.flange_to_sensor.pose();

  SimSensorParams sp;
  sp.C = cfg.sensor.calibration.matrix;
  sp.tool.mass_kg = cfg.tool.mass;
  sp.tool.com_S_m = cfg.tool.com;
  sp.tool.r_SP_S_m = cfg.tool.grasp.xyz;
  sp.tool.R_SP = rpy_to_R(cfg.tool.grasp.rpy);
  sp.noise_force_n = sc.noise.force;
  sp.noise_torque_nm = sc.noise.torque;
  // A real gauge never reads 0 V unloaded: a fixed offset that the bias removes.
  sp.gauge_offset_v << 0.12, -0.08, 0.05, -0.11, 0.07, 0.03;
  sp.seed = seed;
  if (!sensor_.configure(sp, err)) return false;

  C4gSimConfig cc = c4g;
  for (int i = 0; i < 6; ++i) cc.initial_q_rad[size_t(i)] = sc.initial_joints[i];
  // The controller starts kHandshakeNs before t = 0; its drives come on at drive_on_at.
  cc.drive_on_delay_s = sc.drive_on_at + double(kHandshakeNs) * 1e-9;
  ctrl_ = std::make_unique<C4gSimController>(cc);
  sim_port_ = std::make_unique<C4gSimPort>(*ctrl_, 2000000, -kHandshakeNs);
  port_ = std::make_unique<ScenarioC4gPort>(*sim_port_, sc, 0.0);
  next_pendant_ns_ = -kHandshakeNs;
  return true;
}

BoxPorts SimCell::ports() {
  BoxPorts p;
  p.sensor = &sensor_;
  p.c4g = port_.get();
  p.can = &bus_.box();
  return p;
}

void SimCell::apply_faults(double t, exec::ExecutiveCore* ex) {
  // Sensor and slot faults switch at their window edges.
  uint8_t stuck = 0, sat = 0;
  bool disc = false;
  for (size_t i = 0; i < sc_->faults.size(); ++i) {
    const FaultInjection& f = sc_->faults[i];
    const bool on = fault_active(f, t);
    if (on && f.kind == FaultKind::sensor_stuck && f.channel >= 0) stuck |= uint8_t(1u << f.channel);
    if (on && f.kind == FaultKind::sensor_saturate && f.channel >= 0) sat |= uint8_t(1u << f.channel);
    if (on && f.kind == FaultKind::sensor_disconnect) disc = true;
    if (f.kind == FaultKind::slot_overrun && ex != nullptr && i < fault_on_.size()) {
      if (on != fault_on_[i]) {
        const int idx = ex->slot_index(f.slot.c_str());
        if (idx >= 0) {
          if (on) ex->inject_extra_ns(size_t(idx), f.extra_us * 1000, exec::ExecutiveCore::kForever);
          else ex->clear_injection(size_t(idx));
        }
      }
    }
    if (i < fault_on_.size()) fault_on_[i] = on;
  }
  for (int ch = 0; ch < 6; ++ch) {
    sensor_.set_stuck(ch, (stuck >> ch) & 1);
    sensor_.set_saturate(ch, (sat >> ch) & 1, true);
  }
  // A pulled cable: the stream stops (no scans), which the box sees as sensor_read.
  sensor_.set_disconnect(disc, false);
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
    if (t >= p.t && t < p.t + 0.03) pf.buttons |= uint8_t(1u << unsigned(p.button));
  counter_ = uint8_t((counter_ + 1) & 0x0F);
  pf.counter = counter_;
  bus_.pendant().send(encode_pendant(pf, bad_crc));
}

void SimCell::advance_to(int64_t t_ns, exec::ExecutiveCore* ex) {
  const double t = double(t_ns) * 1e-9;
  sim_port_->set_now_ns(t_ns);
  apply_faults(t, ex);

  // Sensor physics at the robot's actual pose.
  // The controller's joints change at its 2 ms packets only: the sensor's
  // orientation is recomputed when they do.
  const std::array<double, 6>& qa = ctrl_->q_rad();
  Joints q;
  for (int i = 0; i < 6; ++i) q[i] = qa[size_t(i)];
  if (!have_S_ || q != q_S_) {
    R_S_ = kin::fk(kin_, q, flange_T_S_).R;
    q_S_ = q;
    have_S_ = true;
  }
  const Vec6 w = t >= 0 ? operator_wrench_at(*sc_, t) : Vec6::Zero();
  SimSensorInputs in;
  in.f_h_world_n = w.head<3>();
  in.tau_h_world_nm = w.tail<3>();
  in.R_S = R_S_;
  sensor_.advance(t, in);

  // Enabling device / pendant: one frame every 10 ms.
  if (!external_pendant_) {
    while (t_ns >= next_pendant_ns_) {
      pendant_frame(std::max(0.0, double(next_pendant_ns_) * 1e-9));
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
