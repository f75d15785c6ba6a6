// Forward kinematics, Jacobian and closed-form inverse kinematics of the
// COMAU Smart SiX (CONTRACT section 5). See include/wtp/kin.hpp.
#include "wtp/kin.hpp"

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
    t.ca[i] = snap(std::cos(kp.alpha_rad[i]));
    t.sa[i] = snap(std::sin(kp.alpha_rad[i]));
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
  const double c = std::cos(theta), s = std::sin(theta);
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

Pose jacobian(const KinParams& kp, const DhTrig& t, const Joints& q, const Pose& off, Mat6& J) {
  std::array<Pose, 7> f;
  fk_frames(kp, t, q, f);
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
int ik_branches(const KinParams& kp, const Pose& T, const Joints& q_near, IkBranches& out) {
  out.count = 0;
  if (!all_finite(T.p) || !all_finite(T.R) || !all_finite(q_near)) return 0;
  const DhTrig t = detail::make_trig(kp);
  const double d1 = kp.d_m[0], a1 = kp.a_m[0], a2 = kp.a_m[1], a3 = kp.a_m[2], d4 = kp.d_m[3],
               d6 = kp.d_m[5];
  const Vec3 z5_in_6(0.0, t.sa[5], t.ca[5]);
  const Vec3 c_w = T.p - d6 * (T.R * z5_in_6);
  // World -> DH base frame 0: Rx(pi) is its own inverse.
  const Vec3 c0(c_w.x(), -c_w.y(), -c_w.z());
  const Mat3 R06 = detail::base_frame().R * T.R;

  const double L3 = std::hypot(a3, d4);
  const double beta = std::atan2(-d4, a3);
  const double r = std::hypot(c0.x(), c0.y());
  double th1_base;
  if (r < 1e-12) {
    th1_base = q_near[0] + kp.offset_rad[0];  // shoulder singularity: J1 free, keep it
  } else {
    th1_base = std::atan2(c0.y(), c0.x());
  }

  for (int sh = 0; sh < 2; ++sh) {
    const double th1 = th1_base + (sh ? kPi : 0.0);
    const double c1 = std::cos(th1), s1 = std::sin(th1);
    const double X = c1 * c0.x() + s1 * c0.y() - a1;
    const double Y = c0.z() - d1;
    const double D = (X * X + Y * Y - a2 * a2 - L3 * L3) / (2.0 * a2 * L3);
    if (!(std::fabs(D) <= 1.0 + 1e-10)) continue;  // out of reach for this shoulder (or NaN)
    const double Dc = clampd(D, -1.0, 1.0);
    const double phi0 = std::acos(Dc);
    for (int el = 0; el < 2; ++el) {
      const double phi = el ? -phi0 : phi0;
      const double th2 = std::atan2(Y, X) - std::atan2(L3 * std::sin(phi), a2 + L3 * std::cos(phi));
      const double th3 = beta - phi;
      // Orientation of frame 3.
      Pose T3;  // in frame 0 (identity base)
      detail::apply_dh(T3, th1, d1, a1, t.ca[0], t.sa[0]);
      detail::apply_dh(T3, th2, kp.d_m[1], a2, t.ca[1], t.sa[1]);
      detail::apply_dh(T3, th3, kp.d_m[2], a3, t.ca[2], t.sa[2]);
      Mat3 M = T3.R.transpose() * R06;
      M.col(1) = -M.col(1);  // * Rx(pi): negate columns y and z
      M.col(2) = -M.col(2);
      const double s5 = std::hypot(M(0, 2), M(1, 2));
      for (int wr = 0; wr < 2; ++wr) {
        double th4, th5, th6;
        if (s5 < 1e-12) {
          // Wrist singularity: only th4 + th6 (c5 = 1) or th4 - th6 (c5 = -1) is fixed; keep J4.
          th4 = q_near[3] + kp.offset_rad[3] + (wr ? kPi : 0.0);
          if (M(2, 2) > 0.0) {
            th5 = 0.0;
            th6 = std::atan2(M(1, 0), M(0, 0)) - th4;
          } else {
            th5 = kPi;
            th6 = th4 - std::atan2(-M(1, 0), -M(0, 0));
          }
          if (wr) th5 = -th5;
        } else if (!wr) {
          th5 = std::atan2(s5, M(2, 2));
          th4 = std::atan2(M(1, 2), M(0, 2));
          th6 = std::atan2(M(2, 1), -M(2, 0));
        } else {
          th5 = std::atan2(-s5, M(2, 2));
          th4 = std::atan2(-M(1, 2), -M(0, 2));
          th6 = std::atan2(-M(2, 1), M(2, 0));
        }
        const double th[6] = {th1, th2, th3, th4, th5, th6};
        Joints q;
        bool lim = true;
        for (int i = 0; i < kJoints; ++i) {
          bool fits = true;
          q[i] = unwrap_near(th[i] - kp.offset_rad[i], q_near[i], kp.q_min_rad[i], kp.q_max_rad[i], &fits);
          lim = lim && fits;
        }
        // Check by forward kinematics.
        const Pose Tq = detail::fk_flange(kp, t, q);
        double ep, er;
        detail::residual(Tq, T, ep, er);
        if (!(ep <= kIkResidualTol && er <= kIkResidualTol)) continue;
        const int k = out.count++;
        out.q_rad[k] = q;
        out.branch[k] = static_cast<uint8_t>((sh ? kShoulderBack : 0) | (el ? kElbowNeg : 0) |
                                             (wr ? kWristFlip : 0));
        out.in_limits[k] = lim;
        out.err_p_m[k] = ep;
        out.err_r_rad[k] = er;
      }
    }
  }
  return out.count;
}

IkResult ik_nearest(const KinParams& kp, const Pose& T_flange, const Joints& q_near, const Joints& weight,
                    Joints& q_out, uint8_t* branch_out) {
  IkBranches br;
  if (ik_branches(kp, T_flange, q_near, br) == 0) return IkResult::unreachable;
  int best = -1;
  double best_d = 0.0;
  for (int k = 0; k < br.count; ++k) {
    if (!br.in_limits[k]) continue;
    const double d = (weight.array() * (br.q_rad[k] - q_near).array().square()).sum();
    if (best < 0 || d < best_d) {
      best = k;
      best_d = d;
    }
  }
  if (best < 0) return IkResult::out_of_limits;
  q_out = br.q_rad[best];
  if (branch_out) *branch_out = br.branch[best];
  return IkResult::ok;
}

}  // namespace kin
}  // namespace wtp
