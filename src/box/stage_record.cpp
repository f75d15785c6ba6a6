// The record stage: the cycle's log row (config/log.md), the exit summary
// and the kinematics of the references sent, measured once
// (control::sent_kinematics) for the log, the summary and the diagnostics.
#include <algorithm>

#include "stages.hpp"

namespace wtp {
namespace stage {

namespace {

/// The virtual tool's state at P: the filters while guiding, else the frame at the references.
struct ToolAtP {
  Vec3 p, v, w, fw = Vec3::Zero();
  Quat q;
  double damping = 0.0, gov = 1.0;
};

ToolAtP tool_at_p(const RecordInputs& in, const control::SentKinematics& k, const control::FrictionParams& friction) {
  ToolAtP t;
  const guidance::CycleState& g = in.guide;
  if (in.verdict.state == BoxState::guiding && g.tool.initialised) {
    t.p = g.tool.r_P_m;
    t.q = g.tool.q_P;
    t.v = g.tool.v_P_mps;
    t.w = g.tool.w_P_radps;
    t.fw = g.out.wall_force_w_n;
    t.damping = g.out.damping_nspm;
    t.gov = g.out.governor_scale;
  } else {
    t.p = k.P.p;
    t.q = Quat(k.P.R);
    t.v = k.v_P;
    t.w = k.w;
    t.damping = control::friction_damping(friction, k.v_P.norm());
  }
  t.q.normalize();
  return t;
}

void copy3(const Vec3& v, double* out) {
  for (int i = 0; i < 3; ++i) out[i] = v[i];
}

void fill_link(const C4gLinkDiag& lc, CycleRecord& r) {
  r.c4g_missed = lc.missed;
  r.c4g_late = lc.late;
  r.c4g_answered = lc.answered;
  r.c4g_early = lc.early;
  r.c4g_foreign = lc.foreign;
  r.c4g_malformed = lc.malformed;
  r.c4g_implausible = lc.implausible;
  r.c4g_restarts = lc.restarts;
}

void fill_row(const RecordInputs& in, const control::SentKinematics& k, const ToolAtP& tool, CycleRecord& r) {
  r.state = in.verdict.state;
  r.fault = in.verdict.fault;
  r.enable = in.pendant.enable;
  r.drift_f = in.wrench.drift_S.head<3>().norm();
  copy3(in.wrench.w.f_h_n, r.fh);
  copy3(in.wrench.w.tau_h_nm, r.th);
  copy3(tool.fw, r.fw);
  copy3(tool.p, r.p);
  copy3(tool.v, r.v);
  copy3(tool.w, r.w);
  copy3(k.tcp.p, r.tcp);
  copy3(k.v_tcp, r.tcp_v);
  r.q[0] = tool.q.w(); r.q[1] = tool.q.x(); r.q[2] = tool.q.y(); r.q[3] = tool.q.z();
  r.tcp_speed = k.v_tcp.norm();
  r.flange_speed = k.v_flange.norm();
  r.damping = tool.damping;
  r.wall_mu = k.tcp_depth_m;
  r.gov_scale = tool.gov;
  const Joints qa = in.link.has_actual ? in.link.q_actual_rad : Joints::Zero();
  for (int i = 0; i < 6; ++i) {
    r.qref[i] = in.command.q_rad[i];
    r.dqref[i] = in.command.dq_rad[i];
    r.qact[i] = qa[i];
    r.volts[i] = in.volts[i];
  }
  const guidance::CycleState& g = in.guide;
  if (g.exact_active) {
    const control::ExactToolState& xs = g.exact.state();
    copy3(xs.r_P_m, r.xp);
    r.exact_err = (xs.r_P_m - tool.p).norm();
    r.exact_err_rot = xs.q_P.angularDistance(tool.q);
  } else {
    copy3(tool.p, r.xp);
    r.exact_err = 0;
    r.exact_err_rot = 0;
  }
  r.faults = in.verdict.faults_latched;
  fill_link(in.link_counters, r);
  r.recording = in.recorder.recording() ? 1 : 0;
  r.points = uint16_t(std::min<uint32_t>(in.recorder.points(), 65535));
  r.segment = int16_t(in.play.segment);
  r.mode = g.mode_name;
  r.edge = guidance::to_string(g.edge);
  r.edge_depth = g.edge_depth_m;
  r.edge_force = g.edge_force_n;
  r.f_contact = in.motion.f_contact_n;
  r.override_pct = in.play.override_pct;
  r.stability = g.observer.index;
  r.adapt = g.observer.adapt;
  r.identify = uint8_t(std::min(in.ident.pose, 255));
}

void summarise(const RecordInputs& in, const control::SentKinematics& k, const CycleRecord& r, BoxSummary& s) {
  ++s.cycles;
  ++s.state_cycles[size_t(r.state) % kBoxStateCount];
  s.max_tcp_speed_mps = std::max(s.max_tcp_speed_mps, r.tcp_speed);
  s.max_flange_speed_mps = std::max(s.max_flange_speed_mps, r.flange_speed);
  s.max_p_speed_mps = std::max(s.max_p_speed_mps, k.v_P.norm());
  s.max_penetration_m = std::max(s.max_penetration_m, k.depth_m);
  s.max_wall_mu_m = std::max(s.max_wall_mu_m, r.wall_mu);
  s.max_exact_err_m = std::max(s.max_exact_err_m, r.exact_err);
  s.c4g = in.link_counters;
  s.ring_full = in.record_dropped;
  s.points_taught = in.recorder.points();
  s.path_samples = in.recorder.path_samples();
}

}  // namespace

double log_time_s(int64_t t_ns, LogStage& s) {
  if (!s.t0_set) {
    s.t0_set = true;
    s.t0_ns = t_ns;
  }
  return double(t_ns - s.t0_ns) * 1e-9;
}

void record(const RecordInputs& in, int64_t t_ns, const CellParams& cell, const control::FrictionParams& friction,
            LogStage& s, CycleRecord& row, CycleKinematics& sent) {
  row.t = log_time_s(t_ns, s);
  // The references sent: the motion stage already measured them when they are its candidate.
  const bool same = in.motion.valid && in.command.q_rad == in.motion.q_rad && in.command.dq_rad == in.motion.dq_rad;
  control::SentKinematics k;
  control::sent_kinematics(cell.ik.kin, cell.watched, cell.walls, in.command.q_rad, in.command.dq_rad,
                           same ? &in.motion.measure : nullptr, k);
  const ToolAtP tool = tool_at_p(in, k, friction);
  fill_row(in, k, tool, row);
  summarise(in, k, row, s.sum);
  sent.tcp_speed_mps = row.tcp_speed;
  sent.flange_speed_mps = row.flange_speed;
  sent.wall_mu_m = row.wall_mu;
  sent.damping_nspm = row.damping;
}

void log_faults(const SafetyOutputs& verdict, LogStage& s) {
  for (int i = 0; i < kFaultCount; ++i)
    if (verdict.new_faults & (FaultMask(1) << i)) ++s.sum.fault_entries;
  s.sum.faults_seen |= verdict.faults_active;
}

}  // namespace stage
}  // namespace wtp
