// Joint-space guiding (src/guidance/joint.hpp): torques, virtual joints,
// edges, speed limit, joint bounds, then the virtual tool follows the arm.
#include "joint.hpp"

#include <algorithm>
#include <cmath>

namespace wtp {
namespace guidance {
namespace detail {

namespace {

/// Share of a joint's acceleration limit with which a newly locked joint is brought to rest.
constexpr double kLockAccelFraction = 0.5;

constexpr int kPoints = 2 + control::kMaxMonitored;

bool is_free(uint8_t mask, int i) { return (mask & (1u << i)) != 0; }

/// The operator's wrench (the mode's share) and the walls' at P on the free joints: tau = J_P^T w.
Joints joint_torques(const CycleParams& p, const Mode& md, const CycleInputs& in, const Mat6& J, const Pose& P,
                     const Joints& inv_m, const Joints& dq0, double dt) {
  const Vec3 tcp_off = P.R * p.adm.frames.tcp.p;
  const Vec6 tw = J * dq0;
  control::WallStability stab;
  const Eigen::Matrix<double, 3, 6> Jv = J.topRows<3>(), Jw = J.bottomRows<3>();
  stab.inv_mass_w = Jv * inv_m.asDiagonal() * Jv.transpose();
  stab.inv_inertia_w = Jw * inv_m.asDiagonal() * Jw.transpose();
  stab.dt_s = dt;
  const Vec3 v_tcp = tw.head<3>() + Vec3(tw.tail<3>()).cross(tcp_off);
  const control::WallResult wr =
      control::evaluate_walls(p.walls, P.p, P.p + tcp_off, v_tcp, p.adm.wall_stability_guard ? &stab : nullptr);
  Vec6 w;
  w << md.scale * in.force_w_n + wr.force_w_n, md.scale * in.torque_w_nm + wr.torque_w_nm;
  Joints tau = J.transpose() * w;
  for (int i = 0; i < kin::kJoints; ++i)
    if (!is_free(md.free, i)) tau[i] = 0.0;
  return tau;
}

/// M ddq + D dq = tau over dt (exact, tau held) on the free joints; a locked joint still moving
/// (just after a switch) decelerates to rest within a share of its acceleration limit.
Joints joint_dynamics(const Mode& md, const kin::KinParams& kp, double k, const Joints& tau, const Joints& dq0,
                      double dt) {
  Joints dq;
  for (int i = 0; i < kin::kJoints; ++i) {
    if (is_free(md.free, i)) {
      const double M = k * md.joint_inertia[i], D = k * md.joint_damping[i];
      const double e = std::exp(-D * dt / M);
      dq[i] = dq0[i] * e + (tau[i] / D) * (1.0 - e);
    } else {
      const double dv = kLockAccelFraction * kp.ddq_max_radps2[i] * dt;
      dq[i] = std::fabs(dq0[i]) <= dv ? 0.0 : dq0[i] - std::copysign(dv, dq0[i]);
    }
  }
  return dq;
}

/// The mode's speed limit on P and the watched points (offsets from P in P): the free joints scaled.
void limit_speed(const CycleParams& p, const Mode& md, const Mat6& J, const Pose& P, const Vec3* points_P, int n,
                 Joints& dq) {
  const Vec6 tw = J * dq;
  Vec3 off[kPoints];
  for (int i = 0; i < n && i < kPoints; ++i) off[i] = P.R * points_P[i];
  // The same margin below the limit as the virtual tool's governor keeps.
  const double vlim = md.max_speed_mps * (p.adm.max_tcp_speed_mps / p.max_tcp_speed_mps);
  const double sc = control::governor_scale(tw.head<3>(), tw.tail<3>(), off, std::min(n, kPoints), vlim);
  if (sc >= 1.0) return;
  for (int i = 0; i < kin::kJoints; ++i)
    if (is_free(md.free, i)) dq[i] *= sc;
}

/// In joint space a joint edge (a joint's limit, the wrist's J5) measures its depth and spring by
/// what a radian of that joint does at P: |h| = 1 / sqrt(|dP/dq_i|^2 + L^2) (a rotation of 1 rad
/// counts as L metres), so the zone resists a joint as stiffly as the operator pushes it.
void joint_metric(const Mat6& J_P, EdgeSet& es) {
  const double L2 = es.length_m * es.length_m;
  for (int k = 0; k < es.n; ++k) {
    EdgeConstraint& c = es.c[size_t(k)];
    const int e = int(c.edge);
    const int i = c.edge == Edge::wrist ? 4 : e - int(Edge::joint1);
    if (i < 0 || i >= kin::kJoints) continue;  // reach, shoulder: their task-space |h|
    c.h_norm = 1.0 / std::sqrt(J_P.block<3, 1>(0, i).squaredNorm() + L2);
    if (c.edge == es.nearest) es.nearest_depth_m = (c.zone - c.margin) / c.h_norm;
  }
}

}  // namespace

void joint_cycle(const CycleParams& p, const Mode& md, const CycleInputs& in, double k, const Vec3* points_P, int n,
                 double dt, CycleState& s, CycleOutputs& out) {
  const kin::KinParams& kp = p.ik.kin;
  const Joints& q = in.q_prev_rad;
  const Joints& dq0 = in.dq_prev_radps;
  Mat6 J;
  const Pose P = kin::jacobian(kp, q, p.flange_T_P, J);
  Joints inv_m;
  for (int i = 0; i < kin::kJoints; ++i) inv_m[i] = 1.0 / (k * md.joint_inertia[i]);
  Joints tau = joint_torques(p, md, in, J, P, inv_m, dq0, dt);
  // The edges at the references being sent (the linearisation taken here: no inverse kinematics runs).
  EdgeSet& es = s.edges;
  if (es.skip == 0) kin::linearise(kp, q, s.ik.lin);
  find_edges(p.edges, kp, s.ik.lin, q, p.flange_T_P, dt, es);
  joint_metric(J, es);
  s.edge = es.nearest;
  s.edge_depth_m = es.nearest_depth_m;
  s.edge_force_n = es.n > 0 ? edge_torques(p.edges, es, md.free, inv_m, dt, dq0, tau) : 0.0;
  Joints dq = joint_dynamics(md, kp, k, tau, dq0, dt);
  if (es.n > 0) brake_joints(es, md.free, inv_m, dt, dq);
  limit_speed(p, md, J, P, points_P, n, dq);
  // The joints' position envelope, speed and acceleration limits (those of the inverse kinematics).
  Joints lo_p, hi_p, lo, hi;
  kin::joint_bounds(p.ik, q, dq0, dt, lo_p, hi_p, lo, hi);
  kin::bound_into(dq0, lo, hi, md.free, dq);
  out.q_rad = q;
  for (int i = 0; i < kin::kJoints; ++i)
    if (dq[i] != 0.0) out.q_rad[i] = q[i] + dq[i] * dt;
  out.dq_rad = dq;
  out.non_finite = !all_finite(out.q_rad) || !all_finite(out.dq_rad);
  // The virtual tool follows the arm: a switch to a Cartesian mode starts from this pose and twist.
  const Pose flange = kin::jacobian_flange(kp, out.q_rad, J);
  control::admittance_reset_to(p.adm, flange, s.tool);
  const Vec6 tw_P = kin::twist_at(J * dq, flange.p, s.tool.r_P_m);
  s.tool.v_P_mps = tw_P.head<3>();
  s.tool.w_P_radps = tw_P.tail<3>();
  control::admittance_outputs_from_state(p.adm, s.tool, p.walls, s.out);
}

}  // namespace detail
}  // namespace guidance
}  // namespace wtp
