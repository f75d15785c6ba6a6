// The sense stage: DAQ scans -> volts -> the moving average (10 kHz), then
// the bias, the wrench at P and the sensor's health (500 Hz), all in the
// sense module (include/wtp/sense/sense.hpp).
#include "stages.hpp"

namespace wtp {
namespace stage {

void adc_sample(const ScanInbox& in, const SenseParams& p, SenseStage& s) {
  const int n = in.status == SensorStatus::ok ? in.n : 0;
  sense::adc_slot_step(in.scans.data(), n, in.status, p.fmt, p.adc, s.adc);
}

void ft_filter(const ScanInbox& in, const SenseParams& p, bool control_minor, SenseStage& s) {
  if (in.status == SensorStatus::ok) sense::ft_filter_step(in.scans.data(), in.n, p.fmt, s.filt, control_minor);
}

namespace {
bool at_rest(const Joints& dq_radps) { return dq_radps.cwiseAbs().maxCoeff() < sense::kDriftRestSpeed_radps; }
}  // namespace

bool drift_tracking(const LinkView& link, const JointCommand& cmd, const SafetyOutputs& verdict,
                    const PendantReading& pendant, const SenseStage& s) {
  if (verdict.state != BoxState::ready && verdict.state != BoxState::drive_off) return false;
  if (pendant.enable != Enable::released || verdict.biasing || verdict.take_bias) return false;
  if (!s.bias.estimator().valid() || s.bias.window_open() || !link.has_actual) return false;
  return at_rest(cmd.dq_rad) && at_rest(link.dq_actual_radps);
}

void wrench(const LinkView& link, const JointCommand& cmd, const SafetyOutputs& verdict, const PendantReading& pendant,
            const ToolUpdate& tool, const CellParams& cell, const SenseParams& p, SenseStage& s, WrenchAtP& out) {
  // An identified tool (accepted in the previous cycle): its weight and the
  // gauge bias of its fit change together, from this cycle on. The fit's
  // bias holds the drift so far: the tracker starts again at zero.
  if (tool.seq != s.tool_seq) {
    s.tool_seq = tool.seq;
    if (s.bias.set_bias(tool.bias_v)) {
      s.wrench.tool.mass_kg = tool.mass_kg;
      s.wrench.tool.com_S_m = tool.com_S_m;
      s.drift.restart();
    }
  }
  // A new bias (boot, the pendant's `bias`) starts the tracker again at zero.
  if (verdict.take_bias) s.drift.restart();
  // Sensor orientation from the robot's actual joints (the reference until
  // the C4G has reported them).
  const Pose S = kin::fk(cell.ik.kin, link.has_actual ? link.q_actual_rad : cmd.q_rad, cell.flange_T_S);
  const sense::AdcFrameFlags fl = sense::adc_take_frame(s.adc);
  // Auto bias while the safety supervisor holds its window open (hands off).
  s.bias.step(verdict.take_bias, s.filt.volts, S.R, p.C_inv, s.wrench.tool);

  sense::WrenchInputs in;
  in.volts = s.filt.volts;
  in.bias_v = s.bias.estimator().bias_v();
  in.R_S = S.R;
  in.drift_S = s.drift.correction_S();
  sense::wrench_step(in, s.wrench, out.w);
  // The residual with this cycle's correction feeds the tracker; its new
  // correction acts from the next cycle on.
  const bool track = drift_tracking(link, cmd, verdict, pendant, s);
  const sense::DriftReport dr =
      s.drift.step(track, track ? sense::load_residual(out.w.wrench_S, S.R, s.wrench.tool) : in.drift_S);
  out.drift_S = in.drift_S;
  sense::HealthInputs h;
  h.adc = fl;
  h.volts = s.filt.volts;
  h.wrench_S = out.w.wrench_S;
  h.wrench_finite = out.w.finite;
  out.faults = sense::sensor_health(h, p.health);
  if (dr.fault) out.faults |= fault_bit(Fault::sensor_drift);
  // Before the bias no operator wrench is trusted.
  out.bias_valid = s.bias.estimator().valid();
  if (!out.bias_valid || verdict.biasing) {
    out.w.f_h_n.setZero();
    out.w.tau_h_nm.setZero();
  }
  out.bias_done = s.bias.done();
  out.bias_settable = !s.bias.window_open();
  out.bias_v = s.bias.estimator().bias_v();
}

}  // namespace stage
}  // namespace wtp
