// exec_latency: runs the cyclic executive with empty slots on the real clock
// and prints the wake-up latency of its minor frames (min/avg/p50/p99/p99.9/max).
//   exec_latency [SECONDS=10] [PRIORITY=80] [CPU=-1]
// The real-time set-up is best effort (reported, not enforced).
#include <atomic>
#include <cstdio>
#include <cstdlib>
#include <cstring>

#include "wtp/clock.hpp"
#include "wtp/exec.hpp"
#include "wtp/rt.hpp"

using namespace wtp;
using namespace wtp::exec;

namespace {

struct Empty {
  int64_t end_ns = 0;                // run until this scheduled time
  std::atomic<bool>* stop = nullptr;
};
void empty_slot(Empty&, const SlotTick&) {}
// The only slot with work: ends the run once its scheduled time reaches end_ns.
void timer_slot(Empty& c, const SlotTick& t) {
  if (t.t_ns >= c.end_ns) c.stop->store(true, std::memory_order_release);
}

// Same rates as the box's table, no work (e500_a only checks the end time).
constexpr Slot<Empty> kTable[] = {
    {{"e10k_a", 1, 0, 20}, &empty_slot},  {{"e10k_b", 1, 0, 20}, &empty_slot},
    {{"e10k_c", 1, 0, 10}, &empty_slot},  {{"e500_a", 20, 0, 20}, &timer_slot},
    {{"e500_b", 20, 1, 20}, &empty_slot}, {{"e500_c", 20, 2, 40}, &empty_slot},
    {{"e500_d", 20, 3, 20}, &empty_slot}, {{"e500_e", 20, 4, 20}, &empty_slot},
    {{"e500_f", 20, 5, 20}, &empty_slot}, {{"e50", 200, 10, 20}, &empty_slot},
};
static_assert(table_ok(kTable), "empty table must be valid");

bool parse_long(const char* s, long lo, long hi, long& out) {
  char* end = nullptr;
  const long v = std::strtol(s, &end, 10);
  if (end == s || *end != '\0' || v < lo || v > hi) return false;
  out = v;
  return true;
}

}  // namespace

int main(int argc, char** argv) {
  long seconds = 10, prio = 80, cpu = -1;
  if (argc > 4 || (argc > 1 && (std::strcmp(argv[1], "-h") == 0 || std::strcmp(argv[1], "--help") == 0))) {
    std::fprintf(stderr, "usage: %s [SECONDS=10 (1..86400)] [PRIORITY=80 (0..98, 0 = no SCHED_FIFO)] [CPU=-1]\n", argv[0]);
    return 2;
  }
  if ((argc > 1 && !parse_long(argv[1], 1, 86400, seconds)) || (argc > 2 && !parse_long(argv[2], 0, 98, prio)) ||
      (argc > 3 && !parse_long(argv[3], -1, 1023, cpu))) {
    std::fprintf(stderr, "%s: bad argument (SECONDS 1..86400, PRIORITY 0..98, CPU -1..1023)\n", argv[0]);
    return 2;
  }

  std::atomic<bool> stop{false};
  install_stop_signals(stop);

  RtParams rp;
  rp.priority = static_cast<int>(prio);
  rp.cpu = static_cast<int>(cpu);
  rp.enforce = false;
  RtSetup rt;
  rt.apply(rp);
  rt.print(stdout);

  Empty ctx;
  RealClock clock;
  ctx.stop = &stop;
  ctx.end_ns = clock.now_ns() + seconds * kNsPerS;
  Executive ex(kTable, ctx, clock);
  if (!ex.ok()) {
    std::fprintf(stderr, "slot table invalid: %s\n", to_string(ex.error()));
    return 1;
  }
  ClockPacer pacer(clock);
  const uint64_t majors = ex.run(pacer, stop);

  std::printf("exec_latency: %llu minor frames (%.3f s), %llu major frames run, priority %ld, cpu %ld\n",
              static_cast<unsigned long long>(ex.next_cycle()), static_cast<double>(ex.next_cycle()) * kMinorNs / 1e9,
              static_cast<unsigned long long>(majors), prio, cpu);
  ex.print_report(stdout);
  const LatencyHistogram& h = ex.latency();
  std::printf("wake latency us: min %.1f avg %.1f p50 %lld p99 %lld p99.9 %lld max %.1f (n %llu, >= 1000 us %llu)\n",
              h.min_ns() / 1e3, h.mean_ns() / 1e3, static_cast<long long>(h.percentile_us(0.5)),
              static_cast<long long>(h.percentile_us(0.99)), static_cast<long long>(h.percentile_us(0.999)),
              h.max_ns() / 1e3, static_cast<unsigned long long>(h.count()),
              static_cast<unsigned long long>(h.overflow()));
  return 0;
}
