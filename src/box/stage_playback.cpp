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

}  // namespace

void playback_step(const JointCommand& cmd, double dt, PlaybackStage& s, Candidate& out) {
  if (!s.started) {
    s.started = true;
    s.done = false;
    // Nothing to play (a step beyond either end, an empty program): the
    // references stay where they are and the state ends at once.
    if (!start_plan(cmd.q_rad, s)) {
      s.done = true;
      s.segment = -1;
      return;
    }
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
  s.done = false;
}

void playback_idle(BoxState st, const JointCommand& cmd, PlaybackStage& s) {
  s.started = false;
  s.done = false;
  s.segment = -1;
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
