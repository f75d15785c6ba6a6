// Private helpers of the kinematics module (not part of the public API).
#pragma once
#include "wtp/kin/kin.hpp"

namespace wtp {
namespace kin {
namespace detail {

/// cos and sin of the DH twists, computed once per public call.
struct DhTrig {
  double ca[6];
  double sa[6];
};

DhTrig make_trig(const KinParams& kp);
Pose base_frame();
void apply_dh(Pose& T, double theta, double d, double a, double ca, double sa);
/// As apply_dh with c = cos(theta), s = sin(theta) given.
void apply_dh_cs(Pose& T, double c, double s, double d, double a, double ca, double sa);
Pose fk_flange(const KinParams& kp, const DhTrig& t, const Joints& q);
void fk_frames(const KinParams& kp, const DhTrig& t, const Joints& q, std::array<Pose, 7>& frames);
/// The Jacobian at off; shoulder / wrist (optional) get the origins of DH frames 1 (on axis 2) and 4 (the wrist centre).
Pose jacobian(const KinParams& kp, const DhTrig& t, const Joints& q, const Pose& off, Mat6& J, Vec3* shoulder = nullptr,
              Vec3* wrist = nullptr);
/// Position distance (m) and rotation angle between R_a and R_b (rad), accurate near zero.
void residual(const Pose& a, const Pose& b, double& ep, double& er);

}  // namespace detail
}  // namespace kin
}  // namespace wtp
