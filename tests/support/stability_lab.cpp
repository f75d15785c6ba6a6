// Closed-loop experiments with the hand (see stability_lab.hpp).
#include "stability_lab.hpp"

#include <algorithm>
#include <cmath>

#include "sim_rig.hpp"

namespace wtp {
namespace lab {

namespace {

constexpr double kDt = 0.002;  // one record per control cycle

// 2nd-order Butterworth high-pass at fc (bilinear, prewarped), one axis: the
// measurement's own filter for the onset of an oscillation.
struct HighPass {
  double b0, b1, b2, a1, a2, z1 = 0, z2 = 0;
  explicit HighPass(double fc_hz) {
    const double K = std::tan(kPi * fc_hz * kDt), r2 = std::sqrt(2.0);
    const double n = 1.0 / (1.0 + r2 * K + K * K);
    b0 = n;
    b1 = -2 * n;
    b2 = n;
    a1 = 2 * (K * K - 1) * n;
    a2 = (1 - r2 * K + K * K) * n;
  }
  double step(double x) {
    const double y = b0 * x + z1;
    z1 = b1 * x - a1 * y + z2;
    z2 = b2 * x - a2 * y;
    return y;
  }
};

Vec3 fh(const CycleRecord& r) { return Vec3(r.fh[0], r.fh[1], r.fh[2]); }

}  // namespace

Joints start_joints() { return kin::make_joints(0, 0, -1.5708, 0, 1.5708, 0); }

Vec3 grasp_point(const Config& cfg, const Joints& q) {
  return kin::fk(kin::KinParams{}, q, testsupport::tool_frames(cfg).flange_T_P).p;
}

Vec3 tcp_point(const Config& cfg, const Joints& q) {
  return kin::fk(kin::KinParams{}, q, testsupport::tool_frames(cfg).flange_T_tcp).p;
}

Joints actual_joints(const CycleRecord& r) {
  Joints q;
  for (int i = 0; i < 6; ++i) q[i] = r.qact[i];
  return q;
}

// ---------------------------------------------------------------- the map

HandSpec grip_hand(double stiffness_npm) {
  HandSpec h;
  h.enabled = true;
  h.mass = 2.0;
  h.stiffness = Vec3::Constant(stiffness_npm);
  h.damping = Vec3::Constant(40.0);
  return h;
}

// The start pose, the paper's sensor noise (0.05 N / 0.002 N m), the device
// released then at center from 0.3 s, for duration_s.
static Scenario centered_scenario(double duration_s) {
  Scenario s;
  s.duration = duration_s;
  s.initial_joints = start_joints();
  s.noise.force = 0.05;
  s.noise.torque = 0.002;
  s.enabling.push_back(EnableKey{0.0, Enable::released});
  s.enabling.push_back(EnableKey{0.3, Enable::center});
  return s;
}

Scenario grip_scenario(const Config& cfg, double stiffness_npm, double duration_s) {
  Scenario s = centered_scenario(duration_s);
  s.hand = grip_hand(stiffness_npm);
  s.hand.grip_t = 0.3;
  s.hand.targets.push_back(HandTarget{0.8, grasp_point(cfg, start_joints()) + Vec3(0.010, 0, 0)});
  s.source = "stability_map_cell";
  return s;
}

Residual residual(const Config& cfg, const std::vector<CycleRecord>& rec, double t0, double t1) {
  // Least-squares line through each component over the window; the RMS of what is left.
  struct Fit {
    double n = 0, st = 0, stt = 0;
    Vec3 sx = Vec3::Zero(), stx = Vec3::Zero(), sxx = Vec3::Zero();
    void add(double t, const Vec3& x) {
      n += 1;
      st += t;
      stt += t * t;
      sx += x;
      stx += t * x;
      sxx += x.cwiseProduct(x);
    }
    double rms() const {
      if (n < 3) return 0.0;
      const double den = n * stt - st * st;
      double ss = 0;
      for (int i = 0; i < 3; ++i) {
        const double b = den != 0 ? (n * stx[i] - st * sx[i]) / den : 0.0, a = (sx[i] - b * st) / n;
        // sum (x - a - b t)^2 expanded
        ss += sxx[i] - 2 * a * sx[i] - 2 * b * stx[i] + n * a * a + 2 * a * b * st + b * b * stt;
      }
      return std::sqrt(std::max(0.0, ss / n));
    }
  } f, p;
  for (const CycleRecord& r : rec) {
    if (r.t < t0 || r.t >= t1) continue;
    const double t = r.t - t0;  // well conditioned
    f.add(t, fh(r));
    p.add(t, grasp_point(cfg, actual_joints(r)));
  }
  Residual o;
  o.force_n = f.rms();
  o.pos_mm = 1e3 * p.rms();
  return o;
}

bool run_grip(const Config& base, double mass_kg, double stiffness_npm, bool observer, double duration_s,
              CellResult& out, std::string* err, std::vector<CycleRecord>* records) {
  Config cfg = base;
  cfg.virtual_tool.mass = mass_kg;
  cfg.virtual_tool.stability.enabled = observer;
  const Scenario sc = grip_scenario(cfg, stiffness_npm, duration_s);
  testsupport::SimRig rig;
  if (!rig.init(cfg, sc, 1, nullptr, err, false)) return false;
  rig.run();
  const std::vector<CycleRecord>& rec = rig.records();
  out = CellResult{};
  out.mass_kg = mass_kg;
  out.stiffness_npm = stiffness_npm;
  out.observer = observer;
  HighPass hp[3] = {HighPass(15.0), HighPass(15.0), HighPass(15.0)};
  for (const CycleRecord& r : rec) {
    if (r.fault != Fault::none && !out.fault) {
      out.fault = true;
      out.fault_name = to_string(r.fault);
    }
    out.adapt_max = std::max(out.adapt_max, r.adapt);
    out.index_max = std::max(out.index_max, r.stability);
    if (out.t_detect_s < 0 && r.adapt > 1.0) out.t_detect_s = r.t;
    Vec3 b;
    for (int i = 0; i < 3; ++i) b[i] = hp[i].step(r.fh[i]);
    out.band_peak_n = std::max(out.band_peak_n, b.norm());
    if (out.t_onset_s < 0 && r.state == BoxState::guiding && b.norm() > kOnsetN) out.t_onset_s = r.t;
  }
  if (!rec.empty()) out.adapt_end = rec.back().adapt;
  out.last = residual(cfg, rec, duration_s - 1.0, duration_s);
  out.before = residual(cfg, rec, duration_s - 2.0, duration_s - 1.0);
  const bool quiet = out.last.force_n < kStableForceN || out.last.force_n < kDecayRatio * out.before.force_n;
  out.stable = !out.fault && quiet;
  if (records) *records = rec;
  return true;
}

// ---------------------------------------------------------------- voluntary steps

Scenario step_scenario(const Vec3& force_n, StepKind kind, double duration_s) {
  Scenario s = centered_scenario(duration_s);
  const Vec3 zero = Vec3::Zero();
  auto key = [&s](double t, const Vec3& f) { s.operator_keys.push_back(OperatorKey{t, f, Vec3::Zero()}); };
  if (kind == StepKind::push) {
    key(kStepS - kDt, zero);  // one cycle from nothing to the whole force
    key(kStepS, force_n);
    key(kStepS + kStepHoldS, force_n);
    key(kStepS + kStepHoldS + kStepEaseS, zero);
  } else {
    key(kStepS - kStepEaseS, zero);
    key(kStepS, force_n);
    key(kStepS + kStepHoldS, force_n);
    key(kStepS + kStepHoldS + kDt, zero);  // let go within one cycle
  }
  s.source = kind == StepKind::push ? "step_push" : "step_release";
  return s;
}

bool run_step(const Config& base, double mass_kg, const Vec3& force_n, StepKind kind, double duration_s,
              StepResult& out, std::string* err) {
  Config cfg = base;
  cfg.virtual_tool.mass = mass_kg;
  const Scenario sc = step_scenario(force_n, kind, duration_s);
  testsupport::SimRig rig;
  if (!rig.init(cfg, sc, 1, nullptr, err, false)) return false;
  rig.run();
  out = StepResult{};
  const Vec3 p0 = grasp_point(cfg, start_joints());
  for (const CycleRecord& r : rig.records()) {
    out.adapt_max = std::max(out.adapt_max, r.adapt);
    if (r.adapt > 1.0) out.adapt_above_s += kDt;
    out.index_max = std::max(out.index_max, r.stability);
    out.moved_m = std::max(out.moved_m, (grasp_point(cfg, actual_joints(r)) - p0).norm());
    out.fault = out.fault || r.fault != Fault::none;
  }
  return true;
}

// ---------------------------------------------------------------- the damping experiment

const char* to_string(DampingLaw l) {
  switch (l) {
    case DampingLaw::d_min: return "constant d_min";
    case DampingLaw::d_max: return "constant d_max";
    case DampingLaw::variable: return "variable, eq (8)";
  }
  return "?";
}

Config damping_config(const Config& base, DampingLaw law) {
  Config c = base;
  VirtualToolConfig& v = c.virtual_tool;
  const double d_min = v.variable_damping.d_min, d_max = v.variable_damping.d_max;
  if (law != DampingLaw::variable) {
    v.variable_damping.enabled = false;
    v.damping.translational = law == DampingLaw::d_min ? d_min : d_max;
  }
  v.friction = control::make_friction(v.friction_spec());
  return c;
}

HandSpec tremor_hand() {
  HandSpec h;
  h.enabled = true;
  h.mass = 2.0;
  h.stiffness = Vec3::Constant(800.0);
  h.damping = Vec3::Constant(40.0);
  h.tremor.force = 0.5;
  h.tremor.hz = 9.0;
  return h;
}

Scenario targets_scenario(const Config& cfg, const HandSpec& hand) {
  Scenario s;
  s.initial_joints = start_joints();
  s.noise.force = 0.05;
  s.noise.torque = 0.002;
  s.enabling.push_back(EnableKey{0.0, Enable::released});
  s.enabling.push_back(EnableKey{kGripS, Enable::center});
  s.hand = hand;
  s.hand.grip_t = kGripS;
  const Vec3 steps[kTargets] = {Vec3(0, 0.2, 0), Vec3(0.2, 0, 0), Vec3(0, -0.2, 0), Vec3(0, -0.2, 0),
                                Vec3(-0.2, 0, 0)};
  Vec3 p = grasp_point(cfg, start_joints());
  double t = kGripS;
  for (const Vec3& d : steps) {
    p += d;
    t += kMoveS;
    s.hand.targets.push_back(HandTarget{t, p});  // reached by t
    t += kHoldS;
    s.hand.targets.push_back(HandTarget{t, p});  // held there
  }
  s.duration = t + 0.2;
  s.source = "damping_experiment";
  return s;
}

bool run_damping(const Config& base, DampingLaw law, DampingResult& out, std::string* err,
                 std::vector<CycleRecord>* records) {
  const Config cfg = damping_config(base, law);
  const Scenario sc = targets_scenario(cfg, tremor_hand());
  testsupport::SimRig rig;
  if (!rig.init(cfg, sc, 1, nullptr, err, false)) return false;
  rig.run();
  const std::vector<CycleRecord>& rec = rig.records();
  out = DampingResult{};
  out.law = law;
  double jitter2 = 0;
  int jitter_n = 0;
  double settle_sum = 0;
  for (int k = 0; k < kTargets; ++k) {
    const HandTarget& reach = sc.hand.targets[size_t(2 * k)];
    const double t_move0 = reach.t - kMoveS, t_hold1 = reach.t + kHoldS;
    // Effort over the move, settling and jitter over the hold.
    Vec3 tsum = Vec3::Zero();
    double t2 = 0;
    int n = 0;
    double last_out = reach.t;  // last time P was more than 1 mm from the target
    bool out_at_end = false;
    for (const CycleRecord& r : rec) {
      if (r.t >= t_move0 && r.t < reach.t) out.effort_ns += fh(r).norm() * kDt;
      if (r.t < t_move0 || r.t >= t_hold1) continue;
      const Joints q = actual_joints(r);
      const double e = (grasp_point(cfg, q) - reach.p).norm();
      if (e > 1e-3) {
        last_out = std::max(last_out, r.t + kDt);
        out_at_end = r.t >= t_hold1 - 2 * kDt;
      }
      if (r.t >= t_hold1 - 1.0) {
        const Vec3 tcp = tcp_point(cfg, q);
        tsum += tcp;
        t2 += tcp.squaredNorm();
        ++n;
      }
    }
    if (n > 0) {
      jitter2 += std::max(0.0, t2 / n - (tsum / n).squaredNorm()) * n;
      jitter_n += n;
    }
    if (out_at_end) ++out.unsettled;
    const double settle = last_out - reach.t;
    settle_sum += settle;
    out.settle_max_s = std::max(out.settle_max_s, settle);
  }
  out.hold_jitter_mm = jitter_n > 0 ? 1e3 * std::sqrt(jitter2 / jitter_n) : 0.0;
  out.settle_mean_s = settle_sum / kTargets;
  for (const CycleRecord& r : rec) {
    out.peak_speed_mps = std::max(out.peak_speed_mps, r.tcp_speed);
    out.adapt_max = std::max(out.adapt_max, r.adapt);
    out.fault = out.fault || r.fault != Fault::none;
  }
  if (records) *records = rec;
  return true;
}

}  // namespace lab
}  // namespace wtp
