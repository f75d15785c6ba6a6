// Layer 3 (simulated cell): the planes of a scenario's `surfaces` as the tool
// tip feels them (config/scenario.md "Surfaces"). Pure, allocation-free.
#pragma once
#include <vector>

#include "wtp/config/scenario.hpp"
#include "wtp/math/math.hpp"

namespace wtp {
namespace sim {

/// Tangential speed (m/s) below which the Coulomb friction is scaled down
/// linearly to zero (a smooth sign(): no chattering at rest).
constexpr double kFrictionSmoothing_mps = 1e-3;

/// The force the surfaces put on the tool tip.
struct ContactForce {
  Vec3 f_world_n = Vec3::Zero();  ///< total force on the TCP, world, N
  double normal_n = 0.0;          ///< sum of the normal reactions, N (>= 0)
  double depth_m = 0.0;           ///< deepest penetration of any plane, m (>= 0)
};

/// Force on a TCP at p (m, world) moving at v (m/s, world): for every plane it
/// is behind by depth d = (point - p) . n > 0, the reaction stiffness d n plus
/// the friction -friction x stiffness d x v_t / max(|v_t|, kFrictionSmoothing_mps)
/// (v_t the velocity in the plane). Zero when it touches nothing.
ContactForce surface_contact(const std::vector<SurfaceSpec>& planes, const Vec3& p, const Vec3& v);

}  // namespace sim
}  // namespace wtp
