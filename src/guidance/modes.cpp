// Guidance modes (README.md "Guidance modes"): projection of the virtual
// tool's twist and wrench onto the free axes, the deadbeat hold of the
// locked axes, the transition ramp of a mode change, and the walls inside
// the free subspace.
#include "wtp/guidance/modes.hpp"

#include <Eigen/LU>
#include <algorithm>
#include <cmath>

#include "wtp/control/brake.hpp"

namespace wtp {
namespace guidance {

namespace {

bool is_free(AxisMask m, int axis) { return (m >> axis) & 1u; }

// Unit normal of a wall, false for a zero or non-finite one.
bool unit_normal(const control::Wall& w, Vec3& n) {
  const double nn = w.normal.norm();
  if (!(nn > 0.0) || !std::isfinite(nn)) return false;
  n = w.normal / nn;
  return true;
}

constexpr double kContainTol_m = 1e-9;

}  // namespace

int next_mode(const ModeSet& s, int index) {
  const int n = std::min(std::max(s.count, 1), kMaxModes);
  if (index < 0 || index >= n) return 0;
  return (index + 1) % n;
}

Subspace subspace_of(const Mode& m, const Mat3& R_tcp) {
  Subspace s;
  s.free = AxisMask(m.free & kAllFree);
  s.world = m.frame == ModeFrame::world;
  s.axes = s.world ? Mat3::Identity() : R_tcp;
  return s;
}

Vec3 free_part(const Subspace& s, const Vec3& x, bool rotation) {
  Vec3 y = x;
  const int base = rotation ? 3 : 0;
  for (int i = 0; i < 3; ++i) {
    if (is_free(s.free, base + i)) continue;
    if (s.world) {
      y[i] = 0.0;
    } else {
      const Vec3 a = s.axes.col(i);
      y -= a * a.dot(y);  // one locked axis at a time (orthogonal to rounding)
    }
  }
  return y;
}

void project_twist(const Subspace& s, Vec3& v, Vec3& w) {
  if (s.locks_translation()) v = free_part(s, v, false);
  if (s.locks_rotation()) w = free_part(s, w, true);
}

void project_wrench(const Subspace& s, double scale, Vec3& f, Vec3& tau) {
  if (scale != 1.0) {
    f *= scale;
    tau *= scale;
  }
  if (s.locks_translation()) f = free_part(s, f, false);
  if (s.locks_rotation()) tau = free_part(s, tau, true);
}

Vec3 quat_log(const Quat& q_in) {
  Quat q = q_in;
  if (q.w() < 0.0) q.coeffs() *= -1.0;  // the shorter way round
  const Vec3 v = q.vec();
  const double s = v.norm();
  if (!(s > 0.0)) return Vec3::Zero();
  return v * (2.0 * std::atan2(s, q.w()) / s);
}

Vec6 locked_error(const Subspace& s, const Anchor& a, const Vec3& r, const Quat& q) {
  Vec6 e;
  e.head<3>() = s.axes.transpose() * (r - a.r_m);
  e.tail<3>() = s.axes.transpose() * quat_log(q * a.q.conjugate());
  for (int i = 0; i < kAxes; ++i)
    if (is_free(s.free, i)) e[i] = 0.0;
  return e;
}

void hold_pose(const Subspace& s, const Anchor& a, Vec3& r, Quat& q) {
  if (s.locks_translation()) {
    for (int i = 0; i < 3; ++i) {
      if (is_free(s.free, i)) continue;
      if (s.world) {
        r[i] = a.r_m[i];
      } else {
        const Vec3 ax = s.axes.col(i);
        r -= ax * ax.dot(r - a.r_m);
      }
    }
  }
  if (s.locks_rotation()) {
    // The orientation lives on {exp(theta) R_a : theta along the free rotations}.
    const Vec3 th = free_part(s, quat_log(q * a.q.conjugate()), true);
    q = (control::quat_exp(th) * a.q).normalized();
  }
}

// ------------------------------------------------------------------ ramp

double ramp_time_s(const Mat6& J, const Vec6& dtw, const Joints& ddq, double fraction, double t_max) {
  if (!(t_max > 0.0) || !std::isfinite(t_max)) t_max = kRampMax_s;
  if (!all_finite(J) || !all_finite(dtw) || !all_finite(ddq) || !(fraction > 0.0) || !std::isfinite(fraction))
    return t_max;
  if (dtw.isZero(0.0)) return 0.0;
  const Eigen::PartialPivLU<Mat6> lu(J);
  if (!(lu.rcond() > 1e-9)) return t_max;
  const Joints dq = lu.solve(dtw);
  double T = 0.0;
  for (int i = 0; i < kAxes; ++i) {
    if (!(ddq[i] > 0.0)) return t_max;
    T = std::max(T, std::abs(dq[i]) / (fraction * ddq[i]));
  }
  if (!std::isfinite(T)) return t_max;
  return std::min(T, t_max);
}

SwitchRamp make_ramp(const Vec6& twist_locked, double T_s, double speed_now_mps, double v_to_mps) {
  SwitchRamp r;
  r.v_to_mps = v_to_mps;
  r.v_from_mps = std::max(v_to_mps, std::isfinite(speed_now_mps) ? speed_now_mps : v_to_mps);
  r.T_s = std::isfinite(T_s) ? std::max(T_s, 0.0) : kRampMax_s;
  r.twist0 = all_finite(twist_locked) ? twist_locked : Vec6::Zero();
  r.active = r.T_s > 0.0;
  r.t_s = 0.0;
  return r;
}

void ramp_step(SwitchRamp& r, double dt, Vec6& tw_end, Vec6& disp) {
  tw_end.setZero();
  disp.setZero();
  if (!r.active || !(dt > 0.0)) return;
  const double T = r.T_s;
  const double t0 = std::min(r.t_s, T), t1 = t0 + dt;
  const double s0 = 1.0 - t0 / T;
  double integral;
  if (t1 >= T) {
    integral = 0.5 * (T - t0) * s0;  // the triangle down to zero at T
    r.active = false;
  } else {
    const double s1 = 1.0 - t1 / T;
    integral = 0.5 * dt * (s0 + s1);
    tw_end = r.twist0 * s1;
  }
  disp = r.twist0 * integral;
  r.t_s = t1;
}

double ramp_speed_limit(const SwitchRamp& r, double ahead_s) {
  if (!r.active || !(r.T_s > 0.0)) return r.v_to_mps;
  const double f = std::min(1.0, std::max(0.0, (r.t_s + ahead_s) / r.T_s));
  return r.v_from_mps + (r.v_to_mps - r.v_from_mps) * f;
}

// ------------------------------------------------------------------ walls

bool brake_into_walls_free(const control::WallSet& walls, double limit_m, double a_mps2, double dt_s,
                           const Vec3& r_P, const Mat3& R_P, const Vec3* pts, int n, const Subspace& s, Vec3& v,
                           const Vec3& w, double stop_time_s) {
  bool changed = false;
  const int nw = std::min(std::max(walls.count, 0), control::kMaxWalls);
  for (int pass = 0; pass < 2; ++pass) {  // a corner: one wall's correction may feed the other
    for (int k = 0; k < nw; ++k) {
      const control::Wall& wl = walls.wall[size_t(k)];
      Vec3 nrm;
      if (!unit_normal(wl, nrm)) continue;
      const Vec3 g = free_part(s, nrm, false);
      const double gn = g.dot(nrm);
      if (!(gn > 1e-9)) continue;  // no free translation towards this wall
      for (int i = 0; i < n; ++i) {
        const Vec3 off = R_P * pts[i];
        const double depth = (wl.point_m - (r_P + off)).dot(nrm);
        if (depth < -0.5) continue;
        const double into = -(v + w.cross(off)).dot(nrm);
        const double allowed = control::brake_speed_limit(std::max(depth, 0.0), limit_m, a_mps2, dt_s, stop_time_s) +
                               (depth < 0.0 ? -depth / dt_s : 0.0);
        if (into > allowed && std::isfinite(into)) {
          v += g * ((into - allowed) / gn);
          changed = true;
        }
      }
    }
  }
  return changed;
}

namespace {

struct Guard {
  const control::WallSet& walls;
  const Vec3* pts;
  int n;
  int nw;
  std::array<Vec3, control::kMaxWalls> nrm{};
  std::array<bool, control::kMaxWalls> ok{};
  // allowed depth of each (wall, point): max(max_pen, start depth)
  std::array<std::array<double, 2 + control::kMaxMonitored>, control::kMaxWalls> allowed{};

  Guard(const control::WallSet& w, double max_pen, const Vec3& r0, const Mat3& R0, const Vec3* p, int np)
      : walls(w), pts(p), n(std::min(std::max(np, 0), 2 + control::kMaxMonitored)),
        nw(std::min(std::max(w.count, 0), control::kMaxWalls)) {
    for (int k = 0; k < nw; ++k) {
      ok[size_t(k)] = unit_normal(walls.wall[size_t(k)], nrm[size_t(k)]);
      for (int i = 0; i < n; ++i)
        allowed[size_t(k)][size_t(i)] = std::max(max_pen, depth(k, r0 + R0 * pts[i]));
    }
  }
  double depth(int k, const Vec3& x) const { return (walls.wall[size_t(k)].point_m - x).dot(nrm[size_t(k)]); }
  double excess(int k, const Vec3& r, const Mat3& R) const {
    double e = -1e300;
    for (int i = 0; i < n; ++i) e = std::max(e, depth(k, r + R * pts[i]) - allowed[size_t(k)][size_t(i)]);
    return e;
  }
  double worst(const Vec3& r, const Mat3& R) const {
    double e = -1e300;
    for (int k = 0; k < nw; ++k)
      if (ok[size_t(k)]) e = std::max(e, excess(k, r, R));
    return e;
  }
};

}  // namespace

bool contain_free_step(const control::WallSet& walls, double max_pen, const Vec3& r0, const Quat& q0, const Vec3* pts,
                       int np, const Subspace& s, Vec3& r1, Quat& q1) {
  if (walls.count <= 0 || np <= 0) return false;
  const Mat3 R0 = q0.toRotationMatrix();
  const Guard gd(walls, max_pen, r0, R0, pts, np);
  Mat3 R1 = q1.toRotationMatrix();
  if (!(gd.worst(r1, R1) > kContainTol_m)) return false;
  // 1) take the translation back along the free part of each normal, only what moved in
  for (int pass = 0; pass < 4; ++pass) {
    bool changed = false;
    for (int k = 0; k < gd.nw; ++k) {
      if (!gd.ok[size_t(k)]) continue;
      const Vec3& nk = gd.nrm[size_t(k)];
      const double e = gd.excess(k, r1, R1);
      const double into = -(r1 - r0).dot(nk);
      const Vec3 g = free_part(s, nk, false);
      const double gn = g.dot(nk);
      if (e > kContainTol_m && into > 0.0 && gn > 1e-9) {
        r1 += g * (std::min(e, into) / gn);
        changed = true;
      }
    }
    if (!changed) break;
  }
  // 2) what is left: scale the whole step back (the start pose is admissible)
  if (gd.worst(r1, R1) > kContainTol_m) {
    const Vec3 dr = r1 - r0;
    const Quat qa = q0, qb = q1;
    double lo = 0.0, hi = 1.0;
    for (int it = 0; it < 30; ++it) {
      const double mid = 0.5 * (lo + hi);
      if (gd.worst(r0 + mid * dr, qa.slerp(mid, qb).toRotationMatrix()) > kContainTol_m) hi = mid;
      else lo = mid;
    }
    r1 = r0 + lo * dr;
    q1 = qa.slerp(lo, qb).normalized();
  }
  return true;
}

// ------------------------------------------------------------------ state

void enter(const ModeSet& set, int index, const Vec3& r, const Quat& q, const Mat3& R_tcp, State& st) {
  const int n = std::min(std::max(set.count, 1), kMaxModes);
  if (index < 0 || index >= n) index = 0;
  st.active = true;
  st.mode = index;
  const Mode& m = set.mode[size_t(index)];
  st.sub = m.joint_space ? Subspace{} : subspace_of(m, R_tcp);  // joint space: no Cartesian axis locked
  st.anchor.r_m = r;
  st.anchor.q = q.normalized();
  st.ramp = SwitchRamp{};
  st.ramp.v_to_mps = set.mode[size_t(index)].max_speed_mps;
}

}  // namespace guidance
}  // namespace wtp
