// The motion stage (admittance slot): the motion source of the state the
// previous cycle's verdict decided -- guiding (the guidance module's cycle),
// production playback or the tool identification; the other sources idle --
// then the last finite check and the hard speed governor on the candidate
// (include/wtp/control/reference.hpp), which the safety stage judges.
#include "motion_sources.hpp"

namespace wtp {
namespace stage {

namespace {

guidance::CycleInputs guide_inputs(const MotionInputs& in) {
  guidance::CycleInputs gi;
  gi.force_w_n = in.wrench.w.f_h_n;
  gi.torque_w_nm = in.wrench.w.tau_h_nm;
  gi.wrench_finite = in.wrench.w.finite;
  gi.q_prev_rad = in.command.q_rad;
  gi.dq_prev_radps = in.command.dq_rad;
  gi.has_actual = in.link.has_actual;
  gi.q_actual_rad = in.link.q_actual_rad;
  gi.dq_actual_radps = in.link.dq_actual_radps;
  return gi;
}

/// Guiding: the candidate of the guidance cycle; true when the arm could not follow the tool exactly.
bool guide(const MotionInputs& in, const MotionParams& p, double dt, MotionStage& s, Candidate& cand, MotionRef& out) {
  guidance::CycleOutputs go;
  guidance::step(p.guide, guide_inputs(in), dt, s.guide, go);
  cand.q_rad = go.q_rad;
  cand.dq_rad = go.dq_rad;
  cand.non_finite = go.non_finite;
  out.ik_failed = go.ik_failed;
  out.joint_limit = go.joint_limit;
  return go.off_target;
}

}  // namespace

namespace {

// A play or step refused before it moved, for the program writer: the pose the robot stays in, why.
void report_refusal(const JointCommand& cmd, double t_s, PlaybackStage& s, ProgramOutbox& out) {
  if (!s.refusal_pending || out.n >= kIoProgramEvents) return;
  ProgramEvent& e = out.events[size_t(out.n++)];
  e.kind = ProgramEvent::refused;
  e.pt = RecordedPoint{};
  e.pt.t_s = t_s;
  e.pt.q = cmd.q_rad;
  e.refusal = s.refusal;
  s.refusal_pending = false;
}

}  // namespace

namespace {

// The candidate of a cycle that advanced: the last finite check, its speeds
// and wall depths, then the hard governor on them.
void finish_candidate(const MotionInputs& in, const CellParams& cell, const MotionParams& p, double dt,
                      bool reanchor, MotionStage& s, Candidate& cand, MotionRef& out) {
  const BoxState st = in.verdict.state;
  const JointCommand& cmd = in.command;
  out.non_finite = cand.non_finite;
  if (!all_finite(cand.q_rad) || !all_finite(cand.dq_rad)) {
    out.non_finite = true;
    cand.q_rad = cmd.q_rad;
    cand.dq_rad.setZero();
  }
  // Speeds and wall depths of the candidate references (what safety judges),
  // then the hard governor on them.
  control::measure_references(cell.ik.kin, cell.watched, cell.walls, cand.q_rad, cand.dq_rad, out.measure);
  const control::GovernorResult g =
      control::govern_references(cell.ik, cell.watched, cell.walls, s.guide.speed_limit_mps, cmd.q_rad, cmd.dq_rad,
                                 dt, cand.q_rad, cand.dq_rad, out.measure);
  if (g.active) reanchor = reanchor || st == BoxState::guiding;
  if (reanchor) guidance::follow_arm(p.guide, out.measure.flange, g.scale, s.guide);
  out.q_rad = cand.q_rad;
  out.dq_rad = cand.dq_rad;
}

}  // namespace

void motion(const MotionInputs& in, const CellParams& cell, const MotionParams& p, double dt, double t_s,
            MotionStage& s, MotionRef& out, MotionReports reports) {
  const BoxState st = in.verdict.state;  // state decided in the previous cycle
  const JointCommand& cmd = in.command;
  out.ik_failed = false;
  out.joint_limit = !within_limits(cmd.q_rad, cell.limits.q_min_rad, cell.limits.q_max_rad);
  Candidate cand;
  cand.q_rad = cmd.q_rad;

  // The motion source of the state decided in the previous cycle. Without a
  // cycle packet to answer (late or lost) none advances and the references
  // being sent stay as they are, so the reply to the next packet moves one
  // cycle from the last reply, never a catch-up (the others' bookkeeping of
  // leaving their state still runs).
  const bool advance = in.link.packet_answered;
  bool reanchor = false;
  if (st != BoxState::guiding) guidance::idle(p.guide, s.guide);
  else if (advance) reanchor = guide(in, p, dt, s, cand, out);
  if (st != BoxState::playback) playback_idle(st, cmd, s.play);
  else if (advance) playback_step(cmd, in.wrench, cell, p, dt, s.play, cand);
  if (st != BoxState::identify) identify_idle(s.ident, reports.tool);
  else if (advance) identify_step(in, cell, dt, s.ident, cand, reports.update, reports.tool);
  report_refusal(cmd, t_s, s.play, reports.program);
  if (advance) {
    finish_candidate(in, cell, p, dt, reanchor, s, cand, out);
  } else {
    control::measure_references(cell.ik.kin, cell.watched, cell.walls, cmd.q_rad, cmd.dq_rad, out.measure);
    out.q_rad = cmd.q_rad;
    out.dq_rad = cmd.dq_rad;
    out.non_finite = false;
  }
  out.valid = true;
  out.program_loaded = s.play.traj.point_count() > 0;
  out.program_done = s.play.done;
  out.identify_done = s.ident.done;
  out.contact = playback_contact(in.wrench, st, p);
  out.contact_lost = st == BoxState::playback && s.play.force.loop.lost;
  // The measured force along the TCP's z axis of these references, pressing positive (log column f_contact).
  out.f_contact_n = force::pressing_n(out.measure.flange.R * cell.watched.flange_T_tcp.R, in.wrench.w.f_h_raw_n);
}

void motion_buttons(ButtonMask edges, const SafetyOutputs& verdict, const JointCommand& cmd, const WrenchAtP& wrench,
                    const CellParams& cell, const MotionParams& p, MotionStage& s) {
  // Any state: the next mode; while guiding it is entered by the next cycle.
  if (edges & button_bit(Button::mode)) guidance::select_next_mode(p.guide, s.guide);
  playback_buttons(edges, verdict.state, verdict.started_by, s.play);
  if (verdict.started_by == int(Button::identify)) identify_start(cmd, wrench, cell, p, s.ident);
}

void playback_append(ProgramOutbox& events, int first, const MotionParams& p, PlaybackStage& s, MotionRef& out) {
  for (int i = first; i < events.n; ++i) {
    ProgramEvent& e = events.events[size_t(i)];
    if (e.kind != ProgramEvent::point) continue;
    // Played at once, with the defaults of program.*; the point a touch-up or a delete acts on next.
    e.index = s.traj.append(taught_motion_point(e.pt.q, p.defaults)) ? s.traj.point_count() - 1 : -1;
    if (e.index >= 0) s.edit_point = e.index;
  }
  out.program_loaded = s.traj.point_count() > 0;
}

}  // namespace stage
}  // namespace wtp
