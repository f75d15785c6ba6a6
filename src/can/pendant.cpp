// Pendant / enabling-device frame codec and stream monitor (board/can.md).
#include "wtp/can/can.hpp"

namespace wtp {

uint8_t crc8_j1850(const uint8_t* data, size_t len) {
  uint8_t crc = 0xFF;
  for (size_t i = 0; i < len; ++i) {
    crc ^= data[i];
    for (int b = 0; b < 8; ++b) crc = (crc & 0x80) ? static_cast<uint8_t>((crc << 1) ^ 0x1D) : static_cast<uint8_t>(crc << 1);
  }
  return static_cast<uint8_t>(crc ^ 0xFF);
}

CanFrame encode_pendant(const PendantFrame& f, bool corrupt_crc) {
  CanFrame c;
  c.id = kPendantCanId;
  c.dlc = 8;
  c.data[0] = static_cast<uint8_t>((f.chan_a & 0x3) | ((f.chan_b & 0x3) << 2));
  c.data[1] = static_cast<uint8_t>(f.buttons & 0x3F);
  c.data[2] = static_cast<uint8_t>((f.buttons >> 6) & 0xFF);
  c.data[6] = static_cast<uint8_t>(f.counter & 0x0F);
  c.data[7] = crc8_j1850(c.data.data(), 7);
  if (corrupt_crc) c.data[7] = static_cast<uint8_t>(~c.data[7]);
  return c;
}

PendantDecode decode_pendant(const CanFrame& c, PendantFrame& out) {
  if (c.id != kPendantCanId) return PendantDecode::wrong_id;  // also rejects error / extended frames
  if (c.dlc != 8) return PendantDecode::bad_dlc;
  if (crc8_j1850(c.data.data(), 7) != c.data[7]) return PendantDecode::bad_crc;
  if (c.data[3] | c.data[4] | c.data[5]) return PendantDecode::bad_reserved;
  const uint8_t a = c.data[0] & 0x3, b = (c.data[0] >> 2) & 0x3;
  if (a > 2 || b > 2) return PendantDecode::bad_channel;
  out.chan_a = a;
  out.chan_b = b;
  out.buttons = static_cast<ButtonMask>((c.data[1] & 0x3F) | (c.data[2] << 6));
  out.counter = static_cast<uint8_t>(c.data[6] & 0x0F);
  return PendantDecode::ok;
}

PendantMonitor::PendantMonitor(const PendantParams& p, int64_t start_ns) : p_(p) { reset(start_ns); }

void PendantMonitor::reset(int64_t start_ns) {
  const PendantParams keep = p_;
  *this = PendantMonitor(keep, 0, 0);
  start_ns_ = start_ns;
}

// private tag constructor: plain member defaults, no reset recursion
PendantMonitor::PendantMonitor(const PendantParams& p, int, int) : p_(p) {}

bool PendantMonitor::check(const CanFrame& f, PendantFrame& pf) {
  const PendantDecode r = decode_pendant(f, pf);
  bool ok = r == PendantDecode::ok;
  if (!ok) {
    if (r == PendantDecode::bad_crc) ++cnt_.crc_errors;
    else ++cnt_.format_errors;
  } else if (counter_ref_) {
    const uint8_t step = static_cast<uint8_t>((pf.counter - last_counter_) & 0x0F);
    last_counter_ = pf.counter;  // resynchronise on this frame
    if (step == 0 || step > 3) {
      ++cnt_.counter_errors;
      ok = false;
    }
  } else {
    last_counter_ = pf.counter;
    counter_ref_ = true;
  }
  if (!ok) {
    invalid_event_ = true;
    last_invalid_ = true;
    center_count_ = 0;
  }
  return ok;
}

void PendantMonitor::judge(const PendantFrame& pf, int64_t now_ns) {
  ++cnt_.frames_ok;
  last_invalid_ = false;
  if (have_valid_) rising_ |= static_cast<ButtonMask>(pf.buttons & ~buttons_);
  buttons_ = pf.buttons;
  have_valid_ = true;
  seen_ = true;
  lost_ = false;
  last_valid_ns_ = now_ns;

  const Enable a = static_cast<Enable>(pf.chan_a), b = static_cast<Enable>(pf.chan_b);
  if (a != b) {
    // A disagreement is no position (IEC 60204-1: both channels must agree):
    // the accepted position stays as it was, except that a channel at panic
    // withdraws it (a panic never turns into anything else unseen).
    if (!disagree_) { disagree_ = true; disagree_since_ns_ = now_ns; }
    center_count_ = 0;
    if (a == Enable::panic || b == Enable::panic) out_ = Enable::panic;
    return;
  }
  disagree_ = false;
  disagree_reported_ = false;
  if (a != Enable::center) {
    center_count_ = 0;
    out_ = a;
  } else if (++center_count_ >= (p_.center_debounce_frames < 1 ? 1 : p_.center_debounce_frames)) {
    out_ = Enable::center;
  }
  // else: keep the previous output until center is confirmed (never a fake `released`)
}

void PendantMonitor::on_frame(const CanFrame& f, int64_t now_ns) {
  if (f.id != kPendantCanId) return;
  PendantFrame pf;
  if (check(f, pf)) judge(pf, now_ns);
}

void PendantMonitor::on_frames(const CanFrame* frames, int n, int64_t now_ns) {
  if (frames == nullptr) return;
  int newest = -1;
  for (int i = 0; i < n; ++i)
    if (frames[i].id == kPendantCanId) newest = i;
  for (int i = 0; i <= newest; ++i) {
    if (frames[i].id != kPendantCanId) continue;
    PendantFrame pf;
    if (!check(frames[i], pf)) continue;
    if (i == newest) judge(pf, now_ns);
    else ++cnt_.stale;  // a backlog: only its newest frame tells where the device is now
  }
}

PendantReading PendantMonitor::sample(int64_t now_ns) {
  if (have_valid_) {
    if (now_ns - last_valid_ns_ >= p_.timeout_ns) {
      lost_ = true;
      have_valid_ = false;
      counter_ref_ = false;
      center_count_ = 0;
      disagree_ = false;
      disagree_reported_ = false;
      ++cnt_.timeouts;
    }
  } else if (!lost_ && now_ns - start_ns_ >= p_.timeout_ns) {
    lost_ = true;
    ++cnt_.timeouts;
  }
  if (lost_ || last_invalid_ || !have_valid_) out_ = Enable::unknown;

  PendantReading r;
  r.lost = lost_;
  r.seen = seen_;
  bool disagree_fault = false;
  if (disagree_ && now_ns - disagree_since_ns_ > p_.disagree_ns) {
    disagree_fault = true;
    if (!disagree_reported_) { ++cnt_.disagree_faults; disagree_reported_ = true; }
  }
  r.invalid = invalid_event_ || last_invalid_ || disagree_fault;
  r.disagree = disagree_ && have_valid_ && !last_invalid_;
  r.enable = r.disagree ? Enable::unknown : out_;
  r.held = r.disagree ? out_ : Enable::unknown;
  r.buttons = have_valid_ ? buttons_ : 0;
  r.rising = rising_;
  rising_ = 0;
  invalid_event_ = false;
  return r;
}

}  // namespace wtp
