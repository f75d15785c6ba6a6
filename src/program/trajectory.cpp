#include "wtp/program/trajectory.hpp"

#include <Eigen/LU>
#include <algorithm>
#include <cmath>

namespace wtp {

namespace {

/// Jerk-phase share of the blend ramps (a smooth, fixed shape; the blend's
/// duration is what the limits choose).
constexpr double kBlendRho = 1.0 / 3.0;
/// A blend slower than this share of the legs' path speeds is not worth it: the point becomes fine.
constexpr double kMinBlendScale = 0.05;
/// Largest joint change between two samples of a linear leg, rad (more = near a singularity).
constexpr double kMaxSampleStep_rad = 0.25;
/// Largest |dq/ds| of a linear leg, rad per unit s (more = near a singularity).
constexpr double kMaxPathGradient_rad = 50.0;
/// The IK at the end of a linear leg must give the taught joints within this, rad.
constexpr double kEndMatch_rad = 1e-6;
/// Bisection steps of a blend zone boundary (the zone is then known to ~1e-6 of the leg).
constexpr int kZoneBisections = 14;
/// Work units charged for a zone search, a finalisation and a leg set-up.
constexpr int kZoneUnits = 4;
constexpr int kFinalizeUnits = 4;
constexpr int kSetupUnits = 2;

double maxabs(const Joints& v) { return v.cwiseAbs().maxCoeff(); }

bool positive(const Joints& v) {
  for (int i = 0; i < 6; ++i)
    if (!(std::isfinite(v[i]) && v[i] > 0.0)) return false;
  return true;
}

// Walls and watched points of the wall check: counts in range, finite, unit normals, depth >= 0.
bool walls_valid(const PlanWalls& w) {
  if (w.count < 0 || w.count > kMaxPlanWalls || w.watched < 0 || w.watched > kMaxWatched) return false;
  if (!(std::isfinite(w.max_depth_m) && w.max_depth_m >= 0.0)) return false;
  for (int i = 0; i < w.count; ++i)
    if (!all_finite(w.point_m[size_t(i)]) || !all_finite(w.normal[size_t(i)]) ||
        !(std::fabs(w.normal[size_t(i)].norm() - 1.0) <= 1e-6))
      return false;
  for (int i = 0; i < w.watched; ++i)
    if (!all_finite(w.flange_m[size_t(i)])) return false;
  return true;
}

// A point, blend or dwell field in its range: speed 0 (absent) or at least kMinLegSpeed_mps, blend
// < 0 (absent), 0 or at least kMinLegBlend_m, dwell 0 or at least kMinLegDwell_s.
bool fields_valid(const MotionPoint& m) {
  return (m.speed_mps == 0.0 || m.speed_mps >= kMinLegSpeed_mps) &&
         (m.blend_m <= 0.0 || m.blend_m >= kMinLegBlend_m) && (m.dwell_s == 0.0 || m.dwell_s >= kMinLegDwell_s) &&
         std::isfinite(m.force_n) && m.force_n >= 0.0;
}

/// Unit quaternion of a rotation matrix.
Quat quat_of(const Mat3& R) {
  Quat q(R);
  q.normalize();
  return q;
}

}  // namespace

// ---------------------------------------------------------------------------
// Ramps
// ---------------------------------------------------------------------------

void Ramp::eval(double t, double& s, double& v, double& a, double& j) const {
  if (!(tau > 0.0)) {
    s = 0.0;
    v = v0 + dv;
    a = 0.0;
    j = 0.0;
    return;
  }
  t = clampd(t, 0.0, tau);
  const double u = t / tau;
  const double r = rho;
  const double P = 1.0 / (1.0 - r);  // peak of the normalised acceleration
  double phi, psi, an, jn;
  if (u <= r) {
    phi = P * u * u / (2.0 * r);
    psi = P * u * u * u / (6.0 * r);
    an = P * u / r;
    jn = P / r;
  } else if (u < 1.0 - r) {
    phi = P * (u - 0.5 * r);
    psi = P * r * r / 6.0 + P * (0.5 * (u * u - r * r) - 0.5 * r * (u - r));
    an = P;
    jn = 0.0;
  } else {
    const double w = 1.0 - u;
    phi = 1.0 - P * w * w / (2.0 * r);
    psi = u - 0.5 + P * w * w * w / (6.0 * r);
    an = P * w / r;
    jn = -P / r;
  }
  v = v0 + dv * phi;
  s = v0 * t + dv * tau * psi;
  a = dv / tau * an;
  j = dv / (tau * tau) * jn;
}

Ramp fastest_ramp(double v0, double dv, double a_max, double j_max) {
  Ramp r;
  r.v0 = v0;
  r.dv = dv;
  const double x = std::fabs(dv);
  if (!(x > 0.0) || !(a_max > 0.0) || !(j_max > 0.0)) return r;  // tau = 0: no ramp
  if (x >= a_max * a_max / j_max) {
    // Trapezoidal acceleration: jerk phases of a/j, flat part at a_max.
    r.tau = x / a_max + a_max / j_max;
    r.rho = (a_max / j_max) / r.tau;
  } else {
    // Triangular acceleration (a_max not reached): peak sqrt(x j).
    r.tau = 2.0 * std::sqrt(x / j_max);
    r.rho = 0.5;
  }
  r.rho = clampd(r.rho, 1e-9, 0.5);
  return r;
}

const char* traj_error_text(TrajError e) {
  switch (e) {
    case TrajError::none: return "no error";
    case TrajError::bad_params: return "a limit is not finite or not > 0, or the fraction is outside (0, 1]";
    case TrajError::not_configured: return "the trajectory generator has no limits (configure failed or missing)";
    case TrajError::too_many_points: return "more program points than the generator holds (256)";
    case TrajError::not_finite: return "a joint value or a field of a point is not finite";
    case TrajError::joint_limit: return "a point or the start is outside the joint limits";
    case TrajError::bad_field: return "speed, blend or dwell is outside its range";
    case TrajError::bad_index: return "no such program point (or an empty program)";
    case TrajError::linear_unreachable: return "the linear move leaves the workspace";
    case TrajError::linear_out_of_limits: return "the linear move needs joints outside their limits";
    case TrajError::linear_branch:
      return "the linear move changes the arm configuration (shoulder, elbow or wrist flip)";
    case TrajError::linear_singular: return "the linear move passes too near a singularity";
    case TrajError::linear_end_mismatch:
      return "the linear move ends in another arm configuration than the taught joints";
    case TrajError::output_check: return "a reference failed the output check (not finite or out of limits)";
    case TrajError::wall: return "the motion takes a watched point deeper behind a wall than allowed";
  }
  return "unknown error";
}

// ---------------------------------------------------------------------------
// Set-up
// ---------------------------------------------------------------------------

Trajectory::Trajectory()
{
  plan_.pts.resize(size_t(kMaxProgramPoints));
  plan_.legs.resize(size_t(kMaxProgramPoints));
  an_.tcp.resize(size_t(kLinearLegSamples + 1));
}

bool Trajectory::configure(const TrajParams& p, TrajError* err) {
  const bool ok = positive(p.max_speed_radps) && positive(p.max_accel_radps2) && positive(p.max_jerk_radps3) &&
                  std::isfinite(p.fraction) && p.fraction > 0.0 && p.fraction <= 1.0 &&
                  std::isfinite(p.max_point_speed_mps) && p.max_point_speed_mps > 0.0 &&
                  std::isfinite(p.default_blend_m) && p.default_blend_m >= 0.0 && std::isfinite(p.tolerance_m) &&
                  p.tolerance_m >= 0.0 && p.plan_units_per_step >= 4 && all_finite(p.flange_T_tcp.p) &&
                  all_finite(p.flange_T_tcp.R) && walls_valid(p.walls);
  if (!ok) {
    if (err) *err = TrajError::bad_params;
    configured_ = false;
    return false;
  }
  p_ = p;
  lim_.V = p.fraction * p.max_speed_radps;
  lim_.A = p.fraction * p.max_accel_radps2;
  lim_.J = p.fraction * p.max_jerk_radps3;
  // Time-scaling ramps: |q'| <= V, so |q' dk/dt| <= m A and |q' d2k/dt2| <= m J.
  lim_.kdot_max = kOverrideMargin * (lim_.A.array() / lim_.V.array()).minCoeff();
  lim_.kddot_max = kOverrideMargin * (lim_.J.array() / lim_.V.array()).minCoeff();
  configure_walls();
  configured_ = true;
  if (err) *err = TrajError::none;
  return true;
}

bool Trajectory::load(const MotionPoint* pts, int count, TrajError* err, int* bad_point) {
  auto refuse = [&](TrajError e, int i) {
    if (err) *err = e;
    if (bad_point) *bad_point = i;
    return false;
  };
  if (active()) return refuse(TrajError::bad_index, -1);
  if (count < 0 || count > kMaxProgramPoints) return refuse(TrajError::too_many_points, -1);
  if (count > 0 && pts == nullptr) return refuse(TrajError::bad_index, -1);
  for (int i = 0; i < count; ++i) {
    const MotionPoint& m = pts[i];
    if (!all_finite(m.joints) || !std::isfinite(m.speed_mps) || !std::isfinite(m.blend_m) ||
        !std::isfinite(m.dwell_s))
      return refuse(TrajError::not_finite, i);
    if (m.speed_mps < 0.0 || m.dwell_s < 0.0 || !fields_valid(m)) return refuse(TrajError::bad_field, i);
    if (!within_limits(m.joints, p_.kin.q_min_rad, p_.kin.q_max_rad)) return refuse(TrajError::joint_limit, i);
  }
  for (int i = 0; i < count; ++i) plan_.pts[size_t(i)] = pts[i];
  plan_.count = count;
  run_.last_point = -1;
  run_.at_point = false;
  run_.mode = Mode::idle;
  if (err) *err = TrajError::none;
  if (bad_point) *bad_point = -1;
  return true;
}

bool Trajectory::append(const MotionPoint& m) {
  if (active() || plan_.count >= kMaxProgramPoints) return false;
  if (!all_finite(m.joints) || !std::isfinite(m.speed_mps) || !std::isfinite(m.blend_m) || !std::isfinite(m.dwell_s))
    return false;
  if (m.speed_mps < 0.0 || m.dwell_s < 0.0 || !fields_valid(m) || !within_limits(m.joints, p_.kin.q_min_rad, p_.kin.q_max_rad)) return false;
  plan_.pts[size_t(plan_.count++)] = m;
  return true;
}

bool Trajectory::replace_joints(int i, const Joints& q) {
  if (active() || i < 0 || i >= plan_.count) return false;
  if (!all_finite(q) || !within_limits(q, p_.kin.q_min_rad, p_.kin.q_max_rad)) return false;
  plan_.pts[size_t(i)].joints = q;
  if (run_.last_point == i) run_.at_point = false;  // the robot is not on the new pose (as far as we know)
  return true;
}

bool Trajectory::remove(int i) {
  if (active() || i < 0 || i >= plan_.count) return false;
  for (int k = i; k + 1 < plan_.count; ++k) plan_.pts[size_t(k)] = plan_.pts[size_t(k + 1)];
  --plan_.count;
  if (run_.last_point >= i) {
    run_.last_point = run_.last_point == i ? i - 1 : run_.last_point - 1;
    if (run_.last_point == i - 1) run_.at_point = false;
  }
  return true;
}

// ---------------------------------------------------------------------------
// Starting a plan
// ---------------------------------------------------------------------------

bool Trajectory::begin(const Joints& q_now, int first, int last, TrajError* err) {
  return begin_dir(q_now, first, last, last >= first ? 1 : -1, err);
}

bool Trajectory::begin_dir(const Joints& q_now, int first, int last, int dir, TrajError* err) {
  auto refuse = [&](TrajError e) {
    if (err) *err = e;
    return false;
  };
  if (!configured_) return refuse(TrajError::not_configured);
  if (plan_.count <= 0 || first < 0 || last < 0 || first >= plan_.count || last >= plan_.count) return refuse(TrajError::bad_index);
  if (!all_finite(q_now)) return refuse(TrajError::not_finite);
  if (!within_limits(q_now, p_.kin.q_min_rad, p_.kin.q_max_rad)) return refuse(TrajError::joint_limit);
  plan_.dir = dir;
  plan_.first = first;
  plan_.n_legs = std::abs(last - first) + 1;
  plan_.end_legs = plan_.n_legs;
  plan_.q_start = q_now;
  an_.leg = 0;
  an_.set_up = false;
  an_.next_final = 0;
  plan_.legs[0].prof.t0 = 0.0;
  plan_.legs[0].prof.has_in = false;
  plan_.legs[0].state = LegState::empty;  // not played before it is planned again (the wall check comes first)
  plan_.legs[0].point = first;            // the point approached, while the check runs
  wall_.leg = wall_.combos > 0 ? 0 : plan_.n_legs;
  wall_.phase = 0;
  wall_.hit = WallHit{};
  wall_.wall_fine = 0;
  run_.mode = Mode::waiting;
  run_.cur = 0;
  run_.tau = 0.0;
  run_.holding = false;
  run_.dwell_left = 0.0;
  run_.k = run_.override;
  run_.kdot = 0.0;
  run_.stop_req = false;
  run_.passed_leg = -1;
  run_.at_point = false;
  run_.q_out = q_now;
  run_.dq_out.setZero();
  run_.have_out = true;
  run_.err = TrajError::none;
  run_.err_point = -1;
  run_.fault = false;
  if (err) *err = TrajError::none;
  return true;
}

bool Trajectory::play(const Joints& q_now, TrajError* err) {
  const int first = (run_.last_point < 0 || run_.last_point >= plan_.count - 1) ? 0 : run_.last_point + 1;
  return begin_dir(q_now, first, plan_.count - 1, 1, err);
}

bool Trajectory::step_forward(const Joints& q_now, TrajError* err) {
  const int t = run_.last_point + 1;
  if (t >= plan_.count) {
    if (err) *err = TrajError::bad_index;
    return false;
  }
  return begin_dir(q_now, t, t, 1, err);
}

bool Trajectory::step_back(const Joints& q_now, TrajError* err) {
  const int t = run_.at_point ? run_.last_point - 1 : run_.last_point;
  if (t < 0 || t >= plan_.count) {
    if (err) *err = TrajError::bad_index;
    return false;
  }
  return begin_dir(q_now, t, t, -1, err);
}

void Trajectory::set_override(double f) {
  if (!std::isfinite(f)) return;
  run_.override = clampd(f, kOverrideSteps.front(), 1.0);
}

bool Trajectory::speed_up() {
  for (double s : kOverrideSteps)
    if (s > run_.override + 1e-9) {
      run_.override = s;
      return true;
    }
  return false;
}

bool Trajectory::speed_down() {
  for (int i = int(kOverrideSteps.size()) - 1; i >= 0; --i)
    if (kOverrideSteps[size_t(i)] < run_.override - 1e-9) {
      run_.override = kOverrideSteps[size_t(i)];
      return true;
    }
  return false;
}

void Trajectory::request_stop() {
  if (active()) run_.stop_req = true;
}

bool Trajectory::resume() {
  if (!active() || !run_.stop_req) return false;
  run_.stop_req = false;
  return true;
}

void Trajectory::cancel() {
  if (run_.mode == Mode::idle) return;
  run_.mode = Mode::idle;
  if (!run_.holding) run_.at_point = false;
}

// ---------------------------------------------------------------------------
// Planning
// ---------------------------------------------------------------------------

double Trajectory::radius_of(const MotionPoint& m) const {
  if (m.dwell_s > 0.0) return 0.0;  // a rest needs a stop
  const double r = m.blend_m < 0.0 ? p_.default_blend_m : m.blend_m;
  return r < p_.tolerance_m || r <= 0.0 ? 0.0 : r;
}

void Trajectory::setup_leg(int l) {
  Leg& L = plan_.legs[size_t(l)];
  // The start blend (t0, has_in, in) is written by the previous leg's finalisation, which may
  // already have run: keep it.
  const double t0 = L.prof.t0;
  const bool has_in = L.prof.has_in;
  const Ramp in = L.prof.in;
  L = Leg{};
  L.prof.t0 = l == 0 ? 0.0 : t0;
  L.prof.has_in = l == 0 ? false : has_in;
  L.prof.in = in;
  const int v = plan_.first + plan_.dir * l;
  L.point = v;
  L.q0 = l == 0 ? plan_.q_start : plan_.pts[size_t(v - plan_.dir)].joints;
  L.q1 = plan_.pts[size_t(v)].joints;
  // Backwards, the leg v+1 -> v is the taught leg v -> v+1 reversed: its move and speed are v+1's.
  const MotionPoint& mp = plan_.dir > 0 ? plan_.pts[size_t(v)] : plan_.pts[size_t(std::min(v + 1, plan_.count - 1))];
  L.move = mp.move;
  L.cap_mps = mp.speed_mps > 0.0 ? std::min(mp.speed_mps, p_.max_point_speed_mps)
                                 : p_.fraction * p_.max_point_speed_mps;
  L.r_out_m = l == plan_.n_legs - 1 ? 0.0 : radius_of(plan_.pts[size_t(v)]);
  L.r_in_m = l == 0 ? 0.0 : plan_.legs[size_t(l - 1)].r_out_m;
  L.dwell_s = plan_.pts[size_t(v)].dwell_s;
  L.zero = maxabs(L.q1 - L.q0) < 1e-9;
  L.seed = L.q0;
  if (L.move == MoveType::linear && !L.zero) {
    const Pose X0 = kin::fk(p_.kin, L.q0, p_.flange_T_tcp);
    const Pose X1 = kin::fk(p_.kin, L.q1, p_.flange_T_tcp);
    L.p0 = X0.p;
    L.dp = X1.p - X0.p;
    L.Q0 = quat_of(X0.R);
    L.Q1 = quat_of(X1.R);
    if (L.Q0.dot(L.Q1) < 0.0) L.Q1.coeffs() = -L.Q1.coeffs();  // the short way, as slerp takes it
    const Eigen::AngleAxisd aa(L.Q1 * L.Q0.conjugate());
    L.w = aa.angle() * aa.axis();
    if (!all_finite(L.w)) L.w.setZero();
    Joints qb;
    uint8_t br = 0;
    const Pose F0 = kin::flange_from_frame(X0, p_.flange_T_tcp);
    if (kin::ik_nearest(p_.kin, F0, L.q0, Joints::Ones(), qb, &br) == kin::IkResult::ok) L.branch = br;
  }
  L.state = LegState::analyzing;
  an_.sample = 0;
  an_.tcp_per_s = 0.0;
  an_.pt_per_s = 0.0;
  an_.prev_q = L.q0;
  an_.prev_g.setZero();
}

bool Trajectory::path_at(Leg& L, double s, Joints& q, Joints& g, bool update_seed) {
  if (L.move == MoveType::joint || L.zero) {
    const Joints d = L.q1 - L.q0;
    q = L.q0 + s * d;
    g = d;
    return true;
  }
  // TCP on the line, orientation by slerp; the flange pose that puts the TCP there.
  Pose X;
  X.p = L.p0 + s * L.dp;
  X.R = L.Q0.slerp(s, L.Q1).toRotationMatrix();
  const Pose F = kin::flange_from_frame(X, p_.flange_T_tcp);
  Joints qn;
  if (kin::ik_nearest(p_.kin, F, L.seed, Joints::Ones(), qn) != kin::IkResult::ok) return false;
  Mat6 Jt;
  kin::jacobian(p_.kin, qn, p_.flange_T_tcp, Jt);
  Vec6 tw;
  tw << L.dp, L.w;
  const Joints gn = Jt.partialPivLu().solve(tw);
  if (!all_finite(qn) || !all_finite(gn)) return false;
  q = qn;
  g = gn;
  if (update_seed) L.seed = qn;
  return true;
}

void Trajectory::fail_leg(int l, TrajError e) {
  Leg& L = plan_.legs[size_t(l)];
  L.state = LegState::failed;
  L.err = e;
  if (plan_.end_legs > l) plan_.end_legs = l;
  if (run_.err == TrajError::none) {
    run_.err = e;
    run_.err_point = L.point;
  }
}

int Trajectory::analyze_some(int l, int units) {
  Leg& L = plan_.legs[size_t(l)];
  if (L.zero) {
    L.Vs = L.As = L.Js = 0.0;
    L.state = LegState::analyzed;
    return 1;
  }
  const bool lin = L.move == MoveType::linear;
  const int N = lin ? kLinearLegSamples : kJointLegSamples;
  const int cost = lin ? 2 : 1;
  int used = 0;
  while (used < units && an_.sample <= N) {
    const int k = an_.sample;
    const double s = double(k) / N;
    Joints q, g;
    Mat6 Jt;
    if (!lin) {
      path_at(L, s, q, g, false);
      const Pose X = kin::jacobian(p_.kin, q, p_.flange_T_tcp, Jt);
      an_.tcp[size_t(k)] = X.p;
      an_.tcp_per_s = std::max(an_.tcp_per_s, (Jt.topRows<3>() * g).norm());
    } else {
      Pose X;
      X.p = L.p0 + s * L.dp;
      X.R = L.Q0.slerp(s, L.Q1).toRotationMatrix();
      const Pose F = kin::flange_from_frame(X, p_.flange_T_tcp);
      uint8_t br = 0;
      const kin::IkResult r = kin::ik_nearest(p_.kin, F, an_.prev_q, Joints::Ones(), q, &br);
      if (r != kin::IkResult::ok) {
        fail_leg(l, r == kin::IkResult::out_of_limits ? TrajError::linear_out_of_limits
                                                      : TrajError::linear_unreachable);
        return used + cost;
      }
      if (br != L.branch) {
        fail_leg(l, TrajError::linear_branch);
        return used + cost;
      }
      if (k > 0 && maxabs(q - an_.prev_q) > kMaxSampleStep_rad) {
        fail_leg(l, TrajError::linear_singular);
        return used + cost;
      }
      kin::jacobian(p_.kin, q, p_.flange_T_tcp, Jt);
      Vec6 tw;
      tw << L.dp, L.w;
      g = Jt.partialPivLu().solve(tw);
      if (!all_finite(g) || maxabs(g) > kMaxPathGradient_rad || (Jt * g - tw).norm() > 1e-6 * (1.0 + tw.norm())) {
        fail_leg(l, TrajError::linear_singular);
        return used + cost;
      }
      if (k > 0) L.hmax = L.hmax.cwiseMax(((g - an_.prev_g) * double(N)).cwiseAbs());
      if (k == N && maxabs(q - L.q1) > kEndMatch_rad) {
        fail_leg(l, TrajError::linear_end_mismatch);
        return used + cost;
      }

    }
    L.gmax = L.gmax.cwiseMax(g.cwiseAbs());
    if (k == 0) L.g0 = g;
    if (k == N) L.g1 = g;
    if (p_.point_speed != nullptr) {
      const double ps = p_.point_speed(p_.point_speed_ctx, q, g);
      if (std::isfinite(ps)) an_.pt_per_s = std::max(an_.pt_per_s, ps);
    }
    an_.prev_q = q;
    an_.prev_g = g;
    ++an_.sample;
    used += cost;
  }
  if (an_.sample > N) {
    finish_analysis(l);
    used += kZoneUnits;
  }
  return used;
}

void Trajectory::finish_analysis(int l) {
  Leg& L = plan_.legs[size_t(l)];
  const bool lin = L.move == MoveType::linear;
  const int N = lin ? kLinearLegSamples : kJointLegSamples;
  // Path speed: joint speeds, then the TCP cap and the monitored points (sampled: margin).
  double Vs = 1e9;
  for (int i = 0; i < 6; ++i)
    if (L.gmax[i] > 1e-12) Vs = std::min(Vs, lim_.V[i] / L.gmax[i]);
  const double tcp_per_s = lin ? L.dp.norm() : an_.tcp_per_s;
  if (tcp_per_s > 1e-12) Vs = std::min(Vs, kCartesianMargin * L.cap_mps / tcp_per_s);
  if (an_.pt_per_s > 1e-12) Vs = std::min(Vs, kCartesianMargin * p_.max_point_speed_mps / an_.pt_per_s);
  // Acceleration: |dq/ds| a + |d2q/ds2| v^2 <= (1 - m) A; keep at least half of A for a.
  const Joints am = (1.0 - kOverrideMargin) * lim_.A;
  const Joints jm = (1.0 - kOverrideMargin) * lim_.J;
  for (int i = 0; i < 6; ++i)
    if (L.hmax[i] > 1e-12) Vs = std::min(Vs, std::sqrt(0.5 * am[i] / L.hmax[i]));
  double As = 1e9, Js = 1e9;
  for (int i = 0; i < 6; ++i) {
    if (L.gmax[i] <= 1e-12) continue;
    As = std::min(As, (am[i] - L.hmax[i] * Vs * Vs) / L.gmax[i]);
  }
  for (int i = 0; i < 6; ++i) {
    if (L.gmax[i] <= 1e-12) continue;
    const double j = (jm[i] - 3.0 * L.hmax[i] * Vs * As) / L.gmax[i];
    Js = std::min(Js, std::max(j, 0.25 * jm[i] / L.gmax[i]));
  }
  L.Vs = Vs;
  L.As = As;
  L.Js = Js;
  if (!(Vs > 0.0) || !(As > 0.0) || !(Js > 0.0) || !std::isfinite(Vs + As + Js)) {
    fail_leg(l, TrajError::linear_singular);
    return;
  }
  // Blend zones: the part of the leg whose TCP is within the radius of its end points.
  if (lin) {
    const double len = L.dp.norm();
    L.zone_in = L.r_in_m > 0.0 ? (len > 1e-12 ? L.r_in_m / len : 1.0) : 0.0;
    L.zone_out = L.r_out_m > 0.0 ? (len > 1e-12 ? L.r_out_m / len : 1.0) : 0.0;
  } else {
    auto tcp_at = [&](double s) { return kin::fk(p_.kin, L.q0 + s * (L.q1 - L.q0), p_.flange_T_tcp).p; };
    const Vec3 a = an_.tcp[0], b = an_.tcp[size_t(N)];
    if (L.r_in_m > 0.0) {
      int k = 0;
      while (k <= N && (an_.tcp[size_t(k)] - a).norm() < L.r_in_m) ++k;
      if (k > N) {
        L.zone_in = 1.0;
      } else {
        double lo = double(k - 1) / N, hi = double(k) / N;  // inside at lo, outside at hi
        for (int it = 0; it < kZoneBisections; ++it) {
          const double m = 0.5 * (lo + hi);
          ((tcp_at(m) - a).norm() < L.r_in_m ? lo : hi) = m;
        }
        L.zone_in = lo;
      }
    }
    if (L.r_out_m > 0.0) {
      int k = N;
      while (k >= 0 && (an_.tcp[size_t(k)] - b).norm() < L.r_out_m) --k;
      if (k < 0) {
        L.zone_out = 1.0;
      } else {
        double lo = double(k) / N, hi = double(k + 1) / N;  // outside at lo, inside at hi
        for (int it = 0; it < kZoneBisections; ++it) {
          const double m = 0.5 * (lo + hi);
          ((tcp_at(m) - b).norm() < L.r_out_m ? hi : lo) = m;
        }
        L.zone_out = 1.0 - hi;
      }
    }
  }
  L.zone_in = std::min(L.zone_in, kMaxBlendShare);
  L.zone_out = std::min(L.zone_out, kMaxBlendShare);
  // How far the joints move within the blend zones (the cross term of blend_inside_walls): a
  // joint line moves |d| per unit s (exact); a linear leg at most its largest sampled |dq/ds|.
  const Joints rate = lin ? L.gmax : Joints((L.q1 - L.q0).cwiseAbs());
  L.dev_head = L.zone_in * rate;
  L.dev_tail = L.zone_out * rate;
  L.state = LegState::analyzed;
}

double Trajectory::profile_distance(const Leg& L, double Vc, bool has_out, double v_out, double tau_out,
                                    double rho_out) const {
  double d = 0.0;
  if (L.prof.has_in) {
    const double v_in = L.prof.in.v0 + L.prof.in.dv;
    d += L.prof.in.distance() + fastest_ramp(v_in, Vc - v_in, L.As, L.Js).distance();
  } else {
    d += fastest_ramp(0.0, Vc, L.As, L.Js).distance();
  }
  if (has_out) {
    Ramp out;
    out.v0 = v_out;
    out.dv = -v_out;
    out.tau = tau_out;
    out.rho = rho_out;
    d += fastest_ramp(Vc, v_out - Vc, L.As, L.Js).distance() + out.distance();
  } else {
    d += fastest_ramp(Vc, -Vc, L.As, L.Js).distance();
  }
  return d;
}

bool Trajectory::build_profile(Leg& L, double v_out, double tau_out, double rho_out, bool has_out) {
  L.prof.nst = 0;
  L.prof.T = 0.0;
  L.prof.ts.fill(0.0);
  L.prof.ss.fill(0.0);
  if (L.zero) return true;
  const double v_in = L.prof.has_in ? L.prof.in.v0 + L.prof.in.dv : 0.0;
  const double lo = std::max(v_in, has_out ? v_out : 0.0);
  const double hi = std::max(L.Vs, lo);
  double Vc = hi;
  if (profile_distance(L, hi, has_out, v_out, tau_out, rho_out) > 1.0) {
    // Largest cruise speed whose ramps fit in the leg (the distance grows with Vc above lo).
    double a = lo, b = hi;
    for (int it = 0; it < 60; ++it) {
      const double m = 0.5 * (a + b);
      (profile_distance(L, m, has_out, v_out, tau_out, rho_out) <= 1.0 ? a : b) = m;
    }
    Vc = a;
  }
  if (!(Vc > 0.0)) return false;
  auto push = [&](const Ramp& r) {
    if (r.tau > 0.0) L.prof.st[size_t(L.prof.nst++)] = r;
  };
  if (L.prof.has_in) {
    push(L.prof.in);
    push(fastest_ramp(v_in, Vc - v_in, L.As, L.Js));
  } else {
    push(fastest_ramp(0.0, Vc, L.As, L.Js));
  }
  const double d = profile_distance(L, Vc, has_out, v_out, tau_out, rho_out);
  Ramp cruise;
  cruise.v0 = Vc;
  cruise.tau = std::max(0.0, (1.0 - d) / Vc);
  push(cruise);
  if (has_out) {
    push(fastest_ramp(Vc, v_out - Vc, L.As, L.Js));
    Ramp out;
    out.v0 = v_out;
    out.dv = -v_out;
    out.tau = tau_out;
    out.rho = rho_out;
    push(out);
  } else {
    push(fastest_ramp(Vc, -Vc, L.As, L.Js));
  }
  double t = 0.0, s = 0.0;
  for (int k = 0; k < L.prof.nst; ++k) {
    L.prof.ts[size_t(k)] = t;
    L.prof.ss[size_t(k)] = s;
    t += L.prof.st[size_t(k)].tau;
    s += L.prof.st[size_t(k)].distance();
  }
  L.prof.ts[size_t(L.prof.nst)] = t;
  L.prof.T = t;
  return std::isfinite(t);
}

void Trajectory::finalize(int l, bool force_fine) {
  Leg& L = plan_.legs[size_t(l)];
  bool blend = !force_fine && !L.zero && L.r_out_m > 0.0 && l + 1 < plan_.end_legs &&
               plan_.legs[size_t(l + 1)].state == LegState::analyzed && !plan_.legs[size_t(l + 1)].zero &&
               L.zone_out > 0.0 && plan_.legs[size_t(l + 1)].zone_in > 0.0;
  if (blend && wall_.combos > 0 && !blend_inside_walls(l)) {
    blend = false;  // the corner is not proven inside the walls: a fine point
    ++wall_.wall_fine;
  }
  double c = 0.0, tau_b = 0.0, Zt = 0.0;
  if (blend) {
    const Leg& N = plan_.legs[size_t(l + 1)];
    Zt = std::min(L.zone_out / L.Vs, N.zone_in / N.Vs);
    const double P = 1.0 / (1.0 - kBlendRho);
    // Scale c of both legs' path speeds at the blend: the ramps last tau = 2 Zt / c and cover
    // Vs Zt of each leg (inside its zone) whatever c; accelerations grow with c^2, jerks with c^3.
    double c0 = 1.0;
    for (int i = 0; i < 6; ++i) {
      const double D = std::fabs(N.Vs * N.g0[i] - L.Vs * L.g1[i]) + L.Vs * L.hmax[i] * L.zone_out +
                       N.Vs * N.hmax[i] * N.zone_in;
      const double H = L.hmax[i] * L.Vs * L.Vs + N.hmax[i] * N.Vs * N.Vs;
      const double acc = D * P / (2.0 * Zt) + H;
      const double jrk = D * P / (kBlendRho * 4.0 * Zt * Zt) +
                         3.0 * (L.hmax[i] * L.Vs + N.hmax[i] * N.Vs) * D * P / (2.0 * Zt);
      if (acc > 0.0) c0 = std::min(c0, std::sqrt((1.0 - kOverrideMargin) * lim_.A[i] / acc));
      if (jrk > 0.0) c0 = std::min(c0, std::cbrt((1.0 - kOverrideMargin) * lim_.J[i] / jrk));
    }
    blend = false;
    for (int tries = 0; tries < 24 && c0 >= kMinBlendScale; ++tries, c0 *= 0.8) {
      const double v_out = c0 * L.Vs, v_in = c0 * N.Vs, tau = 2.0 * Zt / c0;
      // The next leg can still stop at its end after this start (its end blend is not known yet) ...
      const double stop_next = N.Vs * Zt + fastest_ramp(v_in, -v_in, N.As, N.Js).distance();
      if (stop_next > 0.95) continue;
      // ... and this leg fits its start, the way down to v_out and the blend ramp.
      const double v_from = L.prof.has_in ? L.prof.in.v0 + L.prof.in.dv : 0.0;
      if (profile_distance(L, std::max(v_from, v_out), true, v_out, tau, kBlendRho) > 1.0 - 1e-9) continue;
      c = c0;
      tau_b = tau;
      blend = true;
      break;
    }
  }
  if (!build_profile(L, c * L.Vs, tau_b, kBlendRho, blend)) {
    blend = false;
    build_profile(L, 0.0, 0.0, kBlendRho, false);
  }
  L.prof.tau_out = blend ? tau_b : 0.0;
  L.prof.has_out = blend;
  if (l + 1 < plan_.n_legs) {
    Leg& N = plan_.legs[size_t(l + 1)];
    N.prof.t0 = L.prof.t0 + L.prof.T - L.prof.tau_out;
    N.prof.has_in = blend;
    N.prof.in = Ramp{};
    if (blend) {
      N.prof.in.v0 = 0.0;
      N.prof.in.dv = c * N.Vs;
      N.prof.in.tau = tau_b;
      N.prof.in.rho = kBlendRho;
    }
  }
  L.state = LegState::finalized;
}

void Trajectory::plan_some(int units) {
  while (units > 0) {
    // Every leg's wall check before anything else: nothing moves until the whole plan is inside.
    if (wall_.leg < plan_.n_legs) {
      units -= wall_check_some(units);
      continue;
    }
    // Finalise the next leg as soon as its successor is analysed (or it is the last).
    if (an_.next_final < plan_.end_legs && plan_.legs[size_t(an_.next_final)].state == LegState::analyzed) {
      if (an_.next_final + 1 >= plan_.end_legs || an_.leg > an_.next_final + 1) {
        finalize(an_.next_final, false);
        ++an_.next_final;
        units -= kFinalizeUnits;
        continue;
      }
    }
    // Analyse at most one leg beyond the next to finalise.
    if (an_.leg < plan_.end_legs && an_.leg <= an_.next_final + 1) {
      if (!an_.set_up) {
        setup_leg(an_.leg);
        an_.set_up = true;
        units -= kSetupUnits;
        continue;
      }
      units -= analyze_some(an_.leg, units);
      const LegState s = plan_.legs[size_t(an_.leg)].state;
      if (s == LegState::analyzed) {
        ++an_.leg;
        an_.set_up = false;
      } else if (s == LegState::failed) {
        an_.set_up = false;  // plan_.end_legs now stops the plan before this leg
      }
      continue;
    }
    break;
  }
}

// ---------------------------------------------------------------------------
// Wall check (see include/wtp/program/trajectory.hpp)
// ---------------------------------------------------------------------------

void Trajectory::configure_walls() {
  const PlanWalls& w = p_.walls;
  wall_.combos = w.count > 0 && w.watched > 0 ? w.count * w.watched : 0;
  // Distance of the flange origin from joint axis k (the z axis of DH frame k): the
  // perpendicular part |a_k| of the step to frame k + 1, then every later step whole.
  std::array<double, 6> flange_reach{};
  double later = 0.0;
  for (int k = 5; k >= 0; --k) {
    flange_reach[size_t(k)] = std::fabs(p_.kin.a_m[size_t(k)]) + later;
    later += std::hypot(p_.kin.a_m[size_t(k)], p_.kin.d_m[size_t(k)]);
  }
  const Mat3 Rt = p_.flange_T_tcp.R.transpose();
  for (int i = 0; i < w.watched; ++i) {
    const Vec3& r = w.flange_m[size_t(i)];
    for (int k = 0; k < 6; ++k) wall_.reach[size_t(i)][size_t(k)] = flange_reach[size_t(k)] + r.norm();
    wall_.tcp_off[size_t(i)] = Rt * (r - p_.flange_T_tcp.p);
  }
}

double Trajectory::joint_curvature(int watched, const Joints& d) const {
  // d2x/ds2 = sum_ij d_i d_j H_ij, H_ij = a_i x (a_j x r_j) for i <= j (r_j from axis j): |H_ij| <= reach[max(i, j)].
  double m = 0.0;
  for (int i = 0; i < 6; ++i)
    for (int j = 0; j < 6; ++j)
      m += std::fabs(d[i]) * std::fabs(d[j]) * wall_.reach[size_t(watched)][size_t(std::max(i, j))];
  return m;
}

void Trajectory::wall_setup(int l) {
  const PlanWalls& W = p_.walls;
  const int v = plan_.first + plan_.dir * l;
  const Joints q0 = l == 0 ? plan_.q_start : plan_.pts[size_t(v - plan_.dir)].joints;
  const Joints q1 = plan_.pts[size_t(v)].joints;
  const MotionPoint& mp = plan_.dir > 0 ? plan_.pts[size_t(v)] : plan_.pts[size_t(std::min(v + 1, plan_.count - 1))];
  wall_.w_q0 = q0;
  wall_.w_d = q1 - q0;
  wall_.w_zero = maxabs(wall_.w_d) < 1e-9;
  wall_.w_joint = wall_.w_zero || mp.move == MoveType::joint;
  double m_max = 0.0;
  if (wall_.w_joint) {
    for (int p = 0; p < W.watched; ++p) wall_.w_M[size_t(p)] = joint_curvature(p, wall_.w_d);
  } else {
    // x(s) = p0 + s dp + exp(s [w]) R0 r: d2x/ds2 = [w]^2 R(s) r, |.| <= |w|^2 |r|.
    const Pose X0 = kin::fk(p_.kin, q0, p_.flange_T_tcp);
    const Pose X1 = kin::fk(p_.kin, q1, p_.flange_T_tcp);
    wall_.w_p0 = X0.p;
    wall_.w_dp = X1.p - X0.p;
    wall_.w_Q0 = quat_of(X0.R);
    wall_.w_Q1 = quat_of(X1.R);
    if (wall_.w_Q0.dot(wall_.w_Q1) < 0.0) wall_.w_Q1.coeffs() = -wall_.w_Q1.coeffs();  // the short way, as path_at takes it
    const double ang = Eigen::AngleAxisd(wall_.w_Q1 * wall_.w_Q0.conjugate()).angle();
    for (int p = 0; p < W.watched; ++p) wall_.w_M[size_t(p)] = ang * ang * wall_.tcp_off[size_t(p)].norm();
  }
  for (int p = 0; p < W.watched; ++p) m_max = std::max(m_max, wall_.w_M[size_t(p)]);
  // The finest step: M h^2 / 8 = kWallSampleError_m, at least 2^-kWallMaxHalvings of the leg.
  const double hmin = m_max > 0.0 ? std::sqrt(8.0 * kWallSampleError_m / m_max) : 1.0;
  wall_.w_hmin = std::max(std::isfinite(hmin) ? hmin : 0.0, std::ldexp(1.0, -kWallMaxHalvings));
  wall_.depth = 0;
  wall_.w_failed = false;
  for (int c = 0; c < wall_.combos; ++c) {
    wall_.w_deep[size_t(c)] = wall_.w_bound[size_t(c)] = -1e300;
    wall_.w_deep_s[size_t(c)] = 0.0;
  }
}

void Trajectory::wall_depths(double s, double* f) const {
  const PlanWalls& W = p_.walls;
  Pose X;  // the flange (joint line) or the TCP (linear)
  const std::array<Vec3, kMaxWatched>* off = &W.flange_m;
  if (wall_.w_joint) {
    X = kin::fk_flange(p_.kin, wall_.w_q0 + s * wall_.w_d);
  } else {
    X.p = wall_.w_p0 + s * wall_.w_dp;
    X.R = wall_.w_Q0.slerp(s, wall_.w_Q1).toRotationMatrix();
    off = &wall_.tcp_off;
  }
  for (int p = 0; p < W.watched; ++p) {
    const Vec3 x = X.p + X.R * (*off)[size_t(p)];
    for (int w = 0; w < W.count; ++w) f[p * W.count + w] = (W.point_m[size_t(w)] - x).dot(W.normal[size_t(w)]);
  }
}

// Judges the interval on top of the stack: done, halved (one sample), or failed at the finest step.
void Trajectory::wall_interval() {
  const PlanWalls& W = p_.walls;
  WallSpan& t = wall_.stack[size_t(wall_.depth - 1)];
  const double h = t.b - t.a;
  bool inside = true;
  for (int c = 0; c < wall_.combos; ++c) {
    const size_t u = size_t(c);
    const double bound = std::max(t.fa[u], t.fb[u]) + wall_.w_M[size_t(c / W.count)] * h * h / 8.0;
    if (!(bound <= W.max_depth_m)) inside = false;
  }
  if (inside) {
    --wall_.depth;
    return;
  }
  if (h > wall_.w_hmin * (1.0 + 1e-9) && wall_.depth < int(wall_.stack.size())) {
    // Halve: [a, m] on top of [m, b].
    const double m = 0.5 * (t.a + t.b);
    WallDepths fm{};
    wall_depths(m, fm.data());
    for (int c = 0; c < wall_.combos; ++c)
      if (fm[size_t(c)] > wall_.w_deep[size_t(c)]) {
        wall_.w_deep[size_t(c)] = fm[size_t(c)];
        wall_.w_deep_s[size_t(c)] = m;
      }
    WallSpan& left = wall_.stack[size_t(wall_.depth)];
    left.a = t.a;
    left.b = m;
    left.fa = t.fa;
    left.fb = fm;
    t.a = m;
    t.fa = fm;
    ++wall_.depth;
    return;
  }
  // Beyond the allowed depth at the finest step: refused (the rest of the leg is still judged,
  // so the deepest sample is found for the message).
  for (int c = 0; c < wall_.combos; ++c) {
    const size_t u = size_t(c);
    wall_.w_bound[u] = std::max(wall_.w_bound[u], std::max(t.fa[u], t.fb[u]) + wall_.w_M[size_t(c / W.count)] * h * h / 8.0);
  }
  wall_.w_failed = true;
  --wall_.depth;
}

int Trajectory::wall_check_some(int units) {
  int used = 0;
  while (used < units && wall_.leg < plan_.n_legs) {
    if (wall_.phase == 0) {
      wall_setup(wall_.leg);
      wall_.phase = 1;
      used += 1;
      continue;
    }
    if (wall_.phase == 1 || wall_.phase == 2) {
      // The leg's two ends: its first interval [0, 1] (one pose when it does not move).
      WallSpan& t = wall_.stack[0];
      const double s = wall_.phase == 1 ? 0.0 : 1.0;
      WallDepths& f = wall_.phase == 1 ? t.fa : t.fb;
      if (wall_.phase == 2 && wall_.w_zero) {
        f = t.fa;  // one pose
      } else {
        wall_depths(s, f.data());
        for (int c = 0; c < wall_.combos; ++c)
          if (f[size_t(c)] > wall_.w_deep[size_t(c)]) {
            wall_.w_deep[size_t(c)] = f[size_t(c)];
            wall_.w_deep_s[size_t(c)] = s;
          }
      }
      t.a = 0.0;
      t.b = wall_.w_zero ? 0.0 : 1.0;
      wall_.depth = 1;
      ++wall_.phase;
      used += 1;
      continue;
    }
    if (wall_.depth > 0) {
      wall_interval();
      used += 1;
      continue;
    }
    wall_finish(wall_.leg);
    wall_.phase = 0;
  }
  return std::max(used, 1);
}

void Trajectory::wall_finish(int l) {
  ++wall_.leg;
  if (!wall_.w_failed) return;
  const PlanWalls& W = p_.walls;
  // Of the points and walls whose bound failed, the one with the deepest sample (the TCP of equals).
  int worst = -1;
  for (int c = 0; c < wall_.combos; ++c) {
    if (!(wall_.w_bound[size_t(c)] > W.max_depth_m)) continue;
    const double diff = worst < 0 ? 1.0 : wall_.w_deep[size_t(c)] - wall_.w_deep[size_t(worst)];
    if (diff > 1e-12 || (std::fabs(diff) <= 1e-12 && c / W.count == 1)) worst = c;
  }
  if (worst < 0) worst = 0;
  // Refused: the whole plan, before anything moves.
  const int v = plan_.first + plan_.dir * l;
  const MotionPoint& mp = plan_.dir > 0 ? plan_.pts[size_t(v)] : plan_.pts[size_t(std::min(v + 1, plan_.count - 1))];
  wall_.hit.point = v;
  wall_.hit.from = l == 0 ? -1 : v - plan_.dir;
  wall_.hit.move = uint8_t(wall_.w_joint ? MoveType::joint : mp.move);
  wall_.hit.wall = worst % W.count;
  wall_.hit.watched = worst / W.count;
  wall_.hit.depth_m = wall_.w_deep[size_t(worst)];
  wall_.hit.bound_m = wall_.w_bound[size_t(worst)];
  wall_.hit.s = wall_.w_zero ? 1.0 : wall_.w_deep_s[size_t(worst)];
  wall_.hit.allowed_m = W.max_depth_m;
  plan_.end_legs = 0;
  wall_.leg = plan_.n_legs;
  run_.err = TrajError::wall;
  run_.err_point = v;
}

bool Trajectory::blend_inside_walls(int l) const {
  // In the blend the joints are q1 + a + b, a = q_C(s) - q1 (the end of this leg, s within
  // zone_out of 1), b = q_N(s') - q1 (the start of the next, s' within its zone_in), and
  // x(q1 + a + b) = x(q1 + a) + x(q1 + b) - x(q1) + E with |E| <= sum_ij |a_i| |b_j| reach[max(i, j)].
  // Each leg's depth within its zone z is at most the point's + z |n.v| + z^2 M / 2 (Taylor, v = dx/ds
  // at the corner, M the leg's curvature bound).
  const PlanWalls& W = p_.walls;
  const Leg& C = plan_.legs[size_t(l)];
  const Leg& N = plan_.legs[size_t(l + 1)];
  Mat6 J;
  const Pose F = kin::jacobian_flange(p_.kin, C.q1, J);
  const Pose X = F * p_.flange_T_tcp;
  const Vec6 twC = J * (C.q1 - C.q0), twN = J * (N.q1 - N.q0);
  auto leg_rate = [&](const Leg& L, const Vec6& tw, int p, Vec3& v, double& M) {
    if (L.move == MoveType::linear) {
      // TCP on the line, the frame turning at w: v = dp + w x (R r').
      const Vec3 r = X.R * wall_.tcp_off[size_t(p)];
      v = L.dp + L.w.cross(r);
      M = L.w.squaredNorm() * wall_.tcp_off[size_t(p)].norm();
    } else {
      v = tw.head<3>() + tw.tail<3>().cross(F.R * W.flange_m[size_t(p)]);
      M = joint_curvature(p, L.q1 - L.q0);
    }
  };
  for (int p = 0; p < W.watched; ++p) {
    const Vec3 x = F.p + F.R * W.flange_m[size_t(p)];
    double cross = 0.0;
    for (int i = 0; i < 6; ++i)
      for (int j = 0; j < 6; ++j) cross += C.dev_tail[i] * N.dev_head[j] * wall_.reach[size_t(p)][size_t(std::max(i, j))];
    Vec3 vC, vN;
    double MC = 0.0, MN = 0.0;
    leg_rate(C, twC, p, vC, MC);
    leg_rate(N, twN, p, vN, MN);
    const double zC = C.zone_out, zN = N.zone_in;
    for (int w = 0; w < W.count; ++w) {
      const Vec3& n = W.normal[size_t(w)];
      const double f1 = (W.point_m[size_t(w)] - x).dot(n);
      // The depth (p_w - x).n grows at -n.v along a leg: before the corner it was at most the
      // point's + zC max(0, n.vC) + ..., after it at most + zN max(0, -n.vN) + ...
      const double dC = zC * std::max(0.0, n.dot(vC)) + 0.5 * zC * zC * MC;
      const double dN = zN * std::max(0.0, -n.dot(vN)) + 0.5 * zN * zN * MN;
      if (!(f1 + dC + dN + cross <= W.max_depth_m)) return false;
    }
  }
  return true;
}

// ---------------------------------------------------------------------------
// Playing
// ---------------------------------------------------------------------------

void Trajectory::leg_eval(const Leg& L, double t, double& s, double& v) const {
  if (L.prof.nst == 0 || t >= L.prof.T) {
    s = 1.0;
    v = 0.0;
    return;
  }
  if (t <= 0.0) {
    s = 0.0;
    v = 0.0;
    return;
  }
  int k = 0;
  while (k + 1 < L.prof.nst && t >= L.prof.ts[size_t(k + 1)]) ++k;
  double ds, a, j;
  L.prof.st[size_t(k)].eval(t - L.prof.ts[size_t(k)], ds, v, a, j);
  s = clampd(L.prof.ss[size_t(k)] + ds, 0.0, 1.0);
  v = std::max(0.0, v);
}

bool Trajectory::leg_state(Leg& L, double t, Joints& q, Joints& dq, bool update_seed) {
  if (L.zero || t >= L.prof.T) {
    q = L.q1;
    dq.setZero();
    return true;
  }
  double s, v;
  leg_eval(L, t, s, v);
  Joints g;
  if (!path_at(L, s, q, g, update_seed)) return false;
  dq = g * v;
  return true;
}

void Trajectory::update_scale(double dt) {
  const double target = run_.stop_req ? 0.0 : run_.override;
  const double e = target - run_.k;
  if (std::fabs(e) < 1e-12 && std::fabs(run_.kdot) < 1e-12) {
    run_.k = target;
    run_.kdot = 0.0;
    return;
  }
  // Second-order ramp: |dk/dt| <= kdot_max, |d2k/dt2| <= kddot_max, braking in time.
  const double want = (e > 0.0 ? 1.0 : -1.0) * std::min(lim_.kdot_max, std::sqrt(2.0 * lim_.kddot_max * std::fabs(e)));
  run_.kdot += clampd(want - run_.kdot, -lim_.kddot_max * dt, lim_.kddot_max * dt);
  run_.k += run_.kdot * dt;
  if ((e > 0.0 && run_.k >= target) || (e < 0.0 && run_.k <= target)) {
    run_.k = target;
    run_.kdot = 0.0;
  }
  run_.k = clampd(run_.k, 0.0, 1.0);
}

bool Trajectory::check_output(const Joints& q, const Joints& dq, double dt) {
  if (!all_finite(q) || !all_finite(dq)) return false;
  if (!within_limits(q, p_.kin.q_min_rad, p_.kin.q_max_rad)) return false;
  for (int i = 0; i < 6; ++i) {
    if (std::fabs(dq[i]) > p_.max_speed_radps[i] * (1.0 + 1e-9)) return false;
    if (run_.have_out && std::fabs(dq[i] - run_.dq_out[i]) > 1.05 * p_.max_accel_radps2[i] * dt + 1e-9) return false;
  }
  if (p_.point_speed != nullptr) {
    const double v = p_.point_speed(p_.point_speed_ctx, q, dq);
    if (!(v <= p_.max_point_speed_mps + 1e-6)) return false;
  }
  return true;
}

TrajSample Trajectory::hold_sample() const {
  TrajSample o;
  o.q = run_.q_out;
  o.dq = run_.fault ? run_.dq_out : Joints::Zero();
  o.last_point = run_.last_point;
  o.at_point = run_.at_point;
  o.done = run_.mode == Mode::done || run_.mode == Mode::idle;
  o.fault = run_.fault;
  o.error = run_.err;
  o.error_point = run_.err_point;
  o.speed_scale = run_.k;
  o.paused = run_.stop_req && run_.k <= 0.0;
  if (active() && run_.cur < plan_.n_legs) o.target = plan_.legs[size_t(run_.cur)].point;
  return o;
}

// The phases of one step (Trajectory::step).

bool Trajectory::start_playing(TrajSample& o) {
  if (plan_.end_legs == 0) {  // the first leg cannot be played (or a leg failed the wall check): no motion
    run_.mode = Mode::done;
    o = hold_sample();
    o.refused = true;
    return false;
  }
  if (run_.mode == Mode::waiting) {
    if (plan_.legs[0].state != LegState::finalized) {
      o = hold_sample();
      o.planning = true;
      return false;
    }
    run_.mode = Mode::running;
  }
  return true;
}

bool Trajectory::leave_point(double dt, TrajSample& o) {
  Leg& L = plan_.legs[size_t(run_.cur)];
  if (run_.dwell_left > 0.0) {
    run_.dwell_left -= dt;
    o = hold_sample();
    o.dwell = true;
    return false;
  }
  if (run_.cur + 1 >= plan_.end_legs) {
    run_.mode = Mode::done;
    o = hold_sample();
    return false;
  }
  if (plan_.legs[size_t(run_.cur + 1)].state != LegState::finalized) {
    o = hold_sample();
    o.planning = true;
    return false;
  }
  run_.holding = false;
  run_.at_point = false;
  run_.tau = L.prof.t0 + L.prof.T;
  ++run_.cur;
  return true;
}

bool Trajectory::fail_output(int point) {
  run_.fault = true;
  run_.err = TrajError::output_check;
  run_.err_point = point;
  run_.mode = Mode::done;
  return false;
}

bool Trajectory::stop_at_fine_end(const Leg& C, double dt) {
  // Fine end: stop exactly there (clamped: the velocity is zero there).
  run_.tau = C.prof.t0 + C.prof.T;
  run_.holding = true;
  run_.dwell_left = C.dwell_s;
  run_.last_point = C.point;
  run_.at_point = true;
  run_.passed_leg = run_.cur;
  const Joints q = C.q1, dq = Joints::Zero();
  if (!check_output(q, dq, dt)) return fail_output(C.point);
  run_.q_out = q;
  run_.dq_out = dq;
  if (run_.cur + 1 >= plan_.end_legs && run_.dwell_left <= 0.0) run_.mode = Mode::done;
  return true;
}

bool Trajectory::pass_blend(double tau) {
  const Leg& C = plan_.legs[size_t(run_.cur)];
  Leg& N = plan_.legs[size_t(run_.cur + 1)];
  // The next leg's own profile must exist once it starts; if the planner is behind, that leg
  // ends fine (always feasible, see finalize()).
  if (tau >= N.prof.t0 && N.state != LegState::finalized) {
    finalize(run_.cur + 1, true);
    if (an_.next_final == run_.cur + 1) ++an_.next_final;
  }
  bool passed = false;
  if (run_.passed_leg < run_.cur && tau >= C.prof.t0 + C.prof.T - 0.5 * C.prof.tau_out) {
    run_.last_point = C.point;
    run_.passed_leg = run_.cur;
    passed = true;
  }
  if (tau >= C.prof.t0 + C.prof.T) ++run_.cur;
  return passed;
}

TrajSample Trajectory::superpose(double tau, double dt, bool passed) {
  // The active legs: the current one and, inside a blend, the next.
  Leg& C = plan_.legs[size_t(run_.cur)];
  Joints q, dq;
  bool ok = leg_state(C, tau - C.prof.t0, q, dq, true);
  if (ok && C.prof.tau_out > 0.0 && run_.cur + 1 < plan_.end_legs) {
    Leg& N = plan_.legs[size_t(run_.cur + 1)];
    if (tau > N.prof.t0) {
      Joints qn, dqn;
      ok = leg_state(N, tau - N.prof.t0, qn, dqn, true);
      q += qn - N.q0;
      dq += dqn;
    }
  }
  dq *= run_.k;
  if (!ok || !check_output(q, dq, dt)) {
    fail_output(C.point);
    return hold_sample();
  }
  run_.q_out = q;
  run_.dq_out = dq;
  run_.have_out = true;
  TrajSample o;
  o.q = q;
  o.dq = dq;
  o.target = C.point;
  o.last_point = run_.last_point;
  o.at_point = passed;
  o.error = run_.err;
  o.error_point = run_.err_point;
  o.speed_scale = run_.k;
  o.paused = run_.stop_req && run_.k <= 0.0;
  return o;
}

TrajSample Trajectory::step(double dt) {
  if (run_.mode == Mode::idle || run_.mode == Mode::done || !(dt > 0.0) || !std::isfinite(dt)) return hold_sample();
  plan_some(p_.plan_units_per_step);
  TrajSample o;
  if (!start_playing(o)) return o;
  const double k_old = run_.k;
  update_scale(dt);
  if (run_.holding && !leave_point(dt, o)) return o;
  const double tau = run_.tau + 0.5 * (k_old + run_.k) * dt;
  const Leg& C = plan_.legs[size_t(run_.cur)];
  bool passed = false;
  if (C.prof.tau_out <= 0.0) {
    if (tau >= C.prof.t0 + C.prof.T) {
      stop_at_fine_end(C, dt);
      return hold_sample();
    }
  } else {
    passed = pass_blend(tau);
  }
  run_.tau = tau;
  return superpose(tau, dt, passed);
}

// ---------------------------------------------------------------------------
// Non-RT helpers
// ---------------------------------------------------------------------------

bool Trajectory::validate(const Joints& q_start, TrajError* err, int* bad_point) {
  const int lp = run_.last_point;
  const bool ap = run_.at_point;
  auto done = [&](bool ok) {
    run_.mode = Mode::idle;
    run_.last_point = lp;
    run_.at_point = ap;
    return ok;
  };
  TrajError e = TrajError::none;
  if (bad_point) *bad_point = -1;
  if (!begin(q_start, 0, plan_.count - 1, &e)) {
    if (err) *err = e;
    return done(false);
  }
  for (int guard = 0; guard < 1000000 && an_.next_final < plan_.end_legs; ++guard) plan_some(1 << 20);
  if (err) *err = run_.err;
  if (bad_point) *bad_point = run_.err_point;
  return done(run_.err == TrajError::none);
}

double Trajectory::planned_duration_s() const {
  if (plan_.end_legs <= 0 || an_.next_final < plan_.end_legs) return -1.0;
  const Leg& L = plan_.legs[size_t(plan_.end_legs - 1)];
  return L.prof.t0 + L.prof.T;
}

}  // namespace wtp
