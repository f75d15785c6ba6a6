// Layer 3 (simulated cell): the F/T sensor and its DAQ behind the SensorPort
// interface. Physics per 10 kHz sample: operator wrench at P (world) + real
// tool weight -> S-frame wrench (config/keys.md) + Gaussian noise -> gauge
// volts through C^-1 + gauge offset -> 16-bit counts on +-10 V (clipped at
// the rails). Deterministic per seed. Fault injection: stuck, saturated,
// disconnected channel/stream, zero drift.
#pragma once
#include <array>
#include <cstdint>
#include <string>

#include "wtp/math/math.hpp"
#include "wtp/ports/ports.hpp"
#include "wtp/sense/sense.hpp"

namespace wtp {

/// Parameters of the simulated sensor.
struct SimSensorParams {
  Mat6 C = Mat6::Identity();        ///< calibration matrix of the simulated sensor, V -> N, N m (invertible)
  sense::ToolParams tool;           ///< the real tool on the sensor (mass, com, grasp)
  double noise_force_n = 0.0;       ///< std dev per 10 kHz sample of each S force component, N >= 0
  double noise_torque_nm = 0.0;     ///< std dev per 10 kHz sample of each S torque component, N m >= 0
  Vec6 gauge_offset_v = Vec6::Zero();  ///< constant gauge offset added to the volts (unloaded output), V
  double range_v = 10.0;            ///< input range +-range_v, V (> 0)
  uint32_t maxdata = 65535;         ///< largest count (16 bit)
  uint64_t seed = 1;                ///< noise seed (same seed -> same samples)
};

/// What the simulated cell sets before each advance().
struct SimSensorInputs {
  Vec3 f_h_world_n = Vec3::Zero();    ///< operator force at P, world frame, N
  Vec3 tau_h_world_nm = Vec3::Zero(); ///< operator torque at P, world frame, N m
  Mat3 R_S = Mat3::Identity();        ///< actual sensor orientation in the world
};

/// The simulated sensor + DAQ (streaming, one scan per advance()).
class SimSensorPort : public SensorPort {
 public:
  static constexpr int kQueueScans = 256;  ///< scans buffered before an overflow

  /// Sets the parameters (computes C^-1, resets queue, faults and noise). False + err if C is singular.
  bool configure(const SimSensorParams& p, std::string* err);
  /// Produces one scan for time t_s (s, every 100 us) from the inputs.
  void advance(double t_s, const SimSensorInputs& in);
  /// SensorPort: scans queued since the last read, oldest first.
  int read_scans(RawScan* out, int max_scans, SensorStatus& status) override;
  /// SensorPort: linear -range_v..+range_v over 0..maxdata on every channel.
  AdcFormat format() const override;

  /// Fault: hold channel ch's count at its current value (on) / release (off).
  void set_stuck(int ch, bool on);
  /// Fault: drive channel ch to a rail (high: maxdata, else 0) / release.
  void set_saturate(int ch, bool on, bool high = true);
  /// Fault: disconnected stream. as_read_error: reads report read_error;
  /// otherwise no scans arrive (empty reads). Off: the stream resumes.
  void set_disconnect(bool on, bool as_read_error = true);
  /// Fault: a zero drift of the gauges, expressed as the S wrench it makes
  /// (N, N m), added before C^-1 (the box sees it through C like a real
  /// drift). Zero: none.
  void set_drift(const Vec6& offset_S);
  /// Clears every injected fault.
  void clear_faults();

  /// Gauge volts of the last scan before quantisation (for tests/diagnostics).
  const Vec6& last_volts() const { return last_v_; }
  /// Counts of the last scan produced.
  const RawScan& last_scan() const { return last_scan_; }
  /// Time of the last advance, s.
  double last_t_s() const { return t_s_; }
  /// Scans lost because nobody read them (queue full).
  uint64_t overflowed_scans() const { return lost_; }
  /// Standard normal deviate from the port's generator (xoshiro256** + Box-Muller).
  double gauss();

 private:
  uint64_t next_u64();
  uint32_t quantise(double v) const;

  SimSensorParams p_;
  Mat6 C_inv_ = Mat6::Identity();
  std::array<RawScan, kQueueScans> q_{};
  int head_ = 0, count_ = 0;
  bool overflow_pending_ = false;
  uint64_t lost_ = 0;
  std::array<uint64_t, 4> rng_{};
  bool have_spare_ = false;
  double spare_ = 0.0;
  uint8_t stuck_mask_ = 0, sat_mask_ = 0, sat_high_mask_ = 0;
  bool disconnected_ = false, disc_read_error_ = true;
  Vec6 drift_S_ = Vec6::Zero();
  bool drift_on_ = false;
  RawScan last_scan_{};
  Vec6 last_v_ = Vec6::Zero();
  double t_s_ = 0.0;
};

}  // namespace wtp
