// The hands-off drift tracker of the sensing chain (include/wtp/sense/sense.hpp,
// config/sensor.md "Drift"), driven cycle by cycle with a drift the test
// makes itself: the residual the tracker sees is the true drift less its own
// correction, as in the wrench stage.
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "wtp/sense/sense.hpp"

using namespace wtp;
using namespace wtp::sense;

namespace {

constexpr double kDt = 1.0 / 500.0;

// A closed loop of one tracker: each cycle the gauge offset is drift(t) (S,
// N / N m) plus a load(t); the tracker sees that less its correction.
struct Loop {
  DriftTracker tr;
  std::mt19937_64 g{7};
  double noise_n = 0.0;  // std dev of each cycle's force components, N
  int cycle = 0;
  int faults = 0, total_faults = 0;
  double first_fault_s = -1.0;
  explicit Loop(const DriftParams& p = DriftParams{}) { tr.configure(p); }
  double t() const { return cycle * kDt; }
  template <typename Drift, typename Load>
  void run_to(double t_end, Drift drift, Load load, bool track = true) {
    std::normal_distribution<double> n(0.0, 1.0);
    while (t() < t_end - 1e-9) {
      Vec6 r = drift(t()) + load(t()) - tr.correction_S();
      if (noise_n > 0.0)
        for (int i = 0; i < 3; ++i) r[i] += noise_n * n(g);
      const DriftReport rep = tr.step(track, r);
      if (rep.fault) {
        if (first_fault_s < 0) first_fault_s = t();
        ++faults;
        if (rep.total) ++total_faults;
      }
      ++cycle;
    }
  }
};

Vec6 fx(double v) { return (Vec6() << v, 0, 0, 0, 0, 0).finished(); }
Vec6 tz(double v) { return (Vec6() << 0, 0, 0, 0, 0, v).finished(); }
auto none = [](double) { return Vec6::Zero().eval(); };

}  // namespace

TEST(DriftTracker, HorizonAndWindowFromTheParameters) {
  DriftTracker tr;
  tr.configure(DriftParams{});
  EXPECT_EQ(tr.window_cycles(), 250);   // 0.5 s at 500 Hz
  EXPECT_EQ(tr.horizon_windows(), 40);  // 2 x 1 N / 0.1 N/s = 20 s = 40 windows (torque: 2 x 0.1 / 0.01 = 20 s)
  DriftParams p;
  p.load_force_n = 0.2;  // 2 x 0.2 / 0.1 = 4 s: the horizon's floor of 10 s wins
  p.load_torque_nm = 0.02;
  tr.configure(p);
  EXPECT_EQ(tr.horizon_windows(), 20);
}

// 3 N over 60 s (0.05 N/s, the rate of the closed-loop test): the residual at
// each window's end stays within the noise band plus the drift of the two
// windows a step waits for its confirmation (0.05 + 2 x 0.05 x 0.5 = 0.1 N).
TEST(DriftTracker, TracksARampWithinTheNoiseBandPlusOneWindow) {
  Loop l;
  double worst = 0.0;
  for (double te = 1.0; te <= 60.0 + 1e-9; te += 0.5) {
    l.run_to(te, [](double t) { return fx(0.05 * t); }, none);
    worst = std::max(worst, std::fabs(0.05 * l.t() - l.tr.correction_S()[0]));
  }
  EXPECT_LE(worst, 0.1 + 1e-9);
  EXPECT_NEAR(l.tr.correction_S()[0], 3.0, 0.1);
  EXPECT_EQ(l.tr.correction_S().tail<5>().norm(), 0.0);  // only what drifted moves
  EXPECT_EQ(l.faults, 0);
}

TEST(DriftTracker, TracksATorqueRamp) {
  Loop l;
  l.run_to(60.0, [](double t) { return tz(0.004 * t); }, none);  // 0.24 N m over 60 s
  EXPECT_NEAR(l.tr.correction_S()[5], 0.24, 0.005 + 2 * 0.004 * 0.5 + 1e-9);
  EXPECT_EQ(l.faults, 0);
}

// Noise alone (0.1 N per cycle: a window's mean scatters by 0.1 / sqrt(250) =
// 0.006 N, far inside the 0.05 N band) is never learned: the correction stays
// exactly zero.
TEST(DriftTracker, NoiseAloneIsNotLearned) {
  Loop l;
  l.noise_n = 0.1;
  l.run_to(120.0, none, none);
  EXPECT_EQ(l.tr.correction_S().norm(), 0.0);
}

// The residual is held within the band with noise on top of a drift.
TEST(DriftTracker, ResidualBoundWithNoise) {
  Loop l;
  l.noise_n = 0.1;
  double worst = 0.0;
  for (double te = 2.0; te <= 90.0 + 1e-9; te += 0.5) {
    l.run_to(te, [](double t) { return fx(0.05 * t); }, none);
    worst = std::max(worst, std::fabs(0.05 * l.t() - l.tr.correction_S()[0]));
  }
  // band + two windows + 5 sigma of a window's mean
  EXPECT_LE(worst, 0.05 + 0.05 + 5 * 0.1 / std::sqrt(250.0));
  EXPECT_EQ(l.faults, 0);
}

// 10 N leaned on the tool for 20 s, its onset anywhere in a window: the window
// that holds the onset is not confirmed by the next (a load), the one that
// holds its end follows a load: nothing at all is learned. No fault.
TEST(DriftTracker, ALeanIsNotLearned) {
  for (double onset : {10.0, 10.004, 10.05, 10.2, 10.45}) {
    SCOPED_TRACE(onset);
    Loop l;
    double worst = 0.0;
    auto lean = [onset](double t) { return t >= onset && t < onset + 20.0 ? fx(10.0) : Vec6::Zero().eval(); };
    for (double te = 0.5; te <= 40.0 + 1e-9; te += 0.5) {
      l.run_to(te, none, lean);
      worst = std::max(worst, l.tr.correction_S().norm());
    }
    EXPECT_EQ(worst, 0.0);
    EXPECT_EQ(l.faults, 0);
  }
}

// A lean during a drift: the drift learned before it stays, nothing of the lean
// is added beyond one window's slew, and tracking resumes after it.
TEST(DriftTracker, ALeanDuringADriftFreezesThenTrackingResumes) {
  Loop l;
  auto drift = [](double t) { return fx(0.02 * t); };
  l.run_to(30.0, drift, none);
  const double before = l.tr.correction_S()[0];
  auto lean = [](double t) { return t >= 30.1 && t < 45.0 ? fx(-8.0) : Vec6::Zero().eval(); };
  l.run_to(44.9, drift, lean);
  // at most the drift's own steps of the two windows before the load was seen
  EXPECT_LE(std::fabs(l.tr.correction_S()[0] - before), 2 * 0.02 * 0.5 + 0.05 + 1e-9);
  l.run_to(60.0, drift, lean);
  EXPECT_NEAR(l.tr.correction_S()[0], 0.02 * 60.0, 0.05 + 0.02 + 1e-9);
  EXPECT_EQ(l.faults, 0);
}

// Frozen (guiding, playback ...): nothing is learned whatever the residual, the
// correction in use stays, and the partial window is dropped.
TEST(DriftTracker, FrozenWhileNotTracking) {
  Loop l;
  l.run_to(20.0, [](double t) { return fx(0.05 * t); }, none);
  const Vec6 held = l.tr.correction_S();
  ASSERT_GT(held[0], 0.9);
  l.run_to(40.0, [](double) { return fx(30.0); }, none, false);  // the operator pushes 30 N
  EXPECT_EQ(l.tr.correction_S(), held);
  // 200 cycles of 0.6 N residual, freeze, then 250 cycles of none: the 0.6 N
  // would be learned (0.48 N mean) if the partial window were kept.
  DriftTracker tr;
  tr.configure(DriftParams{});
  for (int i = 0; i < 200; ++i) tr.step(true, fx(0.6));
  tr.step(false, fx(0.6));
  for (int i = 0; i < 250; ++i) tr.step(true, Vec6::Zero());
  EXPECT_EQ(tr.correction_S().norm(), 0.0);
}

TEST(DriftTracker, DisabledLearnsNothing) {
  DriftParams p;
  p.enabled = false;
  Loop l(p);
  l.run_to(60.0, [](double t) { return fx(0.05 * t); }, none);
  EXPECT_EQ(l.tr.correction_S().norm(), 0.0);
  EXPECT_EQ(l.faults, 0);
}

// 0.15 N/s: beyond the 0.1 N/s bound, within the tracker's 0.2 N/s slew. The
// horizon of 20 s measures about 0.15 N/s: the fault at the end of the first
// horizon (20 s after tracking began), the correction then back at zero.
TEST(DriftTracker, FaultOnRate) {
  Loop l;
  // the 40th window closes on the 10000th cycle, t = 19.998 s
  l.run_to(20.0 - 1.5 * kDt, [](double t) { return fx(0.15 * t); }, none);
  EXPECT_EQ(l.faults, 0);
  l.run_to(20.0, [](double t) { return fx(0.15 * t); }, none);
  EXPECT_EQ(l.faults, 1);
  EXPECT_EQ(l.total_faults, 0);
  EXPECT_NEAR(l.first_fault_s, 20.0 - kDt, 1e-9);
  EXPECT_EQ(l.tr.correction_S().norm(), 0.0);
}

// 0.09 N/s (below the rate bound) for long enough: the total bound 10 N is
// crossed at about 10 / 0.09 = 111 s (the correction lags by at most the band
// plus two windows, 0.05 + 0.09 N: at most 1.6 s later). No rate fault first.
TEST(DriftTracker, FaultOnTotal) {
  Loop l;
  l.run_to(130.0, [](double t) { return fx(0.09 * t); }, none);
  ASSERT_GE(l.faults, 1);
  EXPECT_EQ(l.total_faults, 1);
  EXPECT_GE(l.first_fault_s, 10.0 / 0.09 - 0.5);
  EXPECT_LE(l.first_fault_s, 10.0 / 0.09 + 1.6 + 0.5);
}

TEST(DriftTracker, TorqueTotalBound) {
  DriftParams p;
  p.total_torque_nm = 0.1;
  Loop l(p);
  l.run_to(40.0, [](double t) { return tz(0.005 * t); }, none);  // 0.1 N m at 20 s
  ASSERT_EQ(l.total_faults, 1);
  EXPECT_NEAR(l.first_fault_s, 20.0, 1.5);
}

// A new bias: the correction back to zero, and a drift learned from there.
TEST(DriftTracker, RestartOnBias) {
  Loop l;
  l.run_to(30.0, [](double t) { return fx(0.05 * t); }, none);
  ASSERT_GT(l.tr.correction_S()[0], 1.4);
  l.tr.restart();
  EXPECT_EQ(l.tr.correction_S().norm(), 0.0);
  // the bias absorbed the 1.5 N: from here the gauges drift from zero again
  l.run_to(60.0, [](double t) { return fx(0.05 * (t - 30.0)); }, none);
  EXPECT_NEAR(l.tr.correction_S()[0], 1.5, 0.1);
}

TEST(DriftTracker, NonFiniteResidualIsSkipped) {
  DriftTracker tr;
  tr.configure(DriftParams{});
  Vec6 bad = fx(0.5);
  bad[2] = std::nan("");
  for (int i = 0; i < 1000; ++i) tr.step(true, bad);
  EXPECT_TRUE(all_finite(tr.correction_S()));
  EXPECT_EQ(tr.correction_S().norm(), 0.0);
}
