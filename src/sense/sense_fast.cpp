// 10 kHz part of the sensing chain: adc_sample and ft_filter slots
// (paper sect. 4: 10 kHz acquisition, 10-tap moving average per channel).
#include <cmath>

#include "wtp/sense/sense.hpp"

namespace wtp {
namespace sense {

namespace {
constexpr int32_t kRunCap = 1 << 30;  // empty_run saturates here (no overflow over years)

inline uint32_t clip_count(uint32_t c, uint32_t maxdata) { return c > maxdata ? maxdata : c; }

// Volts of a (possibly fractional) count, linear over 0..maxdata like comedi_to_phys.
inline double count_to_volts(double count, double min_v, double max_v, uint32_t maxdata) {
  const double md = maxdata ? static_cast<double>(maxdata) : 1.0;
  return min_v + (max_v - min_v) * (count / md);
}

inline uint32_t absdiff(uint32_t a, uint32_t b) { return a > b ? a - b : b - a; }
}  // namespace

void adc_sample(const RawScan& scan, const AdcFormat& fmt, double saturation_v, AdcSample& out) {
  uint8_t mask = 0;
  for (int i = 0; i < kFtChannels; ++i) {
    const uint32_t raw = scan.counts[static_cast<size_t>(i)];
    const uint32_t c = clip_count(raw, fmt.maxdata);
    const double v = count_to_volts(static_cast<double>(c), fmt.min_v[static_cast<size_t>(i)],
                                    fmt.max_v[static_cast<size_t>(i)], fmt.maxdata);
    out.volts[i] = v;
    // Rail: the converter's end codes (comedi_to_phys reports them out of
    // range), anything above maxdata, or a voltage at the saturation level.
    if (raw == 0 || raw >= fmt.maxdata || !(std::fabs(v) < saturation_v)) mask |= uint8_t(1u << i);
  }
  out.rail_mask = mask;
}

namespace {

// adc_sample's rail rule for one channel's count (the same expression).
bool railed_count(uint32_t raw, const AdcFormat& fmt, int i, double saturation_v) {
  const double v = count_to_volts(static_cast<double>(clip_count(raw, fmt.maxdata)), fmt.min_v[static_cast<size_t>(i)],
                                  fmt.max_v[static_cast<size_t>(i)], fmt.maxdata);
  return raw == 0 || raw >= fmt.maxdata || !(std::fabs(v) < saturation_v);
}

}  // namespace

RailBands rail_bands(const AdcFormat& fmt, double saturation_v) {
  RailBands b;
  if (fmt.maxdata == 0 || fmt.maxdata > (1u << 20)) return b;
  for (int i = 0; i < kFtChannels; ++i) {
    // The first and the last unrailed count; one interval: at most two changes along 0..maxdata.
    int64_t lo = -1, hi = -2;
    int changes = 0;
    bool prev = true;  // count -1 counts as railed
    for (uint32_t c = 0; c <= fmt.maxdata; ++c) {
      const bool railed = railed_count(c, fmt, i, saturation_v);
      if (!railed && lo < 0) lo = c;
      if (!railed) hi = c;
      if (railed != prev) ++changes;
      prev = railed;
    }
    if (changes > 2) return RailBands{};  // not one interval: judge each scan by its volts
    b.lo[size_t(i)] = lo < 0 ? 1u : uint32_t(lo);
    b.hi[size_t(i)] = lo < 0 ? 0u : uint32_t(hi);
  }
  b.valid = true;
  return b;
}

void adc_slot_step(const RawScan* scans, int n, SensorStatus status, const AdcFormat& fmt,
                   const AdcParams& p, AdcState& s) {
  if (status != SensorStatus::ok || scans == nullptr) n = 0;
  if (n < 0) n = 0;
  if (n > kMaxScansPerSlot) n = kMaxScansPerSlot;
  if (status == SensorStatus::read_error) { ++s.frame.read_errors; ++s.total_read_errors; }
  if (status == SensorStatus::overflow) { ++s.frame.overflows; ++s.total_overflows; }

  if (n == 0) {
    // Nothing available: hold the last value, count the gap.
    if (s.empty_run < kRunCap) ++s.empty_run;
    if (s.empty_run > s.frame.max_empty_run) s.frame.max_empty_run = s.empty_run;
    ++s.frame.empty_slots;
    ++s.total_empty_slots;
  } else {
    s.empty_run = 0;
    if (n > 1) {
      s.frame.extra_scans += static_cast<uint32_t>(n - 1);
      s.total_extra_scans += static_cast<uint64_t>(n - 1);
    }
    for (int k = 0; k < n; ++k) {
      const RawScan& sc = scans[k];
      if (p.bands.valid) {
        uint8_t mask = 0;
        for (int i = 0; i < kFtChannels; ++i) {
          const uint32_t c = sc.counts[static_cast<size_t>(i)];
          if (c < p.bands.lo[static_cast<size_t>(i)] || c > p.bands.hi[static_cast<size_t>(i)]) mask |= uint8_t(1u << i);
        }
        s.last.rail_mask = mask;
      } else {
        adc_sample(sc, fmt, p.saturation_v, s.last);
      }
      s.frame.rail_mask |= s.last.rail_mask;
      if (p.stuck_enabled) {
        for (int i = 0; i < kFtChannels; ++i) {
          const size_t u = static_cast<size_t>(i);
          const uint32_t c = sc.counts[u];
          if (!s.have_scan || absdiff(c, s.stuck_ref[u]) > p.stuck_tolerance_counts) {
            s.stuck_ref[u] = c;  // moved: new reference, age restarts
            s.stuck_age[u] = 0;
          } else if (s.stuck_age[u] < kRunCap) {
            ++s.stuck_age[u];
          }
        }
      }
      s.last_scan = sc;
      s.have_scan = true;
    }
    s.frame.scans += static_cast<uint32_t>(n);
    s.total_scans += static_cast<uint64_t>(n);
  }

  uint8_t stuck = 0;
  if (p.stuck_enabled && s.have_scan) {
    const int32_t win = p.stuck_window_samples < 1 ? 1 : p.stuck_window_samples;
    for (int i = 0; i < kFtChannels; ++i)
      if (s.stuck_age[static_cast<size_t>(i)] >= win) stuck |= uint8_t(1u << i);
  }
  s.stuck_mask = stuck;
  s.frame.stuck_mask = stuck;
  s.frame.empty_run = s.empty_run;
}

AdcFrameFlags adc_take_frame(AdcState& s) {
  AdcFrameFlags f = s.frame;
  f.empty_run = s.empty_run;
  f.stuck_mask = s.stuck_mask;
  s.frame = AdcFrameFlags{};
  s.frame.empty_run = s.empty_run;
  // max_empty_run restarts at 0: an open gap keeps counting in empty_run and
  // shows again as soon as it grows in the next frame.
  s.frame.stuck_mask = s.stuck_mask;
  return f;
}

void ft_filter_step(const RawScan* scans, int n, const AdcFormat& fmt, FtFilterState& s, bool convert) {
  if (scans != nullptr && n > 0) {
    if (n > kMaxScansPerSlot) n = kMaxScansPerSlot;
    for (int k = 0; k < n; ++k)
      for (int i = 0; i < kFtChannels; ++i)
        s.ch[static_cast<size_t>(i)].push(clip_count(scans[k].counts[static_cast<size_t>(i)], fmt.maxdata));
    s.valid = s.ch[0].fill() == kFilterTaps;
  }
  // Nothing pushed yet: no output (an empty slot holds the last one, which
  // the unchanged sums give again).
  if (!convert || s.ch[0].fill() == 0) return;
  // The mean of the counts maps linearly to the mean of the volts: convert
  // once, after the exact integer average.
  for (int i = 0; i < kFtChannels; ++i) {
    const size_t u = static_cast<size_t>(i);
    s.volts[i] = count_to_volts(s.ch[u].mean(), fmt.min_v[u], fmt.max_v[u], fmt.maxdata);
  }
}

void sense_fast_step(const RawScan* scans, int n, SensorStatus status, const AdcFormat& fmt,
                     const AdcParams& p, AdcState& adc, FtFilterState& filt) {
  if (status != SensorStatus::ok) n = 0;
  adc_slot_step(scans, n, status, fmt, p, adc);
  ft_filter_step(scans, n, fmt, filt);
}

}  // namespace sense
}  // namespace wtp
