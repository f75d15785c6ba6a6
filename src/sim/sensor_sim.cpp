// Simulated ATI F/T sensor + 16-bit DAQ (see include/wtp/sim/sensor.hpp).
#include "wtp/sim/sensor.hpp"

#include <cmath>

namespace wtp {

namespace {
uint64_t splitmix64(uint64_t& x) {
  uint64_t z = (x += 0x9E3779B97F4A7C15ull);
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
  return z ^ (z >> 31);
}
inline uint64_t rotl(uint64_t x, int k) { return (x << k) | (x >> (64 - k)); }
}  // namespace

bool SimSensorPort::configure(const SimSensorParams& p, std::string* err) {
  Mat6 inv;
  if (!sense::invert_calibration(p.C, inv)) {
    if (err) *err = "sim sensor: calibration matrix is not invertible";
    return false;
  }
  if (!(p.range_v > 0.0) || p.maxdata == 0) {
    if (err) *err = "sim sensor: range_v must be > 0 and maxdata >= 1";
    return false;
  }
  p_ = p;
  C_inv_ = inv;
  head_ = count_ = 0;
  overflow_pending_ = false;
  lost_ = 0;
  uint64_t s = p.seed;
  for (auto& r : rng_) r = splitmix64(s);
  have_spare_ = false;
  clear_faults();
  last_scan_ = RawScan{};
  last_v_.setZero();
  t_s_ = 0.0;
  return true;
}

uint64_t SimSensorPort::next_u64() {  // xoshiro256**
  const uint64_t result = rotl(rng_[1] * 5, 7) * 9;
  const uint64_t t = rng_[1] << 17;
  rng_[2] ^= rng_[0];
  rng_[3] ^= rng_[1];
  rng_[1] ^= rng_[2];
  rng_[0] ^= rng_[3];
  rng_[2] ^= t;
  rng_[3] = rotl(rng_[3], 45);
  return result;
}

double SimSensorPort::gauss() {  // Box-Muller, both deviates used
  if (have_spare_) {
    have_spare_ = false;
    return spare_;
  }
  // u1 in (0, 1], u2 in [0, 1): 53-bit uniforms.
  const double u1 = (static_cast<double>(next_u64() >> 11) + 1.0) * (1.0 / 9007199254740992.0);
  const double u2 = static_cast<double>(next_u64() >> 11) * (1.0 / 9007199254740992.0);
  const double r = std::sqrt(-2.0 * std::log(u1));
  const double a = 2.0 * kPi * u2;
  spare_ = r * std::sin(a);
  have_spare_ = true;
  return r * std::cos(a);
}

uint32_t SimSensorPort::quantise(double v) const {
  // Inverse of v = -range + 2 range count / maxdata, rounded, clipped at the rails.
  if (!std::isfinite(v)) return v > 0 ? p_.maxdata : 0u;
  const double c = std::round((v + p_.range_v) / (2.0 * p_.range_v) * static_cast<double>(p_.maxdata));
  if (c <= 0.0) return 0u;
  if (c >= static_cast<double>(p_.maxdata)) return p_.maxdata;
  return static_cast<uint32_t>(c);
}

void SimSensorPort::advance(double t_s, const SimSensorInputs& in) {
  t_s_ = t_s;
  Vec6 w = sense::sensor_wrench_model(in.f_h_world_n, in.tau_h_world_nm, in.R_S, p_.tool);
  if (p_.noise_force_n > 0.0)
    for (int i = 0; i < 3; ++i) w[i] += p_.noise_force_n * gauss();
  if (p_.noise_torque_nm > 0.0)
    for (int i = 3; i < 6; ++i) w[i] += p_.noise_torque_nm * gauss();
  if (drift_on_) w += drift_S_;  // the gauges' zero drift, as the S wrench it makes
  const Vec6 v = C_inv_ * w + p_.gauge_offset_v;  // gauge volts
  last_v_ = v;
  RawScan sc;
  for (int i = 0; i < kFtChannels; ++i) {
    const size_t u = static_cast<size_t>(i);
    const uint8_t bit = uint8_t(1u << i);
    uint32_t c = quantise(v[i]);
    if (stuck_mask_ & bit) c = last_scan_.counts[u];
    if (sat_mask_ & bit) c = (sat_high_mask_ & bit) ? p_.maxdata : 0u;
    sc.counts[u] = c;
  }
  last_scan_ = sc;
  if (disconnected_) return;  // nothing reaches the DAQ buffer
  if (count_ == kQueueScans) {  // the box did not read: the DAQ buffer overflows
    overflow_pending_ = true;
    ++lost_;
    return;
  }
  q_[static_cast<size_t>((head_ + count_) % kQueueScans)] = sc;
  ++count_;
}

int SimSensorPort::read_scans(RawScan* out, int max_scans, SensorStatus& status) {
  if (disconnected_ && disc_read_error_) {
    status = SensorStatus::read_error;
    return 0;
  }
  if (overflow_pending_) {  // like Comedi's EPIPE: reported once, stream then restarts empty
    overflow_pending_ = false;
    head_ = count_ = 0;
    status = SensorStatus::overflow;
    return 0;
  }
  status = SensorStatus::ok;
  if (out == nullptr || max_scans <= 0) return 0;
  int n = count_ < max_scans ? count_ : max_scans;
  for (int k = 0; k < n; ++k) out[k] = q_[static_cast<size_t>((head_ + k) % kQueueScans)];
  head_ = (head_ + n) % kQueueScans;
  count_ -= n;
  return n;
}

AdcFormat SimSensorPort::format() const {
  AdcFormat f;
  f.maxdata = p_.maxdata;
  for (int i = 0; i < kFtChannels; ++i) {
    f.min_v[static_cast<size_t>(i)] = -p_.range_v;
    f.max_v[static_cast<size_t>(i)] = p_.range_v;
  }
  return f;
}

void SimSensorPort::set_stuck(int ch, bool on) {
  if (ch < 0 || ch >= kFtChannels) return;
  const uint8_t bit = uint8_t(1u << ch);
  stuck_mask_ = on ? uint8_t(stuck_mask_ | bit) : uint8_t(stuck_mask_ & ~bit);
}

void SimSensorPort::set_saturate(int ch, bool on, bool high) {
  if (ch < 0 || ch >= kFtChannels) return;
  const uint8_t bit = uint8_t(1u << ch);
  sat_mask_ = on ? uint8_t(sat_mask_ | bit) : uint8_t(sat_mask_ & ~bit);
  sat_high_mask_ = high ? uint8_t(sat_high_mask_ | bit) : uint8_t(sat_high_mask_ & ~bit);
}

void SimSensorPort::set_disconnect(bool on, bool as_read_error) {
  disconnected_ = on;
  disc_read_error_ = as_read_error;
  if (on) head_ = count_ = 0;  // what was in flight is lost
}

void SimSensorPort::set_drift(const Vec6& offset_S) {
  drift_on_ = !(offset_S.array() == 0.0).all();
  drift_S_ = drift_on_ ? offset_S : Vec6::Zero();
}

void SimSensorPort::clear_faults() {
  stuck_mask_ = sat_mask_ = sat_high_mask_ = 0;
  disconnected_ = false;
  disc_read_error_ = true;
  set_drift(Vec6::Zero());
}

}  // namespace wtp
