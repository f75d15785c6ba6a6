// The simulated surfaces (wtp/sim/contact.hpp): a static press against its
// closed form, the friction's direction and magnitude, its smoothing at rest.
#include <gtest/gtest.h>

#include "wtp/sim/contact.hpp"

using namespace wtp;

namespace {

SurfaceSpec table(double z, double k, double mu) {
  SurfaceSpec s;
  s.point = Vec3(0.3, -0.2, z);
  s.normal = Vec3(0, 0, 1);
  s.stiffness_npm = k;
  s.friction = mu;
  return s;
}

}  // namespace

TEST(SurfaceContact, StaticPressIsStiffnessTimesDepth) {
  const std::vector<SurfaceSpec> p{table(0.5, 20000.0, 0.3)};
  // 0.75 mm below the table, at rest: 20000 N/m x 0.00075 m = 15 N up, no friction.
  const sim::ContactForce c = sim::surface_contact(p, Vec3(1.0, 0.4, 0.49925), Vec3::Zero());
  EXPECT_NEAR(c.f_world_n.z(), 15.0, 1e-9);
  EXPECT_NEAR(c.f_world_n.head<2>().norm(), 0.0, 1e-12);
  EXPECT_NEAR(c.normal_n, 15.0, 1e-9);
  EXPECT_NEAR(c.depth_m, 0.00075, 1e-12);
}

TEST(SurfaceContact, NothingAboveThePlane) {
  const std::vector<SurfaceSpec> p{table(0.5, 20000.0, 0.3)};
  const sim::ContactForce c = sim::surface_contact(p, Vec3(1.0, 0.4, 0.5001), Vec3(0.1, 0, -0.1));
  EXPECT_EQ(c.f_world_n, Vec3::Zero());
  EXPECT_EQ(c.depth_m, 0.0);
}

TEST(SurfaceContact, TiltedPlaneReactsAlongItsNormal) {
  SurfaceSpec s = table(0.0, 5000.0, 0.0);
  s.point = Vec3::Zero();
  s.normal = Vec3(1, 0, 1).normalized();
  // 2 mm behind the plane along its normal.
  const Vec3 x = -0.002 * s.normal + Vec3(0, 0.3, 0);
  const sim::ContactForce c = sim::surface_contact({s}, x, Vec3::Zero());
  EXPECT_NEAR((c.f_world_n - 10.0 * s.normal).norm(), 0.0, 1e-9);
}

TEST(SurfaceContact, CoulombFrictionOpposesSliding) {
  const std::vector<SurfaceSpec> p{table(0.5, 20000.0, 0.3)};
  // Sliding at 50 mm/s along (3, 4)/5 while pressing 15 N (and moving into the table).
  const Vec3 v(0.03, 0.04, -0.01);
  const sim::ContactForce c = sim::surface_contact(p, Vec3(0, 0, 0.49925), v);
  const Vec3 ft(c.f_world_n.x(), c.f_world_n.y(), 0.0);
  EXPECT_NEAR(ft.norm(), 0.3 * 15.0, 1e-9);                       // mu x normal force
  EXPECT_NEAR(ft.normalized().dot(Vec3(-0.6, -0.8, 0)), 1.0, 1e-12);  // against the tangential velocity
  EXPECT_NEAR(c.f_world_n.z(), 15.0, 1e-9);                       // the normal velocity adds nothing
}

TEST(SurfaceContact, FrictionFadesToZeroAtRest) {
  const std::vector<SurfaceSpec> p{table(0.5, 20000.0, 0.5)};
  const Vec3 x(0, 0, 0.49925);  // 15 N
  // Half the smoothing speed: half the Coulomb force, linear through zero (no sign() jump).
  const double vs = 0.5 * sim::kFrictionSmoothing_mps;
  const sim::ContactForce a = sim::surface_contact(p, x, Vec3(vs, 0, 0));
  const sim::ContactForce b = sim::surface_contact(p, x, Vec3(-vs, 0, 0));
  EXPECT_NEAR(a.f_world_n.x(), -0.5 * 0.5 * 15.0, 1e-9);
  EXPECT_NEAR(b.f_world_n.x(), +0.5 * 0.5 * 15.0, 1e-9);
  EXPECT_EQ(sim::surface_contact(p, x, Vec3::Zero()).f_world_n.x(), 0.0);
}

TEST(SurfaceContact, TwoPlanesAddUp) {
  SurfaceSpec wall = table(0.0, 10000.0, 0.0);
  wall.point = Vec3(1.0, 0, 0);
  wall.normal = Vec3(-1, 0, 0);
  const std::vector<SurfaceSpec> p{table(0.5, 20000.0, 0.0), wall};
  const sim::ContactForce c = sim::surface_contact(p, Vec3(1.001, 0, 0.4995), Vec3::Zero());
  EXPECT_NEAR(c.f_world_n.z(), 10.0, 1e-9);
  EXPECT_NEAR(c.f_world_n.x(), -10.0, 1e-9);
  EXPECT_NEAR(c.normal_n, 20.0, 1e-9);
  EXPECT_NEAR(c.depth_m, 0.001, 1e-12);
}
