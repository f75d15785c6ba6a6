// CAN codecs: CRC, pendant frame, PendantMonitor, heartbeat, EMCY, diagnostics scheduler (without a
// CANopen slave; the scheduler with one is tested in test_canopen.cpp).
#include <gtest/gtest.h>

#include <cstring>
#include <vector>

#include "wtp/can/can.hpp"

using namespace wtp;

namespace {
constexpr int64_t kMs = 1'000'000;
ButtonMask btn(Button b) { return button_bit(b); }
CanFrame pframe(Enable a, Enable b, ButtonMask buttons, uint8_t counter, bool bad_crc = false) {
  PendantFrame f;
  f.chan_a = enable_code(a);
  f.chan_b = enable_code(b);
  f.buttons = buttons;
  f.counter = counter;
  return encode_pendant(f, bad_crc);
}
// A pendant sending every 10 ms, fed into a monitor sampled every 2 ms.
struct Stream {
  PendantMonitor mon;
  int64_t t_ns = 0;
  uint8_t counter = 0;
  PendantReading last;
  Stream() : mon(PendantParams{}, 0) {}
  // 10 ms: one frame then five samples; returns the OR of the readings' flags in `any`.
  void period(Enable a, Enable b, uint8_t buttons, bool bad_crc = false, int counter_step = 1, bool send = true) {
    counter = static_cast<uint8_t>((counter + counter_step) & 0xF);
    if (send) mon.on_frame(pframe(a, b, buttons, counter, bad_crc), t_ns);
    for (int i = 0; i < 5; ++i) {
      last = mon.sample(t_ns);
      any_invalid |= last.invalid;
      any_center |= last.enable == Enable::center;
      rising |= last.rising;
      t_ns += 2 * kMs;
    }
  }
  bool any_invalid = false, any_center = false;
  uint8_t rising = 0;
};
}  // namespace

TEST(Crc8J1850, CheckValue) {
  const char* s = "123456789";
  EXPECT_EQ(crc8_j1850(reinterpret_cast<const uint8_t*>(s), 9), 0x4B);
}

TEST(PendantCodec, EncodeLayout) {
  const CanFrame f = pframe(Enable::center, Enable::center, btn(Button::record_point), 3);
  EXPECT_EQ(f.id, 0x181u);
  EXPECT_EQ(f.dlc, 8);
  const uint8_t expect[8] = {0x05, 0x01, 0, 0, 0, 0, 0x03, 0x5F};  // CRC computed independently
  for (int i = 0; i < 8; ++i) EXPECT_EQ(f.data[i], expect[i]) << i;
  const CanFrame g = pframe(Enable::panic, Enable::panic, btn(Button::bias), 15);
  EXPECT_EQ(g.data[0], 0x0A);
  EXPECT_EQ(g.data[1], 0x20);
  EXPECT_EQ(g.data[6], 0x0F);
  EXPECT_EQ(g.data[7], 0xF1);
}

// touch_up and delete_point are bits 6 and 7 of byte 2 (board/can.md, "Pendant frame 0x181").
TEST(PendantCodec, TouchUpAndDeletePointAreByteTwoBitsSixAndSeven) {
  const CanFrame f = pframe(Enable::center, Enable::center, btn(Button::touch_up) | btn(Button::delete_point), 3);
  const uint8_t expect[8] = {0x05, 0x00, 0xC0, 0, 0, 0, 0x03, 0xA5};  // CRC computed independently
  for (int i = 0; i < 8; ++i) EXPECT_EQ(f.data[i], expect[i]) << i;
  CanFrame g;
  g.id = kPendantCanId;
  g.dlc = 8;
  const uint8_t bytes[8] = {0x05, 0x00, 0x40, 0, 0, 0, 0x04, 0xD5};  // touch_up alone
  for (int i = 0; i < 8; ++i) g.data[size_t(i)] = bytes[i];
  PendantFrame out;
  ASSERT_EQ(decode_pendant(g, out), PendantDecode::ok);
  EXPECT_EQ(out.buttons, btn(Button::touch_up));
  g.data[2] = 0x80;
  g.data[7] = crc8_j1850(g.data.data(), 7);
  ASSERT_EQ(decode_pendant(g, out), PendantDecode::ok);
  EXPECT_EQ(out.buttons, btn(Button::delete_point));
  EXPECT_STREQ(to_string(Button::touch_up), "touch_up");
  EXPECT_STREQ(to_string(Button::delete_point), "delete_point");
  Button b;
  EXPECT_TRUE(parse_button("delete_point", b));
  EXPECT_EQ(b, Button::delete_point);
}

TEST(PendantCodec, DecodeRejectsEveryMalformation) {
  PendantFrame out;
  CanFrame f = pframe(Enable::center, Enable::center, 0x3F, 7);
  ASSERT_EQ(decode_pendant(f, out), PendantDecode::ok);
  EXPECT_EQ(out.chan_a, 1);
  EXPECT_EQ(out.chan_b, 1);
  EXPECT_EQ(out.buttons, 0x3F);
  EXPECT_EQ(out.counter, 7);
  CanFrame g = f;
  g.id = 0x182;
  EXPECT_EQ(decode_pendant(g, out), PendantDecode::wrong_id);
  g = f;
  g.dlc = 7;
  EXPECT_EQ(decode_pendant(g, out), PendantDecode::bad_dlc);
  EXPECT_EQ(decode_pendant(pframe(Enable::center, Enable::center, 0, 7, true), out), PendantDecode::bad_crc);
  g = f;
  g.data[3] = 1;
  g.data[7] = crc8_j1850(g.data.data(), 7);
  EXPECT_EQ(decode_pendant(g, out), PendantDecode::bad_reserved);
  g = f;
  g.data[0] = 0x0F;  // code 3 on both channels
  g.data[7] = crc8_j1850(g.data.data(), 7);
  EXPECT_EQ(decode_pendant(g, out), PendantDecode::bad_channel);
  g = f;
  g.data[1] ^= 0x01;  // a flipped bit
  EXPECT_EQ(decode_pendant(g, out), PendantDecode::bad_crc);
}

TEST(PendantMonitor, TimeoutIs50msAfterTheLastValidFrame) {
  PendantMonitor m(PendantParams{}, 0);
  EXPECT_FALSE(m.sample(49 * kMs).lost);  // grace from the start
  EXPECT_TRUE(m.sample(50 * kMs).lost);
  m.on_frame(pframe(Enable::released, Enable::released, 0, 1), 60 * kMs);
  PendantReading r = m.sample(60 * kMs);
  EXPECT_FALSE(r.lost);
  EXPECT_EQ(r.enable, Enable::released);
  EXPECT_FALSE(m.sample(109 * kMs).lost);
  r = m.sample(110 * kMs);
  EXPECT_TRUE(r.lost);
  EXPECT_EQ(r.enable, Enable::unknown);
  // bad-CRC frames are not valid frames: still lost
  m.on_frame(pframe(Enable::center, Enable::center, 0, 2, true), 115 * kMs);
  r = m.sample(115 * kMs);
  EXPECT_TRUE(r.lost);
  EXPECT_TRUE(r.invalid);
}

TEST(PendantMonitor, CounterStepsOneToThreeAccepted) {
  PendantMonitor m(PendantParams{}, 0);
  int64_t t = 0;
  const uint8_t seq[] = {5, 6, 8, 11, 14, 1};  // steps 1, 2, 3, 3, 3 (wrap)
  for (uint8_t c : seq) {
    m.on_frame(pframe(Enable::released, Enable::released, 0, c), t);
    EXPECT_FALSE(m.sample(t).invalid) << int(c);
    t += 10 * kMs;
  }
  m.on_frame(pframe(Enable::released, Enable::released, 0, 1), t);  // step 0: stuck
  EXPECT_TRUE(m.sample(t).invalid);
  t += 10 * kMs;
  m.on_frame(pframe(Enable::released, Enable::released, 0, 2), t);  // resynchronised, valid
  EXPECT_FALSE(m.sample(t).invalid);
  t += 10 * kMs;
  m.on_frame(pframe(Enable::released, Enable::released, 0, 6), t);  // step 4
  EXPECT_TRUE(m.sample(t).invalid);
  EXPECT_EQ(m.counters().counter_errors, 2u);
  EXPECT_EQ(m.counters().frames_ok, 7u);
}

TEST(PendantMonitor, CenterIsDebouncedOverTwoFrames) {
  Stream s;
  s.period(Enable::released, Enable::released, 0);
  s.period(Enable::center, Enable::center, 0);
  EXPECT_EQ(s.last.enable, Enable::released);  // first center frame: previous output kept
  s.period(Enable::center, Enable::center, 0);
  EXPECT_EQ(s.last.enable, Enable::center);
  s.period(Enable::released, Enable::released, 0);
  EXPECT_EQ(s.last.enable, Enable::released);  // leaving center is immediate
}

TEST(PendantMonitor, PanicToCenterNeverShowsReleased) {
  Stream s;
  s.period(Enable::panic, Enable::panic, 0);
  EXPECT_EQ(s.last.enable, Enable::panic);
  s.period(Enable::center, Enable::center, 0);
  EXPECT_EQ(s.last.enable, Enable::panic);
  s.period(Enable::center, Enable::center, 0);
  EXPECT_EQ(s.last.enable, Enable::center);
}

// A disagreement is no position: unknown while it lasts, the accepted
// position stays (held), a channel at panic withdraws it; beyond 20 ms the fault.
TEST(PendantMonitor, ChannelDisagreementIsNoPositionAndFaultsAfter20ms) {
  Stream s;
  s.period(Enable::center, Enable::center, 0);
  s.period(Enable::center, Enable::center, 0);
  ASSERT_EQ(s.last.enable, Enable::center);
  EXPECT_FALSE(s.last.disagree);
  EXPECT_EQ(s.last.held, Enable::unknown);
  // t = 20 ms: A center, B released
  s.period(Enable::center, Enable::released, 0);
  EXPECT_EQ(s.last.enable, Enable::unknown);
  EXPECT_TRUE(s.last.disagree);
  EXPECT_EQ(s.last.held, Enable::center);  // not changed by the disagreement
  EXPECT_FALSE(s.any_invalid);
  s.period(Enable::center, Enable::released, 0);  // 10..18 ms of disagreement
  EXPECT_FALSE(s.any_invalid);
  EXPECT_EQ(s.last.held, Enable::center);
  s.mon.on_frame(pframe(Enable::center, Enable::panic, 0, ++s.counter), s.t_ns);  // t0 + 20 ms
  const PendantReading r = s.mon.sample(s.t_ns);
  EXPECT_EQ(r.enable, Enable::unknown);
  EXPECT_EQ(r.held, Enable::panic);                     // a channel at panic withdraws the position
  EXPECT_FALSE(r.invalid);                              // exactly 20 ms: allowed
  EXPECT_TRUE(s.mon.sample(s.t_ns + 2 * kMs).invalid);  // more than 20 ms
  EXPECT_EQ(s.mon.counters().disagree_faults, 1u);
}

// After panic -> center one frame with A center, B released (shorter than
// can.channel_disagree_ms) never reads released: the position stays center.
TEST(PendantMonitor, OneDisagreeingFrameAfterPanicNeverReadsReleased) {
  Stream s;
  s.period(Enable::panic, Enable::panic, 0);
  s.period(Enable::center, Enable::center, 0);
  s.period(Enable::center, Enable::center, 0);
  ASSERT_EQ(s.last.enable, Enable::center);
  bool released = false;
  auto watch = [&] {
    for (int i = 0; i < 5; ++i) {
      const PendantReading r = s.mon.sample(s.t_ns);
      released |= r.enable == Enable::released || r.held == Enable::released;
      s.t_ns += 2 * kMs;
    }
  };
  s.mon.on_frame(pframe(Enable::center, Enable::released, 0, ++s.counter), s.t_ns);
  const PendantReading g = s.mon.sample(s.t_ns);
  EXPECT_EQ(g.enable, Enable::unknown);
  EXPECT_EQ(g.held, Enable::center);
  EXPECT_FALSE(g.invalid);
  watch();
  for (int k = 0; k < 5; ++k) {
    s.mon.on_frame(pframe(Enable::center, Enable::center, 0, ++s.counter), s.t_ns);
    watch();
  }
  EXPECT_FALSE(released);
  EXPECT_EQ(s.mon.sample(s.t_ns).enable, Enable::center);
}

// Pressing from released to center with the channels switching one frame
// apart: released is held through the disagreement, then center after the debounce.
TEST(PendantMonitor, ReleasedThenDisagreementThenCenter) {
  Stream s;
  s.period(Enable::released, Enable::released, 0);
  s.period(Enable::center, Enable::released, 0);
  EXPECT_EQ(s.last.enable, Enable::unknown);
  EXPECT_EQ(s.last.held, Enable::released);
  s.period(Enable::center, Enable::center, 0);
  EXPECT_EQ(s.last.enable, Enable::released);  // first agreeing center frame: the accepted position
  s.period(Enable::center, Enable::center, 0);
  EXPECT_EQ(s.last.enable, Enable::center);
  // released -> (panic, released) -> center: panic, never released again before the center
  s.period(Enable::released, Enable::released, 0);
  s.period(Enable::panic, Enable::released, 0);
  EXPECT_EQ(s.last.held, Enable::panic);
  s.period(Enable::center, Enable::center, 0);
  EXPECT_EQ(s.last.enable, Enable::panic);
  EXPECT_FALSE(s.any_invalid);
}

// A batch (several frames read in one minor frame): all checked, the newest acted on.
TEST(PendantMonitor, BatchJudgesTheNewestAndChecksEveryCounter) {
  PendantMonitor m(PendantParams{}, 0);
  std::vector<CanFrame> b = {pframe(Enable::released, Enable::released, 0, 1)};
  m.on_frames(b.data(), int(b.size()), 0);
  EXPECT_EQ(m.sample(0).enable, Enable::released);
  // a backlog of four consecutive frames, an SDO request among them: the newest (panic) is judged
  b = {pframe(Enable::center, Enable::center, btn(Button::play), 2), pframe(Enable::center, Enable::center, 0, 3),
       CanFrame{0x610, 8, {}}, pframe(Enable::panic, Enable::panic, 0, 4)};
  m.on_frames(b.data(), int(b.size()), 10 * kMs);
  PendantReading r = m.sample(10 * kMs);
  EXPECT_EQ(r.enable, Enable::panic);
  EXPECT_EQ(r.rising, 0);  // the play level of a stale frame is no edge
  EXPECT_FALSE(r.invalid);
  EXPECT_EQ(m.counters().stale, 2u);
  EXPECT_EQ(m.counters().frames_ok, 2u);
  // the chain is checked through stale frames: a gap of 4 in the middle is invalid
  b = {pframe(Enable::panic, Enable::panic, 0, 5), pframe(Enable::panic, Enable::panic, 0, 9),
       pframe(Enable::panic, Enable::panic, 0, 10)};
  m.on_frames(b.data(), int(b.size()), 20 * kMs);
  r = m.sample(20 * kMs);
  EXPECT_TRUE(r.invalid);
  EXPECT_EQ(m.counters().counter_errors, 1u);
  // judging only the newest would let a backlog of 16 frames pass as a step of 1 (mod 16): checked frame by frame it does
  // pass, because each step is 1, and the newest is what counts
  b.clear();
  for (int k = 0; k < 16; ++k) b.push_back(pframe(Enable::released, Enable::released, 0, uint8_t((11 + k) & 15)));
  m.on_frames(b.data(), int(b.size()), 30 * kMs);
  r = m.sample(30 * kMs);
  EXPECT_FALSE(r.invalid);
  EXPECT_EQ(r.enable, Enable::released);
  // an invalid newest frame: unknown and invalid, whatever came before it
  b = {pframe(Enable::center, Enable::center, 0, 11), pframe(Enable::center, Enable::center, 0, 12, true)};
  m.on_frames(b.data(), int(b.size()), 40 * kMs);
  r = m.sample(40 * kMs);
  EXPECT_TRUE(r.invalid);
  EXPECT_EQ(r.enable, Enable::unknown);
}

TEST(PendantMonitor, ButtonRisingEdgesOnce) {
  Stream s;
  s.period(Enable::released, Enable::released, btn(Button::reset));  // first frame: level only
  EXPECT_EQ(s.rising, 0);
  s.period(Enable::released, Enable::released, btn(Button::reset) | btn(Button::stop));
  EXPECT_EQ(s.rising, btn(Button::stop));
  s.rising = 0;
  s.period(Enable::released, Enable::released, btn(Button::reset) | btn(Button::stop));
  s.period(Enable::released, Enable::released, 0);
  EXPECT_EQ(s.rising, 0);
  s.period(Enable::released, Enable::released, btn(Button::stop));
  EXPECT_EQ(s.rising, btn(Button::stop));
  // an edge is reported in exactly one sample
  s.rising = 0;
  PendantMonitor m(PendantParams{}, 0);
  m.on_frame(pframe(Enable::released, Enable::released, 0, 1), 0);
  m.on_frame(pframe(Enable::released, Enable::released, btn(Button::play), 2), 10 * kMs);
  EXPECT_EQ(m.sample(10 * kMs).rising, btn(Button::play));
  EXPECT_EQ(m.sample(12 * kMs).rising, 0);
}

TEST(PendantMonitor, BadCrcStuckCounterAndDisagreementNeverGiveCenter) {
  {
    Stream s;
    for (int i = 0; i < 50; ++i) s.period(Enable::center, Enable::center, 0, true);
    EXPECT_FALSE(s.any_center);
    EXPECT_TRUE(s.last.invalid);
    EXPECT_TRUE(s.last.lost);
  }
  {
    Stream s;
    s.period(Enable::released, Enable::released, 0);
    for (int i = 0; i < 50; ++i) s.period(Enable::center, Enable::center, 0, false, 0);  // counter stuck
    EXPECT_FALSE(s.any_center);
    EXPECT_TRUE(s.any_invalid);
  }
  {
    Stream s;
    s.period(Enable::released, Enable::released, 0);
    for (int i = 0; i < 50; ++i) s.period(Enable::center, Enable::released, 0);
    EXPECT_FALSE(s.any_center);
    EXPECT_TRUE(s.last.invalid);
  }
  {
    Stream s;  // alternating: every other frame bad
    for (int i = 0; i < 50; ++i) s.period(Enable::center, Enable::center, 0, i % 2 == 1);
    EXPECT_FALSE(s.any_center);
  }
}

TEST(PendantMonitor, SilenceThenRecoveryResynchronises) {
  Stream s;
  s.period(Enable::released, Enable::released, btn(Button::reset));
  for (int i = 0; i < 6; ++i) s.period(Enable::released, Enable::released, 0, false, 1, false);
  EXPECT_TRUE(s.last.lost);
  s.rising = 0;
  // counter jumped by 7 while silent and the button is held: accepted as a
  // fresh start, no edge from the held level
  s.period(Enable::released, Enable::released, btn(Button::reset), false, 1, true);
  EXPECT_FALSE(s.last.lost);
  EXPECT_FALSE(s.last.invalid);
  EXPECT_EQ(s.rising, 0);
  EXPECT_EQ(s.last.enable, Enable::released);
}

TEST(CanOpen, HeartbeatAndNmtMapping) {
  const CanFrame h = encode_heartbeat(0x10, NmtState::operational);
  EXPECT_EQ(h.id, 0x710u);
  EXPECT_EQ(h.dlc, 1);
  EXPECT_EQ(h.data[0], 0x05);
  EXPECT_EQ(nmt_state_for(BoxState::boot, false), NmtState::pre_operational);
  EXPECT_EQ(nmt_state_for(BoxState::drive_off, false), NmtState::pre_operational);
  EXPECT_EQ(nmt_state_for(BoxState::fault, false), NmtState::pre_operational);
  EXPECT_EQ(nmt_state_for(BoxState::ready, false), NmtState::operational);
  EXPECT_EQ(nmt_state_for(BoxState::guiding, false), NmtState::operational);
  EXPECT_EQ(nmt_state_for(BoxState::playback, false), NmtState::operational);
  EXPECT_EQ(nmt_state_for(BoxState::identify, false), NmtState::operational);
  EXPECT_EQ(nmt_state_for(BoxState::ready, true), NmtState::stopped);
  EXPECT_EQ(static_cast<int>(NmtState::pre_operational), 0x7F);
  EXPECT_EQ(static_cast<int>(NmtState::stopped), 0x04);
}

TEST(CanOpen, EmcyLayout) {
  const FaultMask latched = fault_bit(Fault::sensor_stuck);
  const CanFrame e = encode_emcy(0x10, Fault::pendant_lost, latched, BoxState::stopping, 0x1234);
  EXPECT_EQ(e.id, 0x090u);
  EXPECT_EQ(e.dlc, 8);
  EXPECT_EQ(e.data[0], 0x30);  // 0x8130 little-endian
  EXPECT_EQ(e.data[1], 0x81);
  EXPECT_EQ(e.data[2], 0x91);  // generic | communication | manufacturer (sensor latched)
  EXPECT_EQ(e.data[3], 1);     // pendant_lost
  EXPECT_EQ(e.data[4], 4);     // stopping
  EXPECT_EQ(e.data[5], 1);     // first latched: pendant_lost before sensor_stuck
  EXPECT_EQ(e.data[6], 0x34);
  EXPECT_EQ(e.data[7], 0x12);
  const CanFrame r = encode_emcy(0x10, Fault::none, 0, BoxState::ready, 0);
  EXPECT_EQ(r.data[0], 0);
  EXPECT_EQ(r.data[1], 0);
  EXPECT_EQ(r.data[2], 0);
}

TEST(CanOpen, EmcyCodesAreDistinctAndDocumented) {
  const uint16_t expect[kFaultCount] = {0x0000, 0x8130, 0x8100, 0x7500, 0x9000, 0x8611, 0x7301, 0x7302, 0x7303,
                                        0x7304, 0x7200, 0x8400, 0x8600, 0x8612, 0x6100, 0x6000, 0xFF00,
                                        0xFF02, 0x7510, 0xFF03, 0x7305};
  for (int i = 0; i < kFaultCount; ++i) {
    EXPECT_EQ(emcy_code(static_cast<Fault>(i)), expect[i]) << to_string(static_cast<Fault>(i));
    for (int j = 0; j < i; ++j) EXPECT_NE(emcy_code(static_cast<Fault>(i)), emcy_code(static_cast<Fault>(j)));
  }
}

TEST(DiagScheduler, HeartbeatEvery100msAfterBootUp) {
  DiagScheduler d;
  DiagSnapshot s;
  s.state = BoxState::ready;
  std::vector<int64_t> hb;
  std::vector<uint8_t> st;
  CanFrame out[DiagScheduler::kMaxFramesPerStep];
  for (int64_t t = 0; t <= 1000 * kMs; t += 2 * kMs) {
    const int n = d.step(t, s, out, DiagScheduler::kMaxFramesPerStep);
    for (int i = 0; i < n; ++i)
      if (out[i].id == 0x710) {
        hb.push_back(t);
        st.push_back(out[i].data[0]);
      }
  }
  ASSERT_EQ(hb.size(), 11u);  // 0 (boot-up), 100, ..., 1000 ms
  EXPECT_EQ(st[0], 0x00);
  for (size_t i = 1; i < hb.size(); ++i) {
    EXPECT_EQ(hb[i] - hb[i - 1], 100 * kMs);
    EXPECT_EQ(st[i], 0x05);
  }
}

TEST(DiagScheduler, DiagnosticsRatesAndSlotMultiplex) {
  DiagParams p;  // node 0x10; TPDO5..7 on configured ids (TPDO8 silent before an identification)
  p.torque_cob_id = 0x6A0;
  p.slot_cob_id = 0x6A1;
  p.bus_cob_id = 0x6A2;
  DiagScheduler d(p);
  DiagSnapshot s;
  s.slot_count = 3;
  const uint32_t ids[7] = {0x190, 0x290, 0x390, 0x6A0, 0x6A1, 0x490, 0x6A2};  // state motion force torque slot c4g bus
  int count[7] = {};
  int other = 0;
  std::vector<int> slots;
  CanFrame out[DiagScheduler::kMaxFramesPerStep];
  for (int64_t t = 0; t < 1000 * kMs; t += 10 * kMs) {  // diag_tx at 100 Hz for 1 s
    const int n = d.step(t, s, out, DiagScheduler::kMaxFramesPerStep);
    for (int i = 0; i < n; ++i) {
      bool known = out[i].id == 0x710;
      for (int k = 0; k < 7; ++k)
        if (out[i].id == ids[k]) {
          ++count[k];
          known = true;
        }
      other += !known;
      if (out[i].id == 0x6A1) slots.push_back(out[i].data[0]);
    }
  }
  EXPECT_EQ(other, 0);
  EXPECT_EQ(count[0], 20);  // 50 ms
  EXPECT_EQ(count[1], 20);
  EXPECT_EQ(count[2], 20);
  EXPECT_EQ(count[3], 20);
  EXPECT_EQ(count[4], 50);  // 20 ms
  EXPECT_EQ(count[5], 30);  // 100 ms, three pages each
  EXPECT_EQ(count[6], 10);
  ASSERT_GE(slots.size(), 6u);
  for (size_t i = 0; i < slots.size(); ++i) EXPECT_EQ(slots[i], static_cast<int>(i % 3));
}

TEST(DiagScheduler, OnlyTheNodesOwnIdsWithoutConfiguredTpdos) {
  for (int node : {0x10, 0x01, 0x7F}) {
    DiagParams p;
    p.node_id = static_cast<uint8_t>(node);
    DiagScheduler d(p);
    DiagSnapshot s;
    s.slot_count = 4;
    CanFrame out[DiagScheduler::kMaxFramesPerStep];
    int n_frames = 0;
    for (int64_t t = 0; t < 500 * kMs; t += 2 * kMs) {
      s.emcy_new = t == 100 * kMs ? fault_bit(Fault::overrun) : 0;
      const int n = d.step(t, s, out, DiagScheduler::kMaxFramesPerStep);
      for (int i = 0; i < n; ++i) {
        ++n_frames;
        const uint32_t id = out[i].id;
        const bool own = id == 0x080u + node || id == 0x180u + node || id == 0x280u + node || id == 0x380u + node ||
                         id == 0x480u + node || id == 0x700u + node;
        EXPECT_TRUE(own) << std::hex << id << " node " << node;
        EXPECT_NE(id, 0x181u) << "node " << node << ": the pendant's id";
      }
    }
    EXPECT_GT(n_frames, 20);
  }
}

TEST(DiagScheduler, CobIdsOfTheTpdos) {
  DiagParams p;
  p.node_id = 0x22;
  EXPECT_EQ(diag_cob_id(p, DiagTpdo::state), 0x1A2u);
  EXPECT_EQ(diag_cob_id(p, DiagTpdo::motion), 0x2A2u);
  EXPECT_EQ(diag_cob_id(p, DiagTpdo::force), 0x3A2u);
  EXPECT_EQ(diag_cob_id(p, DiagTpdo::c4g), 0x4A2u);
  EXPECT_EQ(diag_cob_id(p, DiagTpdo::torque), 0u);  // not configured
  p.torque_cob_id = 0x1A2;                          // = own TPDO1: refused
  EXPECT_EQ(diag_cob_id(p, DiagTpdo::torque), 0u);
  p.torque_cob_id = 0x181;                          // the pendant's id
  EXPECT_EQ(diag_cob_id(p, DiagTpdo::torque), 0u);
  p.torque_cob_id = 0x0A2;                          // an EMCY id
  EXPECT_EQ(diag_cob_id(p, DiagTpdo::torque), 0u);
  p.torque_cob_id = 0x800;                          // not 11-bit
  EXPECT_EQ(diag_cob_id(p, DiagTpdo::torque), 0u);
  p.torque_cob_id = 0x1B5;                          // TPDO1 of node 0x35: allowed
  p.slot_cob_id = 0x1B5;                            // repeated: the first keeps it
  p.bus_cob_id = 0x690;
  EXPECT_EQ(diag_cob_id(p, DiagTpdo::torque), 0x1B5u);
  EXPECT_EQ(diag_cob_id(p, DiagTpdo::slot), 0u);
  EXPECT_EQ(diag_cob_id(p, DiagTpdo::bus), 0x690u);
  EXPECT_EQ(diag_cob_id(p, DiagTpdo::tool), 0u);  // not configured
  p.tool_cob_id = 0x690;                           // = TPDO7's: the first keeps it
  EXPECT_EQ(diag_cob_id(p, DiagTpdo::tool), 0u);
  p.tool_cob_id = 0x6A3;
  EXPECT_EQ(diag_cob_id(p, DiagTpdo::tool), 0x6A3u);
  p.node_id = 1;  // TPDO1 of node 1 is the pendant frame: not sent
  EXPECT_EQ(diag_cob_id(p, DiagTpdo::state), 0u);
  EXPECT_EQ(diag_cob_id(p, DiagTpdo::motion), 0x281u);
}

TEST(DiagScheduler, ToolFrameOnEachOutcomeThenOnePagePerPeriod) {
  DiagParams p;
  p.tool_cob_id = 0x6A3;
  DiagScheduler d(p);
  DiagSnapshot s;
  CanFrame out[DiagScheduler::kMaxFramesPerStep];
  std::vector<std::pair<int64_t, int>> pages;  // (time, page) of every WTP_Tool frame
  auto run = [&](int64_t from_ms, int64_t to_ms) {
    for (int64_t t = from_ms * kMs; t < to_ms * kMs; t += 20 * kMs) {  // diag_tx at 50 Hz
      const int n = d.step(t, s, out, DiagScheduler::kMaxFramesPerStep);
      for (int i = 0; i < n; ++i)
        if (out[i].id == 0x6A3u) {
          EXPECT_EQ(out[i].data[1], s.tool.seq & 0xFF);
          pages.emplace_back(t / kMs, out[i].data[0]);
        }
    }
  };
  run(0, 1000);
  EXPECT_TRUE(pages.empty()) << "no outcome yet: nothing to report";
  s.tool.seq = 1;
  run(1000, 1500);
  // All three pages at once (t = 1000 ms), then one page per 100 ms, cycling from page 0.
  ASSERT_GE(pages.size(), 7u);
  for (int k = 0; k < 3; ++k) {
    EXPECT_EQ(pages[size_t(k)].first, 1000);
    EXPECT_EQ(pages[size_t(k)].second, k);
  }
  for (size_t i = 3; i < pages.size(); ++i) {
    EXPECT_EQ(pages[i].second, int((i - 3) % 3));
    if (i > 3) {
      EXPECT_EQ(pages[i].first - pages[i - 1].first, 100);
    }
  }
  const size_t before = pages.size();
  s.tool.seq = 2;  // a new outcome: all pages again at once
  run(1500, 1520);
  ASSERT_EQ(pages.size(), before + 3);
  for (int k = 0; k < 3; ++k) EXPECT_EQ(pages[before + size_t(k)].second, k);
}

TEST(DiagScheduler, StateFrameAtOnceOnChange) {
  DiagScheduler d;
  DiagSnapshot s;
  CanFrame out[DiagScheduler::kMaxFramesPerStep];
  d.step(0, s, out, DiagScheduler::kMaxFramesPerStep);
  int n = d.step(2 * kMs, s, out, DiagScheduler::kMaxFramesPerStep);
  for (int i = 0; i < n; ++i) EXPECT_NE(out[i].id, 0x190u);
  s.state = BoxState::guiding;
  n = d.step(4 * kMs, s, out, DiagScheduler::kMaxFramesPerStep);
  bool seen = false;
  for (int i = 0; i < n; ++i)
    if (out[i].id == 0x190u) seen = out[i].data[0] == 3;
  EXPECT_TRUE(seen);
}

TEST(DiagScheduler, EmcyOnEachFaultEntryAndPendingWhenFull) {
  DiagScheduler d;
  DiagSnapshot s;
  CanFrame out[DiagScheduler::kMaxFramesPerStep];
  d.step(0, s, out, DiagScheduler::kMaxFramesPerStep);
  s.emcy_new = fault_bit(Fault::c4g_link) | fault_bit(Fault::overrun);
  s.emcy_detail[static_cast<int>(Fault::overrun)] = 4;
  s.faults_latched = s.emcy_new;
  s.state = BoxState::stopping;
  int n = d.step(2 * kMs, s, out, 1);  // room for one frame only
  ASSERT_EQ(n, 1);
  EXPECT_EQ(out[0].id, 0x090u);
  EXPECT_EQ(out[0].data[0] | (out[0].data[1] << 8), 0x7500);
  EXPECT_EQ(d.emcy_pending(), fault_bit(Fault::overrun));
  s.emcy_new = 0;
  n = d.step(4 * kMs, s, out, DiagScheduler::kMaxFramesPerStep);
  ASSERT_GE(n, 1);
  EXPECT_EQ(out[0].id, 0x090u);
  EXPECT_EQ(out[0].data[0] | (out[0].data[1] << 8), 0x6000);
  EXPECT_EQ(out[0].data[6], 4);
  int emcy = 0;
  for (int64_t t = 6 * kMs; t < 300 * kMs; t += 2 * kMs) {
    n = d.step(t, s, out, DiagScheduler::kMaxFramesPerStep);
    for (int i = 0; i < n; ++i) emcy += out[i].id == 0x090u;
  }
  EXPECT_EQ(emcy, 0);  // nothing repeated without a new entry
  s.emcy_reset = true;
  s.faults_latched = 0;
  n = d.step(300 * kMs, s, out, DiagScheduler::kMaxFramesPerStep);
  ASSERT_GE(n, 1);
  EXPECT_EQ(out[0].id, 0x090u);
  EXPECT_EQ(out[0].data[0] | out[0].data[1], 0);
}

TEST(DiagScheduler, EmcyFromTheSafetyStepOnEveryFaultEntry) {
  // closed loop: safety outputs -> snapshot -> scheduler, one EMCY per entry
  SafetyParams p;
  SafetyInputs in;
  SafetyState st;
  SafetyOutputs out;
  in.c4g_link_ok = true;
  in.c4g_drive_on = true;
  in.enable = Enable::released;
  in.bias_done = true;
  DiagScheduler d;
  DiagSnapshot s;
  CanFrame frames[DiagScheduler::kMaxFramesPerStep];
  std::vector<uint16_t> codes;
  FaultMask acc = 0;
  for (int k = 0; k < 2000; ++k) {
    const int64_t t = int64_t(k) * 2 * kMs;
    in.joint_limit = (k >= 200 && k < 210) || (k >= 600 && k < 605);
    in.c4g_following_error = k >= 900 && k < 950;
    in.button_edges = (k == 400 || k == 800 || k == 1200) ? btn(Button::reset) : 0;
    safety_step(p, in, st, out, 0.002);
    acc |= out.new_faults;
    s.emcy_reset |= out.reset_accepted;
    for (int i = 0; i < kFaultCount; ++i)
      if (out.new_faults & (1u << i)) s.emcy_detail[i] = out.detail[i];
    if (k % 10 == 0) {  // diag_tx at 50 Hz
      s.emcy_new = acc;
      acc = 0;
      s.state = out.state;
      s.faults_latched = out.faults_latched;
      const int n = d.step(t, s, frames, DiagScheduler::kMaxFramesPerStep);
      s.emcy_reset = false;
      for (int i = 0; i < n; ++i)
        if (frames[i].id == 0x090u) codes.push_back(static_cast<uint16_t>(frames[i].data[0] | (frames[i].data[1] << 8)));
    }
  }
  const std::vector<uint16_t> expect = {0x8612, 0x0000, 0x8612, 0x0000, 0x8611, 0x0000};
  EXPECT_EQ(codes, expect);
}

TEST(DiagEncoders, ScalingRoundingAndSaturation) {
  DiagSnapshot s;
  s.tcp_speed_mps = 0.25;
  s.flange_speed_mps = 100.0;  // saturates
  s.wall_mu_m = -0.001;        // negative -> 0
  s.damping_nspm = std::nan("");
  CanFrame f = encode_diag_motion(s, 0x290);
  EXPECT_EQ(f.id, 0x290u);
  EXPECT_EQ(f.data[0] | (f.data[1] << 8), 2500);
  EXPECT_EQ(f.data[2] | (f.data[3] << 8), 0xFFFF);
  EXPECT_EQ(f.data[4] | (f.data[5] << 8), 0);
  EXPECT_EQ(f.data[6] | (f.data[7] << 8), 0);
  s.fh_n = Vec3(-1.0, 400.0, 12.345);
  f = encode_diag_force(s, 0x390);
  EXPECT_EQ(f.id, 0x390u);
  EXPECT_EQ(f.data[0], 0x9C);  // -100 = 0xFF9C
  EXPECT_EQ(f.data[1], 0xFF);
  EXPECT_EQ(f.data[2] | (f.data[3] << 8), 32767);
  EXPECT_EQ(f.data[4] | (f.data[5] << 8), 1235);  // 1234.5 rounds away from zero
  s.state = BoxState::playback;
  s.fault = Fault::ik;
  s.enable = Enable::center;
  s.motion_allowed = true;
  s.program_loaded = true;
  s.faults_active = fault_bit(Fault::ik) | fault_bit(Fault::non_finite);
  f = encode_diag_state(s, 0x190);
  EXPECT_EQ(f.id, 0x190u);
  EXPECT_EQ(f.data[0], 6);
  EXPECT_EQ(f.data[1], 14);
  EXPECT_EQ(f.data[2], 1);
  EXPECT_EQ(f.data[3], 0x11);
  EXPECT_EQ(f.data[4], 0x00);
  EXPECT_EQ(f.data[5], 0x40);  // bit 14
  EXPECT_EQ(f.data[6], 0x01);  // bit 16
  s.slots[2] = SlotDiag{12.34, 50.0, 0x123456};
  f = encode_diag_slot(s, 2, 0x6A1);
  EXPECT_EQ(f.id, 0x6A1u);
  EXPECT_EQ(f.data[0], 2);
  EXPECT_EQ(f.data[1] | (f.data[2] << 8), 123);
  EXPECT_EQ(f.data[3] | (f.data[4] << 8), 500);
  EXPECT_EQ(f.data[5], 0x56);
  EXPECT_EQ(f.data[6], 0x34);
  EXPECT_EQ(f.data[7], 0x12);
}

// Closed loop pendant frames -> PendantMonitor -> safety_step: corrupted
// streams never enable motion; a clean stream does (released -> center).
namespace {
enum class Corrupt { none, bad_crc, stuck_counter, disagree, counter_jump };
bool ever_moves(Corrupt c, int* faults_out = nullptr) {
  PendantMonitor mon(PendantParams{}, 0);
  SafetyParams p;
  SafetyInputs in;
  SafetyState st;
  SafetyOutputs out;
  in.c4g_link_ok = true;
  in.c4g_drive_on = true;
  in.bias_done = true;
  uint8_t counter = 0;
  bool moved = false;
  FaultMask faults = 0;
  for (int k = 0; k < 2000; ++k) {  // 4 s of 2 ms cycles
    const int64_t t = int64_t(k) * 2 * kMs;
    const bool center_phase = (k / 100) % 2 == 1;  // 0.2 s released, 0.2 s center, ...
    if (k % 5 == 0) {
      if (c != Corrupt::stuck_counter || k < 50) counter = static_cast<uint8_t>((counter + (c == Corrupt::counter_jump && k > 50 ? 5 : 1)) & 0xF);
      const Enable a = center_phase ? Enable::center : Enable::released;
      const Enable b = (c == Corrupt::disagree && center_phase) ? Enable::released : a;
      uint8_t buttons = (k % 400 == 300) ? btn(Button::reset) : 0;
      mon.on_frame(pframe(a, b, buttons, counter, c == Corrupt::bad_crc), t);
    }
    const PendantReading r = mon.sample(t);
    in.enable = r.enable;
    in.button_edges = r.rising;
    in.pendant_lost = r.lost;
    in.pendant_invalid = r.invalid;
    safety_step(p, in, st, out, 0.002);
    moved |= out.motion_allowed;
    faults |= out.faults_latched;
  }
  if (faults_out) *faults_out = static_cast<int>(faults);
  return moved;
}
}  // namespace

TEST(PendantToSafety, CorruptedStreamsNeverEnableMotion) {
  int f = 0;
  EXPECT_TRUE(ever_moves(Corrupt::none, &f));
  EXPECT_EQ(f, 0);
  EXPECT_FALSE(ever_moves(Corrupt::bad_crc, &f));
  EXPECT_TRUE(f & fault_bit(Fault::pendant_invalid));
  EXPECT_FALSE(ever_moves(Corrupt::stuck_counter, &f));
  EXPECT_TRUE(f & fault_bit(Fault::pendant_invalid));
  EXPECT_FALSE(ever_moves(Corrupt::counter_jump, &f));
  EXPECT_TRUE(f & fault_bit(Fault::pendant_invalid));
  // disagreeing channels: the less permissive channel is used, and after
  // 20 ms the disagreement is a fault
  EXPECT_FALSE(ever_moves(Corrupt::disagree, &f));
  EXPECT_TRUE(f & fault_bit(Fault::pendant_invalid));
}

// A pendant sending every 10 ms (channels A, B and buttons per frame) through
// the monitor into the supervisor, 2 ms cycles, wired as the box's safety slot
// wires them (wire_held false: enable alone, the supervisor's inputs of before).
namespace {
struct PendantLoop {
  PendantMonitor mon{PendantParams{}, 0};
  SafetyParams p;
  SafetyInputs in;
  SafetyState st;
  SafetyOutputs out;
  bool wire_held = true;
  uint8_t counter = 0;
  int64_t t = 0;
  bool moved = false;       // motion allowed in any cycle since clear()
  bool read_released = false;  // the reading showed released in any cycle since clear()
  PendantLoop() {
    in.c4g_link_ok = true;
    in.c4g_drive_on = true;
    in.bias_done = true;
    in.program_loaded = true;
  }
  void clear() { moved = read_released = false; }
  // One frame, then five cycles; buttons are pressed in this frame only.
  void frame(Enable a, Enable b, uint8_t buttons = 0) {
    counter = static_cast<uint8_t>((counter + 1) & 0xF);
    mon.on_frame(pframe(a, b, buttons, counter), t);
    for (int i = 0; i < 5; ++i) {
      const PendantReading r = mon.sample(t);
      in.enable = r.enable;
      in.enable_held = wire_held ? r.held : Enable::unknown;
      in.button_edges = r.rising;
      in.pendant_lost = r.lost;
      in.pendant_invalid = r.invalid;
      safety_step(p, in, st, out, 0.002);
      if (!out.motion_allowed) {
        in.q_ref_rad = out.q_cmd_rad;
        in.dq_ref_rad = out.dq_cmd_rad;
      }
      moved |= out.motion_allowed;
      read_released |= r.enable == Enable::released;
      t += 2 * kMs;
    }
  }
  void frames(int n, Enable a, Enable b, uint8_t buttons = 0) {
    for (int k = 0; k < n; ++k) frame(a, b, k == n / 2 ? buttons : 0);
  }
};
}  // namespace

// Issue: after panic -> center the robot is held; one frame with A center, B
// released (shorter than can.channel_disagree_ms) counted as the released half
// of a released -> center edge and guiding resumed. Never, with or without the
// held position wired, and neither do play, step or identify.
TEST(PendantToSafety, OneChannelGlitchAfterPanicNeverRearms) {
  for (bool wired : {false, true}) {
    PendantLoop L;
    L.wire_held = wired;
    L.frames(30, Enable::released, Enable::released);  // boot, bias, ready
    L.frames(5, Enable::center, Enable::center);
    ASSERT_EQ(L.out.state, BoxState::guiding) << wired;
    L.frames(30, Enable::panic, Enable::panic);
    L.frames(10, Enable::center, Enable::center);
    ASSERT_EQ(L.out.state, BoxState::ready) << wired;
    L.clear();
    for (ButtonMask b : {ButtonMask(0), btn(Button::play), btn(Button::step_fwd), btn(Button::step_back),
                      btn(Button::identify)}) {
      L.frame(Enable::center, Enable::released);  // the glitch
      L.frames(10, Enable::center, Enable::center, b);
      L.frame(Enable::released, Enable::center);  // the other channel
      L.frames(10, Enable::center, Enable::center, b);
    }
    EXPECT_FALSE(L.moved) << wired;
    EXPECT_FALSE(L.read_released) << wired;
    EXPECT_EQ(L.out.state, BoxState::ready) << wired;
    EXPECT_EQ(L.out.faults_latched, 0u) << wired;
    // an agreed release re-arms
    L.frames(2, Enable::released, Enable::released);
    L.frames(3, Enable::center, Enable::center);
    EXPECT_EQ(L.out.state, BoxState::guiding) << wired;
  }
}

// The channels of a real device switch a few ms apart: released -> one
// disagreeing frame -> center is a released -> center edge (guiding, play);
// released -> a disagreement through panic -> center is not.
TEST(PendantToSafety, ADisagreementBetweenReleasedAndCenterKeepsTheEdge) {
  PendantLoop L;
  L.frames(30, Enable::released, Enable::released);
  L.frame(Enable::center, Enable::released);
  L.frames(3, Enable::center, Enable::center);
  EXPECT_EQ(L.out.state, BoxState::guiding);
  L.frames(3, Enable::released, Enable::released);  // stop
  L.frames(60, Enable::released, Enable::released);
  ASSERT_EQ(L.out.state, BoxState::ready);
  L.frame(Enable::released, Enable::center);
  L.frames(3, Enable::center, Enable::center);
  EXPECT_EQ(L.out.state, BoxState::guiding);
  L.frames(3, Enable::center, Enable::center, btn(Button::play));  // center held since the release: play
  L.frames(15, Enable::center, Enable::center);
  EXPECT_EQ(L.out.state, BoxState::playback);
  L.frames(60, Enable::released, Enable::released);
  ASSERT_EQ(L.out.state, BoxState::ready);
  L.clear();
  L.frame(Enable::panic, Enable::released);
  L.frames(10, Enable::center, Enable::center, btn(Button::play));
  EXPECT_FALSE(L.moved);
  EXPECT_EQ(L.out.state, BoxState::ready);
}

// A disagreeing frame is no released: a reset in it is refused; in an agreed released frame it is accepted.
TEST(PendantToSafety, ResetNeedsBothChannelsReleased) {
  PendantLoop L;
  L.frames(30, Enable::released, Enable::released);
  L.frames(2, Enable::released, Enable::released);
  L.mon.on_frame(pframe(Enable::released, Enable::released, 0, L.counter), L.t);  // repeated counter: invalid
  L.frames(60, Enable::released, Enable::released);
  ASSERT_EQ(L.out.state, BoxState::fault);
  L.frame(Enable::released, Enable::center, btn(Button::reset));  // one frame, within can.channel_disagree_ms
  L.frames(6, Enable::released, Enable::released);
  EXPECT_EQ(L.out.state, BoxState::fault);
  EXPECT_FALSE(L.out.faults_active & fault_bit(Fault::pendant_invalid));
  L.frames(3, Enable::released, Enable::released, btn(Button::reset));
  EXPECT_EQ(L.out.state, BoxState::ready);
}
