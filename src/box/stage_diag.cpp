// The diag stage: the box's CANopen slave (NMT, SDO server) and the
// diagnostics frames of board/wtp.dbc (heartbeat, EMCY, TPDOs), fed from the
// published hand-offs only.
#include <algorithm>

#include "stages.hpp"

namespace wtp {
namespace stage {

void canopen_rx(const CanInbox& in, int64_t t_ns, DiagStage& s, CanOutbox& out) {
  for (int i = 0; i < in.n; ++i) {
    const CanFrame& f = in.frames[size_t(i)];
    if (f.id == kPendantCanId) continue;  // the pendant stage's
    // NMT and SDO: at most one answer per request, sent at the end of this minor frame.
    CanFrame answer[1];
    if (s.slave.on_frame(f, t_ns, answer, 1) == 1 && out.n < kIoCanTx) out.frames[size_t(out.n++)] = answer[0];
  }
}

void diag_faults(const SafetyOutputs& verdict, DiagStage& s) {
  if (verdict.new_faults) {
    s.emcy_pending |= verdict.new_faults;
    for (int i = 0; i < kFaultCount; ++i)
      if (verdict.new_faults & (FaultMask(1) << i)) s.emcy_detail[size_t(i)] = verdict.detail[size_t(i)];
  }
  if (verdict.reset_accepted) s.emcy_reset = true;
}

void diag_tx(const DiagInputs& in, int64_t t_ns, DiagStage& s, CanOutbox& out) {
  DiagSnapshot d;
  const SafetyOutputs& o = in.verdict;
  d.state = o.state;
  d.fault = o.fault;
  d.enable = in.pendant.enable;
  d.motion_allowed = o.motion_allowed;
  d.hold = o.hold;
  d.stopping = o.stopping;
  d.biasing = o.biasing;
  d.program_loaded = in.program_loaded;
  d.recording = in.recording;
  d.waiting_pendant = !in.pendant.seen;
  d.overrun_fault = in.overrun_fault;
  d.guidance_mode = uint8_t(in.guide.mode_index);
  d.faults_active = o.faults_active;
  d.faults_latched = o.faults_latched;
  d.tcp_speed_mps = in.sent.tcp_speed_mps;
  d.flange_speed_mps = in.sent.flange_speed_mps;
  d.wall_mu_m = in.sent.wall_mu_m;
  d.damping_nspm = in.sent.damping_nspm;
  d.fh_n = in.wrench.w.f_h_n;
  d.th_nm = in.wrench.w.tau_h_nm;
  d.wall_force_n = in.guide.out.wall_force_w_n.norm();
  d.stability_index = in.guide.observer.index;
  d.adapt = in.guide.observer.adapt;
  d.edge = uint8_t(in.guide.edge);
  d.slot_count = std::min(in.exec.slot_count, kDiagMaxSlots);
  for (int i = 0; i < d.slot_count; ++i) d.slots[size_t(i)] = in.exec.slots[size_t(i)];
  d.c4g = in.link_counters;
  d.can = in.can;
  d.emcy_new = s.emcy_pending;
  d.emcy_detail = s.emcy_detail;
  d.emcy_reset = s.emcy_reset;
  d.shutting_down = in.shutting_down;
  d.tool = in.tool;
  const int room = kIoCanTx - out.n;
  out.n += s.sched.step(t_ns, d, s.slave, out.frames.data() + out.n, room);
  s.emcy_pending = 0;
  s.emcy_reset = false;
}

}  // namespace stage
}  // namespace wtp
