// The edges of guiding in closed loop (board/robot.md "Edges"): the box against
// the simulated cell on the virtual clock, config/cell.yaml without its walls,
// from the ready pose. The pushes that used to end in `speed_limit` (40 N up)
// and `ik` (30 N forward; sideways at long reach) now meet the reach as a soft
// wall: no fault, the log names the edge, and the arm is judged from the joint
// references sent (forward kinematics computed here): never closer than the
// stop line to full stretch, every joint within its acceleration limit.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <string>

#include "../support/sim_rig.hpp"

namespace wtp {
namespace {

using testsupport::SimRig;

Config no_walls() {
  Config c;
  std::string err;
  const std::string text = testsupport::drop_yaml_block(testsupport::read_text("config/cell.yaml"), "walls:");
  EXPECT_TRUE(testsupport::load_config_text(text, "config/cell.yaml", c, &err)) << err;
  EXPECT_TRUE(c.walls.empty());
  return c;
}

Scenario push(const Vec3& f, double duration) {
  Scenario s;
  s.duration = duration;
  s.initial_joints << 0, 0, -1.5708, 0, 1.5708, 0;
  s.noise.force = 0.05;
  s.noise.torque = 0.002;
  s.enabling.push_back(EnableKey{0.0, Enable::released});
  s.enabling.push_back(EnableKey{0.2, Enable::center});
  s.operator_keys.push_back(OperatorKey{0.0, Vec3::Zero(), Vec3::Zero()});
  s.operator_keys.push_back(OperatorKey{0.5, Vec3::Zero(), Vec3::Zero()});
  s.operator_keys.push_back(OperatorKey{0.7, f, Vec3::Zero()});
  s.source = "test_edges";
  return s;
}

// Full stretch minus the wrist centre's distance from DH frame 1 (the reach's e), from the DH frames.
double reach_e(const Joints& q) {
  const kin::KinParams kp;
  std::array<Pose, 7> f;
  kin::fk_frames(kp, q, f);
  const double full = kp.a_m[1] + std::sqrt(kp.a_m[2] * kp.a_m[2] + kp.d_m[3] * kp.d_m[3]);
  return full - (f[4].p - f[1].p).norm();
}

struct Case {
  const char* name;
  Vec3 force;
  double duration;
};

class EdgesPush : public ::testing::TestWithParam<Case> {};

TEST_P(EdgesPush, MeetsTheReachWithoutAFault) {
  const Case& k = GetParam();
  const Config cfg = no_walls();
  SimRig rig;
  std::string err;
  ASSERT_TRUE(rig.init(cfg, push(k.force, k.duration), 1, nullptr, &err)) << err;
  rig.run();
  const auto& rec = rig.records();
  ASSERT_FALSE(rec.empty());
  const kin::KinParams kp;
  int guiding = 0, at_reach = 0;
  double min_e = 1e9, max_acc = 0;
  for (size_t i = 1; i < rec.size(); ++i) {
    const CycleRecord& r = rec[i];
    EXPECT_EQ(r.fault, Fault::none) << k.name << " t " << r.t;
    EXPECT_EQ(r.faults, 0u) << k.name << " t " << r.t;
    if (r.state != BoxState::guiding) continue;
    ++guiding;
    if (std::strcmp(r.edge, "reach") == 0) ++at_reach;
    min_e = std::min(min_e, reach_e(testsupport::rec_q(r)));
    const Joints ddq = (testsupport::rec_dq(r) - testsupport::rec_dq(rec[i - 1])) / 0.002;
    max_acc = std::max(max_acc, ddq.cwiseAbs().cwiseQuotient(kp.ddq_max_radps2).maxCoeff());
  }
  EXPECT_GT(guiding, int(0.8 * k.duration / 0.002)) << k.name;
  EXPECT_GT(at_reach, 0) << k.name << ": the reach was never met";
  EXPECT_GT(min_e, 0.02 - 5e-4) << k.name << ": past the reach stop line";
  EXPECT_LE(max_acc, 1.0 + 1e-6) << k.name;
  std::printf("[ edges ] %s: %d cycles at the reach, closest %.4f m to full stretch, peak joint acceleration %.2f of "
              "its limit\n",
              k.name, at_reach, min_e, max_acc);
}

INSTANTIATE_TEST_SUITE_P(IssuePushes, EdgesPush,
                         ::testing::Values(Case{"up_40N", Vec3(0, 0, 40), 5.0}, Case{"forward_30N", Vec3(30, 0, 0), 5.0},
                                           Case{"sideways_30N", Vec3(0, 30, 0), 7.0}),
                         [](const ::testing::TestParamInfo<Case>& i) { return std::string(i.param.name); });

}  // namespace
}  // namespace wtp
