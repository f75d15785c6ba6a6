// Differential inverse kinematics step for the 500 Hz loop (see include/wtp/kin.hpp):
// damped least squares with variable damping, closed-form re-anchoring, joint limits.
#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <cmath>

#include "kin_internal.hpp"
#include "wtp/kin.hpp"

namespace wtp {
namespace kin {

namespace {

// Largest speed from which a joint stops within dist (rad) decelerating at a (rad/s^2) in steps of
// dt: v dt / 2 + v^2 / (2 a) <= dist, and the step itself v dt <= dist. Continuous limit sqrt(2 a d).
double brake_speed(double dist, double a, double dt) {
  if (!(dist > 0.0)) return 0.0;
  const double h = 0.5 * a * dt;
  const double v = -h + std::sqrt(h * h + 2.0 * a * dist);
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
}

void ik_step(const IkParams& p, const IkInputs& in, IkState& st, IkOutputs& out) {
  out = IkOutputs{};
  const KinParams& kp = p.kin;
  const double dt = in.dt_s;

  // 1. Inputs finite, else hold the previous reference.
  const bool q_ok = all_finite(in.q_prev_rad);
  const Joints q_hold = q_ok ? in.q_prev_rad : (st.valid ? st.q_last_rad : Joints::Zero());
  if (!q_ok || !all_finite(in.dq_prev_radps) || !all_finite(in.twist) ||
      (in.has_target && !pose_finite(in.target)) || !(std::isfinite(dt) && dt > 0.0)) {
    hold(q_hold, IkStatus::non_finite, st, out);
    return;
  }
  const Joints& q = in.q_prev_rad;

  // 2. A reference already outside the limits has no admissible motion.
  for (int i = 0; i < kJoints; ++i) {
    if (q[i] < kp.q_min_rad[i] - 1e-9 || q[i] > kp.q_max_rad[i] + 1e-9) {
      hold(q, IkStatus::joint_limit, st, out);
      return;
    }
  }

  // 3. Current flange pose, Jacobian, singular values.
  const detail::DhTrig trig = detail::make_trig(kp);
  Mat6 J;
  const Pose Tc = detail::jacobian(kp, trig, q, Pose::identity(), J);
  Pose Tt = in.target;
  if (!in.has_target) {
    Tt.p = Tc.p + in.twist.head<3>() * dt;
    const Vec3 w_dt = in.twist.tail<3>() * dt;
    const double ang = w_dt.norm();
    Tt.R = ang > 0.0 ? Mat3(Eigen::AngleAxisd(ang, w_dt / ang).toRotationMatrix() * Tc.R) : Tc.R;
  }
  const Vec6 v = pose_error(Tc, Tt) / dt;  // twist that reaches the target in one step

  // Singular values from the symmetric eigenproblem J^T J = V diag(sigma^2) V^T (3x faster than a
  // 6x6 Jacobi SVD; the squared values lose nothing that matters at the damping threshold).
  const Mat6 JtJ = J.transpose() * J;
  const Eigen::SelfAdjointEigenSolver<Mat6> es(JtJ);
  const Vec6 ev = es.eigenvalues().cwiseMax(0.0);  // sigma_i^2, ascending
  const Mat6& V = es.eigenvectors();
  const double sig_min = std::sqrt(ev[0]);
  out.sigma_min = sig_min;
  out.manipulability = std::sqrt(ev.prod());  // = |det J|
  double lambda2 = 0.0;
  if (sig_min < p.sigma_damp) {
    const double r = sig_min / p.sigma_damp;
    lambda2 = p.lambda_max * p.lambda_max * (1.0 - r * r);
  }
  out.lambda = std::sqrt(lambda2);
  // Damped pseudo-inverse: J^+ x = V diag(1 / (sigma^2 + lambda^2)) V^T J^T x
  //                             (= V diag(sigma / (sigma^2 + lambda^2)) U^T x).
  auto dls = [&](const Vec6& x) -> Joints {
    Vec6 y = V.transpose() * (J.transpose() * x);
    for (int i = 0; i < kJoints; ++i) {
      const double den = ev[i] + lambda2;
      y[i] = den > 1e-300 ? y[i] / den : 0.0;
    }
    return V * y;
  };

  // 4. Damped least squares step (variable damping as sigma_min falls).
  const Joints dq_dls = dls(v);
  const Joints q_dls = q + dq_dls * dt;

  // 5. Re-anchor on the closed-form branch nearest the DLS result when well conditioned.
  Joints q_cf;
  uint8_t branch = st.branch;
  const IkResult r = ik_nearest(kp, Tt, q_dls, p.weight, q_cf, &branch);
  Joints q_des = q_dls;
  out.mode = IkMode::dls;
  if (r == IkResult::ok && sig_min >= p.sigma_anchor && (q_cf - q_dls).cwiseAbs().maxCoeff() <= p.anchor_tol_rad) {
    q_des = q_cf;
    out.mode = IkMode::closed_form;
    st.branch = branch;
  }
  // Feed-forward: the target's own joint velocity (damped like the step). What is left of the step
  // beyond it is a lag to catch up; the catch-up speed is bounded per joint by the braking bound
  // sqrt(2 a |lag|) (one factor for all joints) so a jump of the target is approached without overshoot.
  // (With a twist command the target is defined one step ahead: the whole step is feed-forward.)
  const Joints dq_ff = in.has_target ? dls(in.twist) : Joints((q_des - q) / dt);
  const Joints lag = (q_des - q) - dq_ff * dt;
  double c_lag = 1.0;
  for (int i = 0; i < kJoints; ++i) {
    const double need = std::fabs(lag[i]) / dt;
    if (!(need > 0.0)) continue;
    const double b = brake_speed(std::fabs(lag[i]), p.brake_fraction * kp.ddq_max_radps2[i], dt);
    if (need > b) c_lag = std::fmin(c_lag, b / need);
  }
  Joints dq = dq_ff + lag * (c_lag / dt);
  bool limited = (r == IkResult::out_of_limits) || c_lag < 1.0;

  // 6. Speed: one factor for the whole vector, so the joint-space direction is kept.
  double s = scale_to_speed(kp.dq_max_radps, dq);

  // 7. Position limits: admissible speed interval [lo_p, hi_p] from the braking bound.
  Joints lo_p, hi_p;
  for (int i = 0; i < kJoints; ++i) {
    double lo = kp.q_min_rad[i] + p.limit_margin_rad;
    double hi = kp.q_max_rad[i] - p.limit_margin_rad;
    if (lo > hi) lo = hi = 0.5 * (kp.q_min_rad[i] + kp.q_max_rad[i]);
    const double a_b = p.brake_fraction * kp.ddq_max_radps2[i];
    hi_p[i] = brake_speed(hi - q[i], a_b, dt);
    lo_p[i] = -brake_speed(q[i] - lo, a_b, dt);
  }
  // 8. Blocked joints are fixed at their bound and the others re-solved for the same twist.
  uint8_t fixed = 0;
  Joints dq_fix = Joints::Zero();
  const Vec6 v_step = J * dq;  // the flange twist the (speed-scaled) step makes
  for (int iter = 0; iter < kJoints; ++iter) {
    bool newly = false;
    for (int i = 0; i < kJoints; ++i) {
      if (fixed & (1u << i)) continue;
      if (dq[i] > hi_p[i]) {
        dq_fix[i] = hi_p[i];
      } else if (dq[i] < lo_p[i]) {
        dq_fix[i] = lo_p[i];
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
  out.blocked_mask = fixed;
  if (fixed) {
    limited = true;
    out.mode = IkMode::dls;  // the output comes from the reduced damped solve
  }

  // The re-solved free joints may be over speed again: scale once more (the fixed ones shrink with
  // them and stay within their interval, which contains 0).
  if (fixed) s *= scale_to_speed(kp.dq_max_radps, dq);

  // 9. Acceleration: the largest factor in [0, 1] keeping every joint within dq_prev +- a dt;
  //    when none exists (a joint must brake harder than the path allows), clamp per joint.
  double s_lo = 0.0, s_hi = 1.0;
  Joints lo_a, hi_a;
  for (int i = 0; i < kJoints; ++i) {
    const double da = kp.ddq_max_radps2[i] * dt;
    lo_a[i] = in.dq_prev_radps[i] - da;
    hi_a[i] = in.dq_prev_radps[i] + da;
    if (std::fabs(dq[i]) < 1e-300) {
      if (lo_a[i] > 0.0 || hi_a[i] < 0.0) s_hi = -1.0;  // zero speed not reachable this step
      continue;
    }
    double a = lo_a[i] / dq[i], b = hi_a[i] / dq[i];
    if (a > b) std::swap(a, b);
    s_lo = std::fmax(s_lo, a);
    s_hi = std::fmin(s_hi, b);
  }
  double s_acc = 1.0;
  if (s_lo <= s_hi) {
    s_acc = s_hi;
    dq *= s_acc;
  } else {
    for (int i = 0; i < kJoints; ++i) dq[i] = clampd(dq[i], lo_a[i], hi_a[i]);
    limited = true;
  }
  if (s < 1.0 || s_acc < 1.0) limited = true;
  out.speed_scale = s * s_acc;

  // 10. Hard bounds, position first: never past a limit, never over the max speed.
  for (int i = 0; i < kJoints; ++i) {
    const double b = clampd(clampd(dq[i], lo_p[i], hi_p[i]), -kp.dq_max_radps[i], kp.dq_max_radps[i]);
    if (b != dq[i]) limited = true;
    dq[i] = b;
  }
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
