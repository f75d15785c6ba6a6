// The stability observer (include/wtp/control/stability.hpp): the band filters
// against their analytic responses, the band power's sign and size for
// sinusoids in phase, in anti-phase and in quadrature, the index, the rise of
// adapt, its hold and relaxation against the closed-form solution, the cap,
// the disabled observer, bad inputs, the spec checks.
#include <gtest/gtest.h>

#include <cmath>
#include <complex>
#include <limits>
#include <random>

#include "wtp/control/stability.hpp"

using namespace wtp;
using namespace wtp::control;

namespace {

const double kPiS = 3.14159265358979323846;
const double kDt = 0.002;

// |H|^2 of the band at f_hz, from the continuous prototypes the filters are
// designed from: Butterworth high-pass through the bilinear transform (prewarped)
// and the one-pole low-pass y += a (x - y), evaluated on the unit circle.
double band_gain2(const StabilitySpec& s, double f_hz) {
  const double r = std::tan(kPiS * s.band_lo_hz * kDt) / std::tan(kPiS * f_hz * kDt);
  const double hp2 = 1.0 / (1.0 + std::pow(r, 4));
  const double a = 1.0 - std::exp(-2 * kPiS * s.band_hi_hz * kDt);
  const std::complex<double> z = std::polar(1.0, -2 * kPiS * f_hz * kDt);  // z^-1
  const double lp2 = std::norm(a / (1.0 - (1.0 - a) * z));
  return hp2 * lp2;
}

struct Obs {
  StabilityState st{};
  StabilityOutputs out{};
  double t = 0;
};

// Force F sin(w t) and velocity V sin(w t + phi) along x for `seconds`.
void drive(const StabilityParams& p, Obs& r, double f_hz, double F, double V, double phi, double seconds) {
  const int n = int(std::lround(seconds / kDt));
  for (int k = 0; k < n; ++k) {
    StabilityInputs in;
    const double w = 2 * kPiS * f_hz * r.t;
    in.force_w_n = Vec3(F * std::sin(w), 0, 0);
    in.v_P_mps = Vec3(V * std::sin(w + phi), 0, 0);
    stability_step(p, in, kDt, r.st, r.out);
    r.t += kDt;
  }
}

// Mean of the band power over `periods` whole periods (removes the 2 w ripple).
double mean_power(const StabilityParams& p, Obs& r, double f_hz, double F, double V, double phi, int periods) {
  const int n = int(std::lround(periods / f_hz / kDt));
  double sum = 0;
  for (int k = 0; k < n; ++k) {
    drive(p, r, f_hz, F, V, phi, kDt);
    sum += r.out.power_w;
  }
  return sum / n;
}

}  // namespace

TEST(Stability, DefaultsAreValid) {
  const StabilitySpec s;
  EXPECT_EQ(stability_spec_error(s), nullptr);
  EXPECT_TRUE(s.enabled);
  EXPECT_LT(s.band_lo_hz, s.band_hi_hz);
}

TEST(Stability, BandFilterMatchesItsAnalyticResponse) {
  const StabilitySpec s;
  const StabilityParams p = make_stability(s, kDt);
  // In phase, F = V = 1: the mean band power is 1/2 |H|^2 (both signals through the same filter;
  // at the lower corner, 15 Hz, the Butterworth high-pass passes half the power).
  for (double f : {5.0, 15.0, 30.0, 60.0, 120.0}) {
    Obs r;
    drive(p, r, f, 1.0, 1.0, 0.0, 2.0);  // well past the filters' and the average's start-up
    const double m = mean_power(p, r, f, 1.0, 1.0, 0.0, 20);
    EXPECT_NEAR(m, 0.5 * band_gain2(s, f), 0.02 * 0.5 * band_gain2(s, f) + 1e-9) << f << " Hz";
    EXPECT_EQ(r.out.index, 0.0) << "the robot absorbs: nothing is generated";
    EXPECT_EQ(r.out.adapt, 1.0);
  }
  // RMS outputs: |H| / sqrt(2) for unit sinusoids.
  Obs r;
  drive(p, r, 30.0, 2.0, 0.01, 0.0, 2.0);
  EXPECT_NEAR(r.out.f_rms_n, 2.0 * std::sqrt(band_gain2(s, 30.0) / 2), 0.03 * 2.0);
  EXPECT_NEAR(r.out.v_rms_mps, 0.01 * std::sqrt(band_gain2(s, 30.0) / 2), 0.03 * 0.01);
}

TEST(Stability, GeneratedPowerSetsTheIndexAndRaisesAdapt) {
  const StabilitySpec s;
  const StabilityParams p = make_stability(s, kDt);
  // Anti-phase at 30 Hz: the robot feeds F V / 2 |H|^2 into the hand.
  const double F = 10.0, V = 0.05, f = 30.0;
  const double gen = 0.5 * F * V * band_gain2(s, f);
  ASSERT_GT(gen / s.threshold_w, 2.0) << "the case must be well above the threshold";
  Obs r;
  drive(p, r, f, F, V, kPiS, 0.6);
  EXPECT_NEAR(r.out.power_w, -gen, 0.1 * gen);
  EXPECT_NEAR(r.out.index, gen / s.threshold_w, 0.1 * gen / s.threshold_w);
  EXPECT_TRUE(r.out.detected);
  EXPECT_GT(r.out.adapt, 1.0);
  // Detected from the end of the first window on (and for the rest of the 0.6 s):
  // ln(adapt) grows by ln 2 every rise_s.
  Obs q;
  double t_first = -1, adapt_prev = 1.0;
  for (int k = 0; k < 300; ++k) {
    drive(p, q, f, F, V, kPiS, kDt);
    if (q.out.detected && t_first < 0) t_first = q.t;
    EXPECT_GE(q.out.adapt, adapt_prev) << "adapt never falls while detected";
    adapt_prev = q.out.adapt;
  }
  ASSERT_GT(t_first, 0);
  EXPECT_GE(t_first, s.window_s - 1e-9) << "not judged before one window";
  EXPECT_LT(t_first, 0.25) << "detected within a few windows";
  const double expect = std::pow(2.0, (q.t - t_first + kDt) / s.rise_s);
  EXPECT_NEAR(q.out.adapt, std::min(expect, s.adapt_max), 0.02 * expect);
}

TEST(Stability, QuadratureAndOutOfBandStayQuiet) {
  const StabilitySpec s;
  const StabilityParams p = make_stability(s, kDt);
  // Reactive power (90 degrees) has no mean: never detected.
  Obs r;
  drive(p, r, 30.0, 20.0, 0.1, kPiS / 2, 3.0);
  EXPECT_LT(r.out.index, 0.1 * 0.5 * 20.0 * 0.1 * band_gain2(s, 30.0) / s.threshold_w + 0.05);
  EXPECT_FALSE(r.out.detected);
  EXPECT_EQ(r.out.adapt, 1.0);
  // A slow anti-phase swing (1 Hz, voluntary motion) lies below the band.
  Obs q;
  drive(p, q, 1.0, 30.0, 0.2, kPiS, 5.0);
  EXPECT_LT(q.out.index, 0.05);
  EXPECT_EQ(q.out.adapt, 1.0);
}

// A step is not an oscillation: an 80 N force step met by a 0.5 m/s velocity step the other way
// makes a burst of generated band power far above the threshold, but the band force crosses zero
// once or twice: never detected. The same power as a 30 Hz oscillation is.
TEST(Stability, AStepIsNotAnOscillation) {
  const StabilitySpec s;
  const StabilityParams p = make_stability(s, kDt);
  Obs r;
  double index_max = 0, crossings_max = 0;
  for (int k = 0; k < int(2.0 / kDt); ++k) {
    StabilityInputs in;
    if (r.t >= 0.5) {
      in.force_w_n = Vec3(80.0, 0, 0);
      in.v_P_mps = Vec3(-0.5, 0, 0);
    }
    stability_step(p, in, kDt, r.st, r.out);
    r.t += kDt;
    index_max = std::max(index_max, r.out.index);
    crossings_max = std::max(crossings_max, double(r.out.lobes));
    EXPECT_FALSE(r.out.detected) << r.t;
    EXPECT_EQ(r.out.adapt, 1.0);
  }
  EXPECT_GT(index_max, 10.0) << "the burst is far above the threshold";
  EXPECT_LT(crossings_max, double(kLobes)) << "a single lobe";
  // A 30 Hz oscillation: every lobe at its full height.
  Obs q;
  drive(p, q, 30.0, 10.0, 0.05, kPiS, 1.0);
  EXPECT_TRUE(q.out.oscillating);
  EXPECT_EQ(q.out.lobes, kLobes);
  EXPECT_TRUE(q.out.detected);
}

namespace {

// The voluntary step of a closed loop, open-loop: the operator's force steps
// by dF at t0 (over one cycle) on top of sensor noise (0.05 N RMS per axis,
// as the map's cells); P's velocity answers dV later through the position
// loop, modelled as a transport delay d then a first-order lag tau:
// v(t) = V0 + dV (1 - exp(-(t - t0 - d) / tau)) for t > t0 + d.
struct StepRun {
  double index_max = 0;
  int lobes_max = 0;  ///< most lobes in a row while the index is >= 1
  bool detected = false;
  double adapt_max = 1;
};

StepRun step_run(const StabilityParams& p, double F0, double dF, double V0, double dV, uint32_t seed) {
  const double t0 = 1.0, d = 0.010, tau = 0.010;
  std::mt19937 gen(seed);
  std::normal_distribution<double> noise(0.0, 0.05);
  Obs r;
  StepRun o;
  for (int k = 0; k < int(3.0 / kDt); ++k) {
    StabilityInputs in;
    const double u = r.t - t0 - d;
    in.force_w_n = Vec3(F0 + (r.t >= t0 ? dF : 0.0) + noise(gen), noise(gen), noise(gen));
    in.v_P_mps = Vec3(V0 + (u > 0 ? dV * (1.0 - std::exp(-u / tau)) : 0.0), 0, 0);
    stability_step(p, in, kDt, r.st, r.out);
    r.t += kDt;
    if (r.t > t0) {
      o.index_max = std::max(o.index_max, r.out.index);
      if (r.out.index >= 1.0) o.lobes_max = std::max(o.lobes_max, r.out.lobes);  // lobes while the power is high
    }
    o.detected = o.detected || r.out.detected;
    o.adapt_max = std::max(o.adapt_max, r.out.adapt);
  }
  return o;
}

// First cycle (s after t0) at which a 30 Hz anti-phase oscillation F sin, -V sin starting at t0
// (amplitude growing by `growth` per period, on top of the same noise) is detected; -1 never.
double detect_after(const StabilityParams& p, double F, double V, double growth, double t0, uint32_t seed) {
  std::mt19937 gen(seed);
  std::normal_distribution<double> noise(0.0, 0.05);
  const double f_hz = 30.0;
  Obs r;
  for (int k = 0; k < int((t0 + 1.0) / kDt); ++k) {
    StabilityInputs in;
    const double u = r.t - t0;
    const double g = u > 0 ? std::pow(growth, u * f_hz) : 0.0;
    const double x = g * std::sin(2 * kPiS * f_hz * u);
    in.force_w_n = Vec3(F * x + noise(gen), noise(gen), noise(gen));
    in.v_P_mps = Vec3(-V * x, 0, 0);
    stability_step(p, in, kDt, r.st, r.out);
    r.t += kDt;
    if (r.out.detected) return r.t - t0;
  }
  return -1;
}

}  // namespace

// A hard push and an abrupt release (60 N within one cycle, the tool answering 0.25 m/s 10 ms
// later): the band power of the transient is above the threshold (the index alone would adapt),
// but the band force makes one lobe, far above the noise before it and the high-pass's
// undershoot after it: never a sustained oscillation, adapt stays 1. Five noise seeds each.
TEST(Stability, AVoluntaryPushAndReleaseAreNotDetected) {
  const StabilityParams p = make_stability(StabilitySpec{}, kDt);
  for (uint32_t seed = 1; seed <= 5; ++seed) {
    const StepRun push = step_run(p, 0.0, 60.0, 0.0, 0.25, seed);
    EXPECT_GT(push.index_max, 1.0) << "the push's transient makes band power above the threshold";
    EXPECT_LT(push.lobes_max, kLobes);
    EXPECT_FALSE(push.detected) << "push, seed " << seed;
    EXPECT_EQ(push.adapt_max, 1.0);
    const StepRun release = step_run(p, 60.0, -60.0, 0.25, -0.25, seed);
    EXPECT_GT(release.index_max, 1.0) << "the release's transient too";
    EXPECT_LT(release.lobes_max, kLobes);
    EXPECT_FALSE(release.detected) << "release, seed " << seed;
    EXPECT_EQ(release.adapt_max, 1.0);
  }
}

// A ringing that dies out (30 Hz, each half-cycle 0.3 of the one before, the robot side
// generating: anti-phase) is not sustained: its lobes fall under half the amplitude at once.
TEST(Stability, ADecayingRingingIsNotDetected) {
  const StabilityParams p = make_stability(StabilitySpec{}, kDt);
  Obs r;
  const double f_hz = 30.0, per_half = 0.3, t0 = 0.5;
  const double sigma = -2.0 * f_hz * std::log(per_half);  // e^{-sigma / (2 f)} = per_half
  double index_max = 0;
  for (int k = 0; k < int(2.0 / kDt); ++k) {
    StabilityInputs in;
    const double u = r.t - t0;
    const double x = u > 0 ? std::exp(-sigma * u) * std::sin(2 * kPiS * f_hz * u) : 0.0;
    in.force_w_n = Vec3(60.0 * x, 0, 0);
    in.v_P_mps = Vec3(-0.3 * x, 0, 0);
    stability_step(p, in, kDt, r.st, r.out);
    r.t += kDt;
    index_max = std::max(index_max, r.out.index);
    EXPECT_FALSE(r.out.detected) << r.t;
  }
  EXPECT_GT(index_max, 1.0) << "the ringing generates band power above the threshold";
  EXPECT_EQ(r.out.adapt, 1.0);
}

// A sustained oscillation is detected once it has made kLobes lobes: 30 Hz, steady or growing
// (x1.5 a period), index well above 1, starting on a settled observer. The lobes take
// kLobes + 1 half-periods (83 ms at 30 Hz) counted from the first crossing past the
// hysteresis; the detection lies between kLobes half-periods and 120 ms after the start.
TEST(Stability, ASustainedOscillationIsDetectedWithinTwoPeriods) {
  const StabilityParams p = make_stability(StabilitySpec{}, kDt);
  const double half = 1.0 / 60.0;
  for (uint32_t seed = 1; seed <= 3; ++seed) {
    for (double growth : {1.0, 1.5}) {
      const double F = growth > 1.0 ? 2.0 : 10.0, V = growth > 1.0 ? 0.02 : 0.05;
      const double t = detect_after(p, F, V, growth, 1.0, seed);
      std::printf("[ detect ] 30 Hz, growth %.1f a period, seed %u: detected %.0f ms after the start\n", growth, seed,
                  1e3 * t);
      EXPECT_GE(t, kLobes * half) << "two periods first";
      EXPECT_LT(t, 0.120) << "growth " << growth << ", seed " << seed;
    }
  }
}

TEST(Stability, HoldThenRelaxTowardsTheFloorThenOne) {
  StabilitySpec s;
  s.rise_s = 0.05;
  const StabilityParams p = make_stability(s, kDt);
  Obs r;
  drive(p, r, 30.0, 10.0, 0.05, kPiS, 0.5);
  ASSERT_TRUE(r.out.detected);
  // The oscillation stops: the index decays with the window; adapt holds until hold_s of quiet.
  double ln_peak = 0, t_quiet = -1, adapt_at_quiet = 0;
  for (int k = 0; k < int(3.0 / kDt); ++k) {
    StabilityInputs in;  // zero force and velocity
    stability_step(p, in, kDt, r.st, r.out);
    r.t += kDt;
    ln_peak = std::max(ln_peak, std::log(r.out.adapt));
    if (t_quiet < 0 && r.out.index < 0.5) {
      t_quiet = r.t;
      adapt_at_quiet = r.out.adapt;
    }
    if (t_quiet > 0 && r.t < t_quiet + s.hold_s - 2 * kDt) {
      EXPECT_EQ(r.out.adapt, adapt_at_quiet) << r.t;
    }
  }
  ASSERT_GT(t_quiet, 0);
  // From the end of the hold: ln(floor) = keep ln(peak) e^{-u/Tf}; ln(adapt) follows
  // d/du ln_a = (ln_f - ln_a) / Tr from ln(peak):
  // ln_a(u) = ln_f0 Tf / (Tf - Tr) (e^{-u/Tf} - e^{-u/Tr}) + ln_peak e^{-u/Tr}.
  const double Tf = s.floor_relax_s, Tr = s.relax_s, lf0 = s.floor_keep * ln_peak;
  auto ln_a = [&](double u) { return lf0 * Tf / (Tf - Tr) * (std::exp(-u / Tf) - std::exp(-u / Tr)) + ln_peak * std::exp(-u / Tr); };
  const double t_hold_end = t_quiet + s.hold_s;
  for (int k = 0; k < int(30.0 / kDt); ++k) {
    StabilityInputs in;
    stability_step(p, in, kDt, r.st, r.out);
    r.t += kDt;
    if (k % 2500 == 0) {
      const double u = r.t - t_hold_end;
      EXPECT_NEAR(std::log(r.out.adapt), ln_a(u), 0.01 * ln_peak + 0.002) << "u = " << u;
    }
  }
  EXPECT_LT(r.out.adapt, std::exp(ln_a(r.t - t_hold_end)) * 1.02);
  EXPECT_GT(r.out.adapt, 1.0) << "30 s after, still above 1 (the floor relaxes over floor_relax_s)";
  // Long after, exactly 1 again.
  for (int k = 0; k < int(600.0 / kDt); ++k) {
    StabilityInputs in;
    stability_step(p, in, kDt, r.st, r.out);
  }
  EXPECT_EQ(r.out.adapt, 1.0);
}

TEST(Stability, AdaptCappedAndDisabledObserverNeverActs) {
  StabilitySpec s;
  s.adapt_max = 3.0;
  Obs r;
  drive(make_stability(s, kDt), r, 30.0, 20.0, 0.1, kPiS, 2.0);
  EXPECT_DOUBLE_EQ(r.out.adapt, 3.0);
  s.enabled = false;
  Obs q;
  drive(make_stability(s, kDt), q, 30.0, 20.0, 0.1, kPiS, 2.0);
  EXPECT_TRUE(q.out.detected) << "the index is still computed";
  EXPECT_GT(q.out.index, 1.0);
  EXPECT_EQ(q.out.adapt, 1.0);
}

TEST(Stability, BadInputsAreNotFilteredAndResetForgets) {
  const StabilitySpec s;
  const StabilityParams p = make_stability(s, kDt);
  Obs r;
  drive(p, r, 30.0, 10.0, 0.05, kPiS, 0.5);
  const double adapt = r.out.adapt;
  ASSERT_GT(adapt, 1.0);
  const double nan = std::numeric_limits<double>::quiet_NaN(), inf = std::numeric_limits<double>::infinity();
  StabilityInputs in;
  in.force_w_n = Vec3(nan, 0, 0);
  stability_step(p, in, kDt, r.st, r.out);
  EXPECT_TRUE(std::isfinite(r.out.power_w));
  EXPECT_TRUE(std::isfinite(r.out.adapt));
  in.force_w_n = Vec3::Zero();
  in.v_P_mps = Vec3(0, inf, 0);
  stability_step(p, in, kDt, r.st, r.out);
  EXPECT_TRUE(std::isfinite(r.out.index));
  in.valid = false;
  in.v_P_mps = Vec3::Zero();
  stability_step(p, in, nan, r.st, r.out);  // a bad dt does not move the timers
  EXPECT_TRUE(std::isfinite(r.out.adapt));
  EXPECT_GE(r.out.adapt, 1.0);
  stability_reset(r.st);
  stability_step(p, StabilityInputs{}, kDt, r.st, r.out);
  EXPECT_EQ(r.out.adapt, 1.0);
  EXPECT_EQ(r.out.index, 0.0);
  EXPECT_EQ(r.st.samples, 1);
}

TEST(Stability, SpecChecks) {
  StabilitySpec s;
  s.band_lo_hz = 0;
  EXPECT_NE(stability_spec_error(s), nullptr);
  s = StabilitySpec{};
  s.band_hi_hz = s.band_lo_hz;
  EXPECT_NE(stability_spec_error(s), nullptr);
  s = StabilitySpec{};
  s.band_hi_hz = 150;
  EXPECT_NE(stability_spec_error(s), nullptr);
  s = StabilitySpec{};
  s.threshold_w = 0;
  EXPECT_NE(stability_spec_error(s), nullptr);
  s = StabilitySpec{};
  s.adapt_max = 1.0;
  EXPECT_NE(stability_spec_error(s), nullptr);
  s = StabilitySpec{};
  s.window_s = std::numeric_limits<double>::quiet_NaN();
  EXPECT_NE(stability_spec_error(s), nullptr);
  s = StabilitySpec{};
  s.floor_keep = 1.5;
  EXPECT_NE(stability_spec_error(s), nullptr);
}
