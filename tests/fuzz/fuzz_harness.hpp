// Fuzz harnesses of the input decoders (config, scenario, program file, C4G
// packets on both sides, CAN pendant frames). Each run_* function feeds one
// fuzz input to the code under test and checks the invariants the interface reference (board/, config/)
// promises for any input; it returns nullptr when they hold, else a short
// description of the violated invariant. Used by the libFuzzer targets
// tests/fuzz/fuzz_*.cpp (which abort on a violation) and by the regression
// replays in tests/unit/test_fuzz_regressions.cpp (normal g++ build).
//
// Binary input formats (seeds in tests/fuzz/corpus/<target>/ follow them):
//   c4g_link  records: op byte, then per op (see run_c4g_link); a datagram is
//             op&7 in 0..3, u16 LE length, bytes.
//   c4g_sim   byte 0 picks the controller configuration, then records as in
//             run_c4g_sim.
//   c4g_codec byte 0 picks init (1200-byte packet) or cycle decoding.
//   can       records of 17 bytes: time step byte, 16-byte struct can_frame.
#pragma once
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <sstream>
#include <string>
#include <vector>

#include "wtp/link/c4g.hpp"
#include "wtp/sim/c4g_sim.hpp"
#include "wtp/can/can.hpp"
#include "wtp/ports/can_ports.hpp"
#include "wtp/config/config.hpp"
#include "wtp/program/program_file.hpp"
#include "wtp/config/scenario.hpp"

namespace wtp {
namespace fuzz {

/// Cursor over the fuzz input; reads past the end give zeros.
struct Bytes {
  const uint8_t* p;  ///< input
  size_t n;          ///< input length
  size_t pos = 0;    ///< read position
  bool empty() const { return pos >= n; }
  size_t left() const { return pos < n ? n - pos : 0; }
  uint8_t u8() { return pos < n ? p[pos++] : 0; }
  // (one read per statement: the order of operands within an expression is unspecified)
  uint16_t u16() {
    const uint16_t lo = u8();
    const uint16_t hi = u8();
    return uint16_t(lo | (hi << 8));
  }
  float f32() {
    uint32_t u = 0;
    for (int i = 0; i < 4; ++i) u |= uint32_t(u8()) << (8 * i);
    float f;
    std::memcpy(&f, &u, 4);
    return f;
  }
  /// Up to `want` bytes from the cursor (fewer at the end).
  const uint8_t* take(size_t want, size_t& got) {
    got = want < left() ? want : left();
    const uint8_t* q = p + pos;
    pos += got;
    return q;
  }
};

/// Common checks of a loader result: false <=> errors recorded, every line
/// `FILE:LINE:COL: path: what`, and the output untouched on failure.
inline const char* check_diag(bool ok, const Diagnostics& d, const std::string& file) {
  if (ok != d.ok()) return ok ? "loader returned true with errors" : "loader returned false without an error";
  for (const Diagnostic& e : d.items()) {
    const std::string s = e.str();
    if (s.compare(0, file.size(), file) != 0) return "diagnostic does not start with the file name";
    if (e.mark.line < 0 || e.mark.col < 0) return "diagnostic with a negative position";
    if (e.what.empty()) return "diagnostic without a description";
    if (s.find('\n') != std::string::npos || s.find('\r') != std::string::npos)
      return "diagnostic spans more than one line";
  }
  (void)d.str();
  return nullptr;
}

/// Config loader (load_config_string) on arbitrary text.
inline const char* run_config(const uint8_t* data, size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size), file = "fuzz/cell.yaml";
  Config cfg;
  cfg.source = "untouched";
  Diagnostics d;
  const bool ok = load_config_string(text, file, cfg, d);
  if (const char* e = check_diag(ok, d, file)) return e;
  if (!ok) return cfg.source == "untouched" ? nullptr : "config changed although the load failed";
  for (const WallConfig& w : cfg.walls)
    if (!all_finite(w.normal) || std::fabs(w.normal.norm() - 1.0) > 1e-9) return "wall normal not unit";
  if (cfg.hash.size() != 16) return "config hash is not 16 hex digits";
  std::ostringstream os;
  print_config_summary(cfg, os);
  return nullptr;
}

/// Scenario loader (load_scenario_string) and its evaluation helpers.
inline const char* run_scenario(const uint8_t* data, size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size), file = "fuzz/scenario.yaml";
  Scenario s;
  s.source = "untouched";
  Diagnostics d;
  const bool ok = load_scenario_string(text, file, s, d);
  if (const char* e = check_diag(ok, d, file)) return e;
  if (!ok) return s.source == "untouched" ? nullptr : "scenario changed although the load failed";
  if (!(s.duration > 0.0) || !std::isfinite(s.duration)) return "duration not finite and > 0";
  for (size_t i = 1; i < s.operator_keys.size(); ++i)
    if (!(s.operator_keys[i].t > s.operator_keys[i - 1].t)) return "operator key times do not increase";
  for (size_t i = 1; i < s.enabling.size(); ++i)
    if (!(s.enabling[i].t > s.enabling[i - 1].t)) return "enabling key times do not increase";
  for (const FaultInjection& f : s.faults)  // a drift's rate is six finite values within the documented range
    if (f.kind == FaultKind::sensor_drift && (!all_finite(f.rate) || f.rate.cwiseAbs().maxCoeff() > 100.0))
      return "sensor_drift rate not finite or beyond 100 per second";
  const double ts[] = {-1.0, 0.0, 0.25 * s.duration, 0.5 * s.duration, s.duration, s.duration + 1.0};
  for (double t : ts) {
    if (!all_finite(operator_wrench_at(s, t))) return "operator wrench not finite";
    const Enable e = enabling_at(s, t);
    if (e != Enable::released && e != Enable::center && e != Enable::panic) return "enabling position not a value of board/can.md";
  }
  return nullptr;
}

/// Program-file loader (load_program_string); a loaded program survives serialize + load exactly.
inline const char* run_program(const uint8_t* data, size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size), file = "fuzz/program.yaml";
  Program p;
  p.created = "untouched";
  Diagnostics d;
  const bool ok = load_program_string(text, file, p, d);
  if (const char* e = check_diag(ok, d, file)) return e;
  if (!ok) return p.created == "untouched" ? nullptr : "program changed although the load failed";
  for (const std::vector<ProgramPoint>* v : {&p.points, &p.path})
    for (const ProgramPoint& q : *v) {
      if (!std::isfinite(q.t_s) || !all_finite(q.joints) || !all_finite(q.tcp)) return "program value not finite";
      if (std::fabs(q.quat.norm() - 1.0) > kProgramQuatTolerance + 1e-12) return "program quaternion not unit";
    }
  Program back;
  Diagnostics d2;
  if (!load_program_string(serialize_program(p), file, back, d2)) return "serialized program does not load again";
  if (back.points.size() != p.points.size() || back.path.size() != p.path.size()) return "round trip changed the size";
  for (size_t i = 0; i < p.points.size(); ++i)
    if (back.points[i].joints != p.points[i].joints || back.points[i].t_s != p.points[i].t_s)
      return "round trip changed a point";
  return nullptr;
}

/// Simulated controller file parser (parse_c4g_sim_config).
inline const char* run_c4g_sim_config(const uint8_t* data, size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size), file = "fuzz/c4g_sim.yaml";
  C4gSimConfig c;
  std::vector<std::string> errors;
  const bool ok = parse_c4g_sim_config(text, file, c, errors);
  if (ok != errors.empty()) return ok ? "parser returned true with errors" : "parser returned false without an error";
  for (const std::string& e : errors) {
    if (e.compare(0, file.size(), file) != 0) return "error does not start with the file name";
    if (e.find('\n') != std::string::npos || e.find('\r') != std::string::npos) return "error spans more than one line";
  }
  if (!ok) return nullptr;
  bool used[6] = {false, false, false, false, false, false};
  for (int i = 0; i < 6; ++i) {
    const int b = c.axes_map[size_t(i)];
    if (b < 0 || b > 5 || used[b]) return "axes_map is not a permutation";
    used[b] = true;
    if (!std::isfinite(c.transmission[size_t(i)]) || c.transmission[size_t(i)] == 0.0) return "transmission zero";
  }
  // A controller built from any accepted file must produce its start-up packets.
  C4gSimController sim(c);
  uint8_t buf[c4g::kMaxPacketBytes];
  for (int i = 0; i < 13; ++i) {
    sim.advance(0.002);
    if (sim.make_packet(0.002 * i, buf, int(sizeof buf)) <= 0) return "accepted config gives no start-up packet";
  }
  return nullptr;
}

/// C4G codec on one packet: byte 0 even -> the rest is an init packet (padded/cut to 1200
/// bytes) for parse_init + check_init, and if accepted a cycle packet decoded with it;
/// odd -> the rest is decoded as a cycle packet with the default calibration.
inline const char* run_c4g_codec(const uint8_t* data, size_t size) {
  if (size < 1) return nullptr;
  const uint8_t sel = data[0];
  const uint8_t* b = data + 1;
  const int len = int(size - 1 > 4096 ? 4096 : size - 1);
  c4g::Calib k = c4g::default_calib();
  k.velocity_scale = (sel & 2) ? 0.5 : 1.0;
  if ((sel & 1) == 0) {
    uint8_t init[c4g::kInitBytes];
    std::memset(init, 0, sizeof init);
    std::memcpy(init, b, size_t(len < c4g::kInitBytes ? len : c4g::kInitBytes));
    c4g::InitPacket ip;
    if (c4g::parse_init(b, len, ip) != (len == c4g::kInitBytes)) return "parse_init size check wrong";
    if (!c4g::parse_init(init, c4g::kInitBytes, ip)) return "parse_init refused 1200 bytes";
    const c4g::InitError e = c4g::check_init(ip, k);
    (void)c4g::to_string(e);
    if (e != c4g::InitError::none) return nullptr;
    bool used[c4g::kAxes] = {};
    for (int i = 0; i < c4g::kAxes; ++i) {
      if (k.block[i] < 0 || k.block[i] >= k.n_blocks || used[k.block[i]]) return "accepted init with a bad map";
      used[k.block[i]] = true;
      if (!std::isfinite(k.kr[i]) || k.kr[i] == 0.0 || !std::isfinite(k.c[i])) return "accepted init with bad calib";
    }
    // Decode a cycle packet made of the tail of the input with that calibration.
    uint8_t cyc[c4g::kCycleBytes];
    std::memset(cyc, 0, sizeof cyc);
    const int tail = len > c4g::kInitBytes ? len - c4g::kInitBytes : 0;
    std::memcpy(cyc, b + (len > c4g::kInitBytes ? c4g::kInitBytes : len),
                size_t(tail < c4g::kCycleBytes ? tail : c4g::kCycleBytes));
    c4g::CycleData cd;
    const c4g::DecodeResult r = c4g::decode_cycle(k, cyc, c4g::kCycleBytes, cd);
    if (r == c4g::DecodeResult::ok && (!all_finite(cd.q_rad) || !all_finite(cd.dq_rad_s)))
      return "decode ok with non-finite joints";
    return nullptr;
  }
  c4g::CycleData cd;
  const c4g::DecodeResult r = c4g::decode_cycle(k, b, len, cd);
  if ((len != c4g::kCycleBytes) != (r == c4g::DecodeResult::bad_size)) return "decode_cycle size check wrong";
  if (r == c4g::DecodeResult::ok) {
    if (!all_finite(cd.q_rad) || !all_finite(cd.dq_rad_s) || !all_finite(cd.q_target_rad))
      return "decode ok with non-finite joints";
    if (cd.seq < 1 || cd.seq > c4g::kSeqMax) return "decode ok with seq out of range";
    uint8_t rep[c4g::kMaxPacketBytes];
    const int n = c4g::encode_reply(k, cd.seq, cd.functionality, false, cd.q_rad, cd.dq_rad_s, rep, int(sizeof rep));
    if (n != 0 && n != c4g::kCycleBytes) return "reply of the wrong size";
    if (n > 0 && c4g::get_i32(rep) != c4g::next_seq(cd.seq)) return "reply seq is not seq + 1";
  }
  return nullptr;
}

/// Checks a reply the link produced for the datagram it got.
inline const char* check_link_reply(const C4gLink& link, C4gEvent ev, const uint8_t* in, int in_len,
                                    const uint8_t* rep, int rep_len) {
  if (rep_len < 0 || rep_len > c4g::kMaxPacketBytes) return "reply length out of range";
  if (rep_len == 0) return nullptr;
  if (ev == C4gEvent::rejected) return "rejected datagram answered";
  if (rep_len != in_len) return "reply size differs from the packet";
  const int32_t s = c4g::get_i32(rep);
  if (s < 1 || s > c4g::kSeqMax) return "reply seq out of range";
  if (s != c4g::next_seq(c4g::get_i32(in))) return "reply seq is not seq + 1";
  if (ev == C4gEvent::sync || ev == C4gEvent::init) {
    if (std::memcmp(rep + 4, in + 4, size_t(in_len - 4)) != 0) return "handshake echo differs";
    return nullptr;
  }
  for (int i = 0; i < c4g::kAxes; ++i) {
    const uint8_t* blk = rep + c4g::kHeaderBytes + c4g::kBlockBytes * link.calib().block[i];
    if (c4g::get_i32(blk) != c4g::kModeAbsolute) return "reply block mode is not 4";
    if (!std::isfinite(c4g::get_f32(blk + 4)) || !std::isfinite(c4g::get_f32(blk + 8))) return "non-finite reply";
  }
  return nullptr;
}

/// Box-side link state machine (C4gLink) on a sequence of operations. Record: op byte;
/// the time advances (op >> 3) x 125 us first; then op & 7:
///  0..3 datagram: u16 LE length (mod 1501), that many bytes;  4 set_references (12 floats);
///  5 poll; 6 hold_actual / request_exit / clear_flags (next byte); 7 rebuild_reply.
inline const char* run_c4g_link(const uint8_t* data, size_t size) {
  Bytes in{data, size};
  C4gLinkParams prm;
  C4gLink link(prm);
  static uint8_t rep[c4g::kMaxPacketBytes];
  int64_t t_ns = 0;
  while (!in.empty()) {
    const uint8_t op = in.u8();
    t_ns += int64_t(op >> 3) * 125000;
    switch (op & 7) {
      case 0: case 1: case 2: case 3: {
        size_t got = 0;
        const uint8_t* dg = in.take(size_t(in.u16() % (c4g::kMaxPacketBytes + 1)), got);
        int rl = -1;
        const C4gEvent ev = link.on_datagram(got ? dg : nullptr, int(got), t_ns, rep, rl);
        (void)to_string(link.status().phase);
        if (const char* e = check_link_reply(link, ev, dg, int(got), rep, rl)) return e;
        if (rl > 0) link.on_sent(t_ns, t_ns + 100000);
        break;
      }
      case 4: {
        Joints q, dq;
        for (int i = 0; i < 6; ++i) q[i] = double(in.f32());
        for (int i = 0; i < 6; ++i) dq[i] = double(in.f32());
        const bool acc = link.set_references(q, dq);
        if (acc && (link.q_ref_rad() != q || link.dq_ref_rad_s() != dq)) return "accepted reference not in use";
        if (!all_finite(link.q_ref_rad()) || !all_finite(link.dq_ref_rad_s())) return "reference became non-finite";
        break;
      }
      case 5:
        link.poll(t_ns);
        if (link.next_deadline_ns() < t_ns && link.next_deadline_ns() != INT64_MAX && link.status().n.missed == 0)
          return "deadline passed without a miss";
        break;
      case 6: {
        const uint8_t w = in.u8() % 3;
        if (w == 0) link.hold_actual();
        else if (w == 1) link.request_exit();
        else link.clear_flags();
        break;
      }
      default: {
        int rl = -1;
        if (link.rebuild_reply(rep, rl) != (rl > 0)) return "rebuild_reply result and length disagree";
        if (rl != 0 && rl != c4g::kHeaderBytes + c4g::kBlockBytes * link.calib().n_blocks) return "rebuilt reply size";
        break;
      }
    }
    const C4gLinkCounters& n = link.status().n;
    if (n.replies > n.packets) return "more replies than packets";
  }
  return nullptr;
}

/// Controller configurations the c4g_sim harness picks from (byte 0 of the input).
inline C4gSimConfig sim_config(uint8_t sel) {
  C4gSimConfig c;
  if (sel & 1) {
    c.axes_map = {{5, 3, 1, 0, 2, 4}};
    c.calibration = {{12.5, -40.25, 103.0, 7.75, -3.5, 21.0}};
    c.transmission = {{147.0, -153.0, 141.0, 80.0, 91.0, 50.0}};
    c.k54 = 0.05;
    c.k64 = 0.02;
    c.k65 = 0.1;
  }
  if (sel & 2) c.velocity_scale = 0.5;
  if (sel & 4) c.drive_on_delay_s = 0.0;
  return c;
}

/// Simulated controller (C4gSimController) on a sequence of operations, with a box-side link
/// answering its packets. Record: op byte; (op >> 3) x 250 us of servo time pass first; op & 7:
///  0 make_packet and answer it with the link's reply; 1 make_packet and answer with the link's
///  reply changed at k places (byte k, then k x {u16 pos, u8 xor}); 2 reply with raw input bytes
///  (u16 length mod 1501, bytes); 3 make_packet, no answer; 4 client_restart; 5 reset_drive;
///  6 the box requests exit; 7 finish.
inline const char* run_c4g_sim(const uint8_t* data, size_t size) {
  Bytes in{data, size};
  const C4gSimConfig cfg = sim_config(in.u8());
  C4gSimController sim(cfg);
  C4gLinkParams prm;
  prm.velocity_scale = cfg.velocity_scale;
  C4gLink link(prm);
  static uint8_t pkt[c4g::kMaxPacketBytes], rep[c4g::kMaxPacketBytes];
  double t = 0.0;
  int pkt_len = 0;
  while (!in.empty()) {
    const uint8_t op = in.u8();
    const double dt = double(op >> 3) * 250e-6;
    sim.advance(dt);
    t += dt;
    const int op3 = op & 7;
    if (op3 == 0 || op3 == 1 || op3 == 3) {
      pkt_len = sim.make_packet(t, pkt, int(sizeof pkt));
      if (pkt_len < 0 || pkt_len > c4g::kMaxPacketBytes) return "packet length out of range";
      if (op3 == 3 || pkt_len == 0) continue;
      int rl = 0;
      link.on_datagram(pkt, pkt_len, int64_t(t * 1e9), rep, rl);
      if (op3 == 1) {
        const int k = in.u8() % 8;
        for (int i = 0; i < k; ++i) {
          const uint16_t pos = in.u16();
          const uint8_t x = in.u8();
          if (rl > 0) rep[pos % uint16_t(rl)] ^= x;
        }
      }
      const uint64_t before = sim.stats().replies;
      const bool ok = sim.on_reply(rl > 0 ? rep : nullptr, rl, t + 1e-4);
      if (ok != (sim.stats().replies == before + 1)) return "on_reply result and reply count disagree";
    } else if (op3 == 2) {
      size_t got = 0;
      const uint8_t* r = in.take(size_t(in.u16() % (c4g::kMaxPacketBytes + 1)), got);
      const uint64_t bad = sim.stats().bad_replies, late = sim.stats().late_replies, good = sim.stats().replies;
      const bool ok = sim.on_reply(got ? r : nullptr, int(got), t + 1e-4);
      const C4gSimStats& s = sim.stats();
      const uint64_t moved = (s.bad_replies - bad) + (s.late_replies - late) + (s.replies - good);
      if (moved != 1) return "a reply was not counted exactly once";
      if (ok != (s.replies == good + 1)) return "on_reply result and reply count disagree";
    } else if (op3 == 4) {
      sim.client_restart();
    } else if (op3 == 5) {
      sim.reset_drive();
    } else if (op3 == 6) {
      link.request_exit();
    } else {
      sim.finish();
    }
    for (int i = 0; i < 6; ++i)
      if (!std::isfinite(sim.q_rad()[size_t(i)]) || !std::isfinite(sim.dq_rad_s()[size_t(i)]) ||
          !std::isfinite(sim.q_ref_rad()[size_t(i)]))
        return "controller state became non-finite";
  }
  (void)pkt_len;
  return nullptr;
}

/// CAN records -> can_frame_from_record -> PendantMonitor (and decode_pendant directly).
/// Record of 17 bytes: step byte (bits 0-6: time step x 1 ms, bit 7: sample after the frame),
/// then one 16-byte struct can_frame record.
inline const char* run_can(const uint8_t* data, size_t size) {
  Bytes in{data, size};
  PendantParams prm;
  PendantMonitor mon(prm, 0);
  int64_t t_ns = 0;
  CanFrame batch[8];  // frames of one minor frame (on_frames), step bit 6
  int nb = 0;
  Enable last_agreed = Enable::unknown;  // the channels of the last frame fed alone, when they agree
  while (in.left() >= 1 + kCanRecordBytes) {
    const uint8_t step = in.u8();
    t_ns += int64_t(step & 0x3F) * 1000000;
    size_t got = 0;
    const uint8_t* rec = in.take(kCanRecordBytes, got);
    CanFrame f;
    const bool rec_ok = can_frame_from_record(rec, f);
    if (rec_ok != (rec[4] <= 8)) return "record DLC check wrong";
    if (!rec_ok) continue;
    uint8_t back[kCanRecordBytes];
    can_frame_to_record(f, back);
    if (std::memcmp(back, rec, 5) != 0 || std::memcmp(back + 8, rec + 8, f.dlc) != 0) return "record round trip";
    PendantFrame pf;
    const PendantDecode r = decode_pendant(f, pf);
    if (r == PendantDecode::ok) {
      if (pf.chan_a > 2 || pf.chan_b > 2 || pf.buttons > 0xFFF || pf.counter > 15) return "decoded value out of range";
      const CanFrame e = encode_pendant(pf);
      PendantFrame pf2;
      if (decode_pendant(e, pf2) != PendantDecode::ok || pf2.chan_a != pf.chan_a || pf2.chan_b != pf.chan_b ||
          pf2.buttons != pf.buttons || pf2.counter != pf.counter)
        return "pendant encode/decode round trip";
    }
    if (step & 0x40) {
      batch[nb++] = f;
      if (nb == 8) {
        mon.on_frames(batch, nb, t_ns);
        nb = 0;
      }
    } else {
      if (nb > 0) mon.on_frames(batch, nb, t_ns);
      nb = 0;
      mon.on_frame(f, t_ns);
      if (r == PendantDecode::ok) last_agreed = pf.chan_a == pf.chan_b ? Enable(pf.chan_a) : Enable::unknown;
    }
    if (step & 0x80) {
      const PendantReading rd = mon.sample(t_ns);
      if (rd.lost && rd.enable != Enable::unknown) return "lost pendant with a known enabling position";
      if (rd.buttons > 0xFFF || rd.rising > 0xFFF) return "button bits out of range";
      if (uint8_t(rd.enable) > 3) return "enabling value out of range";
      if (rd.disagree && rd.enable != Enable::unknown) return "a disagreement read as a position";
      if (!rd.disagree && rd.held != Enable::unknown) return "a held position without a disagreement";
      // Right after a frame fed alone: released only after a frame whose channels agree (released,
      // or center not yet debounced), never after a disagreeing one.
      if (!(step & 0x40) && rd.enable == Enable::released && last_agreed != Enable::released &&
          last_agreed != Enable::center)
        return "released after a frame whose channels do not agree on it";
    }
  }
  const PendantReading rd = mon.sample(t_ns + 100000000);
  if (!rd.lost || rd.enable != Enable::unknown) return "no frame for 100 ms is not pendant_lost";
  return nullptr;
}

}  // namespace fuzz
}  // namespace wtp
