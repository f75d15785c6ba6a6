// Differential inverse kinematics step for the 500 Hz loop (see include/wtp/kin/kin.hpp):
// damped least squares with variable damping, closed-form re-anchoring, joint limits
// (position envelope, speed and acceleration bounds held on every joint at once).
#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <cmath>
#include <utility>

#include "kin_internal.hpp"
#include "wtp/kin/kin.hpp"

namespace wtp {
namespace kin {

namespace {

// Largest speed from which a joint stops within dist (rad) decelerating at a (rad/s^2) in steps of
// dt: v dt / 2 + v^2 / (2 a) <= dist, and the step itself v dt <= dist. Continuous limit sqrt(2 a d).
double brake_speed(double dist, double a, double dt) {
  if (!(dist > 0.0)) return 0.0;
  const double h = 0.5 * a * dt;
  // -h + sqrt(h^2 + 2 a d) written without the cancellation: for a tiny d (a lag of rounding size)
  // the difference form gives 0, which would stop the catch-up of every joint.
  const double v = 2.0 * a * dist / (h + std::sqrt(h * h + 2.0 * a * dist));
  const double v_step = dist / dt;
  return v < v_step ? v : v_step;
}

// Scales dq by one factor so that |dq_i| <= dq_max_i; returns the factor (<= 1).
double scale_to_speed(const Joints& dq_max, Joints& dq) {
  double s = 1.0;
  for (int i = 0; i < kJoints; ++i) {
    const double a = std::fabs(dq[i]);
    if (a > dq_max[i]) s = std::fmin(s, dq_max[i] / a);
  }
  dq *= s;
  return s;
}

// Largest s in [0, 1] with lo_i <= s x_i <= hi_i for every joint i in mask; false when none.
bool max_scale(const Joints& x, const Joints& lo, const Joints& hi, uint8_t mask, double& s_out) {
  double s_lo = 0.0, s_hi = 1.0;
  for (int i = 0; i < kJoints; ++i) {
    if (!(mask & (1u << i))) continue;
    if (std::fabs(x[i]) < 1e-300) {
      if (lo[i] > 0.0 || hi[i] < 0.0) return false;  // this joint cannot be at 0
      continue;
    }
    double a = lo[i] / x[i], b = hi[i] / x[i];
    if (a > b) std::swap(a, b);
    s_lo = std::fmax(s_lo, a);
    s_hi = std::fmin(s_hi, b);
  }
  if (!(s_lo <= s_hi)) return false;
  s_out = s_hi;
  return true;
}

}  // namespace

void joint_bounds(const IkParams& p, const Joints& q_rad, const Joints& dq_prev_radps, double dt_s,
                  Joints& lo_p, Joints& hi_p, Joints& lo, Joints& hi) {
  const KinParams& kp = p.kin;
  // Above 8/9 of ddq_max the last braking steps (v <= d / dt) can need more than ddq_max.
  const double bf = clampd(p.brake_fraction, 1e-3, 8.0 / 9.0);
  for (int i = 0; i < kJoints; ++i) {
    double qlo = kp.q_min_rad[i] + p.limit_margin_rad;
    double qhi = kp.q_max_rad[i] - p.limit_margin_rad;
    if (qlo > qhi) qlo = qhi = 0.5 * (kp.q_min_rad[i] + kp.q_max_rad[i]);
    const double a_b = bf * kp.ddq_max_radps2[i];
    hi_p[i] = brake_speed(qhi - q_rad[i], a_b, dt_s);
    lo_p[i] = -brake_speed(q_rad[i] - qlo, a_b, dt_s);
    // Position and speed intervals both contain 0: their intersection is never empty.
    const double l = std::fmax(lo_p[i], -kp.dq_max_radps[i]);
    const double h = std::fmin(hi_p[i], kp.dq_max_radps[i]);
    const double da = kp.ddq_max_radps2[i] * dt_s;
    const double la = dq_prev_radps[i] - da, ha = dq_prev_radps[i] + da;
    if (ha < l) {
      lo[i] = hi[i] = l;  // dq_prev far below what position / speed admit: their nearest value
    } else if (la > h) {
      lo[i] = hi[i] = h;  // dq_prev beyond (not one of ik_step's own references): position first
    } else {
      lo[i] = std::fmax(l, la);
      hi[i] = std::fmin(h, ha);
    }
  }
}

BoundStage bound_into(const Joints& dq_prev_radps, const Joints& lo, const Joints& hi, uint8_t path_mask,
                      Joints& dq, double* kept) {
  if (kept) *kept = 1.0;
  bool inside = true;
  for (int i = 0; i < kJoints; ++i) inside = inside && dq[i] >= lo[i] && dq[i] <= hi[i];
  if (inside) return BoundStage::inside;
  const Joints dq_want = dq;
  // (a) The joints of path_mask scaled by one factor (the others already inside keep their value).
  double s = 1.0;
  bool rest_inside = true;
  for (int i = 0; i < kJoints; ++i)
    if (!(path_mask & (1u << i))) rest_inside = rest_inside && dq[i] >= lo[i] && dq[i] <= hi[i];
  BoundStage stage = BoundStage::per_joint;
  if (rest_inside && max_scale(dq_want, lo, hi, path_mask, s)) {
    for (int i = 0; i < kJoints; ++i)
      if (path_mask & (1u << i)) dq[i] = s * dq_want[i];
    stage = BoundStage::path_scaled;
  } else {
    // (b) The velocity change scaled by one factor: every joint moves from dq_prev towards the wanted
    //     value in the same proportion (a stop decelerates along the current direction).
    const Joints delta = dq_want - dq_prev_radps;
    const Joints lo_d = lo - dq_prev_radps, hi_d = hi - dq_prev_radps;
    double t = 0.0;
    if (max_scale(delta, lo_d, hi_d, 0x3f, t)) {
      dq = dq_prev_radps + t * delta;
      stage = BoundStage::change_scaled;
    }
  }
  // (c) Each joint into its interval (the result of (a) and (b) too: it absorbs rounding).
  for (int i = 0; i < kJoints; ++i) dq[i] = clampd(dq[i], lo[i], hi[i]);
  if (kept) {
    if (stage == BoundStage::path_scaled) {
      *kept = s;
    } else {
      const double n2 = dq_want.squaredNorm();
      *kept = n2 > 1e-300 ? clampd(dq.dot(dq_want) / n2, 0.0, 1.0) : 1.0;
    }
  }
  return stage;
}

namespace {

void hold(const Joints& q, IkStatus s, IkState& st, IkOutputs& out) {
  out.q_ref_rad = q;
  out.dq_ref_radps.setZero();
  out.status = s;
  out.mode = IkMode::dls;
  out.speed_scale = 0.0;
  st.q_last_rad = q;
  st.valid = true;
}

bool pose_finite(const Pose& T) { return all_finite(T.p) && all_finite(T.R); }

}  // namespace

void ik_reset(IkState& st, const Joints& q_rad) {
  st.q_last_rad = q_rad;
  st.valid = all_finite(q_rad);
  if (!st.valid) st.q_last_rad.setZero();
  st.branch = 0;
  st.lin.valid = false;
}

void linearise(const KinParams& kp, const Joints& q_rad, IkLinearisation& lin) {
  lin.valid = false;
  if (!all_finite(q_rad)) return;
  lin.flange = detail::jacobian(kp, detail::make_trig(kp), q_rad, Pose::identity(), lin.J, &lin.shoulder, &lin.wrist);
  const Eigen::SelfAdjointEigenSolver<Mat6> es(lin.J.transpose() * lin.J);
  if (es.info() != Eigen::Success) return;
  lin.V = es.eigenvectors();
  lin.sigma2 = es.eigenvalues().cwiseMax(0.0);
  lin.q_rad = q_rad;
  lin.valid = true;
}

namespace {

// The damped pseudo-inverse of the flange Jacobian at the present reference.
// Singular values from the symmetric eigenproblem J^T J = V diag(sigma^2) V^T
// (3x faster than a 6x6 Jacobi SVD; the squared values lose nothing that
// matters at the damping threshold); the damping lambda grows as sigma_min
// falls below sigma_damp.
struct DampedInverse {
  const Mat6& J;
  Eigen::SelfAdjointEigenSolver<Mat6> es;
  Vec6 ev;            // sigma_i^2, ascending
  double lambda2 = 0.0;

  DampedInverse(const IkParams& p, const Mat6& J_flange, IkOutputs& out) : J(J_flange), es(J_flange.transpose() * J_flange) {
    ev = es.eigenvalues().cwiseMax(0.0);
    const double sig_min = std::sqrt(ev[0]);
    out.sigma_min = sig_min;
    out.manipulability = std::sqrt(ev.prod());  // = |det J|
    if (sig_min < p.sigma_damp) {
      const double r = sig_min / p.sigma_damp;
      lambda2 = p.lambda_max * p.lambda_max * (1.0 - r * r);
    }
    out.lambda = std::sqrt(lambda2);
  }
  // J^+ x = V diag(1 / (sigma^2 + lambda^2)) V^T J^T x (= V diag(sigma / (sigma^2 + lambda^2)) U^T x).
  Joints operator()(const Vec6& x) const {
    const Mat6& V = es.eigenvectors();
    Vec6 y = V.transpose() * (J.transpose() * x);
    for (int i = 0; i < kJoints; ++i) {
      const double den = ev[i] + lambda2;
      y[i] = den > 1e-300 ? y[i] / den : 0.0;
    }
    return V * y;
  }
};

// Phase 1-2: the inputs finite and the reference inside the limits; false
// after a hold (non_finite, or joint_limit: a reference already outside has
// no admissible motion).
bool admissible(const IkParams& p, const IkInputs& in, IkState& st, IkOutputs& out) {
  const bool q_ok = all_finite(in.q_prev_rad);
  const Joints q_hold = q_ok ? in.q_prev_rad : (st.valid ? st.q_last_rad : Joints::Zero());
  if (!q_ok || !all_finite(in.dq_prev_radps) || !all_finite(in.twist) ||
      (in.has_target && !pose_finite(in.target)) || !(std::isfinite(in.dt_s) && in.dt_s > 0.0)) {
    hold(q_hold, IkStatus::non_finite, st, out);
    return false;
  }
  const Joints& q = in.q_prev_rad;
  for (int i = 0; i < kJoints; ++i) {
    if (q[i] < p.kin.q_min_rad[i] - 1e-9 || q[i] > p.kin.q_max_rad[i] + 1e-9) {
      hold(q, IkStatus::joint_limit, st, out);
      return false;
    }
  }
  return true;
}

// Phase 3: the target pose (the given one, its rotation projected back onto
// SO(3), or the twist integrated over one step from the present pose Tc);
// false when the given rotation is no rotation at all.
bool target_pose(const IkInputs& in, const Pose& Tc, Pose& Tt) {
  Tt = in.target;
  if (in.has_target) {
    // The closed form checks its residual to 1e-9: project a slightly drifted target rotation back
    // onto SO(3); a matrix that is no rotation at all is an invalid input.
    if ((Tt.R.transpose() * Tt.R - Mat3::Identity()).cwiseAbs().maxCoeff() > 1e-6 || Tt.R.determinant() < 0.0)
      return false;
    Tt.R = Quat(Tt.R).normalized().toRotationMatrix();
  } else {
    Tt.p = Tc.p + in.twist.head<3>() * in.dt_s;
    const Vec3 w_dt = in.twist.tail<3>() * in.dt_s;
    const double ang = w_dt.norm();
    Tt.R = ang > 0.0 ? Mat3(Eigen::AngleAxisd(ang, w_dt / ang).toRotationMatrix() * Tc.R) : Tc.R;
  }
  return true;
}

// Phases 4-5: the damped least squares step, re-anchored on the closed-form
// branch nearest its result when well conditioned; then the feed-forward
// (the target's own joint velocity, damped like the step) and the lag left
// beyond it, caught up at most at the braking speed sqrt(2 a |lag|) (one
// factor for all joints), so a jump of the target is approached without
// overshoot. With a twist command the target is one step ahead: the whole
// step is feed-forward. Sets *closed_form_r and *limited.
Joints wanted_velocity(const IkParams& p, const IkInputs& in, const Pose& Tt, const Vec6& v, const DampedInverse& dls,
                       IkState& st, IkOutputs& out, IkResult& r, bool& limited) {
  const Joints& q = in.q_prev_rad;
  const double dt = in.dt_s;
  const Joints dq_dls = dls(v);
  const Joints q_dls = q + dq_dls * dt;
  Joints q_cf;
  uint8_t branch = st.branch;
  r = ik_nearest(p.kin, Tt, q_dls, p.weight, q_cf, &branch);
  Joints q_des = q_dls;
  out.mode = IkMode::dls;
  if (r == IkResult::ok && out.sigma_min >= p.sigma_anchor && (q_cf - q_dls).cwiseAbs().maxCoeff() <= p.anchor_tol_rad) {
    q_des = q_cf;
    out.mode = IkMode::closed_form;
    st.branch = branch;
  }
  const Joints dq_ff = in.has_target ? dls(in.twist) : Joints((q_des - q) / dt);
  const Joints lag = (q_des - q) - dq_ff * dt;
  double c_lag = 1.0;
  for (int i = 0; i < kJoints; ++i) {
    const double need = std::fabs(lag[i]) / dt;
    if (!(need > 0.0)) continue;
    const double b = brake_speed(std::fabs(lag[i]), p.brake_fraction * p.kin.ddq_max_radps2[i], dt);
    if (need > b) c_lag = std::fmin(c_lag, b / need);
  }
  limited = (r == IkResult::out_of_limits) || c_lag < 1.0;
  return dq_ff + lag * (c_lag / dt);
}

// Phase 8: a joint whose step would cross its position envelope is blocked:
// it brakes alone, on its own envelope (taken into [lo, hi]), its direction
// leaves the solve and the free joints are re-solved for the same flange
// twist, so they keep moving at their own pace. Returns the blocked mask.
uint8_t block_at_envelope(const IkParams& p, const Mat6& J, double lambda2, const Joints& lo_p, const Joints& hi_p,
                          const Joints& lo, const Joints& hi, Joints& dq) {
  uint8_t fixed = 0;
  Joints dq_fix = Joints::Zero();
  const Vec6 v_step = J * dq;  // the flange twist the (speed-scaled) step makes
  for (int iter = 0; iter < kJoints; ++iter) {
    bool newly = false;
    for (int i = 0; i < kJoints; ++i) {
      if (fixed & (1u << i)) continue;
      if (dq[i] > hi_p[i]) {
        dq_fix[i] = clampd(hi_p[i], lo[i], hi[i]);
      } else if (dq[i] < lo_p[i]) {
        dq_fix[i] = clampd(lo_p[i], lo[i], hi[i]);
      } else {
        continue;
      }
      fixed = static_cast<uint8_t>(fixed | (1u << i));
      newly = true;
    }
    if (!newly) break;
    Mat6 Jf = J;
    Vec6 vf = v_step;
    for (int i = 0; i < kJoints; ++i) {
      if (!(fixed & (1u << i))) continue;
      vf -= J.col(i) * dq_fix[i];
      Jf.col(i).setZero();
    }
    const double l2 = lambda2 > p.lambda_fixed * p.lambda_fixed ? lambda2 : p.lambda_fixed * p.lambda_fixed;
    Mat6 A = Jf * Jf.transpose();
    A.diagonal().array() += l2;
    const Eigen::LLT<Mat6> llt(A);
    dq = Jf.transpose() * llt.solve(vf);
    for (int i = 0; i < kJoints; ++i)
      if (fixed & (1u << i)) dq[i] = dq_fix[i];
  }
  return fixed;
}

}  // namespace

void ik_step(const IkParams& p, const IkInputs& in, IkState& st, IkOutputs& out) {
  out = IkOutputs{};
  const KinParams& kp = p.kin;
  const double dt = in.dt_s;
  if (!admissible(p, in, st, out)) return;
  const Joints& q = in.q_prev_rad;

  // 3. Current flange pose, Jacobian, the target and the twist that reaches it in one step.
  const detail::DhTrig trig = detail::make_trig(kp);
  IkLinearisation& lin = st.lin;
  lin.valid = false;
  Mat6& J = lin.J;  // kept for the edges of guiding, with the frames' origins they use
  const bool keep = in.keep_linearisation;
  const Pose Tc = detail::jacobian(kp, trig, q, Pose::identity(), J, keep ? &lin.shoulder : nullptr,
                                   keep ? &lin.wrist : nullptr);
  Pose Tt;
  if (!target_pose(in, Tc, Tt)) {
    hold(q, IkStatus::non_finite, st, out);
    return;
  }
  const Vec6 v = pose_error(Tc, Tt) / dt;
  const DampedInverse dls(p, J, out);
  if (in.keep_linearisation) {
    lin.valid = true;
    lin.q_rad = q;
    lin.flange = Tc;
    lin.V = dls.es.eigenvectors();
    lin.sigma2 = dls.ev;
  }

  // 4-5. Damped least squares, closed-form re-anchoring, feed-forward and lag.
  IkResult r = IkResult::ok;
  bool limited = false;
  Joints dq = wanted_velocity(p, in, Tt, v, dls, st, out, r, limited);

  // 6. Speed: one factor for the whole vector, so the joint-space direction is kept.
  double s = scale_to_speed(kp.dq_max_radps, dq);

  // 7. Admissible velocity of each joint this step: position envelope [lo_p, hi_p] (braking
  //    bound in front of each limit, planned with the joint's own deceleration), max speed,
  //    acceleration dq_prev +- ddq_max dt; [lo, hi] is their intersection.
  Joints lo_p, hi_p, lo, hi;
  joint_bounds(p, q, in.dq_prev_radps, dt, lo_p, hi_p, lo, hi);

  // 8. Joints at their envelope blocked, the free ones re-solved.
  const uint8_t fixed = block_at_envelope(p, J, dls.lambda2, lo_p, hi_p, lo, hi, dq);
  out.blocked_mask = fixed;
  if (fixed) {
    limited = true;
    out.mode = IkMode::dls;  // the output comes from the reduced damped solve
  }

  // 9. Into [lo, hi] on every joint at once (speed, acceleration and position together): the free
  //    joints scaled by one factor when that suffices (path kept), else the velocity change scaled
  //    (a stop decelerates along the current direction), else per joint. A lag is left behind.
  double kept = 1.0;
  if (bound_into(in.dq_prev_radps, lo, hi, static_cast<uint8_t>(~fixed & 0x3f), dq, &kept) != BoundStage::inside)
    limited = true;
  s *= kept;
  if (s < 1.0) limited = true;
  out.speed_scale = s;

  // 10. Position: the step ends inside [q_min, q_max] (the envelope keeps it inside the margin;
  //     this only absorbs rounding).
  Joints q_ref = q + dq * dt;
  for (int i = 0; i < kJoints; ++i) q_ref[i] = clampd(q_ref[i], kp.q_min_rad[i], kp.q_max_rad[i]);
  dq = (q_ref - q) / dt;

  if (!all_finite(q_ref) || !all_finite(dq)) {
    hold(q, IkStatus::non_finite, st, out);
    return;
  }
  out.q_ref_rad = q_ref;
  out.dq_ref_radps = dq;
  detail::residual(detail::fk_flange(kp, trig, q_ref), Tt, out.err_p_m, out.err_r_rad);
  out.status = (r == IkResult::unreachable) ? IkStatus::no_solution
                                            : (limited ? IkStatus::limited : IkStatus::ok);
  st.q_last_rad = q_ref;
  st.valid = true;
}

}  // namespace kin
}  // namespace wtp
