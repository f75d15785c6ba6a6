// Pacing of the executive: event-aligned pacer (fake C4G on the virtual
// clock) and clean stops of run(). Expected times are worked out by hand.
#include <gtest/gtest.h>

#include <atomic>
#include <chrono>
#include <thread>
#include <vector>

#include "wtp/clock.hpp"
#include "wtp/exec.hpp"

using namespace wtp;
using namespace wtp::exec;

namespace {

// Fake event source: reports each arrival time once, in order, if it is not
// after the deadline; moves the virtual clock like a blocking receive would.
struct FakeC4g {
  VirtualClock& clk;
  std::vector<int64_t> arrivals;
  size_t next = 0;
  int calls = 0;
  bool operator()(int64_t deadline_ns, int64_t& arrival_ns) {
    ++calls;
    if (next < arrivals.size() && arrivals[next] <= deadline_ns) {
      clk.sleep_until(arrivals[next]);
      arrival_ns = arrivals[next++];
      return true;
    }
    clk.sleep_until(deadline_ns);
    return false;
  }
};

struct PaceCtx {
  std::vector<int64_t> frame_t;   // t_ns of every major frame start (period-20 slot)
  std::vector<int64_t> minor_t;   // t_ns of every minor frame (period-1 slot)
};
void pace_minor(PaceCtx& c, const SlotTick& t) { c.minor_t.push_back(t.t_ns); }
void pace_frame(PaceCtx& c, const SlotTick& t) { c.frame_t.push_back(t.t_ns); }

constexpr Slot<PaceCtx> kPaceTable[] = {
    {{"minor", 1, 0, 10}, &pace_minor},
    {{"frame", 20, 0, 10}, &pace_frame},
};

TEST(ExecEventPacer, ReanchorsOnArrivalAndCountsTimeouts) {
  VirtualClock clk(0);
  // a0 first frame; a1 30 us late; a2 10 us early; a3 too late (after 6.62 ms
  // deadline) and then stale at the next frame; a4 20 us early; then silence.
  FakeC4g c4g{clk, {500000, 2530000, 4520000, 6750000, 8500000}};
  EventPacerParams pp;  // margin 100 us, early window 1 ms
  EventAlignedPacer pacer(clk, c4g, pp);
  PaceCtx c;
  Executive ex(kPaceTable, c, clk);
  std::atomic<bool> stop{false};
  EXPECT_EQ(ex.run(pacer, stop, 6), 6u);
  // Frame 3 (nominal 6.52 ms) timed out and ran on the clock; frame 5 (nominal 10.5 ms) too.
  EXPECT_EQ(c.frame_t, (std::vector<int64_t>{500000, 2530000, 4520000, 6520000, 8500000, 10500000}));
  ASSERT_EQ(c.minor_t.size(), 120u);
  EXPECT_EQ(c.minor_t[1], 600000);
  EXPECT_EQ(c.minor_t[19], 2400000);
  EXPECT_EQ(c.minor_t[45], 5020000);   // frame 2 minor 5: 4.52 ms + 500 us
  EXPECT_EQ(c.minor_t[61], 6620000);   // frame 3 minor 1 on the nominal base
  EXPECT_EQ(c.minor_t[119], 12400000);
  EXPECT_EQ(pacer.events(), 4u);
  EXPECT_EQ(pacer.missed_events(), 2u);
  EXPECT_EQ(pacer.consecutive_missed(), 1u);  // only frame 5 is after the last event
  EXPECT_EQ(pacer.stale_events(), 1u);
  EXPECT_EQ(pacer.last_arrival_ns(), 8500000);
  EXPECT_TRUE(pacer.synced());
  EXPECT_EQ(ex.counters().minors_skipped, 0u);
  // Latency is not recorded for the 2 timed-out frame starts; the rest wake on time.
  EXPECT_EQ(ex.latency().count(), 118u);
  EXPECT_EQ(ex.latency().bin(0), 118u);
}

TEST(ExecEventPacer, ConsecutiveMissedResetsOnArrival) {
  VirtualClock clk(0);
  // Frame 0 at 0; frames 1, 2 silent; frame 3 packet at 6.0 ms (nominal).
  FakeC4g c4g{clk, {0, 6000000}};
  EventAlignedPacer pacer(clk, c4g);
  PaceCtx c;
  Executive ex(kPaceTable, c, clk);
  std::atomic<bool> stop{false};
  ex.run(pacer, stop, 3);
  EXPECT_EQ(pacer.consecutive_missed(), 2u);
  EXPECT_EQ(pacer.missed_events(), 2u);
  ex.run(pacer, stop, 1);  // frame 3 (run() resumes the time base from the clock)
  EXPECT_EQ(pacer.consecutive_missed(), 0u);
  EXPECT_EQ(pacer.missed_events(), 2u);
  EXPECT_EQ(pacer.events(), 2u);
}

TEST(ExecEventPacer, StartupTimeoutStartsOnTheClock) {
  VirtualClock clk(0);
  FakeC4g c4g{clk, {}};
  EventPacerParams pp;
  pp.startup_timeout_ns = 2100000;
  EventAlignedPacer pacer(clk, c4g, pp);
  PaceCtx c;
  Executive ex(kPaceTable, c, clk);
  std::atomic<bool> stop{false};
  ex.run(pacer, stop, 2);
  // First wait times out at 2.1 ms and the frame starts there; frame 1 times
  // out at nominal 4.1 ms + 100 us and keeps the nominal base.
  EXPECT_EQ(c.frame_t, (std::vector<int64_t>{2100000, 4100000}));
  EXPECT_EQ(c.minor_t[21], 4200000);
  EXPECT_EQ(pacer.missed_events(), 2u);
  EXPECT_EQ(pacer.events(), 0u);
  EXPECT_FALSE(pacer.synced());
  EXPECT_EQ(ex.counters().minors_skipped, 0u);
}

TEST(ExecEventPacer, WideMarginTimeoutSkipsMinorOne) {
  VirtualClock clk(0);
  FakeC4g c4g{clk, {0}};
  EventPacerParams pp;
  pp.margin_ns = 250000;
  EventAlignedPacer pacer(clk, c4g, pp);
  PaceCtx c;
  Executive ex(kPaceTable, c, clk);
  std::atomic<bool> stop{false};
  ex.run(pacer, stop, 2);
  // Frame 1: timeout at 2.25 ms; minor 21's window [2.1, 2.2) ms is over ->
  // skipped; minor 22 (2.2 ms) runs 50 us late.
  EXPECT_EQ(ex.counters().minors_skipped, 1u);
  EXPECT_EQ(ex.stats(0).slips, 1u);
  EXPECT_EQ(ex.counters().minors_run, 39u);
  EXPECT_EQ(ex.latency().max_ns(), 50000);
  EXPECT_EQ(ex.latency().max_cycle(), 22u);
  EXPECT_EQ(pacer.missed_events(), 1u);
}

TEST(ExecEventPacer, PlainFunctionSource) {
  VirtualClock clk(0);
  struct Src {
    VirtualClock* clk;
    int n;
  } src{&clk, 0};
  auto fn = [](void* u, int64_t deadline, int64_t& arr) -> bool {
    Src* s = static_cast<Src*>(u);
    ++s->n;
    arr = s->clk->now_ns();  // the event is there at once
    (void)deadline;
    return true;
  };
  EventAlignedPacer pacer(clk, fn, &src);
  PaceCtx c;
  Executive ex(kPaceTable, c, clk);
  std::atomic<bool> stop{false};
  ex.run(pacer, stop, 3);
  // Frames start at 0, 1.9 ms (minor 19 end, event immediate), 3.8 ms.
  EXPECT_EQ(c.frame_t, (std::vector<int64_t>{0, 1900000, 3800000}));
  EXPECT_EQ(src.n, 3);
}

// ------------------------------------------------------------ stop

struct CountCtx {
  std::atomic<uint64_t> n{0};
};
void count_slot(CountCtx& c, const SlotTick&) { c.n.fetch_add(1, std::memory_order_relaxed); }
constexpr Slot<CountCtx> kCountTable[] = {{{"count", 1, 0, 50}, &count_slot}};

TEST(ExecStop, StopFromAnotherThreadVirtualClock) {
  CountCtx c;
  VirtualClock clk(0);
  ClockPacer pacer(clk, 0);
  Executive ex(kCountTable, c, clk);
  std::atomic<bool> stop{false};
  std::thread t([&] {
    while (c.n.load() < 5000) std::this_thread::yield();
    stop.store(true);
  });
  const uint64_t majors = ex.run(pacer, stop);
  t.join();
  EXPECT_GE(c.n.load(), 5000u);
  EXPECT_EQ(ex.next_cycle() % 20, 0u);  // ended between major frames
  EXPECT_EQ(majors * 20, ex.next_cycle());
  EXPECT_EQ(c.n.load(), ex.next_cycle());
}

TEST(ExecStop, StopBeforeStartRunsNothing) {
  CountCtx c;
  VirtualClock clk(0);
  ClockPacer pacer(clk);
  Executive ex(kCountTable, c, clk);
  std::atomic<bool> stop{true};
  EXPECT_EQ(ex.run(pacer, stop), 0u);
  EXPECT_EQ(c.n.load(), 0u);
}

TEST(ExecStop, StopFromAnotherThreadRealClock) {
  CountCtx c;
  RealClock clk;
  ClockPacer pacer(clk);
  Executive ex(kCountTable, c, clk);
  std::atomic<bool> stop{false};
  std::thread t([&] {
    while (c.n.load() < 100) std::this_thread::sleep_for(std::chrono::milliseconds(1));
    stop.store(true);
  });
  const uint64_t majors = ex.run(pacer, stop);
  t.join();
  EXPECT_GE(c.n.load(), 100u);
  EXPECT_EQ(ex.counters().majors, majors);
  EXPECT_EQ(ex.counters().minors_run + ex.counters().minors_skipped, ex.next_cycle());
  EXPECT_EQ(ex.latency().count(), ex.counters().minors_run);
}

}  // namespace
