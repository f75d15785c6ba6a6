// Production playback (motion stage, state playback; config/program.md):
// the program module's trajectory generator, started by the button that
// entered the state (play, step_fwd, step_back), the pendant's speed
// override while playing, and the contact stop.
#include "motion_sources.hpp"

namespace wtp {
namespace stage {

namespace {

constexpr ButtonMask bit(Button b) { return ButtonMask(1u << unsigned(b)); }

// Starts the plan the entry button asks for, from the reference being sent
// (at rest: playback is entered from rest). O(1): the planning runs in step().
bool start_plan(const Joints& q, PlaybackStage& s) {
  TrajError e = TrajError::none;
  bool ok = false;
  if (s.request == int(Button::step_fwd)) ok = s.traj.step_forward(q, &e);
  else if (s.request == int(Button::step_back)) ok = s.traj.step_back(q, &e);
  else ok = s.traj.play(q, &e);
  s.error = e;
  s.error_point = -1;
  return ok;
}

// The force loop of this cycle (config/playback.md "Force points"): the path's
// references of s.force offset along tool z; target_n the force of the motion
// being played (0: none, a run in progress releases).
void force_cycle(const WrenchAtP& w, const CellParams& cell, const MotionParams& p, double target_n, bool on_point,
                 double dt, PlaybackStage& s, Candidate& out) {
  ForceRun& f = s.force;
  if (!(target_n > 0.0) && !force::active(f.loop)) return;
  Mat6 J;
  const Pose tcp = kin::jacobian(cell.ik.kin, f.q_path_rad, cell.watched.flange_T_tcp, J);
  force::ForceInput in;
  in.target_n = target_n;
  in.f_n = force::pressing_n(tcp.R, w.w.f_h_raw_n);
  in.on_point = on_point;
  if (!w.w.finite || !std::isfinite(in.f_n)) {
    out.non_finite = true;  // no force, no force loop: the supervisor stops
    return;
  }
  force::step(p.force, in, dt, f.loop);
  if (!force::offset_along_tool_z(cell.ik.kin, cell.watched.flange_T_tcp, f.q_path_rad, f.dq_path_rad, tcp, J,
                                  f.loop.z_m, f.loop.dz_mps, out.q_rad, out.dq_rad))
    out.non_finite = true;
}

}  // namespace

void playback_step(const JointCommand& cmd, const WrenchAtP& w, const CellParams& cell, const MotionParams& p,
                   double dt, PlaybackStage& s, Candidate& out) {
  if (!s.started) {
    s.started = true;
    s.done = false;
    s.force = ForceRun{};  // planned from the references being sent, offset included
    // Nothing to play (a step beyond either end, an empty program): the
    // references stay where they are and the state ends at once.
    if (!start_plan(cmd.q_rad, s)) {
      s.done = true;
      s.segment = -1;
      return;
    }
  }
  if (!s.traj.active() && force::active(s.force.loop)) {
    // The program ended on a force point: release on the last sample, back to the path, then done.
    out.q_rad = s.force.q_path_rad;
    out.dq_rad.setZero();
    s.force.dq_path_rad.setZero();
    force_cycle(w, cell, p, 0.0, false, dt, s, out);
    s.done = false;
    return;
  }
  if (!s.traj.active()) {
    // Finished: the last sample (at rest on the point) was sent in the
    // previous cycle; report done only once the reference rests there, so the
    // stopping ramp that follows has nothing left to stop.
    s.done = cmd.dq_rad.isZero(0.0);
    return;  // the candidate holds the reference being sent
  }
  const int before = s.traj.last_point();
  const TrajSample smp = s.traj.step(dt);
  s.segment = smp.target;
  // A point passed or arrived at is the one a touch-up or a delete acts on next.
  const int reached = s.traj.last_point();
  if (reached >= 0 && !smp.refused && !smp.fault && (reached != before || !s.traj.active())) s.edit_point = reached;
  if (smp.error != TrajError::none) {
    s.error = smp.error;
    s.error_point = smp.error_point;
  }
  if (smp.refused) {
    // Refused before it moved (a motion behind a wall, an unplayable first
    // motion): the robot stays, the state ends, the program writer reports it.
    s.refusal = PlanRefusal{};
    s.refusal.error = uint8_t(smp.error);
    s.refusal.button = int8_t(s.request);
    s.refusal.point = smp.error_point;
    s.refusal.wall = s.traj.wall_hit();
    s.refusal_pending = true;
  }
  if (smp.fault) {
    // A sample failed the generator's own output check (config/program.md):
    // the reference is not to be trusted, the supervisor stops.
    out.non_finite = true;
    return;
  }
  out.q_rad = smp.q;
  out.dq_rad = smp.dq;
  s.force.q_path_rad = smp.q;
  s.force.dq_path_rad = smp.dq;
  const double target_n = smp.target >= 0 && smp.target < s.traj.point_count() ? s.traj.point(smp.target).force_n : 0.0;
  force_cycle(w, cell, p, target_n, smp.at_point || smp.dwell, dt, s, out);
  s.done = false;
}

void playback_idle(BoxState st, const JointCommand& cmd, PlaybackStage& s) {
  s.started = false;
  s.done = false;
  s.segment = -1;
  if (s.force.loop.lost || force::active(s.force.loop)) s.force = ForceRun{};  // the next plan starts where it stands
  if (s.traj.active()) s.traj.cancel();  // stopped on the path: `play` goes on from the last point passed
  // Guided away from the point it rested on: a step back goes to that point first.
  if (st == BoxState::guiding && s.traj.at_point()) {
    const int lp = s.traj.last_point();
    if (lp >= 0 && lp < s.traj.point_count() && cmd.q_rad != s.traj.point(lp).joints) s.traj.set_position(lp);
  }
}

void playback_buttons(ButtonMask edges, BoxState st, int started_by, PlaybackStage& s) {
  if (started_by == int(Button::play) || started_by == int(Button::step_fwd) || started_by == int(Button::step_back)) {
    s.request = started_by;
    s.started = false;  // planned on the first cycle in playback
  }
  if (st == BoxState::playback) {
    if (edges & bit(Button::speed_up)) s.traj.speed_up();
    if (edges & bit(Button::speed_down)) s.traj.speed_down();
  }
  s.override_pct = 100.0 * s.traj.override_factor();
}

namespace {

// The event that tells the program writer what a touch_up / delete_point did.
void push_edit(ProgramEvent::Kind k, const JointCommand& cmd, double t_s, const CellParams& cell, int index,
               bool applied, ProgramOutbox& out) {
  if (out.n >= kIoProgramEvents) return;
  ProgramEvent& e = out.events[size_t(out.n++)];
  e = ProgramEvent{};
  e.kind = k;
  e.index = index;
  e.applied = applied;
  e.pt = recorded_point(cmd, t_s, cell);
}

}  // namespace

void program_edit(ButtonMask edges, BoxState st, const JointCommand& cmd, double t_s, const CellParams& cell,
                  PlaybackStage& s, ProgramOutbox& out, MotionRef& ref) {
  if ((edges & bit(Button::touch_up)) && st == BoxState::guiding) {
    const bool ok = s.edit_point >= 0 && cmd.valid && s.traj.replace_joints(s.edit_point, cmd.q_rad);
    push_edit(ProgramEvent::touch_up, cmd, t_s, cell, s.edit_point, ok, out);
  }
  if ((edges & bit(Button::delete_point)) && st == BoxState::ready) {
    const int i = s.edit_point;
    const bool ok = i >= 0 && s.traj.remove(i);
    push_edit(ProgramEvent::delete_point, cmd, t_s, cell, i, ok, out);
    if (ok) {
      s.edit_point = -1;  // a second press deletes nothing until a point is reached or taught
      ref.program_loaded = s.traj.point_count() > 0;
    }
  }
}

bool playback_contact(const WrenchAtP& w, BoxState prev_state, const MotionParams& p) {
  if (prev_state != BoxState::playback) return false;
  // The wrench at P before the deadband: a collision is judged on what the
  // sensor carries, not on the guiding feel.
  return w.w.f_h_raw_n.norm() > p.contact_force_n || w.w.tau_h_raw_nm.norm() > p.contact_torque_nm;
}

}  // namespace stage
}  // namespace wtp
