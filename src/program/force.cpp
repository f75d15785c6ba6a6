// The force loop of force-controlled playback (wtp/program/force.hpp).
#include "wtp/program/force.hpp"

#include <algorithm>
#include <cmath>

namespace wtp {
namespace force {

namespace {

double toward(double x, double goal, double step) {
  if (x < goal) return std::min(goal, x + step);
  return std::max(goal, x - step);
}

// The stiffness the force has grown with since the touch: (f - f_touch) / (z - z_touch),
// z taken where the arm is (lag_s behind the references), once that has grown 2 um and the
// force 1 % of F + 0.1 N. The estimate starts at the stiffest surface, follows a stiffer one at once
// and a softer one at most by a factor e per stiffness_drop_s: an early, lagging measurement
// cannot make the loop fast on a stiff surface.
void measure_stiffness(const ForceParams& p, const ForceInput& in, double dt, ForceState& s) {
  if (!(s.k_npm > 0.0)) s.k_npm = p.stiffness_max_npm;
  const double dz = s.z_m - s.z_touch_m - s.dz_mps * p.lag_s, df = in.f_n - s.f_touch_n;
  if (!(dz > 2e-6 && df > 0.01 * s.f_peak_n + 0.1)) return;
  const double k = std::clamp(df / dz, p.stiffness_min_npm, p.stiffness_max_npm);
  s.k_npm = k >= s.k_npm ? k : std::max(k, s.k_npm * (1.0 - std::min(1.0, dt / p.stiffness_drop_s)));
}

// dz/dt of this cycle (before the speed and search limits).
double rate_of(const ForceParams& p, const ForceInput& in, const ForceState& s) {
  const double d = damping(p, s);
  const double f = std::max(in.f_n, 0.0);
  if (in.target_n > 0.0) {
    if (s.touched) return (s.f_ref_n - in.f_n) / d;                          // the admittance
    if (s.searching) return p.search_speed_mps * s.f_ref_n / in.target_n;  // slow advance to the first touch
    return 0.0;                                                            // on the path until it touches
  }
  // Releasing: the reference ramps down (never pressing harder), then back to the path.
  if (s.f_ref_n > 0.0) return std::min(s.touched ? (s.f_ref_n - in.f_n) / d : 0.0, 0.0);
  return -s.z_m / p.return_s - f / d;
}

}  // namespace

bool active(const ForceState& s) { return s.f_ref_n > 0.0 || s.z_m != 0.0 || s.touched || s.searching; }

double damping(const ForceParams& p, const ForceState& s) {
  const double k = s.k_npm > 0.0 ? s.k_npm : p.stiffness_max_npm;
  return std::clamp(k, p.stiffness_min_npm, p.stiffness_max_npm) / p.bandwidth_rps;
}

void step(const ForceParams& p, const ForceInput& in, double dt, ForceState& s) {
  const bool press = in.target_n > 0.0;
  if (press && in.target_n > s.f_peak_n) s.f_peak_n = in.target_n;
  if (press && !s.touched && in.f_n > p.touch_share * in.target_n) {
    s.touched = true;
    s.z_touch_m = s.z_m;
    s.f_touch_n = in.f_n;
  }
  if (press && in.on_point) s.searching = true;
  // The reference: up to F once touched or searching, down to 0 on release.
  const double goal = press && (s.touched || s.searching) ? in.target_n : 0.0;
  s.f_ref_n = toward(s.f_ref_n, goal, s.f_peak_n / p.ramp_s * dt);
  if (s.touched && press) measure_stiffness(p, in, dt, s);
  double v = std::clamp(rate_of(p, in, s), -p.max_speed_mps, p.max_speed_mps);
  double z = s.z_m + v * dt;
  if (!press && s.f_ref_n == 0.0 && s.z_m * z <= 0.0) z = 0.0;  // back on the path: no overshoot
  if (z > p.search_m || z < -p.search_m) {
    z = std::clamp(z, -p.search_m, p.search_m);
    v = (z - s.z_m) / dt;
    // At the end of the search without contact: lost (after a touch, or from the point on).
    if (press && (s.touched || s.searching) && in.f_n < p.touch_share * in.target_n) s.lost = true;
  }
  s.z_m = z;
  s.dz_mps = v;
  if (!press && s.f_ref_n == 0.0 && s.z_m == 0.0) {
    const bool lost = s.lost;
    s = ForceState{};  // the run is over
    s.lost = lost;
  }
}

bool offset_along_tool_z(const kin::KinParams& kp, const Pose& flange_T_tcp, const Joints& q, const Joints& dq,
                         const Pose& tcp, const Mat6& J_tcp, double z_m, double dz_mps, Joints& q_out,
                         Joints& dq_out) {
  const Eigen::PartialPivLU<Mat6> lu(J_tcp);
  if (!(std::fabs(lu.determinant()) > 1e-9)) return false;
  const Vec3 zt = tcp.R.col(2);
  const Pose goal{tcp.p + z_m * zt, tcp.R};
  Vec6 e;
  e << z_m * zt, Vec3::Zero();
  Joints q1 = q + lu.solve(e);
  // One Newton correction: the remaining error of position and orientation at q1.
  Mat6 J1;
  const Pose at = kin::jacobian(kp, q1, flange_T_tcp, J1);
  const Eigen::PartialPivLU<Mat6> lu1(J1);
  if (!(std::fabs(lu1.determinant()) > 1e-9)) return false;
  q1 += lu1.solve(kin::pose_error(at, goal));
  Vec6 v;
  v << dz_mps * zt, Vec3::Zero();
  const Joints dq1 = dq + lu.solve(v);
  if (!all_finite(q1) || !all_finite(dq1) || !((q1 - q).cwiseAbs().maxCoeff() <= 0.1)) return false;
  q_out = q1;
  dq_out = dq1;
  return true;
}

}  // namespace force
}  // namespace wtp
