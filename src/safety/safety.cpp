// Safety supervisor: fault detection and the box state machine (paper sect.
// 3.1, config/scenario.md and config/log.md). See include/wtp/safety/safety.hpp for the transitions.
#include <cmath>

#include "wtp/safety/safety.hpp"

namespace wtp {
namespace {

bool edge(ButtonMask edges, Button b) { return (edges >> static_cast<unsigned>(b)) & 1u; }

bool finite_nonneg(double x) { return std::isfinite(x) && x >= 0.0; }

bool moving_state(BoxState s) {
  return s == BoxState::guiding || s == BoxState::playback || s == BoxState::identify;
}

// A stop no servo would follow: the drives are off (the latest packet says
// so: the robot is braked) or the link is lost (the controller stops the
// robot itself). Nothing is ramped then: q_rest is the measured joints of the
// braked robot, or the reference the controller last had.
bool unfollowed_stop(const SafetyInputs& in, Joints& q_rest) {
  if (!in.c4g_drive_on && all_finite(in.q_actual_rad)) {
    q_rest = in.q_actual_rad;
    return true;
  }
  if (!in.c4g_link_ok && all_finite(in.q_ref_rad)) {
    q_rest = in.q_ref_rad;
    return true;
  }
  return false;
}

void start_stopping(const SafetyParams& p, const SafetyInputs& in, SafetyState& st, BoxState after) {
  const bool moving = moving_state(st.state);
  Joints q0 = st.q_hold_rad;
  Joints dq0 = Joints::Zero();
  if (unfollowed_stop(in, q0)) {
    // at rest where the robot is (or was last told to be): no ramp, no snap later
  } else if (moving) {
    // The ramp continues from the reference sent last cycle: no position step,
    // velocity continuous.
    if (all_finite(in.q_ref_rad)) {
      q0 = in.q_ref_rad;
      if (all_finite(in.dq_ref_rad)) dq0 = in.dq_ref_rad;
    } else if (all_finite(in.q_actual_rad)) {
      q0 = in.q_actual_rad;
    }
  }
  st.ramp.start(q0, dq0, p.max_joint_decel, p.stop_time_s);
  st.after_stop = after;
  st.state = BoxState::stopping;
  st.bias_phase = BiasPhase::none;  // an interrupted bias is not valid
  st.bias_elapsed_s = 0.0;
  st.armed = false;
}

void start_bias(SafetyState& st) {
  st.bias_phase = BiasPhase::window;
  st.bias_elapsed_s = 0.0;
  st.armed = false;
}

// Advances a bias request; returns true on the cycle it completes.
bool run_bias(const SafetyParams& p, const SafetyInputs& in, SafetyState& st, SafetyOutputs& out, double dt_s) {
  if (st.bias_phase == BiasPhase::window) {
    if (st.bias_elapsed_s < p.bias_time_s - 1e-9) {
      out.take_bias = true;
      st.bias_elapsed_s += dt_s;
      return false;
    }
    st.bias_phase = BiasPhase::waiting;
  }
  if (st.bias_phase == BiasPhase::waiting && in.bias_done) {
    st.bias_phase = BiasPhase::none;
    st.bias_valid = true;
    return true;
  }
  return false;
}

// Where `play` is accepted (README, "Teaching and playback"): the device
// held at center since a release, a bias, no bias in progress.
bool motion_request_ok(const SafetyInputs& in, const SafetyState& st) {
  return in.enable == Enable::center && st.center_chain && st.bias_valid && st.bias_phase == BiasPhase::none;
}

// The button that asks for playback this cycle (play, step_fwd, step_back), or -1.
int playback_request(const SafetyInputs& in, const SafetyState& st) {
  if (!motion_request_ok(in, st) || !in.program_loaded) return -1;
  for (Button b : {Button::play, Button::step_fwd, Button::step_back})
    if (edge(in.button_edges, b)) return int(b);
  return -1;
}

bool identify_request(const SafetyInputs& in, const SafetyState& st) {
  return edge(in.button_edges, Button::identify) && motion_request_ok(in, st);
}

// Updates the center chain; returns the position the edge rules go by. e (in.enable) is
// what motion, reset and bias go by: a position both channels agree on. While they
// disagree (e unknown, no fault yet) the edge rules go by the last position they agreed
// on (in.enable_held): a disagreement neither arms nor disarms by itself, and it breaks
// the center chain (center is not held through it).
Enable track_enabling(const SafetyInputs& in, SafetyState& st) {
  const Enable e = in.enable;
  const bool disagreeing =
      e == Enable::unknown && in.enable_held != Enable::unknown && !in.pendant_invalid && !in.pendant_lost;
  const Enable edge_e = disagreeing ? in.enable_held : e;
  st.center_chain = (e == Enable::center) && (st.center_chain || st.prev_enable == Enable::released);
  st.prev_enable = edge_e;
  return edge_e;
}

}  // namespace

FaultMask detect_faults(const SafetyParams& p, const SafetyInputs& in, const SafetyState& st) {
  FaultMask m = 0;
  // Before its first valid frame the pendant is awaited, not lost.
  if (in.pendant_lost && !in.pendant_waiting) m |= fault_bit(Fault::pendant_lost);
  if (in.pendant_invalid) m |= fault_bit(Fault::pendant_invalid);
  if (st.link_seen && !in.c4g_link_ok) m |= fault_bit(Fault::c4g_link);
  // Drive power is switched on from outside the cell, never by the box: a
  // drive off after the first drive on is a fault (status only trusted with the link up).
  if (st.drive_seen_on && in.c4g_link_ok && !in.c4g_drive_on) m |= fault_bit(Fault::c4g_drive_off);
  if (in.c4g_following_error) m |= fault_bit(Fault::c4g_following_error);
  m |= in.sensor_faults & kSensorFaultMask;
  bool nonfinite = in.non_finite || !all_finite(in.q_ref_rad) || !all_finite(in.dq_ref_rad);
  if (!finite_nonneg(in.max_point_speed_mps)) nonfinite = true;
  else if (in.max_point_speed_mps > p.speed_fault_factor * p.max_tcp_speed_mps) m |= fault_bit(Fault::speed_limit);
  if (!finite_nonneg(in.max_penetration_m)) nonfinite = true;
  else if (in.max_penetration_m > p.penetration_fault_factor * p.max_penetration_m) m |= fault_bit(Fault::penetration);
  if (in.joint_limit) m |= fault_bit(Fault::joint_limit);
  if (in.ik_failed) m |= fault_bit(Fault::ik);
  if (p.overrun_fault && in.overrun_streak >= (p.overrun_limit < 1 ? 1 : p.overrun_limit))
    m |= fault_bit(Fault::overrun);
  if (nonfinite) m |= fault_bit(Fault::non_finite);
  if (in.contact) m |= fault_bit(Fault::contact);
  if (in.c4g_invalid) m |= fault_bit(Fault::c4g_invalid);
  if (in.contact_lost) m |= fault_bit(Fault::contact_lost);
  return m;
}

namespace {

// ---- the phases of one supervisor cycle (safety_step)

// Fault detection: reacts in this very cycle. Returns the active faults.
FaultMask latch_faults(const SafetyParams& p, const SafetyInputs& in, SafetyState& st, SafetyOutputs& out) {
  const FaultMask active = detect_faults(p, in, st);
  out.new_faults = active & ~st.prev_active;
  st.prev_active = active;
  st.latched |= active;
  for (int i = 1; i < kFaultCount; ++i)
    if (out.new_faults & (FaultMask(1) << i)) out.detail[i] = fault_detail(static_cast<Fault>(i), in);
  if (in.c4g_link_ok) st.link_seen = true;
  if (in.c4g_link_ok && in.c4g_drive_on) st.drive_seen_on = true;
  return active;
}

// The hold reference: where a robot that must not move is held.
void update_hold(const SafetyInputs& in, SafetyState& st) {
  if (!st.hold_valid) {
    if (all_finite(in.q_actual_rad)) { st.q_hold_rad = in.q_actual_rad; st.hold_valid = true; }
    else if (all_finite(in.q_ref_rad)) { st.q_hold_rad = in.q_ref_rad; st.hold_valid = true; }
  }
  const bool held_state = !moving_state(st.state) && st.state != BoxState::stopping;
  // With the drive off the C4G ignores references: follow the actual joints so
  // nothing jumps when the drive comes back.
  if (held_state && !in.c4g_drive_on && all_finite(in.q_actual_rad)) st.q_hold_rad = in.q_actual_rad;
  if (!held_state && st.state != BoxState::stopping && all_finite(in.q_ref_rad)) st.q_hold_rad = in.q_ref_rad;
}

// boot and drive_off: the link, the drives, the bias and the pendant, then ready.
void bring_up(const SafetyParams& p, const SafetyInputs& in, SafetyState& st, SafetyOutputs& out, double dt_s) {
  if (st.state == BoxState::boot) {
    if (!in.c4g_link_ok) return;
    st.state = BoxState::drive_off;
  }
  if (!(in.c4g_link_ok && in.c4g_drive_on)) return;
  if (!p.auto_bias) st.bias_valid = true;
  // Ready only once the pendant has been heard (the bias may be taken meanwhile).
  if (st.bias_valid && st.bias_phase == BiasPhase::none) {
    if (!in.pendant_waiting) {
      st.state = BoxState::ready;
      st.armed = false;  // a device already at center must be released first
    }
  } else {
    if (st.bias_phase == BiasPhase::none) start_bias(st);
    if (run_bias(p, in, st, out, dt_s) && !in.pendant_waiting) {
      st.state = BoxState::ready;
      st.armed = false;
    }
  }
}

// ready: the bias on request, then playback, identification or guiding.
void from_ready(const SafetyParams& p, const SafetyInputs& in, Enable e, Enable edge_e, SafetyState& st,
                SafetyOutputs& out, double dt_s) {
  if (st.bias_phase != BiasPhase::none) {
    run_bias(p, in, st, out, dt_s);
    st.armed = false;
    return;
  }
  if (edge(in.button_edges, Button::bias) && e == Enable::released) {
    // Bias taken again only on the explicit button, device released.
    start_bias(st);
    run_bias(p, in, st, out, dt_s);
    return;
  }
  if (edge_e == Enable::released) st.armed = true;
  else if (edge_e != Enable::center) st.armed = false;
  if (const int b = playback_request(in, st); b >= 0) {
    st.state = BoxState::playback;
    st.started_by = Button(b);
    out.started_by = b;
    st.armed = false;
  } else if (identify_request(in, st)) {
    st.state = BoxState::identify;
    out.started_by = int(Button::identify);
    st.armed = false;
  } else if (st.armed && e == Enable::center && st.bias_valid) {
    st.state = BoxState::guiding;
    st.armed = false;
  }
}

// guiding, playback, identify: what ends them. Returns true when a stop was entered.
bool from_motion(const SafetyParams& p, const SafetyInputs& in, Enable e, SafetyState& st) {
  const bool stop = e != Enable::center || edge(in.button_edges, Button::stop);
  if (st.state == BoxState::guiding) {
    if (stop) {
      start_stopping(p, in, st, BoxState::ready);
    } else if (const int b = playback_request(in, st); b >= 0) {
      start_stopping(p, in, st, BoxState::playback);  // playback starts from rest
      st.started_by = Button(b);
    } else if (identify_request(in, st)) {
      start_stopping(p, in, st, BoxState::identify);  // so does the identification
      st.started_by = Button::identify;
    } else {
      return false;
    }
    return true;
  }
  // Playback ends at its end; the identification when the wrist is back at
  // its start pose, at rest. Releasing the device or stop ends either
  // (nothing of an identification is applied then).
  const bool done = st.state == BoxState::playback ? in.program_done : in.identify_done;
  if (!(stop || done)) return false;
  start_stopping(p, in, st, BoxState::ready);
  return true;
}

// fault: a reset with the device released and no fault active clears the latch.
void from_fault(const SafetyInputs& in, Enable e, FaultMask active, SafetyState& st, SafetyOutputs& out) {
  if (!(edge(in.button_edges, Button::reset) && e == Enable::released && active == 0)) return;
  st.latched = 0;
  out.reset_accepted = true;
  st.armed = false;
  st.bias_phase = BiasPhase::none;
  if (!st.link_seen) st.state = BoxState::boot;
  else if (!st.bias_valid || !st.drive_seen_on) st.state = BoxState::drive_off;
  else st.state = BoxState::ready;
}

// The state machine: every fault stops, then each state's own rules. Returns
// true when a stop was entered in this cycle.
bool transition(const SafetyParams& p, const SafetyInputs& in, Enable e, Enable edge_e, FaultMask active,
                SafetyState& st, SafetyOutputs& out, double dt_s) {
  if (active != 0 && st.state != BoxState::stopping && st.state != BoxState::fault) {
    start_stopping(p, in, st, BoxState::fault);
    return true;
  }
  switch (st.state) {
    case BoxState::boot:
    case BoxState::drive_off: bring_up(p, in, st, out, dt_s); break;
    case BoxState::ready: from_ready(p, in, e, edge_e, st, out, dt_s); break;
    case BoxState::guiding:
    case BoxState::playback:
    case BoxState::identify: return from_motion(p, in, e, st);
    case BoxState::stopping:
      if (edge(in.button_edges, Button::stop) || e != Enable::center) st.after_stop = BoxState::ready;
      if (Joints q_rest; unfollowed_stop(in, q_rest)) st.ramp.start(q_rest, Joints::Zero(), p.max_joint_decel, p.stop_time_s);
      break;
    case BoxState::fault: from_fault(in, e, active, st, out); break;
  }
  return false;
}

// stopping: bring the robot to rest along its path, then the state after the stop.
void run_stopping(const SafetyInputs& in, Enable e, bool stop_entered, SafetyState& st, SafetyOutputs& out,
                  double dt_s) {
  if (st.state != BoxState::stopping) return;
  if (stop_entered || !st.ramp.done()) {
    st.ramp.step(in.packet_answered ? dt_s : 0.0, out.q_cmd_rad, out.dq_cmd_rad);  // one cycle per packet answered
    out.stopping = true;
    return;
  }
  st.q_hold_rad = st.ramp.rest_rad();
  st.hold_valid = true;
  BoxState next = st.after_stop;
  if (st.latched != 0) next = BoxState::fault;
  if (next == BoxState::playback && !(e == Enable::center && st.center_chain && in.program_loaded))
    next = BoxState::ready;
  if (next == BoxState::identify && !(e == Enable::center && st.center_chain)) next = BoxState::ready;
  if (next == BoxState::playback || next == BoxState::identify) out.started_by = int(st.started_by);
  st.state = next;
  st.armed = false;
}

// The references and the verdict of this cycle.
void write_outputs(const SafetyInputs& in, FaultMask active, const SafetyState& st, SafetyOutputs& out) {
  out.state = st.state;
  out.motion_allowed = moving_state(st.state);
  if (out.motion_allowed) {
    out.hold = false;
    out.q_cmd_rad = all_finite(in.q_ref_rad) ? in.q_ref_rad : st.q_hold_rad;
    out.dq_cmd_rad.setZero();
  } else if (!out.stopping) {
    out.hold = true;
    out.q_cmd_rad = st.q_hold_rad;
    out.dq_cmd_rad.setZero();
  } else {
    out.hold = false;
  }
  out.biasing = st.bias_phase != BiasPhase::none;
  out.waiting_pendant = in.pendant_waiting;
  out.faults_active = active;
  out.faults_latched = st.latched;
  out.fault = first_fault(st.latched);
}

}  // namespace

void safety_step(const SafetyParams& p, const SafetyInputs& in, SafetyState& st, SafetyOutputs& out, double dt_s) {
  out = SafetyOutputs{};
  if (!(std::isfinite(dt_s) && dt_s > 0.0)) dt_s = 0.002;
  ++st.cycles;
  const FaultMask active = latch_faults(p, in, st, out);
  const Enable e = in.enable;                   // what motion, reset and bias go by
  const Enable edge_e = track_enabling(in, st);  // what the edge rules go by
  update_hold(in, st);
  const bool stop_entered = transition(p, in, e, edge_e, active, st, out, dt_s);
  run_stopping(in, e, stop_entered, st, out, dt_s);
  write_outputs(in, active, st, out);
}

uint16_t fault_detail(Fault f, const SafetyInputs& in) {
  auto sat16 = [](double x) -> uint16_t {
    if (!std::isfinite(x) || x <= 0.0) return 0;
    return x >= 65535.0 ? uint16_t(65535) : static_cast<uint16_t>(std::lround(x));
  };
  switch (f) {
    case Fault::speed_limit: return sat16(in.max_point_speed_mps * 1000.0);  // mm/s
    case Fault::penetration: return sat16(in.max_penetration_m * 1e5);      // 0.01 mm
    case Fault::overrun: return in.overrun_slot < 0 ? uint16_t(0xFFFF) : static_cast<uint16_t>(in.overrun_slot & 0xFFFF);
    case Fault::sensor_range:
    case Fault::sensor_saturated:
    case Fault::sensor_stuck:
    case Fault::sensor_nan:
    case Fault::sensor_read: return static_cast<uint16_t>(in.sensor_faults & 0xFFFF);
    default: return 0;
  }
}

// ---------------------------------------------------------------- last line

bool select_references(const SafetyOutputs& o, const Joints& q_cand, const Joints& dq_cand, const Joints& q_prev,
                       const ReferenceLimits& lim, Joints& q, Joints& dq) {
  if (o.motion_allowed && motion_state(o.state)) {
    q = q_cand;
    dq = dq_cand;
  } else {
    q = o.q_cmd_rad;
    dq = o.dq_cmd_rad;
  }
  bool ok = all_finite(q) && all_finite(dq);
  for (int i = 0; ok && i < 6; ++i) ok = std::fabs(dq[i]) <= lim.dq_max_radps[i] * 1.0001;
  if (ok) ok = within_limits(q, lim.q_min_rad, lim.q_max_rad) || !within_limits(q_prev, lim.q_min_rad, lim.q_max_rad);
  if (!ok) {
    q = q_prev;
    dq.setZero();
  }
  return ok;
}

// ---------------------------------------------------------------- shutdown

ButtonMask ShutdownSequence::edges(bool requested, ButtonMask edges_in) {
  if (requested && !stop_sent_) {
    edges_in |= button_bit(Button::stop);  // an orderly stop, as the pendant's stop button
    stop_sent_ = true;
  }
  return edges_in;
}

bool ShutdownSequence::after_step(bool requested, BoxState s) {
  if (requested && stop_sent_ && s != BoxState::stopping && !motion_state(s)) {
    if (++rest_cycles_ >= 2) done_ = true;
  }
  return done_;
}

}  // namespace wtp
