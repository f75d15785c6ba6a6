// Layer 2: force/torque sensing chain (paper sect. 4: ATI SI-130-10 sampled at
// 10 kHz, each channel filtered by a 10-tap moving average; config/keys.md
// "Wrench conventions" for the gravity compensation and the auto bias).
//
//   10 kHz  adc_slot_step   raw counts -> volts, rail flags, empty-read / stuck tracking
//   10 kHz  ft_filter_step  10-tap moving average on integer counts (exact, no drift)
//   500 Hz  BiasEstimator   auto bias over a window of filtered volts
//   500 Hz  wrench_step     C (V - bias) -> S wrench -> operator wrench at P (world)
//   500 Hz  sensor_health   range / saturation / stuck / NaN / read faults
//   500 Hz  DriftTracker    hands-off zero drift in S (config/sensor.md)
//
// Pure code: no I/O, no clock, no heap, no exceptions; includes only math.hpp,
// types.hpp and the layer-1 values of io_types.hpp (RawScan, AdcFormat,
// SensorStatus).
#pragma once
#include <array>
#include <cstdint>

#include "wtp/math/math.hpp"
#include "wtp/math/io_types.hpp"
#include "wtp/math/types.hpp"

namespace wtp {
namespace sense {

constexpr int kFilterTaps = 10;        ///< taps of the moving average (paper sect. 4)
constexpr int kMaxScansPerSlot = 32;   ///< most scans one 10 kHz slot consumes (read buffer size)
constexpr double kFastRate_hz = 10000.0;  ///< rate of adc_slot_step / ft_filter_step
constexpr double kCycleRate_hz = 500.0;   ///< rate of bias / wrench / health

// ---------------------------------------------------------------- adc_sample

/// The counts of each channel that adc_sample does not flag as railed, for
/// one format and saturation level: channel i is railed unless
/// lo[i] <= count <= hi[i] (the rail rule in counts, no conversion).
struct RailBands {
  std::array<uint32_t, kFtChannels> lo{}, hi{};  ///< inclusive bounds; lo > hi: every count railed
  bool valid = false;                            ///< false: not built (each scan is converted to judge it)
};

/// Evaluates adc_sample's rail rule on every count 0..maxdata of each channel
/// and returns the bands when the unrailed counts of each channel are one
/// interval (they are for the linear conversion of a finite format); invalid
/// for maxdata > 2^20 or a rule that is not an interval. Not real-time (at init).
RailBands rail_bands(const AdcFormat& fmt, double saturation_v);

/// Parameters of the adc_sample slot.
struct AdcParams {
  double saturation_v = 9.9;          ///< |V| at or above which a sample counts as railed (0 < x <= 10)
  bool stuck_enabled = false;         ///< stuck-channel detection on/off (off by default)
  int stuck_window_samples = 5000;    ///< 10 kHz samples without change -> stuck (window_s * 10000), >= 1
  uint32_t stuck_tolerance_counts = 0;  ///< a change of at most this many counts is "no change", >= 0
  RailBands bands{};                  ///< rail_bands(fmt, saturation_v) when built: scans judged in counts,
                                      ///< AdcState::last then holds the rail mask only (its volts are not written)
};

/// One converted scan.
struct AdcSample {
  Vec6 volts = Vec6::Zero();  ///< channel voltages, V (linear min_v..max_v over 0..maxdata)
  uint8_t rail_mask = 0;      ///< bit i: channel i at count 0 / >= maxdata or |V| >= saturation_v
};

/// Pure conversion of one scan: v = min_v + (max_v - min_v) * count / maxdata
/// (as comedi_to_phys), counts above maxdata clipped to maxdata; flags rails.
void adc_sample(const RawScan& scan, const AdcFormat& fmt, double saturation_v, AdcSample& out);

/// Flags and counters accumulated by adc_slot_step since the last adc_take_frame.
struct AdcFrameFlags {
  uint8_t rail_mask = 0;       ///< channels railed in any scan of the frame
  uint8_t stuck_mask = 0;      ///< channels currently stuck (only with stuck_enabled)
  uint32_t scans = 0;          ///< scans consumed in the frame
  uint32_t empty_slots = 0;    ///< slots with no scan in the frame
  uint32_t extra_scans = 0;    ///< scans beyond one per slot (catch-up) in the frame
  uint32_t read_errors = 0;    ///< slots whose read reported read_error
  uint32_t overflows = 0;      ///< slots whose read reported overflow
  int32_t empty_run = 0;       ///< consecutive slots without a scan, at the end of the frame
  int32_t max_empty_run = 0;   ///< longest run of consecutive empty slots seen in the frame (a gap
                               ///< that ended inside the frame counts too)
};

/// State of the adc_sample slot (zero-initialised = before the first scan).
struct AdcState {
  AdcSample last;                     ///< last converted scan, held over empty slots
  RawScan last_scan;                  ///< last raw scan
  bool have_scan = false;             ///< at least one scan seen
  int32_t empty_run = 0;              ///< consecutive slots without a scan (saturates at 2^30)
  std::array<uint32_t, kFtChannels> stuck_ref{};  ///< reference count of the stuck detector
  std::array<int32_t, kFtChannels> stuck_age{};   ///< samples since the count left the tolerance band
  uint8_t stuck_mask = 0;             ///< channels currently stuck
  AdcFrameFlags frame;                ///< accumulated since the last adc_take_frame
  uint64_t total_scans = 0, total_empty_slots = 0, total_extra_scans = 0;  ///< lifetime counters
  uint64_t total_read_errors = 0, total_overflows = 0;                     ///< lifetime counters
};

/// 10 kHz slot "adc_sample": consumes the n (0..kMaxScansPerSlot) scans the
/// port returned this minor frame, oldest first, with the port's status.
/// n == 0: counted as an empty slot, the last value is held. n > 1: all are
/// converted (rail flags of all), counted as catch-up. status != ok: counted
/// as a read error / overflow (its scans, if any, are ignored).
void adc_slot_step(const RawScan* scans, int n, SensorStatus status, const AdcFormat& fmt,
                   const AdcParams& p, AdcState& s);

/// Returns the frame flags accumulated since the previous call and clears
/// them (called once per 500 Hz cycle before sensor_health).
AdcFrameFlags adc_take_frame(AdcState& s);

// ----------------------------------------------------------------- ft_filter

/// Exact moving average of the last kFilterTaps integer samples of one
/// channel: O(1) per sample, int64 running sum (never drifts).
class MovingAverage10 {
 public:
  /// Pushes one sample (a raw count, 0..2^32-1).
  void push(uint32_t x) {
    sum_ += static_cast<int64_t>(x) - static_cast<int64_t>(ring_[head_]);
    ring_[head_] = x;
    head_ = head_ + 1 == kFilterTaps ? 0 : head_ + 1;
    if (fill_ < kFilterTaps) ++fill_;
  }
  /// Sum of the samples in the window (the last min(fill, 10)).
  int64_t sum() const { return sum_; }
  /// Samples in the window, 0..kFilterTaps.
  int fill() const { return fill_; }
  /// Mean of the window in counts (0 before the first sample).
  double mean() const { return fill_ ? static_cast<double>(sum_) / fill_ : 0.0; }
  /// Back to empty.
  void reset() { *this = MovingAverage10{}; }

 private:
  std::array<uint32_t, kFilterTaps> ring_{};
  int64_t sum_ = 0;
  int head_ = 0;
  int fill_ = 0;
};

/// State of the ft_filter slot.
struct FtFilterState {
  std::array<MovingAverage10, kFtChannels> ch;  ///< one average per gauge channel
  Vec6 volts = Vec6::Zero();  ///< filtered volts (mean counts converted), updated by ft_filter_step
  bool valid = false;         ///< true once the window is full (kFilterTaps samples)
};

/// 10 kHz slot "ft_filter": feeds the n scans in order into the averages
/// (counts clipped to maxdata), then, with `convert`, converts the mean
/// counts to volts with fmt (the box converts in the minor frame whose
/// control cycle reads them; the sums are exact, so a later conversion gives
/// what an earlier one would have). Before the window is full the mean of the
/// samples so far is used.
void ft_filter_step(const RawScan* scans, int n, const AdcFormat& fmt, FtFilterState& s, bool convert = true);

/// Both 10 kHz slots in order (adc_slot_step then ft_filter_step).
void sense_fast_step(const RawScan* scans, int n, SensorStatus status, const AdcFormat& fmt,
                     const AdcParams& p, AdcState& adc, FtFilterState& filt);

// -------------------------------------------------------------------- wrench

/// The real tool + handle mounted on the sensor (config `tool`).
struct ToolParams {
  double mass_kg = 0.0;                  ///< tool.mass, kg >= 0 (its weight is compensated)
  Vec3 com_S_m = Vec3::Zero();           ///< tool.com: centre of mass c in S, m
  Vec3 r_SP_S_m = Vec3::Zero();          ///< tool.grasp.xyz: S_r_SP, P's origin in S, m
  Mat3 R_SP = Mat3::Identity();          ///< tool.grasp.rpy: S_R_P, P's orientation in S
};

/// Parameters of the wrench slot.
struct WrenchParams {
  Mat6 C = Mat6::Identity();  ///< calibration matrix, volts -> [F (N); T (N m)] in S
  ToolParams tool;            ///< tool mass / com / grasp
  double deadband_force_n = 0.0;    ///< sensor.deadband.force, N >= 0 (0 = off)
  double deadband_torque_nm = 0.0;  ///< sensor.deadband.torque, N m >= 0 (0 = off)
};

/// Inputs of the wrench slot (one 500 Hz cycle).
struct WrenchInputs {
  Vec6 volts = Vec6::Zero();  ///< filtered gauge volts (FtFilterState::volts)
  Vec6 bias_v = Vec6::Zero(); ///< bias volts (BiasEstimator or explicit)
  Mat3 R_S = Mat3::Identity();  ///< sensor orientation in the world at this cycle
  Vec6 drift_S = Vec6::Zero();  ///< learned zero drift in S, N, N m (DriftTracker), subtracted from C (V - bias)
};

/// Outputs of the wrench slot.
struct WrenchOutputs {
  Vec6 wrench_S = Vec6::Zero();  ///< C (V - bias) - drift = [f_S; tau_S] in S, N, N m (what the sensor carries)
  Vec3 f_h_raw_n = Vec3::Zero();    ///< operator force at P, world frame, before the deadband, N
  Vec3 tau_h_raw_nm = Vec3::Zero(); ///< operator torque at P, world frame, before the deadband, N m
  Vec3 f_h_n = Vec3::Zero();        ///< operator force at P, world frame, after the deadband, N
  Vec3 tau_h_nm = Vec3::Zero();     ///< operator torque at P, world frame, after the deadband, N m
  Vec3 f_h_P_n = Vec3::Zero();      ///< f_h_n expressed in P: (R_S S_R_P)^T f_h_n, N
  Vec3 tau_h_P_nm = Vec3::Zero();   ///< tau_h_nm expressed in P, N m
  bool finite = true;  ///< false if any input/output was NaN/inf (then all outputs are zero)
};

/// Forward model of config/keys.md: the S-frame wrench [f_S; tau_S] for the
/// operator's f_h, tau_h at P (world) and the tool weight w = m g at c:
/// f_S = R_S^T (f_h + w), tau_S = S_r_SP x R_S^T f_h + R_S^T tau_h + c x R_S^T w.
Vec6 sensor_wrench_model(const Vec3& f_h_world_n, const Vec3& tau_h_world_nm, const Mat3& R_S,
                         const ToolParams& tool);

/// Smooth deadband of a magnitude x >= 0: g(x) = x - d tanh(x / d) (d > 0),
/// g(x) = x for d <= 0. Odd, g(0) = 0, g'(0) = 0, C-infinity, monotonic;
/// g(x) = x - d + 2 d e^(-2x/d) + ..., i.e. -> x - d sign(x) for |x| >> d.
double smooth_deadband(double x, double d);

/// Isotropic smooth deadband on a vector: scales v by g(|v|) / |v| (direction
/// kept, magnitude shrunk by ~d; zero vector stays zero; d <= 0 returns v).
Vec3 smooth_deadband(const Vec3& v, double d);

/// 500 Hz slot "wrench": f_S, tau_S = C (V - bias) - drift; inverts the model above:
/// f_h = R_S f_S - w, tau_h = R_S (tau_S - S_r_SP x R_S^T f_h - c x R_S^T w);
/// then the deadband on |f_h| and |tau_h|. Every output is checked finite.
void wrench_step(const WrenchInputs& in, const WrenchParams& p, WrenchOutputs& out);

/// The S wrench (WrenchOutputs::wrench_S, the drift already subtracted) less
/// the tool's weight [w_S; c x w_S] at R_S: what the operator (and a drift
/// not yet learned) loads the sensor with, in S, N, N m (the drift tracker's residual).
Vec6 load_residual(const Vec6& wrench_S, const Mat3& R_S, const ToolParams& tool);

/// Inverse of a calibration matrix (for the bias and the simulated sensor).
/// Returns false (C_inv untouched) if C is singular or has a reciprocal
/// condition number below min_rcond. Not real-time (call at configuration).
bool invert_calibration(const Mat6& C, Mat6& C_inv, double min_rcond = 1e-10);

// ---------------------------------------------------------------------- bias

/// Number of 500 Hz cycles of a bias window of window_s seconds (>= 1).
int bias_window_cycles(double window_s, double rate_hz = kCycleRate_hz);

/// Auto bias (config/keys.md): averages the filtered volts over a window of
/// 500 Hz cycles (default 50 = 0.1 s; each sample already a 10-tap average of
/// 10 kHz scans) and sets bias = mean(V) - C^-1 [f_S; tau_S](tool weight only,
/// R_S of the window's last cycle), so the estimate is zero at bias time and
/// the tool weight is compensated (not subtracted twice) afterwards.
class BiasEstimator {
 public:
  /// Starts a new estimate over window_cycles (>= 1) cycles; the previous bias stays in use meanwhile.
  void start(int window_cycles = 50);
  /// Adds one cycle's filtered volts (non-finite samples are skipped). On the
  /// call that completes the window computes the bias and returns true.
  bool step(const Vec6& volts, const Mat3& R_S, const Mat6& C_inv, const ToolParams& tool);
  /// Sets an explicit bias (config `sensor.bias: [6 volts]`); cancels a running estimate.
  void set_explicit(const Vec6& bias_v);
  /// True while a window is being averaged.
  bool running() const { return running_; }
  /// True once a bias (estimated or explicit) is available.
  bool valid() const { return valid_; }
  /// Cycles still to go in the running window (0 when idle).
  int remaining() const { return running_ ? window_ - count_ : 0; }
  /// The bias in use, volts (zero before the first one).
  const Vec6& bias_v() const { return bias_; }

 private:
  Vec6 sum_ = Vec6::Zero();
  Vec6 bias_ = Vec6::Zero();
  int window_ = 50;
  int count_ = 0;
  bool running_ = false;
  bool valid_ = false;
};

/// The bias-window protocol between the safety supervisor and the estimator.
/// The supervisor holds `take_bias` high for its window (hands off); the
/// window's first cycle starts a new estimate, every cycle of it feeds one
/// sample; a window the supervisor closes before the estimate completed is
/// finished on the next sample. done() reports the completed estimate the
/// supervisor waits for (SafetyInputs::bias_done).
class BiasWindow {
 public:
  /// window_cycles (>= 1): samples per estimate; auto_bias false: the fixed bias explicit_v is used.
  void configure(int window_cycles, bool auto_bias, const Vec6& explicit_v);
  /// One 500 Hz cycle.
  void step(bool take_bias, const Vec6& volts, const Mat3& R_S, const Mat6& C_inv, const ToolParams& tool);
  /// Replaces the bias in use by bias_v (volts, finite; e.g. the gauge bias
  /// of a tool identification, README "Tool identification"). Refused (false,
  /// nothing changed) while a window is open or when bias_v is not finite;
  /// done() and the next window are unaffected.
  bool set_bias(const Vec6& bias_v);
  /// The estimate of the latest window is complete.
  bool done() const { return done_; }
  /// A window is open (set_bias is refused until it closes).
  bool window_open() const { return open_; }
  /// The estimator (bias in use, validity).
  const BiasEstimator& estimator() const { return est_; }

 private:
  BiasEstimator est_;
  int cycles_ = 50;
  bool open_ = false, done_ = false;
};

// -------------------------------------------------------------------- health

/// Parameters of the sensor health check.
struct HealthParams {
  Vec6 limits = (Vec6() << 130.0, 130.0, 400.0, 10.0, 10.0, 10.0).finished();  ///< |S wrench| range per axis, N / N m (> 0)
  int missing_limit = 50;  ///< consecutive 10 kHz slots without a scan -> sensor_read (>= 1)
};

/// Inputs of one health check (500 Hz).
struct HealthInputs {
  AdcFrameFlags adc;              ///< adc_take_frame() of this cycle
  Vec6 volts = Vec6::Zero();      ///< filtered volts used this cycle
  Vec6 wrench_S = Vec6::Zero();   ///< WrenchOutputs::wrench_S of this cycle
  bool wrench_finite = true;      ///< WrenchOutputs::finite of this cycle
};

/// Pure per-cycle sensor health: returns the conditions present now as a
/// FaultMask of sensor_range (|wrench_S_i| > limits_i), sensor_saturated
/// (a railed sample this frame), sensor_stuck, sensor_nan (non-finite volts,
/// wrench or outputs), sensor_read (read error / overflow this frame or
/// empty_run >= missing_limit). Latching is the safety logic's business.
FaultMask sensor_health(const HealthInputs& in, const HealthParams& p);

// --------------------------------------------------------------------- drift

/// Parameters of the hands-off drift tracker (config `sensor.drift.*`, the
/// rule and its figures in config/sensor.md).
struct DriftParams {
  bool enabled = true;             ///< sensor.drift.enabled: track and correct
  double window_s = 0.5;           ///< sensor.drift.window, s (0.05..10): residual averaged over this long
  double rate_force_nps = 0.1;     ///< sensor.drift.rate_force, N/s (> 0): fault above; the tracker slews 2x this
  double rate_torque_nmps = 0.01;  ///< sensor.drift.rate_torque, N m/s (> 0): likewise for the torque
  double total_force_n = 10.0;     ///< sensor.drift.total_force, N (> 0): |learned force| above it -> fault
  double total_torque_nm = 1.0;    ///< sensor.drift.total_torque, N m (> 0): |learned torque| above it -> fault
  double load_force_n = 1.0;       ///< sensor.drift.load_force, N (> noise_force): a window mean above it is a
                                   ///< load (a hand, a lean), never learned
  double load_torque_nm = 0.1;     ///< sensor.drift.load_torque, N m (> noise_torque): likewise for the torque
  double noise_force_n = 0.05;     ///< sensor.drift.noise_force, N (>= 0): a window mean within it is not learned
  double noise_torque_nm = 0.005;  ///< sensor.drift.noise_torque, N m (>= 0): likewise for the torque
};

/// Joint speed below which the robot counts as at rest for the tracker
/// (reference and actual, every joint), rad/s.
constexpr double kDriftRestSpeed_radps = 0.002;

/// What one tracker cycle reports.
struct DriftReport {
  bool fault = false;    ///< the learned drift went beyond its rate or total bound this cycle (then restarted at 0)
  bool total = false;    ///< the fault is the total bound (else the rate bound)
  bool loaded = false;   ///< the last window's residual was a load: tracking frozen until one is back within it
};

/// Hands-off drift tracker (config/sensor.md "Drift"): while track is true
/// it averages the residual (load_residual, with the correction already
/// applied) over windows; a window whose mean is within the load
/// threshold asks to move the correction by that mean, beyond the noise band
/// only, at most 2 x rate bound x window, and the step is taken when the
/// next window is no load either and the one before was none; a window
/// beyond it is a load and freezes the learning until a window is back
/// within. The rate (change of the correction over a
/// horizon of continuous tracking, 2 x load / rate bound, at least 10 s) and
/// the total are checked against their bounds. Pure, no heap, O(1) per cycle;
/// a frozen cycle costs one branch.
class DriftTracker {
 public:
  /// Sets the parameters (rate_hz > 0: calls of step per second) and restarts at zero.
  void configure(const DriftParams& p, double rate_hz = kCycleRate_hz);
  /// Correction back to zero, window and horizon restarted (a new bias).
  void restart();
  /// One cycle: track false freezes (the partial window and the horizon are dropped).
  DriftReport step(bool track, const Vec6& residual_S);
  /// The correction in use, [f; tau] in S, N, N m (zero when disabled).
  const Vec6& correction_S() const { return d_; }
  /// Windows per rate horizon.
  int horizon_windows() const { return horizon_; }
  /// Cycles per window.
  int window_cycles() const { return window_; }
  /// The parameters in use.
  const DriftParams& params() const { return p_; }

 private:
  DriftReport close_window();
  DriftParams p_{};
  Vec6 d_ = Vec6::Zero(), sum_ = Vec6::Zero(), mark_ = Vec6::Zero(), pending_ = Vec6::Zero();
  int window_ = 250, horizon_ = 40, n_ = 0, windows_ = 0;
  double dt_s_ = 1.0 / kCycleRate_hz;
  bool loaded_ = false, pending_valid_ = false, prev_loaded_ = true;
};

}  // namespace sense
}  // namespace wtp
