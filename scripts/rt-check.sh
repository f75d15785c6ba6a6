#!/usr/bin/env bash
# Wake-up latency of this host/target: the executive with empty slots
# (build/exec_latency) and, if installed, cyclictest with the same period
# (100 us) and priority, one after the other. Prints one summary line each:
#   exec_latency us: min A avg B p50 C p99 D p99.9 E max F
#   cyclictest   us: min A avg B p50 C p99 D p99.9 E max F
# Usage: scripts/rt-check.sh [BUILD=build] [SECONDS=10] [PRIORITY=80]
# With MAX_P999_US set, exits 1 when either p99.9 is above it.
set -u
build=${1:-build}; secs=${2:-10}; prio=${3:-80}
status=0
exe="$build/exec_latency"
if [[ ! -x "$exe" ]]; then echo "rt-check: $exe not built (make $exe)" >&2; exit 2; fi

out=$("$exe" "$secs" "$prio") || { echo "rt-check: exec_latency failed" >&2; exit 1; }
echo "$out" | grep '^rt: '
line=$(echo "$out" | grep '^wake latency us:')
echo "exec_latency us: ${line#wake latency us: }"
ex_p999=$(echo "$line" | sed -n 's/.* p99\.9 \([0-9]*\).*/\1/p')

cy_p999=""
if command -v cyclictest >/dev/null 2>&1; then
  loops=$((secs * 10000))
  hist=$(cyclictest -m -p "$prio" -i 100 -l "$loops" -q -h 1000 2>&1)
  echo "$hist" | awk '
    /^[0-9]+ [0-9]+$/ { b = $1 + 0; c = $2 + 0; n[b] = c; tot += c; next }
    /^# Min Latencies:/ { mn = $4 + 0 } /^# Avg Latencies:/ { av = $4 + 0 }
    /^# Max Latencies:/ { mx = $4 + 0 } /^# Histogram Overflows:/ { ov = $4 + 0 }
    END {
      all = tot + ov
      if (all == 0) { print "cyclictest   us: no samples"; exit }
      split("0.5 0.99 0.999", q, " ")
      for (k = 1; k <= 3; ++k) {
        t = int(q[k] * all); if (t < q[k] * all) t++; if (t < 1) t = 1
        cum = 0; p[k] = mx
        for (b = 0; b < 1000; ++b) { cum += n[b]; if (cum >= t) { p[k] = b; break } }
      }
      printf "cyclictest   us: min %d avg %d p50 %d p99 %d p99.9 %d max %d (n %d, >= 1000 us %d)\n", mn, av, p[1], p[2], p[3], mx, all, ov
    }' | tee /tmp/rt-check.$$
  cy_p999=$(sed -n 's/.* p99\.9 \([0-9]*\).*/\1/p' /tmp/rt-check.$$)
  rm -f /tmp/rt-check.$$
else
  echo "cyclictest   us: not installed (apt-get install rt-tests)"
fi

if [[ -n "${MAX_P999_US:-}" ]]; then
  for v in "$ex_p999" "$cy_p999"; do
    if [[ -n "$v" && "$v" -gt "$MAX_P999_US" ]]; then status=1; fi
  done
  [[ $status -ne 0 ]] && echo "rt-check: p99.9 above ${MAX_P999_US} us"
fi
exit $status
