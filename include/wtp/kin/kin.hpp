// Layer 2: kinematics of the COMAU Smart SiX 6-1.4 (board/robot.md).
// Forward kinematics of the flange and of any frame rigidly attached to it,
// the geometric Jacobian, the closed-form inverse kinematics of the
// spherical-wrist arm (8 branches) and the 500 Hz differential step used by the
// admittance slot (damped least squares near singularities, closed-form
// re-anchoring elsewhere, joint position / speed / acceleration limits).
// Pure: no I/O, no clock, no heap, no exceptions, fixed-size Eigen only.
#pragma once
#include <array>
#include <cstdint>

#include "wtp/math/math.hpp"

namespace wtp {
namespace kin {

constexpr int kJoints = 6;        ///< number of joints
constexpr int kMaxBranches = 8;   ///< closed-form branches: shoulder x elbow x wrist

/// Degrees to radians.
constexpr double deg_to_rad(double deg) { return deg * kPi / 180.0; }

/// Joint vector from six values (same unit as given).
inline Joints make_joints(double j1, double j2, double j3, double j4, double j5, double j6) {
  Joints q;
  q << j1, j2, j3, j4, j5, j6;
  return q;
}

/// Robot model: standard DH rows (A_i = Rz(q_i + offset_i) Tz(d_i) Tx(a_i) Rx(alpha_i)),
/// base rotated by pi about world x, and the joint limits. Defaults: board/robot.md.
/// The closed-form IK assumes this family: d2 = d3 = d5 = 0, a4 = a5 = a6 = 0,
/// alpha = (pi/2, pi, -pi/2, -pi/2, pi/2, pi); the lengths may change (calibration).
struct KinParams {
  std::array<double, 6> d_m{{-0.450, 0.0, 0.0, -0.6471, 0.0, -0.095}};       ///< DH d_i, m
  std::array<double, 6> a_m{{0.150, 0.590, 0.130, 0.0, 0.0, 0.0}};           ///< DH a_i, m
  std::array<double, 6> alpha_rad{{kPi / 2, kPi, -kPi / 2, -kPi / 2, kPi / 2, kPi}};  ///< DH alpha_i
  std::array<double, 6> offset_rad{{0.0, -kPi / 2, kPi / 2, 0.0, 0.0, kPi}};  ///< theta_i = q_i + offset_i
  /// Lower joint limits, rad (J1 -170, J2 -85, J3 -170, J4 -210, J5 -130, J6 -2700 deg).
  Joints q_min_rad = make_joints(deg_to_rad(-170), deg_to_rad(-85), deg_to_rad(-170), deg_to_rad(-210),
                                 deg_to_rad(-130), deg_to_rad(-2700));
  /// Upper joint limits, rad (J1 170, J2 155, J3 0, J4 210, J5 130, J6 2700 deg).
  Joints q_max_rad = make_joints(deg_to_rad(170), deg_to_rad(155), deg_to_rad(0), deg_to_rad(210),
                                 deg_to_rad(130), deg_to_rad(2700));
  /// Max joint speeds, rad/s (140, 160, 170, 450, 375, 550 deg/s), > 0.
  Joints dq_max_radps = make_joints(deg_to_rad(140), deg_to_rad(160), deg_to_rad(170), deg_to_rad(450),
                                    deg_to_rad(375), deg_to_rad(550));
  /// Max joint accelerations, rad/s^2 (20, 20, 20, 35, 45, 45), > 0.
  Joints ddq_max_radps2 = make_joints(20, 20, 20, 35, 45, 45);
};

// ---------------------------------------------------------------------------
// Forward kinematics and Jacobian
// ---------------------------------------------------------------------------

/// Flange pose (DH frame 6) in the world: Rx(pi) * prod_i A_i(q_i + offset_i). q in rad, any value.
Pose fk_flange(const KinParams& kp, const Joints& q_rad);

/// Pose in the world of a frame attached to the flange (flange_T_frame: sensor, grasp point, TCP).
Pose fk(const KinParams& kp, const Joints& q_rad, const Pose& flange_T_frame);

/// World poses of the DH frames 0..6 (frame 0 = base after Rx(pi); frame 6 = flange).
void fk_frames(const KinParams& kp, const Joints& q_rad, std::array<Pose, 7>& frames);

/// Geometric Jacobian at the origin of a frame attached to the flange, world frame:
/// rows 0-2 linear velocity of the frame origin (m/s per rad/s), rows 3-5 angular velocity.
/// Returns that frame's world pose.
Pose jacobian(const KinParams& kp, const Joints& q_rad, const Pose& flange_T_frame, Mat6& J);

/// Geometric Jacobian at the flange origin (as jacobian() with the identity offset).
Pose jacobian_flange(const KinParams& kp, const Joints& q_rad, Mat6& J);

/// Flange pose that puts the attached frame (flange_T_frame) at world pose T_frame.
inline Pose flange_from_frame(const Pose& T_frame, const Pose& flange_T_frame) {
  return T_frame * flange_T_frame.inverse();
}

/// The same rigid-body twist [v; w] (world frame) referred from point from_p to point to_p (m):
/// v_to = v_from + w x (to_p - from_p), w unchanged.
inline Vec6 twist_at(const Vec6& twist, const Vec3& from_p, const Vec3& to_p) {
  Vec6 t = twist;
  t.head<3>() += twist.tail<3>().cross(to_p - from_p);
  return t;
}

/// Pose error [p_b - p_a; rotation vector of R_b R_a^T] (world frame): the twist that moves a to b in 1 s.
Vec6 pose_error(const Pose& a, const Pose& b);

// ---------------------------------------------------------------------------
// Closed-form inverse kinematics
// ---------------------------------------------------------------------------

/// Branch bits of a closed-form solution.
enum BranchBits : uint8_t {
  kShoulderBack = 1,  ///< theta1 = atan2(y, x) + pi (wrist centre behind the shoulder)
  kElbowNeg = 2,      ///< the other elbow (phi = -acos), see src/kin/kin.cpp
  kWristFlip = 4,     ///< q5 of the other sign (q4 + pi, q6 + pi)
};

/// All closed-form solutions of one flange pose.
struct IkBranches {
  std::array<Joints, kMaxBranches> q_rad;   ///< solutions, J4/J6 (and J1..J5) unwrapped near q_near
  std::array<uint8_t, kMaxBranches> branch; ///< BranchBits of each solution
  std::array<bool, kMaxBranches> in_limits; ///< all six joints within [q_min, q_max]
  std::array<double, kMaxBranches> err_p_m;   ///< FK position residual of each solution, m
  std::array<double, kMaxBranches> err_r_rad; ///< FK orientation residual of each solution, rad
  int count = 0;                              ///< number of valid solutions (0..8)
};

/// Largest FK residual accepted for a closed-form solution (m and rad).
constexpr double kIkResidualTol = 1e-9;

/// Every closed-form solution of the flange pose T_flange, each checked by forward kinematics
/// (residual <= kIkResidualTol in position and orientation, else dropped). Each joint is moved by
/// multiples of 2 pi to the value nearest q_near_rad within its range (or nearest q_near when no
/// multiple fits: then in_limits is false). At a shoulder / wrist singularity q_near fixes the free
/// angle (J1 resp. J4). Returns count (0 = unreachable or non-finite input).
int ik_branches(const KinParams& kp, const Pose& T_flange, const Joints& q_near_rad, IkBranches& out);

/// Outcome of ik_nearest.
enum class IkResult : uint8_t {
  ok = 0,             ///< a solution within the joint limits was found
  out_of_limits = 1,  ///< the pose is reachable, but only outside the joint limits
  unreachable = 2,    ///< no solution (outside the workspace) or non-finite input
};

/// The in-limits branch nearest q_near (weighted squared distance sum w_i (q_i - q_near_i)^2,
/// w_i >= 0). q_out is written only on ok; branch_out (optional) gets its BranchBits.
IkResult ik_nearest(const KinParams& kp, const Pose& T_flange, const Joints& q_near_rad,
                    const Joints& weight, Joints& q_out_rad, uint8_t* branch_out = nullptr);

/// Joint q moved by a multiple of 2 pi to the value nearest ref inside [lo, hi] (tolerance 1e-12);
/// when no multiple fits, the value nearest ref and *fits = false.
double unwrap_near(double q, double ref, double lo, double hi, bool* fits);

// ---------------------------------------------------------------------------
// Differential step for the 500 Hz loop
// ---------------------------------------------------------------------------

/// Parameters of ik_step. Defaults tuned for the Smart SiX at 500 Hz.
struct IkParams {
  KinParams kin;  ///< robot model and limits
  /// Branch distance weights w_i (>= 0) for the closed-form choice.
  Joints weight = make_joints(1.0, 1.0, 1.0, 0.5, 0.5, 0.5);
  /// Smallest singular value of the flange Jacobian below which damping starts (> 0; m/rad mix).
  double sigma_damp = 0.05;
  /// Damping at sigma_min = 0 (>= 0): lambda^2 = lambda_max^2 (1 - (sigma_min/sigma_damp)^2).
  double lambda_max = 0.05;
  /// Damping used when joints blocked at a limit are taken out of the solve (> 0).
  double lambda_fixed = 1e-3;
  /// Re-anchor on the closed form only when sigma_min >= sigma_anchor (>= 0).
  double sigma_anchor = 0.05;
  /// ... and the nearest branch is within this of the DLS result (max |dq_i| over joints, rad).
  double anchor_tol_rad = 0.02;
  /// The references stop this far inside each joint limit, rad (>= 0).
  double limit_margin_rad = deg_to_rad(0.5);
  /// Fraction (0, 1] of ddq_max used for the braking bound in front of a limit (capped at 8/9: above,
  /// the last braking steps could need more than ddq_max).
  double brake_fraction = 0.8;
};

/// Inputs of one step.
struct IkInputs {
  Joints q_prev_rad = Joints::Zero();     ///< previous joint reference, rad
  Joints dq_prev_radps = Joints::Zero();  ///< previous joint velocity reference, rad/s
  /// Flange target pose at the end of the step (has_target); R is re-orthonormalised, and one off
  /// SO(3) by more than 1e-6 is refused as invalid (status non_finite).
  Pose target;
  /// Flange twist [v (m/s) of the flange origin; w (rad/s)], world frame, at the target: the
  /// feed-forward. Leave it zero only for a target at rest (a moving target without it lags by
  /// about v^2 / (2 a)). With has_target false it is the command itself.
  Vec6 twist = Vec6::Zero();
  bool has_target = true;                 ///< false: target = FK(q_prev) moved by twist * dt
  bool keep_linearisation = false;        ///< true: IkState::lin keeps this step's Jacobian (else it is left invalid)
  double dt_s = 0.002;                    ///< step, s (> 0)
};

/// How the unconstrained solution was obtained.
enum class IkMode : uint8_t { closed_form = 0, dls = 1 };

/// Result of a step, worst first: non_finite > joint_limit > no_solution > limited > ok.
enum class IkStatus : uint8_t {
  ok = 0,           ///< target tracked, no limit active
  limited = 1,      ///< a joint limit, speed or acceleration bound (or damping lag) shaped the step
  no_solution = 2,  ///< target outside the workspace (Fault::ik); q_ref is the best-effort damped step
  joint_limit = 3,  ///< q_prev outside the joint limits: no admissible motion; q_ref = q_prev, dq_ref = 0
  non_finite = 4,   ///< an input was not finite / not a rotation (or the solve failed): q_ref held, dq_ref = 0
};

/// The linearisation of the latest step at its q_prev (what the edges of guiding reuse): the
/// flange Jacobian and the eigen-decomposition of J^T J = V diag(sigma^2) V^T.
struct IkLinearisation {
  bool valid = false;                 ///< set by a step that got past the input checks
  Joints q_rad = Joints::Zero();      ///< the joints it was taken at, rad
  Pose flange{};                      ///< flange pose there (world)
  Vec3 shoulder = Vec3::Zero();       ///< origin of DH frame 1 (on axis 2) there, world
  Vec3 wrist = Vec3::Zero();          ///< the wrist centre (origin of DH frame 4) there, world
  Mat6 J = Mat6::Zero();              ///< geometric flange Jacobian (world; rows v, w)
  Mat6 V = Mat6::Identity();          ///< eigenvectors of J^T J (columns)
  Vec6 sigma2 = Vec6::Zero();         ///< its eigenvalues sigma_i^2 (>= 0, ascending)
};

/// State kept between steps.
struct IkState {
  Joints q_last_rad = Joints::Zero();  ///< last finite reference (held on non-finite input)
  bool valid = false;                  ///< q_last_rad has been set
  uint8_t branch = 0;                  ///< BranchBits of the last closed-form anchor
  IkLinearisation lin{};               ///< the latest step's Jacobian and its decomposition
};

/// Outputs of one step.
struct IkOutputs {
  Joints q_ref_rad = Joints::Zero();     ///< joint reference, rad, always within the limits (except joint_limit)
  Joints dq_ref_radps = Joints::Zero();  ///< (q_ref - q_prev)/dt, rad/s, |dq_i| <= dq_max_i
  double manipulability = 0.0;           ///< |det J| of the flange Jacobian at q_prev (>= 0)
  double sigma_min = 0.0;                ///< smallest singular value of that Jacobian (>= 0)
  double lambda = 0.0;                   ///< damping used (>= 0)
  double err_p_m = 0.0;                  ///< |target position - FK(q_ref)|, m
  double err_r_rad = 0.0;                ///< target orientation error at q_ref, rad
  IkMode mode = IkMode::closed_form;     ///< closed_form: anchored on the closed form; dls otherwise
  IkStatus status = IkStatus::ok;        ///< see IkStatus
  uint8_t blocked_mask = 0;              ///< bit i: joint i+1 held back by its position limit
  /// Fraction of the wanted joint velocity kept by the speed / acceleration / position bounds, [0, 1]
  /// (the uniform factor when the path was kept).
  double speed_scale = 1.0;
};

/// How bound_into brought a joint velocity into its admissible intervals.
enum class BoundStage : uint8_t {
  inside = 0,         ///< already admissible: unchanged
  path_scaled = 1,    ///< the path_mask joints scaled by one factor in [0, 1]: joint-space direction kept
  change_scaled = 2,  ///< the change from dq_prev scaled by one factor in [0, 1): acceleration direction kept
  per_joint = 3,      ///< each joint clamped into its own interval: direction lost
};

/// Admissible velocity of each joint (rad/s) for one step of dt_s from q_rad after dq_prev_radps:
/// [lo_p, hi_p] is the position envelope (largest speed that still stops limit_margin inside the
/// limit braking at brake_fraction * ddq_max, the fraction capped at 8/9; contains 0), and
/// [lo, hi] the intersection of the envelope, [-dq_max, dq_max] and [dq_prev -+ ddq_max dt].
/// Whenever dq_prev was itself admissible one step earlier (every ik_step reference is), that
/// intersection is not empty. Otherwise lo = hi = the value of envelope-and-speed nearest the
/// acceleration interval (priority: position > speed > acceleration).
void joint_bounds(const IkParams& p, const Joints& q_rad, const Joints& dq_prev_radps, double dt_s,
                  Joints& lo_p, Joints& hi_p, Joints& lo, Joints& hi);

/// Moves dq (rad/s) into [lo, hi] (from joint_bounds) on every joint: (a) the joints of path_mask
/// (bit i = joint i+1) scaled by the largest common factor in [0, 1] that fits, when the others are
/// already inside; else (b) dq_prev + t (dq - dq_prev) with the largest t in [0, 1] that fits; else
/// (c) each joint clamped. kept (optional) gets the fraction of the wanted dq that was kept, [0, 1].
/// Inputs finite. A governor that rescales ik_step's dq afterwards can pass its result through this
/// (with joint_bounds of the same q_prev, dq_prev) to keep the acceleration bound.
BoundStage bound_into(const Joints& dq_prev_radps, const Joints& lo, const Joints& hi, uint8_t path_mask,
                      Joints& dq, double* kept = nullptr);

/// Resets the state to a known joint reference.
void ik_reset(IkState& st, const Joints& q_rad);

/// The linearisation at joints q_rad without a step (joint-space guiding, which runs no inverse
/// kinematics): flange pose and Jacobian, the origins of DH frames 1 and 4, the decomposition of
/// J^T J. lin.valid is false when q_rad is not finite.
void linearise(const KinParams& kp, const Joints& q_rad, IkLinearisation& lin);

/// One 500 Hz step: joint reference that moves the flange from FK(q_prev) to the target.
/// Damped least squares on the pose error (damping grows as sigma_min falls), re-anchored on the
/// nearest closed-form branch when well conditioned; the part of the step beyond the feed-forward
/// (a lag) is caught up at most at the braking speed sqrt(2 a |lag|); then the limits (joint_bounds):
/// a joint whose step would cross its position envelope (braking bound ~sqrt(2 a d) in front of the
/// limit, planned with that joint's own deceleration) brakes alone and its direction leaves the
/// solve, the free joints are re-solved for the same twist; then speed and acceleration together
/// (bound_into: the free joints scaled by one factor, else the velocity change scaled, else per
/// joint; the target is then lagged, status limited). Every reference keeps, on every joint,
/// |dq_ref| <= dq_max, |dq_ref - dq_prev| <= ddq_max dt and q_ref within the limits, as long as
/// dq_prev is ik_step's previous reference (or any admissible one); priority otherwise: position >
/// speed > acceleration. A hold (non_finite, joint_limit) sets dq_ref = 0 outright.
void ik_step(const IkParams& p, const IkInputs& in, IkState& st, IkOutputs& out);

}  // namespace kin
}  // namespace wtp
