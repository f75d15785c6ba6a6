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

// ------------------------------------------------------------ experiment (h)

// config/cell.yaml without its walls and with the guidance modes of (h), as scripts/edges_experiment.py
// writes it for `make run`.
Config h_config() {
  Config c;
  std::string err;
  std::string text = testsupport::drop_yaml_block(testsupport::read_text("config/cell.yaml"), "walls:");
  text = testsupport::drop_yaml_block(text, "guidance:") + "\n" + testsupport::read_text("config/h_edges_modes.yaml");
  EXPECT_TRUE(testsupport::load_config_text(text, "h_cell.yaml", c, &err)) << err;
  EXPECT_TRUE(c.walls.empty());
  EXPECT_EQ(c.guidance.modes.size(), 7u);
  return c;
}

struct HCase {
  const char* name;  // config/scenarios/h_<name>.yaml
  const char* edge;  // the edge it meets
  int joint;         // joint mode: the free joint (0-based), else -1
};

class EdgesExperiment : public ::testing::TestWithParam<HCase> {};

// Each push of (h): no fault, the edge met, at rest (P under 5 mm/s) within 1 s of meeting it, every
// joint within its acceleration limit, pulled back at least 40 mm in the 2 s from 3.7 s; in a joint
// mode the locked joints move less than 1e-6 rad. Judged from the joint references sent (forward
// kinematics here) and the log's edge column; speeds and distances of P in the metric of the edges
// (a turn of 1 rad counts as 0.1 m, so a twist of the wrist counts too).
TEST_P(EdgesExperiment, RestsAtTheEdgeAndPullsBack) {
  const HCase& k = GetParam();
  static const Config cfg = h_config();
  Scenario sc;
  std::string err;
  const std::string file = std::string("config/scenarios/") + "h_" + k.name + ".yaml";
  ASSERT_TRUE(testsupport::load_scenario_file(file, sc, &err)) << err;
  SimRig rig;
  ASSERT_TRUE(rig.init(cfg, sc, 1, nullptr, &err)) << err;
  rig.run();
  const auto& rec = rig.records();
  ASSERT_FALSE(rec.empty());
  const kin::KinParams kp;
  Pose fP;
  fP.p = Vec3(0, 0, 0.10);  // P on the flange: config/cell.yaml's sensor at the flange, grasp 0.10 m
  auto P = [&](const CycleRecord& r) { return kin::fk(kp, testsupport::rec_q(r), fP); };
  // P's displacement in the metric of the edges: a turn of 1 rad counts as L = 0.1 m.
  auto moved = [](const Pose& a, const Pose& b) {
    const double turn = Eigen::AngleAxisd(Mat3(b.R * a.R.transpose())).angle();
    return std::hypot((b.p - a.p).norm(), 0.1 * turn);
  };
  double t_meet = -1, max_acc = 0, rest = 0, locked = 0;
  Joints q_first = Joints::Zero();
  bool first = true;
  for (size_t i = 1; i < rec.size(); ++i) {
    const CycleRecord& r = rec[i];
    EXPECT_EQ(r.fault, Fault::none) << k.name << " t " << r.t;
    if (r.state != BoxState::guiding || rec[i - 1].state != BoxState::guiding) continue;
    if (first) q_first = testsupport::rec_q(r), first = false;
    if (t_meet < 0 && std::strcmp(r.edge, k.edge) == 0) t_meet = r.t;
    const Joints ddq = (testsupport::rec_dq(r) - testsupport::rec_dq(rec[i - 1])) / 0.002;
    max_acc = std::max(max_acc, ddq.cwiseAbs().cwiseQuotient(kp.ddq_max_radps2).maxCoeff());
    if (t_meet >= 0 && r.t >= t_meet + 1.0 && r.t <= 3.7) rest = std::max(rest, moved(P(rec[i - 1]), P(r)) / 0.002);
    if (k.joint >= 0)
      for (int j = 0; j < 6; ++j)
        if (j != k.joint) locked = std::max(locked, std::fabs(testsupport::rec_q(r)[j] - q_first[j]));
  }
  auto at = [&](double t) { return *std::min_element(rec.begin(), rec.end(), [t](const CycleRecord& a, const CycleRecord& b) {
                              return std::fabs(a.t - t) < std::fabs(b.t - t);
                            }); };
  const double pulled = moved(P(at(3.7)), P(at(5.7)));
  ASSERT_GE(t_meet, 0) << k.name << ": never met " << k.edge;
  EXPECT_LT(t_meet, 3.0) << k.name;
  EXPECT_LT(rest, 0.005) << k.name;
  EXPECT_LE(max_acc, 1.0 + 1e-6) << k.name;
  EXPECT_GE(pulled, 0.04) << k.name;
  if (k.joint >= 0) {
    EXPECT_LT(locked, 1e-6) << k.name;
  }
  std::printf("[ (h) ] %-15s met %-8s at %.2f s, rest %.2f mm/s, accel %.2f of the limit, pulled back %.1f mm%s\n",
              k.name, k.edge, t_meet, 1e3 * rest, max_acc, 1e3 * pulled,
              k.joint >= 0 ? (", locked joints moved " + std::to_string(locked) + " rad").c_str() : "");
}

INSTANTIATE_TEST_SUITE_P(
    Pushes, EdgesExperiment,
    ::testing::Values(HCase{"reach_forward", "reach", -1}, HCase{"reach_up", "reach", -1},
                      HCase{"reach_side", "reach", -1}, HCase{"reach_down", "reach", -1},
                      HCase{"reach_diag_up", "reach", -1}, HCase{"reach_back", "reach", -1},
                      HCase{"shoulder", "shoulder", -1}, HCase{"wrist", "wrist", -1}, HCase{"joint1", "joint1", 0},
                      HCase{"joint2", "joint2", 1}, HCase{"joint3", "joint3", 2}, HCase{"joint4", "joint4", 3},
                      HCase{"joint5", "joint5", 4}, HCase{"joint6", "joint6", 5}),
    [](const ::testing::TestParamInfo<HCase>& i) { return std::string(i.param.name); });

}  // namespace
}  // namespace wtp
