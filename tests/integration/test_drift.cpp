// Hands-off drift compensation in the closed loop (config/sensor.md "Drift"):
// the simulated gauges drift (scenario fault kind sensor_drift) while the
// robot stands released, then the operator takes it with no force and no
// deadband; the TCP's creep and the residual wrench are measured from the
// log, with and without the compensation. A lean while released, a new bias
// and a drift beyond its rate bound; the scenarios a-g learn nothing.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <string>

#include "../support/sim_rig.hpp"
#include "wtp/config/scenario.hpp"

namespace wtp {
namespace {

using testsupport::SimRig;

Config cell(bool drift_enabled) {
  Config c;
  std::string err;
  EXPECT_TRUE(testsupport::load_config_file("config/cell.yaml", c, &err)) << err;
  c.sensor.deadband.force = 0.0;  // no deadband: every residual newton moves the virtual tool
  c.sensor.deadband.torque = 0.0;
  c.sensor.drift.enabled = drift_enabled;
  return c;
}

Scenario scenario(const std::string& text) {
  Scenario s;
  Diagnostics d;
  EXPECT_TRUE(load_scenario_string(text, "drift.yaml", s, d)) << d.str();
  return s;
}

const std::string kHead =
    "initial_joints: [0, 0.0622, -2.0853, 0, 0.9941, 0]\n"  // flange (0.80, 0, 0.70) pointing down
    "noise: {force: 0.05, torque: 0.002}\n";

struct Taken {
  double creep_m = 0;        // largest TCP distance from where it was taken, over the 2 s after
  double residual_n = 0;     // mean |f_h| over those 2 s
  double learned_n = 0;      // drift_f when taken
  double max_learned_n = 0;  // largest drift_f of the run
  int drift_faults = 0;      // cycles with fault sensor_drift
  bool guiding = false;      // the box was guiding 0.1 s after the take
};

Taken measure(const SimRig& rig, double t_take) {
  Taken m;
  Vec3 p0 = Vec3::Zero();
  bool have = false;
  int n = 0;
  for (const CycleRecord& r : rig.records()) {
    m.max_learned_n = std::max(m.max_learned_n, r.drift_f);
    if (r.fault == Fault::sensor_drift || (r.faults & fault_bit(Fault::sensor_drift))) ++m.drift_faults;
    if (r.t < t_take - 1e-9 || r.t > t_take + 2.0 + 1e-9) continue;
    const Vec3 tcp(r.tcp[0], r.tcp[1], r.tcp[2]);
    if (!have) {
      p0 = tcp;
      have = true;
      m.learned_n = r.drift_f;
    }
    m.creep_m = std::max(m.creep_m, (tcp - p0).norm());
    m.residual_n += Vec3(r.fh[0], r.fh[1], r.fh[2]).norm();
    ++n;
    if (std::fabs(r.t - (t_take + 0.1)) < 1e-6) m.guiding = r.state == BoxState::guiding;
  }
  if (n) m.residual_n /= n;
  return m;
}

// 3 N over 60 s hands-off (0.05 N/s in S, along x and y of the sensor), then
// the operator takes the robot at the center with no force for 2 s.
const std::string kThreeNewtons = kHead +
                                  "duration: 63.5\n"
                                  "enabling:\n  - {t: 0.0, position: released}\n  - {t: 61.0, position: center}\n"
                                  "operator:\n  - {t: 0.0}\n"
                                  "faults:\n  - {t: 0.5, kind: sensor_drift, duration: 60.0, "
                                  "rate: [0.04, -0.03, 0, 0, 0, 0]}\n";

TEST(Drift, TakenAfterThreeNewtonsOverSixtySecondsCreepsLessThanFiveMillimetres) {
  Taken with, without;
  for (bool on : {true, false}) {
    SimRig rig;
    std::string err;
    ASSERT_TRUE(rig.init(cell(on), scenario(kThreeNewtons), 1, nullptr, &err)) << err;
    rig.run();
    (on ? with : without) = measure(rig, 61.0);
  }
  std::printf("[ drift ] 3 N over 60 s, taken with no force, no deadband: compensated creep %.2f mm, residual "
              "%.3f N (learned %.3f N); uncompensated creep %.1f mm, residual %.3f N\n",
              with.creep_m * 1e3, with.residual_n, with.learned_n, without.creep_m * 1e3, without.residual_n);
  EXPECT_TRUE(with.guiding);
  EXPECT_TRUE(without.guiding);
  EXPECT_LT(with.creep_m, 0.005);
  EXPECT_LT(with.residual_n, 0.125);
  EXPECT_NEAR(with.learned_n, 3.0, 0.125);  // |(0.04, -0.03)| x 60 s, less the lag of two windows and the band
  EXPECT_EQ(with.drift_faults, 0);
  // Without the compensation the whole drift is the operator's "push".
  EXPECT_NEAR(without.residual_n, 3.0, 0.1);
  EXPECT_GT(without.creep_m, 0.02);
  EXPECT_EQ(without.max_learned_n, 0.0);
}

// 10 N leaned on the tool for 20 s while released (device never pressed): not
// learned, no fault; the robot taken afterwards does not creep.
TEST(Drift, ALeanWhileReleasedIsNotLearned) {
  const std::string text = kHead +
                           "duration: 36.0\n"
                           "enabling:\n  - {t: 0.0, position: released}\n  - {t: 33.0, position: center}\n"
                           "operator:\n  - {t: 0.0}\n  - {t: 5.0}\n  - {t: 5.2, force: [0, 0, -10]}\n"
                           "  - {t: 25.0, force: [0, 0, -10]}\n  - {t: 25.2}\n";
  SimRig rig;
  std::string err;
  ASSERT_TRUE(rig.init(cell(true), scenario(text), 1, nullptr, &err)) << err;
  rig.run();
  const Taken m = measure(rig, 33.0);
  std::printf("[ drift ] 10 N leaned for 20 s while released: largest learned %.3f N, learned when taken %.3f N, "
              "creep %.2f mm\n",
              m.max_learned_n, m.learned_n, m.creep_m * 1e3);
  EXPECT_LE(m.max_learned_n, 0.1);
  EXPECT_LE(m.learned_n, 0.1);
  EXPECT_EQ(m.drift_faults, 0);
  EXPECT_TRUE(m.guiding);
  EXPECT_LT(m.creep_m, 0.005);
}

// The pendant's `bias` (device released) restarts the tracker at zero: the new
// bias holds the drift so far.
TEST(Drift, ANewBiasRestartsTheTrackerAtZero) {
  const std::string text = kHead +
                           "duration: 32.0\n"
                           "enabling:\n  - {t: 0.0, position: released}\n"
                           "operator:\n  - {t: 0.0}\n"
                           "pendant:\n  - {t: 30.0, button: bias}\n"
                           "faults:\n  - {t: 0.5, kind: sensor_drift, duration: 29.0, rate: [0, 0, 0.05, 0, 0, 0]}\n";
  SimRig rig;
  std::string err;
  ASSERT_TRUE(rig.init(cell(true), scenario(text), 1, nullptr, &err)) << err;
  rig.run();
  double before = -1, after = -1;
  for (const CycleRecord& r : rig.records()) {
    if (std::fabs(r.t - 29.9) < 1e-6) before = r.drift_f;
    if (std::fabs(r.t - 31.9) < 1e-6) after = r.drift_f;
  }
  EXPECT_NEAR(before, 0.05 * 29.0, 0.1);
  EXPECT_EQ(after, 0.0);
}

// 0.15 N/s: beyond the 0.1 N/s bound (within what the tracker follows): the
// fault sensor_drift within two rate horizons (40 s) of tracking.
TEST(Drift, ADriftBeyondItsRateBoundIsTheFaultSensorDrift) {
  const std::string text = kHead +
                           "duration: 45.0\n"
                           "enabling:\n  - {t: 0.0, position: released}\n"
                           "operator:\n  - {t: 0.0}\n"
                           "faults:\n  - {t: 0.5, kind: sensor_drift, duration: 44.0, rate: [0.15, 0, 0, 0, 0, 0]}\n";
  SimRig rig;
  std::string err;
  ASSERT_TRUE(rig.init(cell(true), scenario(text), 1, nullptr, &err)) << err;
  rig.run();
  double t_fault = -1;
  for (const CycleRecord& r : rig.records())
    if (r.fault == Fault::sensor_drift) {
      t_fault = r.t;
      EXPECT_EQ(r.state == BoxState::fault || r.state == BoxState::stopping, true) << r.t;
      break;
    }
  std::printf("[ drift ] 0.15 N/s: fault sensor_drift at %.2f s\n", t_fault);
  ASSERT_GT(t_fault, 0.0);
  EXPECT_LT(t_fault, 0.5 + 40.0 + 1.0);
}

// The paper's scenarios learn nothing and never see the fault.
TEST(Drift, ScenariosAToGLearnNothing) {
  for (const char* name : {"a_free_motion", "b_walls", "c_speed_limit", "d_teach", "d_play", "e_guidance",
                           "f_production", "g_identify"}) {
    SCOPED_TRACE(name);
    Config cfg;
    std::string err;
    const std::string cfg_path = std::string(name) == "f_production" ? "config/f_production.yaml" : "config/cell.yaml";
    ASSERT_TRUE(testsupport::load_config_file(cfg_path, cfg, &err)) << err;
    Scenario sc;
    ASSERT_TRUE(testsupport::load_scenario_file(std::string("config/scenarios/") + name + ".yaml", sc, &err)) << err;
    Program prog;
    const Program* pp = nullptr;
    SimRig rig;
    ASSERT_TRUE(rig.init(cfg, sc, 1, pp, &err)) << err;
    rig.run();
    double learned = 0;
    int faults = 0;
    for (const CycleRecord& r : rig.records()) {
      learned = std::max(learned, r.drift_f);
      if (r.faults & fault_bit(Fault::sensor_drift)) ++faults;
    }
    EXPECT_EQ(learned, 0.0);
    EXPECT_EQ(faults, 0);
  }
}

}  // namespace
}  // namespace wtp
