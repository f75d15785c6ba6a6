// The safety stage: the supervisor (include/wtp/safety/safety.hpp) on this cycle's
// hand-offs, and the references it lets through to the controller.
#include "stages.hpp"

namespace wtp {
namespace stage {

bool command_seed(const LinkView& link, JointCommand& cmd) {
  if (cmd.valid) return true;
  if (!link.has_actual) return false;  // nothing to move before the C4G reported its joints
  cmd.q_rad = link.q_actual_rad;
  cmd.dq_rad.setZero();
  cmd.valid = true;
  return true;
}

void safety_edges(const PendantReading& pendant, const SafetyEnv& env, SafetyStage& s, ButtonMask& edges,
                  Enable& enable) {
  edges = s.shutdown.edges(env.shutdown_request, pendant.rising);
  enable = s.shutdown.enable(env.shutdown_request, pendant.enable);
}

namespace {

SafetyInputs inputs(const PendantReading& pendant, ButtonMask edges, Enable enable, const LinkView& link,
                    const WrenchAtP& wrench, const MotionRef& motion, const SafetyEnv& env, const SafetyStage& s,
                    const JointCommand& cmd) {
  SafetyInputs in;
  in.enable = enable;
  // During a channel disagreement the edge rules go by the position held from before it.
  in.enable_held = env.shutdown_request ? Enable::unknown : pendant.held;
  in.button_edges = edges;
  in.pendant_lost = pendant.lost;
  in.pendant_invalid = pendant.invalid;
  in.pendant_waiting = !pendant.seen;  // before its first valid frame the box waits for the pendant
  // After our own exit request the controller leaving open mode is no fault.
  in.c4g_link_ok = (link.up && !link.lost && link.has_actual) || s.shutdown.done();
  in.c4g_drive_on = link.drive_on;
  in.c4g_following_error = link.following_error;
  in.c4g_invalid = link.invalid;
  in.sensor_faults = wrench.faults;
  in.bias_done = wrench.bias_done;
  in.max_point_speed_mps = motion.measure.max_point_speed_mps;
  in.max_penetration_m = motion.measure.max_depth_m;
  in.joint_limit = motion.joint_limit;
  in.ik_failed = motion.ik_failed;
  in.overrun_streak = env.overrun_streak;
  in.overrun_slot = env.overrun_slot;
  in.non_finite = motion.non_finite || cmd.check_failed;
  in.program_loaded = motion.program_loaded;
  in.program_done = motion.program_done;
  in.identify_done = motion.identify_done;
  in.contact = motion.contact;
  in.contact_lost = motion.contact_lost;
  in.q_ref_rad = cmd.q_rad;
  in.dq_ref_rad = cmd.dq_rad;
  in.q_actual_rad = link.has_actual ? link.q_actual_rad : cmd.q_rad;
  in.packet_answered = link.packet_answered;  // the stopping ramp advances once per cycle packet answered
  return in;
}

}  // namespace

void safety(const PendantReading& pendant, ButtonMask edges, Enable enable, const LinkView& link,
            const WrenchAtP& wrench, const MotionRef& motion, const SafetyEnv& env, const CellParams& cell,
            const SafetyParams& p, double dt_s, SafetyStage& s, SafetyOutputs& verdict, JointCommand& cmd) {
  // Until the C4G has reported its joints the box stays in boot: there is
  // nothing to hold yet and nothing is sent but the controller's own position.
  if (!cmd.valid) return;
  const SafetyInputs in = inputs(pendant, edges, enable, link, wrench, motion, env, s, cmd);
  cmd.check_failed = false;
  safety_step(p, in, s.st, verdict, dt_s);
  // The references to send: the motion of this cycle only while motion is
  // allowed, and never a non-finite or out-of-limit value.
  Joints q, dq;
  if (!select_references(verdict, motion.q_rad, motion.dq_rad, cmd.q_rad, cell.limits, q, dq))
    cmd.check_failed = true;  // reported to the supervisor next cycle (non_finite)
  cmd.q_rad = q;
  cmd.dq_rad = dq;
}

bool safety_exit_due(const SafetyEnv& env, const SafetyOutputs& verdict, SafetyStage& s) {
  return s.shutdown.after_step(env.shutdown_request, verdict.state);
}

}  // namespace stage
}  // namespace wtp
