// The scenario's surfaces as the tool tip feels them: a linear spring along
// each plane's normal and a smoothed Coulomb friction in the plane.
#include "wtp/sim/contact.hpp"

#include <algorithm>

namespace wtp {
namespace sim {

ContactForce surface_contact(const std::vector<SurfaceSpec>& planes, const Vec3& p, const Vec3& v) {
  ContactForce c;
  for (const SurfaceSpec& s : planes) {
    const double d = (s.point - p).dot(s.normal);
    if (!(d > 0.0)) continue;
    const double fn = s.stiffness_npm * d;
    const Vec3 vt = v - v.dot(s.normal) * s.normal;
    const double vt_n = vt.norm();
    c.f_world_n += fn * s.normal - (s.friction * fn / std::max(vt_n, kFrictionSmoothing_mps)) * vt;
    c.normal_n += fn;
    c.depth_m = std::max(c.depth_m, d);
  }
  return c;
}

}  // namespace sim
}  // namespace wtp
