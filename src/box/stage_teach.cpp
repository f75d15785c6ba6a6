// The teach stage: the pendant's record_point / record_toggle edges into
// taught points and path samples of the references being sent (the
// program module's Recorder), for the program writer.
#include "stages.hpp"

namespace wtp {
namespace stage {

RecordedPoint recorded_point(const JointCommand& cmd, double t_s, const CellParams& cell) {
  RecordedPoint p;
  p.t_s = t_s;
  p.q = cmd.q_rad;
  const Pose tcp = kin::fk(cell.ik.kin, cmd.q_rad, cell.watched.flange_T_tcp);
  p.tcp = tcp.p;
  p.quat = Quat(tcp.R).normalized();
  return p;
}

void teach(const SafetyOutputs& verdict, ButtonMask edges, const JointCommand& cmd, double t_s, const CellParams& cell,
           TeachStage& s, ProgramOutbox& out) {
  auto make = [&cmd, &cell, t_s]() { return recorded_point(cmd, t_s, cell); };
  out.n += s.recorder.step(verdict.state, t_s, edges, make, out.events.data() + out.n, kIoProgramEvents - out.n);
}

}  // namespace stage
}  // namespace wtp
