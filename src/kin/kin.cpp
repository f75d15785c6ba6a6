// Forward kinematics, Jacobian and closed-form inverse kinematics of the
// COMAU Smart SiX (board/robot.md). See include/wtp/kin/kin.hpp.
#include "wtp/kin/kin.hpp"

#include <algorithm>
#include <cmath>

#include "kin_internal.hpp"

namespace wtp {
namespace kin {
namespace detail {

namespace {
// Exact zeros / ones for cos and sin of the DH twists (cos(pi/2) = 6e-17 otherwise).
double snap(double x) {
  if (std::fabs(x) < 1e-15) return 0.0;
  if (std::fabs(x - 1.0) < 1e-15) return 1.0;
  if (std::fabs(x + 1.0) < 1e-15) return -1.0;
  return x;
}
}  // namespace

DhTrig make_trig(const KinParams& kp) {
  DhTrig t;
  for (int i = 0; i < kJoints; ++i) {
    const double a = kp.alpha_rad[i];
    // The usual twists exactly, without calling cos / sin.
    if (a == 0.0) {
      t.ca[i] = 1.0, t.sa[i] = 0.0;
    } else if (a == kPi / 2) {
      t.ca[i] = 0.0, t.sa[i] = 1.0;
    } else if (a == -kPi / 2) {
      t.ca[i] = 0.0, t.sa[i] = -1.0;
    } else if (a == kPi || a == -kPi) {
      t.ca[i] = -1.0, t.sa[i] = 0.0;
    } else {
      t.ca[i] = snap(std::cos(a));
      t.sa[i] = snap(std::sin(a));
    }
  }
  return t;
}

// World frame 0: the base rotated by pi about x.
Pose base_frame() {
  Pose b;
  b.R << 1, 0, 0, 0, -1, 0, 0, 0, -1;
  return b;
}

// T <- T * A_i(theta): A = Rz(theta) Tz(d) Tx(a) Rx(alpha).
void apply_dh(Pose& T, double theta, double d, double a, double ca, double sa) {
  apply_dh_cs(T, std::cos(theta), std::sin(theta), d, a, ca, sa);
}

void apply_dh_cs(Pose& T, double c, double s, double d, double a, double ca, double sa) {
  // Position of frame i in frame i-1: (a c, a s, d).
  T.p += T.R.col(0) * (a * c) + T.R.col(1) * (a * s) + T.R.col(2) * d;
  // Rotation: columns x_i = (c, s, 0), y_i = (-s ca, c ca, sa), z_i = (s sa, -c sa, ca).
  const Vec3 x0 = T.R.col(0), y0 = T.R.col(1), z0 = T.R.col(2);
  const Vec3 xi = x0 * c + y0 * s;
  const Vec3 yi = -x0 * (s * ca) + y0 * (c * ca) + z0 * sa;
  const Vec3 zi = x0 * (s * sa) - y0 * (c * sa) + z0 * ca;
  T.R.col(0) = xi;
  T.R.col(1) = yi;
  T.R.col(2) = zi;
}

Pose fk_flange(const KinParams& kp, const DhTrig& t, const Joints& q) {
  Pose T = base_frame();
  for (int i = 0; i < kJoints; ++i)
    apply_dh(T, q[i] + kp.offset_rad[i], kp.d_m[i], kp.a_m[i], t.ca[i], t.sa[i]);
  return T;
}

void fk_frames(const KinParams& kp, const DhTrig& t, const Joints& q, std::array<Pose, 7>& frames) {
  frames[0] = base_frame();
  for (int i = 0; i < kJoints; ++i) {
    frames[i + 1] = frames[i];
    apply_dh(frames[i + 1], q[i] + kp.offset_rad[i], kp.d_m[i], kp.a_m[i], t.ca[i], t.sa[i]);
  }
}

Pose jacobian(const KinParams& kp, const DhTrig& t, const Joints& q, const Pose& off, Mat6& J, Vec3* shoulder,
              Vec3* wrist) {
  std::array<Pose, 7> f;
  fk_frames(kp, t, q, f);
  if (shoulder) *shoulder = f[1].p;
  if (wrist) *wrist = f[4].p;
  const Pose T = f[6] * off;
  for (int i = 0; i < kJoints; ++i) {
    // Joint i+1 turns about z of frame i, through the origin of frame i.
    const Vec3 z = f[i].R.col(2);
    J.block<3, 1>(0, i) = z.cross(T.p - f[i].p);
    J.block<3, 1>(3, i) = z;
  }
  return T;
}

void residual(const Pose& a, const Pose& b, double& ep, double& er) {
  ep = (a.p - b.p).norm();
  // ||R_a - R_b||_F = 2 sqrt(2) |sin(theta/2)|, accurate at small angles.
  const double s = (a.R - b.R).norm() / (2.0 * std::sqrt(2.0));
  er = 2.0 * std::asin(s < 1.0 ? s : 1.0);
}

}  // namespace detail

using detail::DhTrig;

Pose fk_flange(const KinParams& kp, const Joints& q_rad) {
  return detail::fk_flange(kp, detail::make_trig(kp), q_rad);
}

Pose fk(const KinParams& kp, const Joints& q_rad, const Pose& flange_T_frame) {
  return detail::fk_flange(kp, detail::make_trig(kp), q_rad) * flange_T_frame;
}

void fk_frames(const KinParams& kp, const Joints& q_rad, std::array<Pose, 7>& frames) {
  detail::fk_frames(kp, detail::make_trig(kp), q_rad, frames);
}

Pose jacobian(const KinParams& kp, const Joints& q_rad, const Pose& flange_T_frame, Mat6& J) {
  return detail::jacobian(kp, detail::make_trig(kp), q_rad, flange_T_frame, J);
}

Pose jacobian_flange(const KinParams& kp, const Joints& q_rad, Mat6& J) {
  return detail::jacobian(kp, detail::make_trig(kp), q_rad, Pose::identity(), J);
}

Vec6 pose_error(const Pose& a, const Pose& b) {
  Vec6 e;
  e.head<3>() = b.p - a.p;
  const Eigen::AngleAxisd aa(Mat3(b.R * a.R.transpose()));
  e.tail<3>() = aa.axis() * aa.angle();
  return e;
}

double unwrap_near(double q, double ref, double lo, double hi, bool* fits) {
  constexpr double kTwoPi = 2.0 * kPi;
  constexpr double kTol = 1e-12;
  // Fast path: q itself is the representation nearest ref, and it fits.
  if (q >= lo - kTol && q <= hi + kTol && std::fabs(q - ref) <= kPi) {
    if (fits) *fits = true;
    return q;
  }
  const double k_near = std::round((ref - q) / kTwoPi);
  const double k_lo = std::ceil((lo - kTol - q) / kTwoPi);
  const double k_hi = std::floor((hi + kTol - q) / kTwoPi);
  if (k_lo > k_hi) {
    if (fits) *fits = false;
    return q + kTwoPi * k_near;
  }
  if (fits) *fits = true;
  const double k = k_near < k_lo ? k_lo : (k_near > k_hi ? k_hi : k_near);
  return q + kTwoPi * k;
}

// Closed form. Notation: theta_i = q_i + offset_i, frame 0 = DH base (world = Rx(pi) frame 0).
//  Wrist centre c = origin of frames 4 and 5 (a4 = a5 = d5 = 0). The flange is d6 along z5 from it,
//  and z5 in flange coordinates is Rx(-alpha6) e_z = (0, sin alpha6, cos alpha6) (= -z6 here), so
//  c = p_flange - d6 R_flange (0, sa6, ca6) = p_flange - 0.095 z_flange for the Smart SiX.
//  Joint 1: frame 1 has x1 = (c1, s1, 0), y1 = z0, z1 = (s1, -c1, 0), origin (a1 c1, a1 s1, d1), so
//  the wrist centre lies in the plane z1 . (c - o1) = 0: theta1 = atan2(c0y, c0x) (+ pi).
//  Joints 2, 3 (alpha2 = pi, alpha3 = -pi/2, d2 = d3 = 0): in frame 1,
//    (X, Y) = a2 e(theta2) + L3 e(theta2 + phi),  e(x) = (cos x, sin x),
//    L3 = hypot(a3, d4), phi = beta - theta3, beta = atan2(-d4, a3),
//  a planar two-link arm: cos(phi) = (X^2 + Y^2 - a2^2 - L3^2) / (2 a2 L3).
//  Wrist (alpha4 = -pi/2, alpha5 = pi/2, alpha6 = pi): R_36 = Rz(th4) Ry(th5) Rz(th6) Rx(pi), i.e.
//  M = R_36 Rx(pi) is a ZYZ Euler matrix: th5 = atan2(+-sqrt(M02^2 + M12^2), M22),
//  th4 = atan2(+-M12, +-M02), th6 = atan2(+-M21, -+M20).
namespace {

// Unverified closed-form candidates (up to 8): joints, branch bits, within-limits flags.
struct Candidates {
  std::array<Joints, kMaxBranches> q;
  std::array<uint8_t, kMaxBranches> branch;
  std::array<bool, kMaxBranches> in_limits;
  int count = 0;
};

void ik_candidates(const KinParams& kp, const DhTrig& t, const Pose& T, const Joints& q_near, Candidates& out) {
  out.count = 0;
  const double d1 = kp.d_m[0], a1 = kp.a_m[0], a2 = kp.a_m[1], a3 = kp.a_m[2], d4 = kp.d_m[3],
               d6 = kp.d_m[5];
  const Vec3 z5_in_6(0.0, t.sa[5], t.ca[5]);
  const Vec3 c_w = T.p - d6 * (T.R * z5_in_6);
  // World -> DH base frame 0: Rx(pi) is its own inverse.
  const Vec3 c0(c_w.x(), -c_w.y(), -c_w.z());
  const Mat3 R06 = detail::base_frame().R * T.R;

  const double L3 = std::sqrt(a3 * a3 + d4 * d4);
  const double beta = std::atan2(-d4, a3);
  const double cb = a3 / L3, sb = -d4 / L3;  // cos, sin of beta
  const double r = std::sqrt(c0.x() * c0.x() + c0.y() * c0.y());
  double th1_base, c1_base, s1_base;
  if (r < 1e-12) {
    th1_base = q_near[0] + kp.offset_rad[0];  // shoulder singularity: J1 free, keep it
    c1_base = std::cos(th1_base);
    s1_base = std::sin(th1_base);
  } else {
    th1_base = std::atan2(c0.y(), c0.x());
    c1_base = c0.x() / r;
    s1_base = c0.y() / r;
  }

  for (int sh = 0; sh < 2; ++sh) {
    const double th1 = th1_base + (sh ? kPi : 0.0);
    const double c1 = sh ? -c1_base : c1_base, s1 = sh ? -s1_base : s1_base;
    const double X = c1 * c0.x() + s1 * c0.y() - a1;
    const double Y = c0.z() - d1;
    const double D = (X * X + Y * Y - a2 * a2 - L3 * L3) / (2.0 * a2 * L3);
    if (!(std::fabs(D) <= 1.0 + 1e-10)) continue;  // out of reach for this shoulder (or NaN)
    const double cphi = clampd(D, -1.0, 1.0);
    const double sphi0 = std::sqrt(1.0 - cphi * cphi);
    const double phi0 = std::atan2(sphi0, cphi);
    const double psi = std::atan2(Y, X);
    const double rho = std::sqrt(X * X + Y * Y);
    const double cA = rho > 0.0 ? X / rho : 1.0, sA = rho > 0.0 ? Y / rho : 0.0;
    // Frame 1 (joint 1 only), shared by both elbows.
    Pose T1;
    detail::apply_dh_cs(T1, c1, s1, d1, a1, t.ca[0], t.sa[0]);
    for (int el = 0; el < 2; ++el) {
      const double phi = el ? -phi0 : phi0;
      const double sphi = el ? -sphi0 : sphi0;
      // th2 = psi - atan2(L3 sin phi, a2 + L3 cos phi); th3 = beta - phi (cos / sin by angle sums).
      const double bx = a2 + L3 * cphi, by = L3 * sphi;
      const double bn = std::sqrt(bx * bx + by * by);
      const double cB = bn > 0.0 ? bx / bn : 1.0, sB = bn > 0.0 ? by / bn : 0.0;
      const double th2 = psi - std::atan2(by, bx);
      const double th3 = beta - phi;
      const double c2 = cA * cB + sA * sB, s2 = sA * cB - cA * sB;
      const double c3 = cb * cphi + sb * sphi, s3 = sb * cphi - cb * sphi;
      // Orientation of frame 3.
      Pose T3 = T1;  // in frame 0 (identity base)
      detail::apply_dh_cs(T3, c2, s2, kp.d_m[1], a2, t.ca[1], t.sa[1]);
      detail::apply_dh_cs(T3, c3, s3, kp.d_m[2], a3, t.ca[2], t.sa[2]);
      Mat3 M = T3.R.transpose() * R06;
      M.col(1) = -M.col(1);  // * Rx(pi): negate columns y and z
      M.col(2) = -M.col(2);
      const double s5 = std::sqrt(M(0, 2) * M(0, 2) + M(1, 2) * M(1, 2));
      double w4 = 0.0, w5 = 0.0, w6 = 0.0;  // the non-flipped wrist
      if (s5 < 1e-12) {
        // Wrist singularity: only th4 + th6 (c5 = 1) or th4 - th6 (c5 = -1) is fixed; keep J4.
        w4 = q_near[3] + kp.offset_rad[3];
        if (M(2, 2) > 0.0) {
          w5 = 0.0;
          w6 = std::atan2(M(1, 0), M(0, 0)) - w4;
        } else {
          w5 = kPi;
          w6 = w4 - std::atan2(-M(1, 0), -M(0, 0));
        }
      } else {
        w5 = std::atan2(s5, M(2, 2));
        w4 = std::atan2(M(1, 2), M(0, 2));
        w6 = std::atan2(M(2, 1), -M(2, 0));
      }
      for (int wr = 0; wr < 2; ++wr) {
        // Flipped wrist: Rz(th4 + pi) Ry(-th5) Rz(th6 + pi) = Rz(th4) Ry(th5) Rz(th6).
        const double th4 = wr ? w4 + kPi : w4;
        const double th5 = wr ? -w5 : w5;
        const double th6 = wr ? w6 + kPi : w6;
        const double th[6] = {th1, th2, th3, th4, th5, th6};
        Joints q;
        bool lim = true;
        for (int i = 0; i < kJoints; ++i) {
          bool fits = true;
          q[i] = unwrap_near(th[i] - kp.offset_rad[i], q_near[i], kp.q_min_rad[i], kp.q_max_rad[i], &fits);
          lim = lim && fits;
        }
        if (!all_finite(q)) continue;
        const int k = out.count++;
        out.q[k] = q;
        out.branch[k] = static_cast<uint8_t>((sh ? kShoulderBack : 0) | (el ? kElbowNeg : 0) |
                                             (wr ? kWristFlip : 0));
        out.in_limits[k] = lim;
      }
    }
  }
}

// Forward-kinematics check of one candidate.
bool verify(const KinParams& kp, const DhTrig& t, const Pose& T, const Joints& q, double& ep, double& er) {
  detail::residual(detail::fk_flange(kp, t, q), T, ep, er);
  return ep <= kIkResidualTol && er <= kIkResidualTol;
}

bool pose_ok(const Pose& T, const Joints& q_near) {
  return all_finite(T.p) && all_finite(T.R) && all_finite(q_near);
}

}  // namespace

int ik_branches(const KinParams& kp, const Pose& T, const Joints& q_near, IkBranches& out) {
  out.count = 0;
  if (!pose_ok(T, q_near)) return 0;
  const DhTrig t = detail::make_trig(kp);
  Candidates c;
  ik_candidates(kp, t, T, q_near, c);
  for (int j = 0; j < c.count; ++j) {
    double ep, er;
    if (!verify(kp, t, T, c.q[j], ep, er)) continue;  // off by more than 1e-9: rejected
    const int k = out.count++;
    out.q_rad[k] = c.q[j];
    out.branch[k] = c.branch[j];
    out.in_limits[k] = c.in_limits[j];
    out.err_p_m[k] = ep;
    out.err_r_rad[k] = er;
  }
  return out.count;
}

IkResult ik_nearest(const KinParams& kp, const Pose& T_flange, const Joints& q_near, const Joints& weight,
                    Joints& q_out, uint8_t* branch_out) {
  if (!pose_ok(T_flange, q_near)) return IkResult::unreachable;
  const DhTrig t = detail::make_trig(kp);
  Candidates c;
  ik_candidates(kp, t, T_flange, q_near, c);
  // Candidates in order of weighted distance; the first in-limits one that passes the FK check wins
  // (so usually one FK evaluation instead of eight). Any verified one means reachable.
  std::array<double, kMaxBranches> dist;
  std::array<int, kMaxBranches> order;
  for (int k = 0; k < c.count; ++k) {
    dist[k] = (weight.array() * (c.q[k] - q_near).array().square()).sum();
    order[k] = k;
  }
  for (int i = 1; i < c.count; ++i)  // insertion sort, at most 8
    for (int j = i; j > 0 && dist[order[j]] < dist[order[j - 1]]; --j) std::swap(order[j], order[j - 1]);
  for (int i = 0; i < c.count; ++i) {
    const int k = order[i];
    if (!c.in_limits[k]) continue;
    double ep, er;
    if (!verify(kp, t, T_flange, c.q[k], ep, er)) continue;
    q_out = c.q[k];
    if (branch_out) *branch_out = c.branch[k];
    return IkResult::ok;
  }
  for (int k = 0; k < c.count; ++k) {
    double ep, er;
    if (!c.in_limits[k] && verify(kp, t, T_flange, c.q[k], ep, er)) return IkResult::out_of_limits;
  }
  return IkResult::unreachable;
}

}  // namespace kin
}  // namespace wtp
