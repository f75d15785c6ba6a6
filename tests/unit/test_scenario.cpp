// Scenario loader (config/scenario.md): valid files, errors with exact positions,
// piecewise-linear operator wrench and piecewise-constant enabling device.
#include <gtest/gtest.h>

#include <fstream>

#include "wtp/files/files.hpp"
#include "wtp/config/scenario.hpp"

using namespace wtp;

namespace {

std::string example_path() {
  std::ifstream f("config/scenarios/example.yaml");
  if (f) return "config/scenarios/example.yaml";
  std::string here = __FILE__;
  return here.substr(0, here.rfind("tests/unit/")) + "config/scenarios/example.yaml";
}

// Minimal scenario prefix (lines 1-2) to which the tests append lists.
const std::string kHead = "duration: 10.0\ninitial_joints: [0, 0, -1.5708, 0, 1.5708, 0]\n";

Scenario sentinel() {
  Scenario s;
  s.duration = 77.0;
  s.source = "sentinel";
  return s;
}

::testing::AssertionResult fails_at(const std::string& text, const std::string& path, int line, int col,
                                    std::size_t count = 1) {
  Scenario s = sentinel();
  Diagnostics d;
  if (load_scenario_string(text, "s.yaml", s, d)) return ::testing::AssertionFailure() << "loaded";
  if (s.duration != 77.0 || s.source != "sentinel") return ::testing::AssertionFailure() << "partial state";
  const Diagnostic* x = d.find(path);
  if (!x) return ::testing::AssertionFailure() << "no error at " << path << ", got:\n" << d.str();
  if (x->mark.line != line || (col && x->mark.col != col))
    return ::testing::AssertionFailure() << "wanted " << line << ":" << col << ", got " << x->str();
  if (count && d.size() != count) return ::testing::AssertionFailure() << "wanted " << count << " errors:\n" << d.str();
  return ::testing::AssertionSuccess();
}

Vec6 w6(double fx, double fy, double fz, double tx, double ty, double tz) {
  Vec6 w;
  w << fx, fy, fz, tx, ty, tz;
  return w;
}

}  // namespace

TEST(Scenario, ExampleLoads) {
  Scenario s;
  Diagnostics d;
  ASSERT_TRUE(load_scenario(example_path(), s, d)) << d.str();
  EXPECT_EQ(s.duration, 4.0);
  EXPECT_EQ(s.initial_joints[2], -1.5708);
  EXPECT_EQ(s.initial_joints[4], 1.5708);
  ASSERT_EQ(s.operator_keys.size(), 5u);
  EXPECT_EQ(s.operator_keys[2].force, Vec3(20, 0, 0));
  ASSERT_EQ(s.enabling.size(), 3u);
  EXPECT_EQ(s.enabling[1].position, Enable::center);
  ASSERT_EQ(s.pendant.size(), 2u);
  EXPECT_EQ(s.pendant[0].button, Button::record_point);
  ASSERT_EQ(s.faults.size(), 1u);
  EXPECT_EQ(s.faults[0].kind, FaultKind::c4g_drop);
  EXPECT_EQ(s.faults[0].duration, 0.02);
  EXPECT_EQ(s.source, example_path());
}

TEST(Scenario, ContractExampleLoads) {
  const std::string t =
      "duration: 10.0\n"
      "initial_joints: [0, 0, -1.5708, 0, 1.5708, 0]\n"
      "noise: {force: 0.0, torque: 0.0}\n"
      "drive_on_at: 0.0\n"
      "operator:\n"
      "  - {t: 0.0, force: [0, 0, 0], torque: [0, 0, 0]}\n"
      "  - {t: 0.5, force: [0, 0, 0]}\n"
      "  - {t: 1.0, force: [20, 0, 0]}\n"
      "enabling:\n"
      "  - {t: 0.0, position: released}\n"
      "  - {t: 0.2, position: center}\n"
      "pendant:\n"
      "  - {t: 2.0, button: record_point}\n"
      "faults:\n"
      "  - {t: 3.0, kind: c4g_drop, duration: 0.02}\n";
  Scenario s;
  Diagnostics d;
  ASSERT_TRUE(load_scenario_string(t, "c.yaml", s, d)) << d.str();
  EXPECT_EQ(operator_wrench_at(s, 0.75), w6(10, 0, 0, 0, 0, 0));
}

TEST(Scenario, EveryFaultKindWithItsParameters) {
  const std::string t = kHead +
                        "faults:\n"
                        "  - {t: 1.0, kind: c4g_drop, duration: 0.02}\n"
                        "  - {t: 1.1, kind: c4g_late, duration: 0.5, delay_us: 1500}\n"
                        "  - {t: 1.2, kind: sensor_stuck, duration: 0.5, channel: 0}\n"
                        "  - {t: 1.3, kind: sensor_saturate, duration: 0.5, channel: 5}\n"
                        "  - {t: 1.4, kind: sensor_disconnect, duration: 0.1}\n"
                        "  - {t: 1.5, kind: pendant_silence, duration: 0.2}\n"
                        "  - {t: 1.6, kind: pendant_bad_crc, duration: 0.2}\n"
                        "  - {t: 1.7, kind: slot_overrun, duration: 0.01, slot: admittance, extra_us: 300}\n";
  Scenario s;
  Diagnostics d;
  ASSERT_TRUE(load_scenario_string(t, "f.yaml", s, d)) << d.str();
  ASSERT_EQ(s.faults.size(), 8u);
  for (int i = 0; i < 8; ++i) EXPECT_EQ(s.faults[static_cast<std::size_t>(i)].kind, static_cast<FaultKind>(i));
  EXPECT_EQ(s.faults[1].delay_us, 1500);
  EXPECT_EQ(s.faults[2].channel, 0);
  EXPECT_EQ(s.faults[3].channel, 5);
  EXPECT_EQ(s.faults[0].channel, -1);
  EXPECT_EQ(s.faults[7].slot, "admittance");
  EXPECT_EQ(s.faults[7].extra_us, 300);
  EXPECT_TRUE(fault_active(s.faults[0], 1.0));
  EXPECT_TRUE(fault_active(s.faults[0], 1.019));
  EXPECT_FALSE(fault_active(s.faults[0], 1.02 + 1e-9));
  EXPECT_FALSE(fault_active(s.faults[0], 0.999));
  EXPECT_STREQ(to_string(FaultKind::pendant_bad_crc), "pendant_bad_crc");
  FaultKind k;
  EXPECT_TRUE(parse_fault_kind("sensor_saturate", k));
  EXPECT_EQ(k, FaultKind::sensor_saturate);
  EXPECT_FALSE(parse_fault_kind("sensor_saturated", k));
}

TEST(Scenario, OptionalKeysDefault) {
  Scenario s;
  Diagnostics d;
  ASSERT_TRUE(load_scenario_string(kHead, "m.yaml", s, d)) << d.str();
  EXPECT_EQ(s.noise.force, 0.0);
  EXPECT_EQ(s.drive_on_at, 0.0);
  EXPECT_TRUE(s.operator_keys.empty());
  EXPECT_EQ(operator_wrench_at(s, 1.0), Vec6::Zero());
  EXPECT_EQ(enabling_at(s, 1.0), Enable::released);
}

TEST(Scenario, TrueTool) {
  Scenario s;
  Diagnostics d;
  EXPECT_FALSE(s.true_tool.given);
  ASSERT_TRUE(load_scenario_string(kHead + "true_tool: {mass: 2.7, com: [0.03, -0.02, 0.08]}\n", "t.yaml", s, d))
      << d.str();
  EXPECT_TRUE(s.true_tool.given);
  EXPECT_EQ(s.true_tool.mass, 2.7);
  EXPECT_EQ(s.true_tool.com, Vec3(0.03, -0.02, 0.08));
  Scenario n;
  ASSERT_TRUE(load_scenario_string(kHead, "t.yaml", n, d)) << d.str();
  EXPECT_FALSE(n.true_tool.given);  // the configuration's tool
}

TEST(ScenarioErrors, TrueToolKeys) {
  EXPECT_TRUE(fails_at(kHead + "true_tool: {mass: -1, com: [0, 0, 0]}\n", "true_tool.mass", 3, 19));
  EXPECT_TRUE(fails_at(kHead + "true_tool: {mass: 101, com: [0, 0, 0]}\n", "true_tool.mass", 3, 19));
  EXPECT_TRUE(fails_at(kHead + "true_tool: {mass: 1, com: [0, 0]}\n", "true_tool.com", 3, 27));
  EXPECT_TRUE(fails_at(kHead + "true_tool: {com: [0, 0, 0]}\n", "true_tool.mass", 3, 12));
  EXPECT_TRUE(fails_at(kHead + "true_tool: {mass: 1, com: [0, 0, 0], inertia: 1}\n", "true_tool.inertia", 3, 0));
  EXPECT_TRUE(fails_at(kHead + "true_tool: 2.7\n", "true_tool", 3, 0));
}

// ------------------------------------------------------------- evaluation

TEST(ScenarioEval, OperatorWrenchPiecewiseLinear) {
  const std::string t = kHead +
                        "operator:\n"
                        "  - {t: 1.0, force: [10, 0, 0], torque: [0, 0, 2]}\n"
                        "  - {t: 2.0, force: [20, -10, 0]}\n"
                        "  - {t: 4.0, torque: [0, 0, 1]}\n";
  Scenario s;
  Diagnostics d;
  ASSERT_TRUE(load_scenario_string(t, "o.yaml", s, d)) << d.str();
  EXPECT_EQ(operator_wrench_at(s, 0.0), Vec6::Zero());   // before the first key
  EXPECT_EQ(operator_wrench_at(s, 0.999), Vec6::Zero());
  EXPECT_EQ(operator_wrench_at(s, 1.0), w6(10, 0, 0, 0, 0, 2));
  EXPECT_TRUE(operator_wrench_at(s, 1.5).isApprox(w6(15, -5, 0, 0, 0, 1), 1e-12));
  EXPECT_TRUE(operator_wrench_at(s, 1.25).isApprox(w6(12.5, -2.5, 0, 0, 0, 1.5), 1e-12));
  EXPECT_EQ(operator_wrench_at(s, 2.0), w6(20, -10, 0, 0, 0, 0));  // torque left out = zero at the key
  EXPECT_TRUE(operator_wrench_at(s, 3.0).isApprox(w6(10, -5, 0, 0, 0, 0.5), 1e-12));
  EXPECT_EQ(operator_wrench_at(s, 4.0), w6(0, 0, 0, 0, 0, 1));
  EXPECT_EQ(operator_wrench_at(s, 9.0), w6(0, 0, 0, 0, 0, 1));  // held after the last
}

TEST(ScenarioEval, SingleKeyHeld) {
  Scenario s;
  s.operator_keys.push_back(OperatorKey{0.5, Vec3(1, 2, 3), Vec3(4, 5, 6)});
  EXPECT_EQ(operator_wrench_at(s, 0.4), Vec6::Zero());
  EXPECT_EQ(operator_wrench_at(s, 0.5), w6(1, 2, 3, 4, 5, 6));
  EXPECT_EQ(operator_wrench_at(s, 100.0), w6(1, 2, 3, 4, 5, 6));
}

TEST(ScenarioEval, EnablingPiecewiseConstant) {
  const std::string t = kHead +
                        "enabling:\n"
                        "  - {t: 0.2, position: center}\n"
                        "  - {t: 1.0, position: panic}\n"
                        "  - {t: 1.5, position: released}\n";
  Scenario s;
  Diagnostics d;
  ASSERT_TRUE(load_scenario_string(t, "e.yaml", s, d)) << d.str();
  EXPECT_EQ(enabling_at(s, 0.0), Enable::released);  // before the first key
  EXPECT_EQ(enabling_at(s, 0.199), Enable::released);
  EXPECT_EQ(enabling_at(s, 0.2), Enable::center);
  EXPECT_EQ(enabling_at(s, 0.99), Enable::center);
  EXPECT_EQ(enabling_at(s, 1.0), Enable::panic);
  EXPECT_EQ(enabling_at(s, 1.49), Enable::panic);
  EXPECT_EQ(enabling_at(s, 1.5), Enable::released);
  EXPECT_EQ(enabling_at(s, 50.0), Enable::released);
}

// ----------------------------------------------------------------- errors

TEST(ScenarioErrors, MissingDuration) {
  EXPECT_TRUE(fails_at("initial_joints: [0, 0, 0, 0, 0, 0]\n", "duration", 1, 1));
}

TEST(ScenarioErrors, DurationNotPositive) {
  EXPECT_TRUE(fails_at("duration: 0\ninitial_joints: [0, 0, 0, 0, 0, 0]\n", "duration", 1, 11));
}

TEST(ScenarioErrors, InitialJointsWrongLength) {
  EXPECT_TRUE(fails_at("duration: 1\ninitial_joints: [0, 0, 0, 0, 0]\n", "initial_joints", 2, 17));
}

TEST(ScenarioErrors, NoiseNegativeAndUnknown) {
  EXPECT_TRUE(fails_at(kHead + "noise: {force: -0.1}\n", "noise.force", 3, 16));
  EXPECT_TRUE(fails_at(kHead + "noise: {force: 0.1, rate: 2}\n", "noise.rate", 3, 21));
}

TEST(ScenarioErrors, DriveOnAfterEnd) {
  EXPECT_TRUE(fails_at(kHead + "drive_on_at: 11\n", "drive_on_at", 3, 14));
}

TEST(ScenarioErrors, TimesMustStrictlyIncrease) {
  const std::string t = kHead +
                        "operator:\n"                                   // 3
                        "  - {t: 0.0, force: [0, 0, 0]}\n"              // 4
                        "  - {t: 1.0, force: [1, 0, 0]}\n"              // 5
                        "  - {t: 1.0, force: [2, 0, 0]}\n";             // 6
  EXPECT_TRUE(fails_at(t, "operator[2].t", 6, 9));
  const std::string e = kHead +
                        "enabling:\n"
                        "  - {t: 0.5, position: center}\n"
                        "  - {t: 0.2, position: released}\n";
  EXPECT_TRUE(fails_at(e, "enabling[1].t", 5, 9));
}

TEST(ScenarioErrors, TimeAfterDuration) {
  EXPECT_TRUE(fails_at(kHead + "pendant:\n  - {t: 12, button: play}\n", "pendant[0].t", 4, 9));
}

TEST(ScenarioErrors, NegativeTime) {
  EXPECT_TRUE(fails_at(kHead + "pendant:\n  - {t: -1, button: play}\n", "pendant[0].t", 4, 9));
}

TEST(ScenarioErrors, UnknownKeys) {
  EXPECT_TRUE(fails_at(kHead + "operator:\n  - {t: 0, force: [0, 0, 0], forse: 1}\n", "operator[0].forse", 4, 30));
  EXPECT_TRUE(fails_at(kHead + "speed: 3\n", "speed", 3, 1));
}

TEST(ScenarioErrors, OperatorForceWrongLength) {
  EXPECT_TRUE(fails_at(kHead + "operator:\n  - {t: 0, force: [0, 0]}\n", "operator[0].force", 4, 19));
}

TEST(ScenarioErrors, BadEnablingPosition) {
  EXPECT_TRUE(fails_at(kHead + "enabling:\n  - {t: 0, position: pressed}\n", "enabling[0].position", 4, 22));
  EXPECT_TRUE(fails_at(kHead + "enabling:\n  - {t: 0, position: unknown}\n", "enabling[0].position", 4, 22));
}

TEST(ScenarioErrors, BadButton) {
  EXPECT_TRUE(fails_at(kHead + "pendant:\n  - {t: 1, button: record}\n", "pendant[0].button", 4, 20));
  EXPECT_TRUE(fails_at(kHead + "pendant:\n  - {t: 1}\n", "pendant[0].button", 4, 5));
}

TEST(ScenarioErrors, UnknownFaultKind) {
  EXPECT_TRUE(fails_at(kHead + "faults:\n  - {t: 1, kind: c4g_link, duration: 1}\n", "faults[0].kind", 4, 18));
}

TEST(ScenarioErrors, FaultDurationRequiredAndPositive) {
  EXPECT_TRUE(fails_at(kHead + "faults:\n  - {t: 1, kind: c4g_drop}\n", "faults[0].duration", 4, 5));
  EXPECT_TRUE(fails_at(kHead + "faults:\n  - {t: 1, kind: c4g_drop, duration: 0}\n", "faults[0].duration", 4, 38));
}

TEST(ScenarioErrors, FaultParametersPerKind) {
  EXPECT_TRUE(fails_at(kHead + "faults:\n  - {t: 1, kind: c4g_late, duration: 1}\n", "faults[0].delay_us", 4, 5));
  EXPECT_TRUE(
      fails_at(kHead + "faults:\n  - {t: 1, kind: c4g_late, duration: 1, delay_us: 0}\n", "faults[0].delay_us", 4, 51));
  EXPECT_TRUE(fails_at(kHead + "faults:\n  - {t: 1, kind: sensor_stuck, duration: 1}\n", "faults[0].channel", 4, 5));
  EXPECT_TRUE(fails_at(kHead + "faults:\n  - {t: 1, kind: sensor_stuck, duration: 1, channel: 6}\n",
                       "faults[0].channel", 4, 54));
  EXPECT_TRUE(fails_at(kHead + "faults:\n  - {t: 1, kind: sensor_saturate, duration: 1, channel: -1}\n",
                       "faults[0].channel", 4, 57));
  EXPECT_TRUE(fails_at(kHead + "faults:\n  - {t: 1, kind: slot_overrun, duration: 1, extra_us: 100}\n",
                       "faults[0].slot", 4, 5));
  EXPECT_TRUE(fails_at(kHead + "faults:\n  - {t: 1, kind: slot_overrun, duration: 1, slot: wrench}\n",
                       "faults[0].extra_us", 4, 5));
  EXPECT_TRUE(fails_at(kHead + "faults:\n  - {t: 1, kind: slot_overrun, duration: 1, slot: \"a b\", extra_us: 5}\n",
                       "faults[0].slot", 4, 51));
  // a parameter of another kind is refused
  EXPECT_TRUE(fails_at(kHead + "faults:\n  - {t: 1, kind: c4g_drop, duration: 1, channel: 2}\n", "faults[0].channel",
                       4, 50));
}

TEST(ScenarioErrors, ListNotASequence) {
  EXPECT_TRUE(fails_at(kHead + "faults: {t: 1}\n", "faults", 3, 9));
}

TEST(ScenarioErrors, ManyErrorsAtOnce) {
  const std::string t = "duration: -1\n"                                   // 1
                        "initial_joints: [0, 0, 0]\n"                      // 2
                        "enabling:\n"                                      // 3
                        "  - {t: 0, position: centre}\n"                   // 4
                        "pendant:\n"                                       // 5
                        "  - {t: 1, button: play}\n"                       // 6
                        "  - {t: 0.5, button: stop}\n";                    // 7
  Scenario s = sentinel();
  Diagnostics d;
  EXPECT_FALSE(load_scenario_string(t, "many.yaml", s, d));
  EXPECT_EQ(d.str(),
            "many.yaml:1:11: duration: must be > 0 (got -1)\n"
            "many.yaml:2:17: initial_joints: expected a sequence of 6 numbers (got [0, 0, 0])\n"
            "many.yaml:4:22: enabling[0].position: must be one of released | center | panic (got centre)\n"
            "many.yaml:7:9: pendant[1].t: times must strictly increase, previous key at t = 1 (got 0.5)\n");
  EXPECT_EQ(s.duration, 77.0);
}

// Memory independent of `duration`: the duration itself is capped at one hour of simulated time.
TEST(ScenarioErrors, DurationCappedAtOneHour) {
  Scenario s;
  Diagnostics d;
  EXPECT_TRUE(load_scenario_string("duration: 3600\ninitial_joints: [0, 0, -1.5708, 0, 1.5708, 0]\n", "s.yaml", s, d))
      << d.str();
  EXPECT_TRUE(fails_at("duration: 1000000\ninitial_joints: [0, 0, -1.5708, 0, 1.5708, 0]\n", "duration", 1, 11));
  d.clear();
  EXPECT_FALSE(load_scenario_string("duration: 3600.5\ninitial_joints: [0, 0, 0, 0, 0, 0]\n", "s.yaml", s, d));
  EXPECT_EQ(d.str(),
            "s.yaml:1:11: duration: must be in (0, 3600]: a scenario lasts at most 3600 s of simulated time "
            "(got 3600.5)\n");
}

// `duration` after the lists: the keys were read while parsing, the check against it comes after.
TEST(ScenarioErrors, TimeAfterDurationWrittenLater) {
  EXPECT_TRUE(fails_at("operator:\n  - {t: 1}\n  - {t: 12}\nduration: 10\ninitial_joints: [0, 0, 0, 0, 0, 0]\n",
                       "operator[1].t", 3, 9));
}

// A list of more keys than allowed is refused at the first extra key, while parsing.
TEST(ScenarioErrors, TooManyKeysRefusedWhileParsing) {
  std::string t = "duration: 3600\ninitial_joints: [0, 0, 0, 0, 0, 0]\nenabling:\n";
  for (std::size_t i = 0; i <= kMaxScenarioKeys; ++i) t += "  - {t: " + std::to_string(i) + ", position: center}\n";
  Scenario s = sentinel();
  Diagnostics d;
  EXPECT_FALSE(load_scenario_string(t, "big.yaml", s, d));
  EXPECT_EQ(s.source, "sentinel");
  ASSERT_EQ(d.size(), 1u) << d.str();
  const Diagnostic& e = d.items()[0];
  EXPECT_EQ(e.path, "enabling[" + std::to_string(kMaxScenarioKeys) + "]");
  EXPECT_EQ(e.mark.line, int(4 + kMaxScenarioKeys));  // header lines 1-3, key i on line 4 + i
  EXPECT_EQ(e.mark.col, 5);
  EXPECT_EQ(e.what, "more than 100000 keys in enabling");
}

TEST(ScenarioErrors, TimesStillCheckedAcrossStreamedItems) {
  EXPECT_TRUE(fails_at(kHead + "pendant:\n  - {t: 2, button: stop}\n  - {t: 2, button: play}\n", "pendant[1].t", 5, 9));
}

// ---- `operator: {model: hand, ...}` (README, "The hand")

namespace {
const std::string kHand = kHead +
                          "enabling:\n"                                            // 3
                          "  - {t: 0.0, position: released}\n"                     // 4
                          "  - {t: 0.4, position: center}\n"                       // 5
                          "operator:\n"                                            // 6
                          "  model: hand\n"                                        // 7
                          "  mass: 1.5\n"                                          // 8
                          "  stiffness: [800, 900, 1000]\n"                        // 9
                          "  damping: [40, 41, 42]\n"                              // 10
                          "  tremor: {force: 0.5, hz: 9.0}\n"                      // 11
                          "  targets:\n"                                           // 12
                          "    - {t: 1.0, p: [0.80, 0.00, 0.70]}\n"                // 13
                          "    - {t: 2.5, p: [0.95, 0.10, 0.70]}\n";               // 14
}  // namespace

TEST(ScenarioHand, ContractFormLoads) {
  Scenario s;
  Diagnostics d;
  ASSERT_TRUE(load_scenario_string(kHand, "h.yaml", s, d)) << d.str();
  const HandSpec& h = s.hand;
  EXPECT_TRUE(h.enabled);
  EXPECT_TRUE(s.operator_keys.empty());
  EXPECT_EQ(h.mass, 1.5);
  EXPECT_EQ(h.stiffness, Vec3(800, 900, 1000));
  EXPECT_EQ(h.damping, Vec3(40, 41, 42));
  EXPECT_EQ(h.tremor.force, 0.5);
  EXPECT_EQ(h.tremor.hz, 9.0);
  ASSERT_EQ(h.targets.size(), 2u);
  EXPECT_EQ(h.targets[0].t, 1.0);
  EXPECT_EQ(h.targets[1].p, Vec3(0.95, 0.10, 0.70));
  EXPECT_EQ(h.grip_t, 0.4) << "the first enabling key at center";
  // The hand's force depends on the robot: the wrench list is zero.
  EXPECT_EQ(operator_wrench_at(s, 1.5), Vec6::Zero());
}

TEST(ScenarioHand, DefaultsAndNoTargets) {
  Scenario s;
  Diagnostics d;
  ASSERT_TRUE(load_scenario_string(kHead + "operator: {model: hand}\n", "h.yaml", s, d)) << d.str();
  EXPECT_TRUE(s.hand.enabled);
  EXPECT_EQ(s.hand.mass, 2.0);
  EXPECT_EQ(s.hand.stiffness, Vec3(800, 800, 800));
  EXPECT_EQ(s.hand.damping, Vec3(40, 40, 40));
  EXPECT_EQ(s.hand.tremor.force, 0.0);
  EXPECT_TRUE(s.hand.targets.empty());
  EXPECT_LT(s.hand.grip_t, 0.0) << "no enabling key at center: the hand never grips";
}

TEST(ScenarioHand, WrenchListStillLoads) {
  Scenario s;
  Diagnostics d;
  ASSERT_TRUE(load_scenario_string(kHead + "operator:\n  - {t: 1.0, force: [1, 2, 3]}\n", "w.yaml", s, d)) << d.str();
  EXPECT_FALSE(s.hand.enabled);
  ASSERT_EQ(s.operator_keys.size(), 1u);
}

TEST(ScenarioHandErrors, ModelRequiredAndKnown) {
  EXPECT_TRUE(fails_at(kHead + "operator: {mass: 2}\n", "operator.model", 3, 11));
  EXPECT_TRUE(fails_at(kHead + "operator: {model: foot}\n", "operator.model", 3, 19));
}

TEST(ScenarioHandErrors, RangesAndLengths) {
  EXPECT_TRUE(fails_at(kHead + "operator: {model: hand, mass: -1}\n", "operator.mass", 3, 31));
  EXPECT_TRUE(fails_at(kHead + "operator: {model: hand, stiffness: [1, 2]}\n", "operator.stiffness", 3, 36));
  EXPECT_TRUE(fails_at(kHead + "operator: {model: hand, damping: [1, -2, 3]}\n", "operator.damping[1]", 3, 38));
  EXPECT_TRUE(fails_at(kHead + "operator: {model: hand, tremor: {force: 1, hz: 0}}\n", "operator.tremor.hz", 3, 48));
  EXPECT_TRUE(fails_at(kHead + "operator: {model: hand, tremor: {force: 1}}\n", "operator.tremor.hz", 3, 33));
  EXPECT_TRUE(fails_at(kHead + "operator: {model: hand, grip: 3}\n", "operator.grip", 3, 25));
}

TEST(ScenarioHandErrors, TargetsCheckedItemByItem) {
  const std::string head = kHead + "operator:\n  model: hand\n  targets:\n";  // targets from line 6
  EXPECT_TRUE(fails_at(head + "    - {t: 1.0, p: [0, 0]}\n", "operator.targets[0].p", 6, 19));
  EXPECT_TRUE(fails_at(head + "    - {t: 1.0}\n", "operator.targets[0].p", 6, 7));
  EXPECT_TRUE(fails_at(head + "    - {t: 2.0, p: [0, 0, 0]}\n    - {t: 2.0, p: [0, 0, 0]}\n",
                       "operator.targets[1].t", 7, 11));
  EXPECT_TRUE(fails_at(head + "    - {t: 11.0, p: [0, 0, 0]}\n", "operator.targets[0].t", 6, 11));
  EXPECT_TRUE(fails_at(head + "    - {t: 1.0, p: [0, 0, 0], q: 1}\n", "operator.targets[0].q", 6, 30));
  EXPECT_TRUE(fails_at(kHead + "operator:\n  model: hand\n  targets: {t: 1}\n", "operator.targets", 5, 12));
}

TEST(ScenarioHandErrors, FirstTargetAfterTheGrip) {
  const std::string t = kHead + "enabling:\n  - {t: 0.5, position: center}\n"
                                "operator:\n  model: hand\n  targets:\n    - {t: 0.5, p: [0, 0, 0]}\n";
  EXPECT_TRUE(fails_at(t, "operator.targets[0].t", 8, 11));
}

TEST(ScenarioHandErrors, OperatorNeitherListNorHand) {
  EXPECT_TRUE(fails_at(kHead + "operator: 3\n", "operator", 3, 11));
}

TEST(Scenario, SensorDriftLoadsItsRate) {
  Scenario s;
  Diagnostics d;
  ASSERT_TRUE(load_scenario_string(
      kHead + "faults:\n  - {t: 2, kind: sensor_drift, duration: 300, rate: [0.0133, 0, -0.002, 0, 0.0001, 0]}\n",
      "s.yaml", s, d))
      << d.str();
  ASSERT_EQ(s.faults.size(), 1u);
  EXPECT_EQ(s.faults[0].kind, FaultKind::sensor_drift);
  EXPECT_EQ(s.faults[0].rate, w6(0.0133, 0, -0.002, 0, 0.0001, 0));
  EXPECT_EQ(s.faults[0].duration, 300.0);
  EXPECT_STREQ(to_string(FaultKind::sensor_drift), "sensor_drift");
}

TEST(ScenarioErrors, SensorDriftRate) {
  // missing
  EXPECT_TRUE(fails_at(kHead + "faults:\n  - {t: 1, kind: sensor_drift, duration: 1}\n", "faults[0].rate", 4, 5));
  // five values, a string, out of range, not finite
  EXPECT_TRUE(fails_at(kHead + "faults:\n  - {t: 1, kind: sensor_drift, duration: 1, rate: [1, 2, 3, 4, 5]}\n",
                       "faults[0].rate", 4, 0));
  EXPECT_TRUE(fails_at(kHead + "faults:\n  - {t: 1, kind: sensor_drift, duration: 1, rate: fast}\n",
                       "faults[0].rate", 4, 0));
  EXPECT_TRUE(fails_at(kHead + "faults:\n  - {t: 1, kind: sensor_drift, duration: 1, rate: [0, 0, 101, 0, 0, 0]}\n",
                       "faults[0].rate[2]", 4, 58));
  EXPECT_TRUE(fails_at(kHead + "faults:\n  - {t: 1, kind: sensor_drift, duration: 1, rate: [0, 0, .nan, 0, 0, 0]}\n",
                       "faults[0].rate[2]", 4, 58));
  // not a parameter of another kind
  EXPECT_TRUE(fails_at(kHead + "faults:\n  - {t: 1, kind: c4g_drop, duration: 1, rate: [0, 0, 0, 0, 0, 0]}\n",
                       "faults[0].rate", 4, 0));
}

TEST(Scenario, SurfacesLoadWithTheirNormalMadeUnit) {
  Scenario s;
  Diagnostics d;
  ASSERT_TRUE(load_scenario_string(kHead + "surfaces:\n  - {point: [1, 0, 0.5], normal: [0, 0, 2], stiffness: 20000, friction: 0.3}\n",
                                   "s.yaml", s, d))
      << d.str();
  ASSERT_EQ(s.surfaces.size(), 1u);
  EXPECT_EQ(s.surfaces[0].point, Vec3(1, 0, 0.5));
  EXPECT_EQ(s.surfaces[0].normal, Vec3(0, 0, 1));  // 2 along z, scaled to unit length
  EXPECT_EQ(s.surfaces[0].stiffness_npm, 20000.0);
  EXPECT_EQ(s.surfaces[0].friction, 0.3);
}

TEST(ScenarioErrors, SurfaceKeys) {
  const std::string a = kHead + "surfaces:\n  - {point: [1, 0, 0.5], normal: [0, 0, 0], stiffness: 20000, friction: 0.3}\n";
  EXPECT_TRUE(fails_at(a, "surfaces[0].normal", 4, 34));
  const std::string b = kHead + "surfaces:\n  - {point: [1, 0, 0.5], normal: [0, 0, 1], stiffness: 1, friction: 0.3}\n";
  EXPECT_TRUE(fails_at(b, "surfaces[0].stiffness", 4, 0));
  const std::string c = kHead + "surfaces:\n  - {point: [1, 0, 0.5], normal: [0, 0, 1], stiffness: 1e4, friction: -1}\n";
  EXPECT_TRUE(fails_at(c, "surfaces[0].friction", 4, 0));
  const std::string e = kHead + "surfaces:\n  - {point: [1, 0], normal: [0, 0, 1], stiffness: 1e4, friction: 0}\n";
  EXPECT_TRUE(fails_at(e, "surfaces[0].point", 4, 0));
  const std::string f = kHead + "surfaces: {point: [1, 0, 0]}\n";
  EXPECT_TRUE(fails_at(f, "surfaces", 3, 0));
  const std::string g = kHead + "surfaces:\n  - {point: [1, 0, 0], normal: [0, 0, 1], stiffness: 1e4}\n";
  EXPECT_TRUE(fails_at(g, "surfaces[0].friction", 4, 0));
}
