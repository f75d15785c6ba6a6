// Layer 2: the stability observer of the walk-through (config/operator.md,
// "Stability observer"). The operator closes a loop outside the robot's position control
// (paper, section 3, Fig. 2); with a stiff grip, a light virtual tool or the
// position loop's bandwidth and delay, that loop can oscillate. The observer
// watches the power flowing through the operator's port in the band of such
// an oscillation and, when the robot side generates it, makes the virtual
// tool heavier and more damped by a factor `adapt` (on m of eq (6), the
// inertia of eq (7) and the friction D(|v|) of eqs (8)-(9)) until the
// oscillation is gone, then relaxes back to 1.
//
// The test is a band-limited passivity observer (after Hannaford and Ryu):
// with f the operator's force on P and v P's actual velocity (from the
// robot's actual joints), both band-passed to f_b, v_b,
//
//   P_b = < f_b . v_b >   (exponential average over window_s)
//
// is the mean power the operator puts into the robot in that band. A passive
// hand (spring, damper, mass) cannot sustain an oscillation: in a coupled
// instability the robot drives it, and P_b < 0 (the hand dissipates what the
// robot generates). Voluntary motion lies below the band; a tremor or any
// other force the hand itself produces meets a robot that absorbs it (P_b >
// 0) or, for a heavy virtual tool, moves so little that |P_b| stays far below
// the threshold. The index is max(0, -P_b) / threshold_w: 0 when nothing is
// generated, 1 at the threshold.
//
// An instability is a sustained oscillation: detection also needs the band
// force on the axis carrying the most of it to swing to and fro, half-cycle
// after half-cycle, at the height it has now. A half-cycle (a lobe) runs from
// one zero crossing of that force to the next (hysteresis a quarter of its
// RMS); its height is the largest |f_b| inside it. The force oscillates when
// the last kLobes lobes (two periods) all reach kLobeShare of the amplitude
// the band force has now (sqrt(2) times its RMS over window_s) and the last
// kLobes + 1 crossings span at most kLobes + 1 of the band's longest
// half-periods, 1 / (2 band_lo_hz). A growing or steady oscillation passes;
// a voluntary step does not: a push or an abrupt release (or a sensor fault
// ending) puts a single lobe into the band, tens of times the sensor noise,
// and the 2nd-order Butterworth high-pass rings out after it with lobes of about
// e^(-pi/2) = 0.21 and e^(-3 pi/2) = 0.009 of it (its step response
// e^(-x) (cos x - sin x), x = 2 pi band_lo_hz t / sqrt(2)), so the lobes
// before it (the noise) and after it stay far below its amplitude. A
// ringing that dies out within a couple of half-cycles fails the same way.
//
// Pure: no I/O, no clock (time passed in), no allocation, no exceptions.
#pragma once
#include "wtp/math/math.hpp"

namespace wtp {
namespace control {

/// User-level description (config `virtual_tool.stability`).
struct StabilitySpec {
  bool enabled = true;          ///< false: adapt stays 1, the index is still computed
  double band_lo_hz = 15.0;     ///< Hz, lower edge of the band (2nd-order high-pass), (0, band_hi_hz)
  double band_hi_hz = 60.0;     ///< Hz, upper edge (1st-order low-pass), (band_lo_hz, 100]
  double window_s = 0.1;        ///< s, averaging time constant of the band power, [0.02, 5]
  double threshold_w = 0.04;    ///< W, generated band power at which the index reaches 1, > 0
  double rise_s = 0.1;          ///< s, adapt doubles every rise_s while detected, [0.005, 10]
  double adapt_max = 20.0;      ///< largest factor, (1, 1000]
  double hold_s = 1.0;          ///< s, quiet time (index < 0.5) before relaxing, [0, 60]
  double relax_s = 2.0;         ///< s, time constant of ln(adapt) back towards its floor, [0.01, 600]
  double floor_keep = 0.8;      ///< share of ln(adapt) at detection kept as a floor, [0, 1]
  double floor_relax_s = 20.0;  ///< s, time constant of the floor back to 1, [0.01, 3600]
};

/// nullptr if the spec is valid, else a short reason.
const char* stability_spec_error(const StabilitySpec& s);

/// Coefficients of one biquad y = b0 x + b1 x1 + b2 x2 - a1 y1 - a2 y2 (transposed direct form II).
struct Biquad {
  double b0 = 1, b1 = 0, b2 = 0, a1 = 0, a2 = 0;
};

/// Lobes (half-cycles of the band force) judged: two periods of the oscillation.
constexpr int kLobes = 4;
/// Share of the band force's present amplitude (sqrt(2) RMS) every judged lobe must reach.
constexpr double kLobeShare = 0.5;

/// Boot-time parameters: the spec and the filters for the control period.
struct StabilityParams {
  StabilitySpec spec{};
  double dt_s = 0.002;        ///< control period the filters are designed for
  Biquad hp{};                ///< 2nd-order Butterworth high-pass at band_lo_hz (bilinear, prewarped)
  double lp_alpha = 1.0;      ///< 1st-order low-pass at band_hi_hz: y += alpha (x - y)
  double avg_alpha = 0.01;    ///< exponential average over window_s: 1 - exp(-dt / window_s)
  double ln_adapt_max = 2.995732273553991;  ///< ln(spec.adapt_max) (the default: ln 20)
};

/// Parameters for a valid spec at control period dt_s (> 0).
StabilityParams make_stability(const StabilitySpec& s, double dt_s);

/// One band-pass channel per world axis (high-pass then low-pass).
struct BandState {
  Vec3 z1 = Vec3::Zero(), z2 = Vec3::Zero();  ///< biquad state
  Vec3 y = Vec3::Zero();                      ///< low-pass output
};

/// The observer's state (zero-initialised = reset).
struct StabilityState {
  BandState f{}, v{};
  double power_w = 0.0;      ///< exponential average of f_b . v_b, W
  double f2 = 0.0, v2 = 0.0; ///< averages of |f_b|^2 (N^2), |v_b|^2 (m^2/s^2)
  Vec3 f2_axis = Vec3::Zero();     ///< per-axis averages of f_b^2, N^2
  Eigen::Matrix<signed char, 3, 1> sign = Eigen::Matrix<signed char, 3, 1>::Zero();  ///< last side (+1/-1, 0 none)
  Vec3 peak_n = Vec3::Zero();      ///< per axis, largest |f_b| of the lobe under way, N
  Eigen::Matrix<double, 3, kLobes> lobe_n = Eigen::Matrix<double, 3, kLobes>::Zero();  ///< heights of the last lobes, newest last, N
  Eigen::Matrix<uint32_t, 3, kLobes + 1> cross_tick = Eigen::Matrix<uint32_t, 3, kLobes + 1>::Zero();  ///< ticks of the last crossings, newest last
  uint32_t tick = 0;         ///< samples filtered since reset (wraps; only differences are used)
  double ln_adapt = 0.0;     ///< ln(adapt) >= 0
  double ln_floor = 0.0;     ///< ln of the floor adapt relaxes to, >= 0
  double quiet_s = 0.0;      ///< time since the index was last >= 0.5
  int samples = 0;           ///< samples since reset (saturates)
};

/// One cycle's signals.
struct StabilityInputs {
  Vec3 force_w_n = Vec3::Zero();  ///< operator force on P, world, N
  Vec3 v_P_mps = Vec3::Zero();    ///< P's actual velocity (the robot's actual joints), world, m/s
  bool valid = true;              ///< false: the signals are not usable this cycle (nothing is filtered)
};

/// What the observer reports.
struct StabilityOutputs {
  double index = 0.0;     ///< max(0, -P_b) / threshold_w (0 passive; >= 1 detected)
  double adapt = 1.0;     ///< factor >= 1 on the virtual tool's mass, inertia and damping (1 when disabled)
  double power_w = 0.0;   ///< P_b, W (the operator's mean band power into the robot)
  double f_rms_n = 0.0;   ///< band force RMS, N
  double v_rms_mps = 0.0; ///< band velocity RMS, m/s
  int lobes = 0;          ///< newest lobes of the band force on its main axis in a row reaching kLobeShare of its amplitude, 0..kLobes
  bool oscillating = false;  ///< lobes == kLobes within kLobes + 1 of the band's longest half-periods (a sustained oscillation)
  bool detected = false;  ///< index >= 1 and oscillating this cycle
};

/// Forgets everything (adapt back to 1).
void stability_reset(StabilityState& st);

/// One guiding cycle of dt_s (the control period): filters, band power,
/// index, adapt (raised while detected, held for hold_s once quiet, then
/// relaxed towards the floor, the floor towards 1). Non-finite inputs count
/// as invalid. Bounded work, no allocation.
void stability_step(const StabilityParams& p, const StabilityInputs& in, double dt_s, StabilityState& st,
                    StabilityOutputs& out);

}  // namespace control
}  // namespace wtp
