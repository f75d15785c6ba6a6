// The box's slot functions driven one by one with literal inputs: a FrameIo
// filled by hand (DAQ counts, CAN frames built here with their own CRC, C4G
// datagrams of the simulated controller, which has its own codec), the core
// booted from config/cell.yaml, and the ticks of the executive written out.
// Expected values are worked out here: the home pose's flange of README
// "Robot model", the tool offsets of config/cell.yaml, the count-to-volt map
// of a 16-bit +-10 V input, the stopping ramp's duration.
#include <gtest/gtest.h>

#include <array>
#include <cmath>
#include <cstring>
#include <memory>
#include <vector>

#include "wtp/box/box.hpp"
#include "wtp/sim/c4g_sim.hpp"
#include "wtp/files/files.hpp"

using namespace wtp;

namespace {

constexpr int64_t kMinor = exec::kMinorNs;

uint8_t crc8(const uint8_t* d, int n) {  // SAE J1850, written out again here
  uint8_t c = 0xFF;
  for (int i = 0; i < n; ++i) {
    c ^= d[i];
    for (int b = 0; b < 8; ++b) c = (c & 0x80) ? uint8_t((c << 1) ^ 0x1D) : uint8_t(c << 1);
  }
  return uint8_t(c ^ 0xFF);
}

CanFrame pendant(int position, uint16_t buttons, uint8_t counter) {
  CanFrame f;
  f.id = 0x181;
  f.dlc = 8;
  f.data[0] = uint8_t(position | (position << 2));
  f.data[1] = uint8_t(buttons & 0x3F);
  f.data[2] = uint8_t((buttons >> 6) & 0xFF);
  f.data[6] = uint8_t(counter & 0x0F);
  f.data[7] = crc8(f.data.data(), 7);
  return f;
}

AdcFormat pm10v() {
  AdcFormat f;
  f.maxdata = 65535;
  for (int i = 0; i < 6; ++i) {
    f.min_v[size_t(i)] = -10.0;
    f.max_v[size_t(i)] = 10.0;
  }
  return f;
}

exec::SlotTick tick(int64_t t_ns, uint32_t minor, uint32_t period) {
  return exec::SlotTick{t_ns, double(period) * 1e-4, minor, 0, 0, 0};
}

Joints home() { return (Joints() << 0, 0, -kPi / 2, 0, kPi / 2, 0).finished(); }

// The box core with every slot run in table order, minor frame by minor
// frame, against the simulated controller's packets (every 2 ms), pendant
// frames built here (every 10 ms) and constant DAQ counts.
struct Slots : ::testing::Test {
  Config cfg;
  BoxCore c;
  FrameIo io;
  std::unique_ptr<C4gSimController> sim;
  int64_t t = 0;
  uint32_t minor = 0;
  int position = 0;        // enabling device: 0 released, 1 center
  uint16_t buttons = 0;    // levels of the next pendant frames
  uint8_t counter = 0;
  std::array<uint32_t, 6> counts{};  // every scan
  uint64_t replies_ok = 0, replies_bad = 0;
  bool pendant_talks = true;         // false: no pendant frames at all
  bool c4g_talks = true;             // false: the controller's packets are left to the test
  CanFrame last_state{};             // the last TPDO1 (WTP_State) the box sent
  std::vector<ProgramEvent> events;  // every program event the box handed to the writer
  int state_frames = 0;

  void SetUp() override {
    Diagnostics d;
    ASSERT_TRUE(load_config("config/cell.yaml", cfg, d)) << d.str();
    cfg.sensor.bias_auto = false;  // a fixed bias: ready at drive on
    cfg.sensor.bias_v.setZero();
    std::string err;
    ASSERT_TRUE(box_init(c, cfg, pm10v(), BoxOptions{}, &err)) << err;
    box_set_time_origin(c, 0);
    C4gSimConfig sc;
    sc.drive_on_delay_s = 0.0;
    for (int i = 0; i < 6; ++i) sc.initial_q_rad[size_t(i)] = home()[i];
    sim = std::make_unique<C4gSimController>(sc);
    load_S(Vec6::Zero());
  }

  // The DAQ counts of the S-frame wrench at the home pose: the tool's weight
  // (flange = S pointing down: R_S^T w = (0, 0, m g), no moment since its
  // centre of mass is on S's z axis) plus an operator force f_h (world) at P,
  // given in S; volts = C^-1 w_S (fixed bias 0).
  void load_S(const Vec6& operator_S) {
    Vec6 w_S = operator_S;
    w_S[2] += cfg.tool.mass * kGravity_mps2;
    const Vec6 v = c.p.sense.C_inv * w_S;
    for (int i = 0; i < 6; ++i) counts[size_t(i)] = uint32_t(std::lround((v[i] + 10.0) * 65535.0 / 20.0));
  }

  // One minor frame: what io_in would have copied, every slot due, then what io_out would send.
  void minor_frame() {
    io.in.scan.n = 1;
    io.in.scan.status = SensorStatus::ok;
    io.in.scan.scans[0].counts = counts;
    io.in.can.n = 0;
    if (pendant_talks && t % 10000000 == 0) io.in.can.frames[size_t(io.in.can.n++)] = pendant(position, buttons, ++counter);
    if (c4g_talks && t % 2000000 == 0) {
      sim->advance(t == 0 ? 0.0 : 0.002);
      C4gDatagram& dg = io.in.c4g.datagrams[size_t(io.in.c4g.n++)];
      dg.len = sim->make_packet(double(t) * 1e-9, dg.bytes.data(), int(dg.bytes.size()));
      dg.arrival_ns = t;
      if (dg.len <= 0) --io.in.c4g.n;
    }
    const exec::SlotTick fast = tick(t, minor, 1);
    flow::c4g_receive(io, c, fast);
    if (io.frame == exec::FrameStart::now) minor = 0;  // what the executive does with the gate
    flow::adc_sample(io, c, fast);
    flow::ft_filter(io, c, fast);
    flow::pendant_rx(io, c, fast);
    if (minor == 0) {
      const exec::SlotTick slow = tick(t, 0, 20);
      flow::wrench(io, c, slow);
      flow::admittance(io, c, slow);
      flow::safety(io, c, slow);
      flow::c4g_send(io, c, slow);
      flow::record(io, c, slow);
    }
    if (minor == 10) flow::diag_tx(io, c, tick(t, 10, 20));
    // io_out: the replies reach the controller
    for (int i = 0; i < io.out.c4g.n; ++i) {
      const bool ok = sim->on_reply(io.out.c4g.datagrams[size_t(i)].bytes.data(), io.out.c4g.datagrams[size_t(i)].len, double(t) * 1e-9);
      (ok ? replies_ok : replies_bad) += 1;
    }
    io.out.c4g.n = 0;
    for (int i = 0; i < io.out.can.n; ++i)
      if (io.out.can.frames[size_t(i)].id == 0x180u + uint32_t(cfg.can.node_id)) {
        last_state = io.out.can.frames[size_t(i)];
        ++state_frames;
      }
    io.out.can.n = 0;
    io.out.record_ready = false;
    for (int i = 0; i < io.out.program.n; ++i) events.push_back(io.out.program.events[size_t(i)]);
    io.out.program.n = 0;
    t += kMinor;
    minor = (minor + 1) % 20;
  }
  void run_s(double s) {
    const int64_t end = t + int64_t(std::llround(s * 1e9));
    while (t < end) minor_frame();
  }
  // Up to ready: handshake, drive on, the fixed bias.
  void bring_up() {
    run_s(0.2);
    ASSERT_EQ(c.bus.verdict.state, BoxState::ready) << to_string(c.bus.verdict.state);
  }
  // One press of button b (a level for three pendant frames), then released for as long.
  void press(Button b) {
    buttons = uint16_t(buttons | button_bit(b));
    run_s(0.03);
    buttons = uint16_t(buttons & ~button_bit(b));
    run_s(0.03);
  }
  // The program events of kind k since index `from` of events.
  std::vector<ProgramEvent> events_of(ProgramEvent::Kind k, size_t from = 0) const {
    std::vector<ProgramEvent> r;
    for (size_t i = from; i < events.size(); ++i)
      if (events[i].kind == k) r.push_back(events[i]);
    return r;
  }
  // released -> center: guiding.
  void to_guiding() {
    position = 0;
    run_s(0.05);
    position = 1;
    run_s(0.05);
    ASSERT_EQ(c.bus.verdict.state, BoxState::guiding);
  }
};

}  // namespace

// ------------------------------------------------------------------ c4g_receive / c4g_send

TEST_F(Slots, HandshakeAnsweredAtOnceCyclePacketStartsTheFrameAndIsAnsweredByC4gSend) {
  // Sync packet 1: answered in the same minor frame, and it starts the frame (the controller's clock).
  C4gDatagram& dg = io.in.c4g.datagrams[0];
  dg.len = sim->make_packet(0.0, dg.bytes.data(), int(dg.bytes.size()));
  ASSERT_EQ(dg.len, 732);
  io.in.c4g.n = 1;
  flow::c4g_receive(io, c, tick(0, 7, 1));
  EXPECT_EQ(io.frame, exec::FrameStart::now);
  ASSERT_EQ(io.out.c4g.n, 1);
  EXPECT_FALSE(io.out.c4g.datagrams[0].cycle_reply);
  EXPECT_TRUE(sim->on_reply(io.out.c4g.datagrams[0].bytes.data(), io.out.c4g.datagrams[0].len, 0.0));
  EXPECT_EQ(io.in.c4g.n, 0);
  io.out.c4g.n = 0;
  // The rest of the start-up, then the first cycle packet: it waits for c4g_send.
  replies_ok = 0;
  for (int k = 1; k < 12; ++k) {
    dg.len = sim->make_packet(0.002 * k, dg.bytes.data(), int(dg.bytes.size()));
    io.in.c4g.n = 1;
    flow::c4g_receive(io, c, tick(2000000 * k, 0, 1));
    ASSERT_EQ(io.out.c4g.n, 1) << k;
    EXPECT_TRUE(sim->on_reply(io.out.c4g.datagrams[0].bytes.data(), io.out.c4g.datagrams[0].len, 0.002 * k)) << k;
    io.out.c4g.n = 0;
  }
  EXPECT_EQ(c.link.link.status().phase, C4gPhase::cycle);
  dg.len = sim->make_packet(0.024, dg.bytes.data(), int(dg.bytes.size()));
  dg.arrival_ns = 24000000;
  ASSERT_EQ(dg.len, 12 + 6 * 36);
  io.in.c4g.n = 1;
  flow::c4g_receive(io, c, tick(24000000, 13, 1));
  EXPECT_EQ(io.frame, exec::FrameStart::now);  // minor 13: the frame starts now, not 7 minor frames later
  EXPECT_TRUE(c.link.reply.due);
  EXPECT_EQ(io.out.c4g.n, 0);
  flow::c4g_send(io, c, tick(24000000, 0, 20));
  ASSERT_EQ(io.out.c4g.n, 1);
  EXPECT_TRUE(io.out.c4g.datagrams[0].cycle_reply);
  EXPECT_EQ(io.out.c4g.datagrams[0].rx_ns, 24000000);
  EXPECT_TRUE(sim->on_reply(io.out.c4g.datagrams[0].bytes.data(), io.out.c4g.datagrams[0].len, 0.024));
  EXPECT_FALSE(c.link.reply.due);
}

// Two cycle packets waiting in one minor frame (delivered together, or read
// late): one control cycle, for the newer; the older is answered at once
// with the references being sent (two control cycles 0.1 ms apart would move
// the reference twice within one controller period).
TEST_F(Slots, TwoCyclePacketsInOneMinorFrameGetOneControlCycle) {
  run_s(0.03);  // link up
  ASSERT_EQ(c.link.link.status().phase, C4gPhase::cycle);
  const Joints sent = c.bus.command.q_rad;
  int32_t seq[2] = {0, 0};
  for (int k = 0; k < 2; ++k) {
    C4gDatagram& dg = io.in.c4g.datagrams[size_t(io.in.c4g.n++)];
    sim->advance(0.002);
    dg.len = sim->make_packet(double(t) * 1e-9 + 0.002 * k, dg.bytes.data(), int(dg.bytes.size()));
    dg.arrival_ns = t - 2000000 + 2000000 * k;
    seq[k] = c4g::get_i32(dg.bytes.data());
  }
  flow::c4g_receive(io, c, tick(t, 5, 1));
  EXPECT_EQ(io.frame, exec::FrameStart::now);
  EXPECT_EQ(io.in.c4g.n, 0) << "every waiting datagram handled in this minor frame";
  ASSERT_EQ(io.out.c4g.n, 1) << "the older packet answered at once";
  EXPECT_TRUE(io.out.c4g.datagrams[0].cycle_reply);
  EXPECT_EQ(io.out.c4g.datagrams[0].rx_ns, t - 2000000);
  EXPECT_EQ(c4g::get_i32(io.out.c4g.datagrams[0].bytes.data()), c4g::next_seq(seq[0]));
  EXPECT_EQ(c.link.link.q_ref_rad(), sent) << "with the references being sent";
  EXPECT_TRUE(c.link.reply.due) << "the newer waits for this minor frame's control cycle";
  flow::c4g_send(io, c, tick(t, 0, 20));
  ASSERT_EQ(io.out.c4g.n, 2);
  EXPECT_EQ(c4g::get_i32(io.out.c4g.datagrams[1].bytes.data()), c4g::next_seq(seq[1]));
  EXPECT_EQ(io.out.c4g.datagrams[1].rx_ns, t);
  io.out.c4g.n = 0;
}

// Two packets swapped on the way (the newer first, the older right behind it,
// in one minor frame): the newer keeps this minor frame's control cycle, the
// older is answered at once with the references being sent and starts nothing.
TEST_F(Slots, AReorderedPairKeepsTheNewerPacketsControlCycle) {
  run_s(0.03);
  ASSERT_EQ(c.link.link.status().phase, C4gPhase::cycle);
  const Joints sent = c.bus.command.q_rad;
  C4gDatagram pk[2];
  for (int k = 0; k < 2; ++k) {
    sim->advance(0.002);
    pk[k].len = sim->make_packet(double(t) * 1e-9 + 0.002 * k, pk[k].bytes.data(), int(pk[k].bytes.size()));
    pk[k].arrival_ns = t;
  }
  io.in.c4g.datagrams[0] = pk[1];
  io.in.c4g.datagrams[1] = pk[0];
  io.in.c4g.n = 2;
  flow::c4g_receive(io, c, tick(t, 5, 1));
  EXPECT_EQ(io.frame, exec::FrameStart::now);
  EXPECT_TRUE(c.link.reply.due) << "the newer one's control cycle";
  ASSERT_EQ(io.out.c4g.n, 1) << "the older one answered at once";
  EXPECT_EQ(c4g::get_i32(io.out.c4g.datagrams[0].bytes.data()), c4g::next_seq(c4g::get_i32(pk[0].bytes.data())));
  EXPECT_EQ(c.link.link.q_ref_rad(), sent);
  EXPECT_EQ(c.link.link.status().n.old_seq, 1u);
  flow::c4g_send(io, c, tick(t, 0, 20));
  ASSERT_EQ(io.out.c4g.n, 2);
  EXPECT_EQ(c4g::get_i32(io.out.c4g.datagrams[1].bytes.data()), c4g::next_seq(c4g::get_i32(pk[1].bytes.data())));
  io.out.c4g.n = 0;
}

// A cycle packet right behind the one whose control cycle just ran (less than
// half a period later: the first came late, the second on time) is answered
// at once with the references being sent and starts no control cycle.
TEST_F(Slots, APacketRightBehindALateOneIsAnsweredAtOnce) {
  run_s(0.030);  // link up; the packet of 30 ms not sent yet
  ASSERT_EQ(c.link.link.status().phase, C4gPhase::cycle);
  c4g_talks = false;
  run_s(0.0014);  // it comes 1.4 ms late
  C4gDatagram& a = io.in.c4g.datagrams[size_t(io.in.c4g.n++)];
  sim->advance(0.002);
  a.len = sim->make_packet(double(t) * 1e-9, a.bytes.data(), int(a.bytes.size()));
  a.arrival_ns = t;
  minor_frame();  // its control cycle
  EXPECT_FALSE(c.link.reply.due);
  const Joints sent = c.bus.command.q_rad;
  const uint64_t answered = c.link.link.status().n.answered;
  run_s(0.0002);
  C4gDatagram& b = io.in.c4g.datagrams[size_t(io.in.c4g.n++)];
  sim->advance(0.002);
  b.len = sim->make_packet(double(t) * 1e-9, b.bytes.data(), int(b.bytes.size()));
  b.arrival_ns = t;
  const int32_t seq = c4g::get_i32(b.bytes.data());
  flow::c4g_receive(io, c, tick(t, 3, 1));
  EXPECT_NE(io.frame, exec::FrameStart::now) << "no control cycle 0.3 ms after the last one";
  EXPECT_FALSE(c.link.reply.due);
  ASSERT_EQ(io.out.c4g.n, 1);
  EXPECT_EQ(c4g::get_i32(io.out.c4g.datagrams[0].bytes.data()), c4g::next_seq(seq));
  EXPECT_EQ(c.link.link.q_ref_rad(), sent);
  EXPECT_EQ(c.link.link.status().n.answered, answered + 1);
  io.out.c4g.n = 0;
}

// A control cycle without a packet to answer (the packet is late or lost)
// keeps the references being sent: the virtual tool does not advance while
// guiding with a push, and the next packet's reply moves one cycle from the
// last one.
TEST_F(Slots, AControlCycleWithoutAPacketHoldsTheReferences) {
  bring_up();
  to_guiding();
  Vec6 up;
  up << 0, 0, -20, 0, 0, 0;
  load_S(up);
  run_s(0.2);
  ASSERT_EQ(c.bus.verdict.state, BoxState::guiding);
  ASSERT_GT(c.bus.command.dq_rad.cwiseAbs().maxCoeff(), 0.0);
  const Joints q = c.bus.command.q_rad, dq = c.bus.command.dq_rad;
  // the control slots of a frame the clock started (no packet): references unchanged
  const exec::SlotTick slow = tick(t, 0, 20);
  ASSERT_FALSE(c.link.reply.due);
  flow::wrench(io, c, slow);
  flow::admittance(io, c, slow);
  flow::safety(io, c, slow);
  flow::c4g_send(io, c, slow);
  EXPECT_EQ(c.bus.command.q_rad, q);
  EXPECT_EQ(c.bus.command.dq_rad, dq);
  EXPECT_EQ(io.out.c4g.n, 0);
  EXPECT_EQ(c.bus.verdict.state, BoxState::guiding);
  // the next packet's cycle moves about one cycle at the same speed (dq x 2 ms)
  run_s(0.002);
  for (int i = 0; i < 6; ++i) EXPECT_NEAR(c.bus.command.q_rad[i] - q[i], dq[i] * 0.002, 0.25 * std::fabs(dq[i]) * 0.002 + 1e-9) << i;
}

// The box itself stalled for 7 ms (not scheduled): four packets arrived in
// time (the kernel's receive times, 2 ms apart) and wait for it. None of them
// was missed: no miss is counted (3 would be c4g_link), every one is answered
// in this minor frame, and one control cycle runs, for the newest.
TEST_F(Slots, PacketsWaitingThroughAStallOfTheBoxAreNotMissed) {
  run_s(0.03);
  ASSERT_EQ(c.link.link.status().phase, C4gPhase::cycle);
  const uint64_t missed0 = c.link.link.status().n.missed, answered0 = c.link.link.status().n.answered;
  for (int k = 0; k < 4; ++k) {
    C4gDatagram& dg = io.in.c4g.datagrams[size_t(io.in.c4g.n++)];
    sim->advance(0.002);
    dg.len = sim->make_packet(double(t) * 1e-9 + 0.002 * k, dg.bytes.data(), int(dg.bytes.size()));
    dg.arrival_ns = t + 2000000 * k;
  }
  const int64_t now = t + 6000000 + 1000000;  // read 1 ms after the newest came
  flow::c4g_receive(io, c, tick(now, 0, 1));
  EXPECT_EQ(c.link.link.status().n.missed, missed0);
  EXPECT_FALSE(c.link.link.status().link_lost);
  EXPECT_EQ(io.in.c4g.n, 0);
  EXPECT_EQ(io.out.c4g.n, 3);
  EXPECT_TRUE(c.link.reply.due);
  flow::c4g_send(io, c, tick(now, 0, 20));
  EXPECT_EQ(io.out.c4g.n, 4);
  EXPECT_EQ(c.link.link.status().n.answered, answered0 + 4);
  io.out.c4g.n = 0;
}

TEST_F(Slots, SentRepliesFeedTheLinksLatencyStatistics) {
  run_s(0.03);
  const uint64_t n0 = c.link.link.timer().latency().count();
  io.in.c4g.sent[0] = C4gSent{t - 30000, t + 45000};
  io.in.c4g.n_sent = 1;
  flow::c4g_receive(io, c, tick(t, 3, 1));
  EXPECT_EQ(c.link.link.timer().latency().count(), n0 + 1);
  EXPECT_EQ(io.in.c4g.n_sent, 0);
  EXPECT_GE(c.link.link.timer().latency().max_ns(), 75000);
}

// ------------------------------------------------------------------ adc_sample / ft_filter

TEST_F(Slots, ScansToVoltsThroughTheMovingAverage) {
  // Counts c on a 16-bit +-10 V input: v = -10 + 20 c / 65535.
  for (int k = 0; k < 10; ++k) {
    io.in.scan.n = 1;
    io.in.scan.status = SensorStatus::ok;
    io.in.scan.scans[0].counts = {49151, 16384, 32768, 65534, 1, 40000};
    flow::adc_sample(io, c, tick(k * kMinor, uint32_t(k), 1));
    flow::ft_filter(io, c, tick(k * kMinor, uint32_t(k), 1));
  }
  const double expect[6] = {-10 + 20.0 * 49151 / 65535, -10 + 20.0 * 16384 / 65535, -10 + 20.0 * 32768 / 65535,
                            -10 + 20.0 * 65534 / 65535, -10 + 20.0 * 1 / 65535,     -10 + 20.0 * 40000 / 65535};
  for (int i = 0; i < 6; ++i) EXPECT_NEAR(c.sense.filt.volts[i], expect[i], 1e-12) << i;
  EXPECT_TRUE(c.sense.filt.valid);
  // Channel 3 at 65534 reads 9.9997 V >= saturation_v 9.9: a railed sample.
  // Channel 4 at count 1 reads -9.9997 V: railed too.
  EXPECT_EQ(sense::adc_take_frame(c.sense.adc).rail_mask, (1u << 3) | (1u << 4));
  // An empty minor frame holds the value and is counted.
  io.in.scan.n = 0;
  flow::adc_sample(io, c, tick(10 * kMinor, 10, 1));
  flow::ft_filter(io, c, tick(10 * kMinor, 10, 1));
  EXPECT_NEAR(c.sense.filt.volts[0], expect[0], 1e-12);
  EXPECT_EQ(c.sense.adc.empty_run, 1);
  // A read error: nothing converted.
  io.in.scan.n = 1;
  io.in.scan.status = SensorStatus::read_error;
  io.in.scan.scans[0].counts.fill(0);
  flow::adc_sample(io, c, tick(11 * kMinor, 11, 1));
  flow::ft_filter(io, c, tick(11 * kMinor, 11, 1));
  EXPECT_NEAR(c.sense.filt.volts[0], expect[0], 1e-12);
  EXPECT_EQ(c.sense.adc.frame.read_errors, 1u);
}

// The volts of the moving average are converted in minor 0 only (where the
// control cycle reads them): scans of the other minor frames move the sums,
// and the next minor 0, even without a scan of its own, gives their mean.
TEST_F(Slots, TheMovingAverageIsConvertedInTheControlCyclesMinorFrame) {
  io.in.scan.n = 1;
  io.in.scan.status = SensorStatus::ok;
  io.in.scan.scans[0].counts = {40000, 40000, 40000, 40000, 40000, 40000};
  flow::ft_filter(io, c, tick(0, 0, 1));
  const double first = -10 + 20.0 * 40000 / 65535;
  EXPECT_NEAR(c.sense.filt.volts[0], first, 1e-12);
  io.in.scan.scans[0].counts = {20000, 20000, 20000, 20000, 20000, 20000};
  for (int k = 1; k < 10; ++k) flow::ft_filter(io, c, tick(k * kMinor, uint32_t(k), 1));
  EXPECT_NEAR(c.sense.filt.volts[0], first, 1e-12) << "not converted outside minor 0";
  io.in.scan.n = 0;
  flow::ft_filter(io, c, tick(20 * kMinor, 0, 1));
  EXPECT_NEAR(c.sense.filt.volts[0], -10 + 20.0 * ((40000.0 + 9 * 20000.0) / 10.0) / 65535, 1e-12);
  EXPECT_TRUE(c.sense.filt.valid);
}

// ------------------------------------------------------------------ pendant_rx

TEST_F(Slots, PendantFramesAndCanopenRequests) {
  flow::diag_tx(io, c, tick(0, 10, 20));  // the CANopen boot-up: the SDO server answers from then on
  io.out.can.n = 0;
  io.in.can.n = 1;
  io.in.can.frames[0] = pendant(1, 0, 1);
  flow::pendant_rx(io, c, tick(0, 0, 1));
  io.in.can.frames[0] = pendant(1, 0, 2);
  flow::pendant_rx(io, c, tick(10000000, 0, 1));
  EXPECT_EQ(c.pendant.monitor.sample(10000000).enable, Enable::center);
  // An SDO upload of 0x1000 (device type) is answered in the same minor frame on 0x580 + node.
  CanFrame sdo;
  sdo.id = 0x600 + uint32_t(cfg.can.node_id);
  sdo.dlc = 8;
  sdo.data = {0x40, 0x00, 0x10, 0x00, 0, 0, 0, 0};
  io.in.can.frames[0] = sdo;
  io.out.can.n = 0;
  flow::pendant_rx(io, c, tick(20000000, 0, 1));
  ASSERT_EQ(io.out.can.n, 1);
  EXPECT_EQ(io.out.can.frames[0].id, 0x580u + uint32_t(cfg.can.node_id));
  EXPECT_EQ(io.out.can.frames[0].data[1], 0x00);
  EXPECT_EQ(io.out.can.frames[0].data[2], 0x10);
  // A corrupt pendant frame is an invalid event, whatever else is on the bus.
  io.in.can.frames[0] = pendant(1, 0, 3);
  io.in.can.frames[0].data[7] ^= 0x5A;
  flow::pendant_rx(io, c, tick(30000000, 0, 1));
  EXPECT_TRUE(c.pendant.monitor.sample(30000000).invalid);
}

// ------------------------------------------------------------------ wrench (bias window)

TEST_F(Slots, BiasWindowThenTheOperatorForceOfAKnownGaugeChange) {
  BoxCore a;
  Config ca = cfg;
  ca.sensor.bias_auto = true;
  std::string err;
  ASSERT_TRUE(box_init(a, ca, pm10v(), BoxOptions{}, &err)) << err;
  a.bus.command.q_rad = home();  // no C4G yet: the wrench slot takes the reference as the sensor's pose
  // Unloaded gauges with an offset: counts 33000 on every channel.
  a.sense.filt.volts = Vec6::Constant(-10 + 20.0 * 33000 / 65535);
  a.bus.verdict.take_bias = true;
  for (int k = 0; k < 50; ++k) {
    EXPECT_FALSE(a.sense.bias.done()) << k;
    flow::wrench(io, a, tick(k * 2000000, 0, 20));
  }
  EXPECT_TRUE(a.sense.bias.done());
  a.bus.verdict.take_bias = false;
  a.bus.verdict.biasing = false;
  // At home the flange (= S) points down: an S-frame force (0, 0, -10 N) is the
  // operator lifting P with 10 N; through the grasp offset (0, 0, 0.1) it makes no torque.
  Vec6 w_S;
  w_S << 0, 0, -10, 0, 0, 0;
  a.sense.filt.volts += a.p.sense.C_inv * w_S;
  flow::wrench(io, a, tick(100000000, 0, 20));
  EXPECT_NEAR(a.bus.wrench.w.f_h_n.x(), 0.0, 1e-9);
  EXPECT_NEAR(a.bus.wrench.w.f_h_n.y(), 0.0, 1e-9);
  EXPECT_NEAR(a.bus.wrench.w.f_h_n.z(), 10.0, 1e-9);
  EXPECT_NEAR(a.bus.wrench.w.tau_h_nm.norm(), 0.0, 1e-9);
  EXPECT_EQ(a.bus.wrench.faults, 0u);
}

// ------------------------------------------------------------------ admittance, safety, record

TEST_F(Slots, GuidingFollowsTheForceWithinTheSpeedLimitAndRecordsTheTcp) {
  bring_up();
  // The record of a held robot at home: TCP 0.25 m below the flange (0.7971, 0, 1.0750).
  EXPECT_NEAR(io.out.record.tcp[0], 0.7971, 1e-4);
  EXPECT_NEAR(io.out.record.tcp[1], 0.0, 1e-9);
  EXPECT_NEAR(io.out.record.tcp[2], 1.0750 - 0.25, 1e-4);
  EXPECT_EQ(io.out.record.state, BoxState::ready);
  // Hands off: the estimated operator force is the counts' rounding only.
  EXPECT_LT(c.bus.wrench.w.f_h_n.norm(), 0.05);
  to_guiding();
  // 20 N up at P (S-frame -20 N along z) for 1 s: the virtual tool moves up,
  // never faster than 0.25 m/s anywhere, and every reply is correct.
  Vec6 up;
  up << 0, 0, -20, 0, 0, 0;
  load_S(up);
  double vmax = 0;
  for (int k = 0; k < 500; ++k) {
    run_s(0.002);
    vmax = std::max(vmax, c.bus.motion.measure.max_point_speed_mps);
    ASSERT_TRUE(all_finite(c.bus.command.q_rad));
  }
  EXPECT_NEAR(c.bus.wrench.w.f_h_n.z(), 20.0, 0.05);
  EXPECT_EQ(c.bus.verdict.state, BoxState::guiding);
  EXPECT_GT(io.out.record.tcp[2], 1.0750 - 0.25 + 0.05);      // well above where it started
  EXPECT_NEAR(io.out.record.tcp[0], 0.7971, 1e-3);            // straight up
  EXPECT_LE(vmax, cfg.safety.max_tcp_speed + 1e-12);
  EXPECT_GT(io.out.record.v[2], 0.05);
  EXPECT_EQ(replies_bad, 0u);
}

// touch_up (guiding) and delete_point (ready) act on the point last taught: the playback program
// changes at once and the program writer is told which point and the new pose.
TEST_F(Slots, TouchUpMovesTheLastTaughtPointAndDeletePointRemovesIt) {
  bring_up();
  press(Button::touch_up);  // nothing taught, not guiding: ignored
  press(Button::delete_point);  // ready, nothing to delete: said, nothing changed
  ASSERT_EQ(events_of(ProgramEvent::touch_up).size(), 0u);
  ASSERT_EQ(events_of(ProgramEvent::delete_point).size(), 1u);
  EXPECT_FALSE(events_of(ProgramEvent::delete_point)[0].applied);
  EXPECT_EQ(events_of(ProgramEvent::delete_point)[0].index, -1);
  to_guiding();
  Vec6 up;
  up << 0, 0, -20, 0, 0, 0;
  auto guide = [&](double s) {  // 20 N up at P for s, then hands off until at rest
    load_S(up);
    run_s(s);
    load_S(Vec6::Zero());
    run_s(1.5);
  };
  press(Button::record_point);
  guide(0.3);
  press(Button::record_point);
  const std::vector<ProgramEvent> taught = events_of(ProgramEvent::point);
  ASSERT_EQ(taught.size(), 2u);
  EXPECT_EQ(taught[0].index, 0);
  EXPECT_EQ(taught[1].index, 1);
  const Joints p0 = c.motion.play.traj.point(0).joints, p1 = c.motion.play.traj.point(1).joints;
  EXPECT_EQ(p1, taught[1].pt.q);
  guide(0.3);
  const Joints here = c.bus.command.q_rad;
  ASSERT_GT((here - p1).norm(), 1e-3) << "guided away from the point";
  press(Button::touch_up);
  const std::vector<ProgramEvent> tu = events_of(ProgramEvent::touch_up);
  ASSERT_EQ(tu.size(), 1u);
  EXPECT_TRUE(tu[0].applied);
  EXPECT_EQ(tu[0].index, 1);
  EXPECT_LT((tu[0].pt.q - here).norm(), 1e-3) << "the pose of the references sent (coming to rest)";
  EXPECT_GT((tu[0].pt.q - p1).norm(), 1e-3);
  ASSERT_EQ(c.motion.play.traj.point_count(), 2);
  EXPECT_EQ(c.motion.play.traj.point(0).joints, p0) << "only that point changes";
  EXPECT_EQ(c.motion.play.traj.point(1).joints, tu[0].pt.q);
  // The event's TCP is the forward kinematics of its joints: up from the home pose's TCP.
  EXPECT_GT(tu[0].pt.tcp.z(), 1.0750 - 0.25 + 0.05);
  press(Button::delete_point);  // guiding: ignored
  EXPECT_EQ(events_of(ProgramEvent::delete_point).size(), 1u);
  position = 0;  // released: ready
  run_s(0.6);
  ASSERT_EQ(c.bus.verdict.state, BoxState::ready);
  press(Button::delete_point);
  std::vector<ProgramEvent> del = events_of(ProgramEvent::delete_point);
  ASSERT_EQ(del.size(), 2u);
  EXPECT_TRUE(del[1].applied);
  EXPECT_EQ(del[1].index, 1);
  ASSERT_EQ(c.motion.play.traj.point_count(), 1);
  EXPECT_EQ(c.motion.play.traj.point(0).joints, p0);
  press(Button::delete_point);  // one press, one point
  del = events_of(ProgramEvent::delete_point);
  ASSERT_EQ(del.size(), 3u);
  EXPECT_FALSE(del[2].applied);
  EXPECT_EQ(c.motion.play.traj.point_count(), 1);
  EXPECT_TRUE(c.bus.motion.program_loaded);
  EXPECT_EQ(replies_bad, 0u);
}

TEST_F(Slots, FinalCheckHoldsWhenTheCandidateIsNotFinite) {
  bring_up();
  to_guiding();
  run_s(0.01);
  const Joints before = c.bus.command.q_rad;
  // A non-finite candidate (as from a broken IK): the admittance slot replaces it by a hold ...
  c.bus.motion.q_rad.fill(std::nan(""));
  c.bus.motion.dq_rad.fill(std::nan(""));
  c.bus.verdict.state = BoxState::playback;  // no motion source fills the candidate this cycle
  c.motion.play.traj.cancel();
  flow::safety(io, c, tick(t, 0, 20));
  EXPECT_TRUE(all_finite(c.bus.command.q_rad));
  EXPECT_TRUE(all_finite(c.bus.command.dq_rad));
  EXPECT_EQ(c.bus.command.q_rad, before);
  // ... and the supervisor reports it in the next cycle: stopping, then fault.
  EXPECT_TRUE(c.bus.command.check_failed);
  run_s(0.2);
  EXPECT_EQ(c.bus.verdict.fault, Fault::non_finite);
  EXPECT_TRUE(all_finite(c.bus.command.q_rad));
}

TEST_F(Slots, ShutdownStopsThenAsksTheControllerToLeaveOpenMode) {
  bring_up();
  to_guiding();
  Vec6 up;
  up << 0, 0, -20, 0, 0, 0;
  load_S(up);
  run_s(0.2);
  EXPECT_GT(c.bus.command.dq_rad.norm(), 0.0);
  io.in.shutdown_request = true;
  run_s(0.002);
  EXPECT_EQ(c.bus.verdict.state, BoxState::stopping);
  EXPECT_FALSE(c.link.link.status().exit_requested);
  // At rest within the stop time (0.1 s), then two cycles at rest: the exit request.
  run_s(0.1 + 0.004 + 0.002);
  EXPECT_NE(c.bus.verdict.state, BoxState::stopping);
  EXPECT_TRUE(c.safety.shutdown.done());
  EXPECT_TRUE(c.link.link.status().exit_requested);
  EXPECT_EQ(c.bus.command.dq_rad, Joints::Zero());
}

// ------------------------------------------------------------------ diag_tx

TEST_F(Slots, DiagnosticsStartWithTheBootUpMessage) {
  io.out.can.n = 0;
  flow::diag_tx(io, c, tick(0, 10, 20));
  ASSERT_GE(io.out.can.n, 1);
  EXPECT_EQ(io.out.can.frames[0].id, 0x700u + uint32_t(cfg.can.node_id));
  EXPECT_EQ(io.out.can.frames[0].dlc, 1);
  EXPECT_EQ(io.out.can.frames[0].data[0], 0x00);
}

// ------------------------------------------------------------------ the pendant awaited at boot

TEST_F(Slots, WithoutAPendantFrameTheBoxWaitsThenALossAfterItWasSeenIsPendantLost) {
  pendant_talks = false;
  run_s(1.0);  // 20 pendant timeouts long, link up and drive on (fixed bias)
  EXPECT_EQ(c.bus.verdict.state, BoxState::drive_off);
  EXPECT_TRUE(c.bus.verdict.waiting_pendant);
  EXPECT_EQ(c.bus.verdict.faults_latched, 0u);
  EXPECT_EQ(c.log.sum.fault_entries, 0u);
  // WTP_State: state drive_off (1), no fault, enable unknown (3), flags
  // byte: hold (0x02) | waiting for the pendant (0x40) | overruns a fault (0x80, auto on this clock).
  ASSERT_GT(state_frames, 0);
  EXPECT_EQ(last_state.data[0], uint8_t(BoxState::drive_off));
  EXPECT_EQ(last_state.data[1], 0);
  EXPECT_EQ(last_state.data[2] & 0x0F, 3);
  EXPECT_EQ(last_state.data[3], 0x02 | 0x40 | 0x80);
  // The pendant speaks (released): ready at once, the flag gone.
  pendant_talks = true;
  position = 0;
  run_s(0.05);
  EXPECT_EQ(c.bus.verdict.state, BoxState::ready);
  EXPECT_FALSE(c.bus.verdict.waiting_pendant);
  EXPECT_EQ(last_state.data[3] & 0x40, 0);
  // Silent again after it was seen: pendant_lost, latched, as before.
  pendant_talks = false;
  run_s(0.2);
  EXPECT_NE(c.bus.verdict.faults_latched & fault_bit(Fault::pendant_lost), 0u);
  EXPECT_EQ(c.bus.verdict.fault, Fault::pendant_lost);
  EXPECT_EQ(last_state.data[1], uint8_t(Fault::pendant_lost));
}

TEST_F(Slots, OverrunPolicyCountedOnlyIsSentInTheStateFrame) {
  c.p.safety.overrun_fault = false;  // what `wtp run` sets on a host without the real-time set-up
  bring_up();
  run_s(0.1);
  ASSERT_GT(state_frames, 0);
  EXPECT_EQ(last_state.data[3] & 0x80, 0);
  EXPECT_EQ(last_state.data[3] & 0x40, 0);
}
