// The operator in the loop, on the virtual clock (README, "Stability
// observer"): the simulated controller's lag with a stiff grip on a light
// virtual tool makes the coupled loop oscillate; the observer detects it and
// brings it to rest; an ordinary hand-driven walk-through never makes it act.
// The cells are the map's (tests/support/stability_lab.hpp, build/stability_map).
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <string>
#include <vector>

#include "../support/sim_rig.hpp"
#include "../support/stability_lab.hpp"

namespace wtp {
namespace {

Config base_config() {
  Config c;
  std::string err;
  EXPECT_TRUE(testsupport::load_config_file("config/cell.yaml", c, &err)) << err;
  return c;
}

// An unstable cell of the map with the observer off: a light virtual tool on a stiff grip.
constexpr double kLightKg = 1.0, kStiffNpm = 3000.0, kRunS = 6.0;

// Without the observer the lag of the position loop (c4g_sim.yaml servo) makes this
// grip oscillate: the force oscillation does not die out, the position shakes.
TEST(StabilityLoop, StiffGripOnALightToolOscillatesWithoutTheObserver) {
  const Config cfg = base_config();
  lab::CellResult c;
  std::string err;
  ASSERT_TRUE(lab::run_grip(cfg, kLightKg, kStiffNpm, false, kRunS, c, &err)) << err;
  EXPECT_FALSE(c.stable) << "residual force " << c.last.force_n << " N (before " << c.before.force_n << ")";
  EXPECT_GT(c.last.force_n, lab::kStableForceN);
  EXPECT_GT(c.t_onset_s, 0.3) << "the oscillation starts once the hand grips";
  EXPECT_EQ(c.adapt_max, 1.0) << "observer off: adapt stays 1";
  EXPECT_GT(c.index_max, 1.0) << "the index is still computed and sees it";
}

// With the observer: detected soon after the onset, the oscillation gone, adapt
// bounded; the force stays far inside the sensor's range (130 N at S).
TEST(StabilityLoop, ObserverDetectsAndEndsTheOscillation) {
  const Config cfg = base_config();
  lab::CellResult c;
  std::string err;
  std::vector<CycleRecord> rec;
  ASSERT_TRUE(lab::run_grip(cfg, kLightKg, kStiffNpm, true, kRunS, c, &err, &rec)) << err;
  ASSERT_GT(c.t_onset_s, 0.0);
  ASSERT_GT(c.t_detect_s, 0.0) << "never detected";
  const double detect_ms = 1e3 * (c.t_detect_s - c.t_onset_s);
  std::printf("[ stability ] %.1f kg, %.0f N/m: onset %.3f s, adapt > 1 at %.3f s (%.0f ms), adapt max %.2f end %.2f, "
              "residual %.3f N / %.4f mm, peak band force %.1f N\n",
              kLightKg, kStiffNpm, c.t_onset_s, c.t_detect_s, detect_ms, c.adapt_max, c.adapt_end, c.last.force_n,
              c.last.pos_mm, c.band_peak_n);
  EXPECT_GE(detect_ms, 0.0);
  EXPECT_LT(detect_ms, 300.0) << "detection within 0.3 s of the onset";
  EXPECT_TRUE(c.stable);
  EXPECT_FALSE(c.fault) << c.fault_name;
  EXPECT_LT(c.last.force_n, lab::kStableForceN) << "residual force oscillation, N RMS";
  EXPECT_LT(c.last.pos_mm, 0.1) << "residual position oscillation, mm RMS";
  EXPECT_GT(c.adapt_max, 1.0);
  EXPECT_LE(c.adapt_max, cfg.virtual_tool.stability.adapt_max);
  double fmax = 0;
  for (const CycleRecord& r : rec) {
    fmax = std::max(fmax, std::sqrt(r.fh[0] * r.fh[0] + r.fh[1] * r.fh[1] + r.fh[2] * r.fh[2]));
    ASSERT_TRUE(std::isfinite(r.adapt) && r.adapt >= 1.0) << "t = " << r.t;
  }
  EXPECT_LT(fmax, 65.0) << "operator force within half the sensor's 130 N";
}

// Never a false alarm: a hand-driven walk-through with the default virtual tool
// and a 500 N/m grip through the scenarios' workspace, adapt exactly 1 every cycle.
TEST(StabilityLoop, OrdinaryWalkThroughNeverAdapts) {
  const Config cfg = base_config();
  HandSpec hand = lab::grip_hand(500.0);
  Scenario sc;
  sc.initial_joints = lab::start_joints();
  sc.noise.force = 0.05;
  sc.noise.torque = 0.002;
  sc.enabling.push_back(EnableKey{0.0, Enable::released});
  sc.enabling.push_back(EnableKey{0.3, Enable::center});
  sc.hand = hand;
  sc.hand.grip_t = 0.3;
  const Vec3 p0 = lab::grasp_point(cfg, lab::start_joints());
  // 0.2 m out in 1.5 s, held, a diagonal back, up and down: speeds up to about 0.25 m/s.
  const double t[] = {1.8, 2.8, 4.3, 5.3, 6.3, 7.3};
  const Vec3 p[] = {p0 + Vec3(0.2, 0, 0), p0 + Vec3(0.2, 0, 0),   p0 + Vec3(0.05, 0.15, 0),
                    p0 + Vec3(0.05, 0.15, 0.1), p0 + Vec3(0.05, 0.15, 0.1), p0};
  for (int i = 0; i < 6; ++i) sc.hand.targets.push_back(HandTarget{t[i], p[i]});
  sc.duration = 8.5;
  sc.source = "walk_through_500";
  testsupport::SimRig rig;
  std::string err;
  ASSERT_TRUE(rig.init(cfg, sc, 1, nullptr, &err, false)) << err;
  rig.run();
  int acted = 0, faults = 0, guiding = 0;
  double idx = 0, moved = 0;
  for (const CycleRecord& r : rig.records()) {
    if (r.adapt != 1.0) ++acted;
    if (r.fault != Fault::none) ++faults;
    if (r.state == BoxState::guiding) ++guiding;
    idx = std::max(idx, r.stability);
    moved = std::max(moved, (lab::grasp_point(cfg, lab::actual_joints(r)) - p0).norm());
  }
  std::printf("[ stability ] walk-through, 500 N/m grip: largest index %.3f, P moved up to %.3f m\n", idx, moved);
  EXPECT_EQ(acted, 0) << "cycles with adapt != 1";
  EXPECT_EQ(faults, 0);
  EXPECT_GT(guiding, 3000);
  EXPECT_GT(moved, 0.15) << "the hand really moved the robot";
  EXPECT_LT(idx, 1.0);
}

}  // namespace
}  // namespace wtp

namespace wtp {
namespace {

// Voluntary steps of the operator's force at P (tests/support/stability_lab.hpp,
// step_scenario): a hard push (the whole force within one cycle) and an abrupt
// release (let go within one cycle, the tool still moving), 20, 40 and 60 N in
// five directions, on a 0.5 kg virtual tool and on the default one. The sensor
// sees them in range: P is 0.10 m below S (the flange points down), so a force
// F at P makes |F| <= 60 N (130 N) and a torque at S of 0.10 m x F_horizontal,
// at most 6 N m (10 N m). A step is not an oscillation: adapt stays exactly 1.
struct StepCase {
  double mass_kg;
  double force_n;
  Vec3 dir;
  lab::StepKind kind;
};

std::vector<StepCase> step_cases(double default_kg) {
  const Vec3 dirs[] = {Vec3(1, 0, 0), Vec3(0, -1, 0), Vec3(0, 0, 1), Vec3(0, 0, -1),
                       Vec3(-1, 1, 0).normalized()};
  std::vector<StepCase> v;
  for (double m : {0.5, default_kg})
    for (double f : {20.0, 40.0, 60.0})
      for (const Vec3& d : dirs)
        for (lab::StepKind k : {lab::StepKind::push, lab::StepKind::release}) v.push_back(StepCase{m, f, d, k});
  return v;
}

TEST(StabilityLoop, VoluntaryStepsNeverAdapt) {
  const Config cfg = base_config();
  constexpr double kGraspOffsetM = 0.10;  // config/cell.yaml tool.grasp: P 0.10 m along S's z
  int runs = 0, acted = 0;
  for (const StepCase& c : step_cases(cfg.virtual_tool.mass)) {
    const Vec3 f = c.force_n * c.dir;
    ASSERT_LE(f.norm(), 130.0);
    ASSERT_LE(kGraspOffsetM * Vec3(f.x(), f.y(), 0).norm(), 10.0) << "torque at S within range";
    lab::StepResult r;
    std::string err;
    ASSERT_TRUE(lab::run_step(cfg, c.mass_kg, f, c.kind, 3.5, r, &err)) << err;
    ++runs;
    const char* kind = c.kind == lab::StepKind::push ? "push" : "release";
    if (r.adapt_max != 1.0) ++acted;
    std::printf("[ step ] %5.1f kg %4.0f N along (%5.2f %5.2f %5.2f) %-7s: adapt max %.3f, above 1 for %.3f s, "
                "index max %.2f, moved %.3f m%s\n",
                c.mass_kg, c.force_n, c.dir.x(), c.dir.y(), c.dir.z(), kind, r.adapt_max, r.adapt_above_s,
                r.index_max, r.moved_m, r.fault ? " FAULT" : "");
    EXPECT_EQ(r.adapt_max, 1.0) << c.mass_kg << " kg, " << c.force_n << " N " << kind;
    EXPECT_FALSE(r.fault) << c.mass_kg << " kg, " << c.force_n << " N " << kind;
    EXPECT_GT(r.moved_m, 0.005) << "the step really moved the tool";
  }
  std::printf("[ step ] %d runs, %d with adapt > 1\n", runs, acted);
}

}  // namespace
}  // namespace wtp
