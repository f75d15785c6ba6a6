// The edges of guiding (include/wtp/guidance/edges.hpp): find the zones the
// arm is in, hold the tool's rate into each under its braking envelope, and
// the zones' one-sided spring and damper.
#include "wtp/guidance/edges.hpp"

#include <algorithm>
#include <cmath>
#include <initializer_list>

namespace wtp {
namespace guidance {

namespace {

/// The linearisation is used while the joints moved less than this since (some ten cycles at full speed).
constexpr double kLinStale_rad = 0.05;
/// Damping of the inverse J^-T in the joint edges' gradient, m^2 (far below sigma^2 at every stop line).
constexpr double kInvDamping2 = 1e-6;

/// Largest rate (e per s) from which e stops within dist decelerating at a in steps of dt:
/// v dt / 2 + v^2 / (2 a) <= dist and v dt <= dist (the inverse kinematics' braking bound).
double brake_speed(double dist, double a, double dt) {
  if (!(dist > 0.0)) return 0.0;
  const double h = 0.5 * a * dt;
  const double v = 2.0 * a * dist / (h + std::sqrt(h * h + 2.0 * a * dist));
  return std::min(v, dist / dt);
}

/// Reach and shoulder hold P's translation (their e is the wrist centre's, which the tool could
/// otherwise keep still while P pivots about it on the wrist), the wrist singularity the tool's
/// rotation; a joint limit acts along the whole twist.
bool translation_only(Edge e) { return e == Edge::reach || e == Edge::shoulder; }
bool rotation_only(Edge e) { return e == Edge::wrist; }

/// The metric direction of an edge's h inside the free subspace, and h . dir (false: none).
bool edge_direction(const EdgeSet& es, const EdgeConstraint& c, const Subspace& sub, Vec6& d, double& hd) {
  Vec3 dv = c.h.head<3>(), dw = c.h.tail<3>() / (es.length_m * es.length_m);
  if (translation_only(c.edge)) dw.setZero();
  if (rotation_only(c.edge)) dv.setZero();
  if (!sub.all_free()) project_twist(sub, dv, dw);
  d << dv, dw;
  hd = c.h.dot(d);
  return hd > 1e-12 * c.h_norm * c.h_norm;
}

/// Time constant (s) of the return to the stop line from beyond it (rounding, the curvature of e
/// along the edge, a start past it): never a jump.
constexpr double kReturn_s = 0.1;

/// Least rate of e (e per s) the envelope admits at margin: -v_brake before the stop line, a
/// slow return (at most 0.05 e per s) beyond it.
double min_rate(const EdgeConstraint& c, double margin, double dt) {
  if (margin >= 0.0) return -brake_speed(margin, c.brake, dt);
  return std::min(-margin / kReturn_s, 0.05);
}

/// Twist at P -> twist at the flange gradient: h_f = [h_v; h_w - r x h_v], r = flange - P.
Vec6 to_flange(const Vec6& h_P, const Vec3& r) {
  Vec6 h;
  h << h_P.head<3>(), h_P.tail<3>() - r.cross(Vec3(h_P.head<3>()));
  return h;
}

/// Flange gradient -> P: h_P = [h_v; h_w + r x h_v].
Vec6 to_P(const Vec6& h_f, const Vec3& r) {
  Vec6 h;
  h << h_f.head<3>(), h_f.tail<3>() + r.cross(Vec3(h_f.head<3>()));
  return h;
}

/// The joint-space gradient g = J^T h_f's braking deceleration: the joints' accelerations
/// along the least-norm direction g a / |g|^2 stay within fraction x ddq_max.
double brake_of(const EdgeParams& p, const Joints& ddq_max, const Joints& g) {
  const double g2 = g.squaredNorm();
  double a = 1e300;
  for (int i = 0; i < kin::kJoints; ++i) {
    const double gi = std::fabs(g[i]);
    if (gi > 1e-12 * std::sqrt(g2)) a = std::min(a, ddq_max[i] * g2 / gi);
  }
  a *= p.brake_fraction;
  return std::isfinite(a) && a > 0.0 ? a : 1.0;
}

/// What find_edges works from.
struct Ctx {
  const EdgeParams& p;
  const kin::KinParams& kp;
  const kin::IkLinearisation& lin;
  const Joints& q;
  Vec3 r;  // P -> flange, world
  Vec3 a;  // P -> wrist centre, world
  mutable double clear_s = 1e300;  // the least time in which the joints' speed limits bring the arm into a zone
  void clear(double distance, double speed) const { clear_s = std::min(clear_s, distance / speed); }
};

/// Appends an edge with its gradient at P; the nearest is the deepest relative to its zone.
void push(const Ctx& x, Edge e, double margin, double zone, const Vec6& h_P, const Joints& g, EdgeSet& out) {
  if (out.n >= kMaxEdges) return;
  const double L = x.p.length_m;
  // |h| over the part of the twist the edge holds (edge_direction): depth, rate and force in its units.
  const double hv2 = rotation_only(e) ? 0.0 : h_P.head<3>().squaredNorm();
  const double hw2 = translation_only(e) ? 0.0 : h_P.tail<3>().squaredNorm() / (L * L);
  const double hn = std::sqrt(hv2 + hw2);
  if (!(hn > 1e-9) || !std::isfinite(hn) || !std::isfinite(margin)) return;
  EdgeConstraint& c = out.c[size_t(out.n++)];
  c.edge = e;
  c.margin = margin;
  c.zone = zone;
  c.h = h_P;
  c.h_norm = hn;
  c.brake = brake_of(x.p, x.kp.ddq_max_radps2, g);
  c.g = g;
  double best = 1e300;
  for (int i = 0; i < out.n - 1; ++i) best = std::min(best, out.c[size_t(i)].margin / out.c[size_t(i)].zone);
  if (margin / zone < best) {
    out.nearest = e;
    out.nearest_depth_m = (zone - margin) / hn;
  }
}

/// A joint-space edge (joint limits, wrist): gradient e_i sign in joints, J^-T in the flange's twist.
void joint_edge(const Ctx& x, Edge e, int i, double sign, double margin, double zone, EdgeSet& out) {
  const kin::IkLinearisation& l = x.lin;
  Vec6 y = sign * l.V.row(i).transpose();
  for (int k = 0; k < kin::kJoints; ++k) y[k] /= l.sigma2[k] + kInvDamping2;
  const Vec6 h_f = l.J * (l.V * y);  // J^-T e_i = J (J^T J)^-1 e_i
  Joints g = Joints::Zero();
  g[i] = sign;
  push(x, e, margin, zone, to_P(h_f, x.r), g, out);
}

/// A task-space edge (reach, shoulder): its gradient at P given; the margin carried from the
/// linearisation's joints to the cycle's along g = J^T h_f.
void task_edge(const Ctx& x, Edge e, double margin_lin, double zone, const Vec6& h_P, EdgeSet& out) {
  const Joints g = x.lin.J.transpose() * to_flange(h_P, x.r);
  const double margin = margin_lin + g.dot(x.q - x.lin.q_rad);
  if (margin < zone) push(x, e, margin, zone, h_P, g, out);
}

void joint_edges(const Ctx& x, EdgeSet& out) {
  const EdgeParams& p = x.p;
  for (int i = 0; i < kin::kJoints; ++i) {
    const Edge e = static_cast<Edge>(int(Edge::joint1) + i);
    const double lo = x.q[i] - (x.kp.q_min_rad[i] + p.joint_stop_rad);
    const double hi = (x.kp.q_max_rad[i] - p.joint_stop_rad) - x.q[i];
    if (lo < p.joint_zone_rad && lo <= hi) joint_edge(x, e, i, 1.0, lo, p.joint_zone_rad, out);
    else if (hi < p.joint_zone_rad) joint_edge(x, e, i, -1.0, hi, p.joint_zone_rad, out);
    x.clear(std::min(lo, hi) - p.joint_zone_rad, x.kp.dq_max_radps[i]);
  }
  const double q5 = x.q[4];
  const double m5 = std::fabs(q5) - p.wrist_stop_rad;
  if (m5 < p.wrist_zone_rad) joint_edge(x, Edge::wrist, 4, q5 >= 0.0 ? 1.0 : -1.0, m5, p.wrist_zone_rad, out);
  x.clear(m5 - p.wrist_zone_rad, x.kp.dq_max_radps[4]);
}

void task_edges(const Ctx& x, const Vec3& c, EdgeSet& out) {
  const EdgeParams& p = x.p;
  // Reach: e = full stretch - |c - s|, s on axis 2 (it moves across the arm's plane only: no share in de/dt).
  const Vec3 cs = c - x.lin.shoulder;
  const double dist = cs.norm();
  const double m_reach = p.full_reach_m - dist - p.reach_stop_m;
  if (m_reach < p.reach_zone_m + 0.01 && dist > 1e-9) {
    const Vec3 u = cs / dist;
    Vec6 h;
    h << -u, -x.a.cross(u);
    task_edge(x, Edge::reach, m_reach, p.reach_zone_m, h, out);
  }
  x.clear(m_reach - p.reach_zone_m - 0.01, p.wrist_speed_max_mps);
  // Shoulder: e = distance of the wrist centre from axis 1 (the world z axis).
  const double rho = std::sqrt(c.x() * c.x() + c.y() * c.y());
  const double m_sh = rho - p.shoulder_stop_m;
  if (m_sh < p.shoulder_zone_m + 0.01) {
    const Vec3 u = rho > 1e-9 ? Vec3(c.x() / rho, c.y() / rho, 0.0) : Vec3::UnitX();
    Vec6 h;
    h << u, x.a.cross(u);
    task_edge(x, Edge::shoulder, m_sh, p.shoulder_zone_m, h, out);
  }
  x.clear(m_sh - p.shoulder_zone_m - 0.01, p.wrist_speed_max_mps);
}

}  // namespace

const char* to_string(Edge e) {
  switch (e) {
    case Edge::none: return "none";
    case Edge::joint1: return "joint1";
    case Edge::joint2: return "joint2";
    case Edge::joint3: return "joint3";
    case Edge::joint4: return "joint4";
    case Edge::joint5: return "joint5";
    case Edge::joint6: return "joint6";
    case Edge::reach: return "reach";
    case Edge::shoulder: return "shoulder";
    case Edge::wrist: return "wrist";
  }
  return "none";
}

void edge_geometry(const kin::KinParams& kp, EdgeParams& p) {
  p.full_reach_m = full_reach_m(kp);
  const Joints& v = kp.dq_max_radps;
  p.wrist_speed_max_mps = (v[0] + v[1] + v[2]) * (p.full_reach_m + 2.0 * std::fabs(kp.a_m[0]));
}

double full_reach_m(const kin::KinParams& kp) {
  return kp.a_m[1] + std::sqrt(kp.a_m[2] * kp.a_m[2] + kp.d_m[3] * kp.d_m[3]);
}

void find_edges(const EdgeParams& p, const kin::KinParams& kp, const kin::IkLinearisation& lin, const Joints& q_rad,
                const Pose& flange_T_P, double dt_s, EdgeSet& out) {
  out.n = 0;
  out.nearest = Edge::none;
  out.nearest_depth_m = 0.0;
  out.length_m = p.length_m;
  if (out.skip > 0) {  // no zone within reach of the joints since the last look
    --out.skip;
    return;
  }
  if (!p.enabled || !lin.valid || !all_finite(q_rad)) return;
  if ((q_rad - lin.q_rad).cwiseAbs().maxCoeff() > kLinStale_rad) return;
  const Vec3 pP = lin.flange.p + lin.flange.R * flange_T_P.p;
  const Vec3& c = lin.wrist;
  const Ctx x{p, kp, lin, q_rad, lin.flange.p - pP, c - pP};
  joint_edges(x, out);
  task_edges(x, c, out);
  // The cycles in which no zone can be reached (one cycle of margin, at most 50 skipped).
  const double cycles = out.n == 0 && dt_s > 0.0 ? std::floor(x.clear_s / dt_s) - 1.0 : 0.0;
  out.skip = cycles >= 1.0 ? int(std::min(cycles, 50.0)) : 0;
}

bool brake_into_edges(const EdgeSet& es, const Subspace& sub, double dt_s, Vec3& v_mps, Vec3& w_radps) {
  bool changed = false;
  // Two passes: a correction for one edge may move the twist into another.
  for (int pass = 0; pass < 2; ++pass) {
    for (int i = 0; i < es.n; ++i) {
      const EdgeConstraint& c = es.c[size_t(i)];
      const double rate = c.h.head<3>().dot(v_mps) + c.h.tail<3>().dot(w_radps);
      const double allowed = min_rate(c, c.margin, dt_s);
      if (rate >= allowed) continue;
      // The least change of the twist in the metric of L: along [h_v; h_w / L^2], in the free subspace.
      Vec6 d;
      double hd = 0.0;
      if (!edge_direction(es, c, sub, d, hd)) continue;  // not reachable by the free axes: left to the IK
      const double k = (allowed - rate) / hd;
      v_mps += k * d.head<3>();
      w_radps += k * d.tail<3>();
      changed = true;
    }
  }
  return changed;
}

bool hold_edges(const EdgeSet& es, const Subspace& sub, double dt_s, const Vec3& r0_m, const Quat& q0, Vec3& r1_m,
                Quat& q1, Vec3& v1_mps, Vec3& w1_radps) {
  bool changed = false;
  const Quat q0n = q0.normalized();
  for (int pass = 0; pass < 4; ++pass) {
    bool any = false;
    for (int i = 0; i < es.n; ++i) {
      const EdgeConstraint& c = es.c[size_t(i)];
      Vec6 d;
      double hd = 0.0;
      if (!edge_direction(es, c, sub, d, hd)) continue;
      Vec6 disp;
      disp << r1_m - r0_m, quat_log((q1 * q0n.conjugate()).normalized());
      const double de = c.h.dot(disp);
      const double de_min = min_rate(c, c.margin, dt_s) * dt_s;
      if (de < de_min - 1e-12) {
        const double k = (de_min - de) / hd;
        r1_m += k * d.head<3>();
        q1 = (control::quat_exp(k * d.tail<3>()) * q1).normalized();
        any = true;
      }
      const double rate = c.h.head<3>().dot(v1_mps) + c.h.tail<3>().dot(w1_radps);
      const double rate_min = min_rate(c, c.margin + std::max(de, de_min), dt_s);
      if (rate < rate_min - 1e-12) {
        const double k = (rate_min - rate) / hd;
        v1_mps += k * d.head<3>();
        w1_radps += k * d.tail<3>();
        any = true;
      }
    }
    changed = changed || any;
    if (!any) break;
  }
  return changed;
}

namespace {

/// A zone's resisting force, N, in [0, max_force]: spring K depth plus damper D rate_in, with K and D
/// held to what the explicit step keeps stable for the inverse mass m_inv along the edge
/// (1/kg in the metric of L), and D at most critical with K (a slower creep to rest helps nothing).
double zone_force(const EdgeParams& p, double m_inv, double depth_m, double rate_in_mps, double dt_s) {
  const double K = std::min(p.stiffness_npm, 0.25 / (m_inv * dt_s * dt_s));
  const double D = std::min({p.damping_nspm, 0.5 / (m_inv * dt_s), 2.0 * std::sqrt(K / m_inv)});
  return clampd(K * std::max(depth_m, 0.0) + D * rate_in_mps, 0.0, p.max_force_n);
}

}  // namespace

double edge_wrench(const EdgeParams& p, const EdgeSet& es, double mass_kg, double inv_inertia_max, double dt_s,
                   const Vec3& v_mps, const Vec3& w_radps, Vec3& f_n, Vec3& tau_nm) {
  double f_max = 0.0;
  for (int i = 0; i < es.n; ++i) {
    const EdgeConstraint& c = es.c[size_t(i)];
    const double hn = c.h_norm;
    const double depth_m = (c.zone - c.margin) / hn;
    const double rate_in_mps = -(c.h.head<3>().dot(v_mps) + c.h.tail<3>().dot(w_radps)) / hn;
    // The wrench acts on the part of the twist the edge holds (edge_direction).
    const Vec3 hv = rotation_only(c.edge) ? Vec3::Zero() : Vec3(c.h.head<3>());
    const Vec3 hw = translation_only(c.edge) ? Vec3::Zero() : Vec3(c.h.tail<3>());
    // The tool's inverse mass along the edge's direction: the explicit step stays stable below 1 / (m_inv dt).
    const double m_inv = (hv.squaredNorm() / mass_kg + hw.squaredNorm() * inv_inertia_max) / (hn * hn);
    const double f = zone_force(p, m_inv, depth_m, rate_in_mps, dt_s);
    if (!std::isfinite(f)) continue;
    f_n += (f / hn) * hv;
    tau_nm += (f / hn) * hw;
    f_max = std::max(f_max, f);
  }
  return f_max;
}

namespace {

/// The edge's gradient on the free joints, and its squared norm in the inverse inertias' metric.
Joints free_gradient(const EdgeConstraint& c, uint8_t free_joints, const Joints& inv_inertia, double& gmg) {
  Joints g = c.g;
  gmg = 0.0;
  for (int i = 0; i < kin::kJoints; ++i) {
    if (!(free_joints & (1u << i))) g[i] = 0.0;
    gmg += g[i] * g[i] * inv_inertia[i];
  }
  return g;
}

}  // namespace

bool brake_joints(const EdgeSet& es, uint8_t free_joints, const Joints& inv_inertia, double dt_s, Joints& dq_radps) {
  bool changed = false;
  for (int pass = 0; pass < 2; ++pass) {
    for (int i = 0; i < es.n; ++i) {
      const EdgeConstraint& c = es.c[size_t(i)];
      const double rate = c.g.dot(dq_radps);
      const double allowed = min_rate(c, c.margin, dt_s);
      if (rate >= allowed) continue;
      double gmg = 0.0;
      const Joints g = free_gradient(c, free_joints, inv_inertia, gmg);
      if (!(gmg > 1e-18)) continue;  // no free joint moves this edge
      dq_radps += ((allowed - rate) / gmg) * g.cwiseProduct(inv_inertia);
      changed = true;
    }
  }
  return changed;
}

double edge_torques(const EdgeParams& p, const EdgeSet& es, uint8_t free_joints, const Joints& inv_inertia,
                    double dt_s, const Joints& dq_radps, Joints& tau_nm) {
  double f_max = 0.0;
  for (int i = 0; i < es.n; ++i) {
    const EdgeConstraint& c = es.c[size_t(i)];
    double gmg = 0.0;
    const Joints g = free_gradient(c, free_joints, inv_inertia, gmg);
    if (!(gmg > 1e-18)) continue;
    const double hn = c.h_norm;
    const double depth_m = (c.zone - c.margin) / hn;
    const double rate_in_mps = -c.g.dot(dq_radps) / hn;
    // Inverse mass along the edge (metric of L): a force f along it accelerates its depth by f gmg / |h|^2.
    const double m_inv = gmg / (hn * hn);
    const double f = zone_force(p, m_inv, depth_m, rate_in_mps, dt_s);
    if (!std::isfinite(f)) continue;
    tau_nm += (f / hn) * g;
    f_max = std::max(f_max, f);
  }
  return f_max;
}

}  // namespace guidance
}  // namespace wtp
