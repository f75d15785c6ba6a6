#!/usr/bin/env bash
# Real-time check of this host/target: wake-up latency of the executive
# running the real Box against the simulated cell (build/exec_latency --box:
# the executive's real-time loop Executive::run(), SCHED_FIFO, mlockall,
# pinned, 100 us minor frames on CLOCK_MONOTONIC) and of
# cyclictest with the same interval (100 us), priority and CPU, interleaved in
# ROUNDS rounds of SECONDS/ROUNDS each (the order alternates every round), so
# both see the same host conditions. Like cyclictest, which skips the periods
# it overran, the box's histogram holds wake-ups only: a minor frame started
# late without sleeping (the previous one overran) is reported by exec_latency
# on its "start lateness" line, shown per round.
#
# Prints per round and pooled: min / avg / p50 / p99 / p99.9 / max (us) and the
# 1 us histograms side by side, then the ratios box / cyclictest. Percentiles
# come from the 1 us histograms of both tools, computed the same way: pNN =
# lower edge of the bin holding the ceil(NN% * n)-th sample; pNN~ the same
# interpolated linearly inside that bin (used for the ratio).
#
# Target: p99~(box) <= 1.2 x p99~(cyclictest) over the pooled rounds; exit 1
# when missed, 2 when a tool is missing or fails.
# Usage: scripts/rt-check.sh [BUILD=build] [SECONDS=30] [PRIORITY=80] [CPU=1] [ROUNDS=5]
# Env: RT_SCENARIO (config/scenarios/a_free_motion.yaml), RT_CONFIG (config/cell.yaml),
#      RT_MAX_RATIO (1.2), RT_EMPTY (1: also the executive with empty slots each
#      round, "exec empty", for reference; 0: box and cyclictest only).
set -u
build=${1:-build}; secs=${2:-30}; prio=${3:-80}; cpu=${4:-1}; rounds=${5:-5}
scenario=${RT_SCENARIO:-config/scenarios/a_free_motion.yaml}
config=${RT_CONFIG:-config/cell.yaml}
max_ratio=${RT_MAX_RATIO:-1.2}
empty=${RT_EMPTY:-1}
exe="$build/exec_latency"
if [[ ! -x "$exe" ]]; then echo "rt-check: $exe not built (make $exe)" >&2; exit 2; fi
if ! command -v cyclictest >/dev/null 2>&1; then
  echo "rt-check: cyclictest not installed (apt-get install rt-tests)" >&2; exit 2
fi
ncpu=$(nproc)
if (( cpu >= ncpu )); then echo "rt-check: CPU $cpu not present ($ncpu CPUs), using -1 (no affinity)"; cpu=-1; fi
per=$(( secs / rounds )); (( per < 1 )) && per=1
tmp=$(mktemp -d /tmp/rt-check.XXXXXX)
trap 'rm -rf "$tmp"' EXIT
cy_aff=(); (( cpu >= 0 )) && cy_aff=(-a "$cpu")

echo "rt-check: $rounds rounds x ${per} s, interval 100 us, SCHED_FIFO $prio, cpu $cpu, $(uname -r)," \
     "realtime kernel: $(cat /sys/kernel/realtime 2>/dev/null || echo no)"
echo "  box:        $exe $per $prio $cpu --box --config $config --scenario $scenario --hist"
[[ $empty == 1 ]] && echo "  exec empty: $exe $per $prio $cpu --hist"
echo "  cyclictest: cyclictest -m -p $prio ${cy_aff[*]} -t1 -i 100 -l $((per * 10000)) -h 1000 -q"

run_box() {  # round -> $tmp/hbox.R (bin count), $tmp/box.R.out
  local r=$1
  "$exe" "$per" "$prio" "$cpu" --box --config "$config" --scenario "$scenario" --hist >"$tmp/box.$r.out" 2>&1 \
    || { echo "rt-check: exec_latency failed:"; cat "$tmp/box.$r.out"; exit 2; }
  awk '/^hist [0-9]+ [0-9]+$/ { print $2, $3 } /^hist_overflow / { print 1000, $2 }' "$tmp/box.$r.out" >"$tmp/hbox.$r"
  awk '/^wake latency us:/ { print $5 }' "$tmp/box.$r.out" >"$tmp/box.$r.min"
  awk '/^wake latency us:/ { print $15 }' "$tmp/box.$r.out" >"$tmp/box.$r.max"
}
run_empty() {  # the executive with empty slots (the mechanism alone)
  local r=$1
  "$exe" "$per" "$prio" "$cpu" --hist >"$tmp/empty.$r.out" 2>&1 \
    || { echo "rt-check: exec_latency (empty) failed:"; cat "$tmp/empty.$r.out"; exit 2; }
  awk '/^hist [0-9]+ [0-9]+$/ { print $2, $3 } /^hist_overflow / { print 1000, $2 }' "$tmp/empty.$r.out" >"$tmp/hempty.$r"
  awk '/^wake latency us:/ { print $5 }' "$tmp/empty.$r.out" >"$tmp/empty.$r.min"
  awk '/^wake latency us:/ { print $15 }' "$tmp/empty.$r.out" >"$tmp/empty.$r.max"
}
run_cy() {
  local r=$1
  cyclictest -m -p "$prio" "${cy_aff[@]}" -t1 -i 100 -l $((per * 10000)) -h 1000 -q >"$tmp/cy.$r.out" 2>&1 \
    || { echo "rt-check: cyclictest failed:"; cat "$tmp/cy.$r.out"; exit 2; }
  awk '/^[0-9]+[ \t]+[0-9]+$/ { b = $1 + 0; if ($2 + 0 > 0) print b, $2 + 0 }
       /^# Histogram Overflows:/ { if ($4 + 0 > 0) print 1000, $4 + 0 }' "$tmp/cy.$r.out" >"$tmp/hcy.$r"
  awk '/^# Min Latencies:/ { print $4 + 0 }' "$tmp/cy.$r.out" >"$tmp/cy.$r.min"
  awk '/^# Max Latencies:/ { print $4 + 0 }' "$tmp/cy.$r.out" >"$tmp/cy.$r.max"
}

# stats FILE... -> "n avg p50 p99 p99i p999 p999i" from "bin count" lines (summed)
stats() {
  cat "$@" | awk '
    { n[$1 + 0] += $2; tot += $2; s += ($1 + 0.5) * $2 }
    END {
      if (tot == 0) { print "0 0 0 0 0 0 0"; exit }
      split("0.5 0.99 0.999", q, " ")
      for (k = 1; k <= 3; ++k) {
        t = q[k] * tot; ti = int(t); if (ti < t) ti++; if (ti < 1) ti = 1
        cum = 0
        for (b = 0; b <= 1000; ++b) {
          if (cum + n[b] >= ti) { p[k] = b; pi[k] = b + (t - cum) / n[b]; break }
          cum += n[b]
        }
      }
      printf "%d %.2f %d %d %.2f %d %.2f\n", tot, s / tot, p[1], p[2], pi[2], p[3], pi[3]
    }'
}
line() {  # label min max stats...
  local label=$1 mn=$2 mx=$3; shift 3
  read -r n avg p50 p99 p99i p999 p999i <<<"$*"
  printf '  %-12s min %5s  avg %6s  p50 %4s  p99 %4s (p99~ %7s)  p99.9 %4s (p99.9~ %7s)  max %7s  n %s\n' \
    "$label" "$mn" "$avg" "$p50" "$p99" "$p99i" "$p999" "$p999i" "$mx" "$n"
}

for ((r = 1; r <= rounds; ++r)); do
  if (( r % 2 == 1 )); then run_box "$r"; run_cy "$r"; else run_cy "$r"; run_box "$r"; fi
  [[ $empty == 1 ]] && run_empty "$r"
  echo "round $r:"
  grep -E '^exec_latency --box:|^start lateness' "$tmp/box.$r.out" | sed 's/^/  /'
  line "box" "$(cat "$tmp/box.$r.min")" "$(cat "$tmp/box.$r.max")" "$(stats "$tmp/hbox.$r")"
  line "cyclictest" "$(cat "$tmp/cy.$r.min")" "$(cat "$tmp/cy.$r.max")" "$(stats "$tmp/hcy.$r")"
  [[ $empty == 1 ]] && line "exec empty" "$(cat "$tmp/empty.$r.min")" "$(cat "$tmp/empty.$r.max")" "$(stats "$tmp/hempty.$r")"
done
grep '^rt: ' "$tmp/box.1.out" | sed 's/^/  /'

bmin=$(cat "$tmp"/box.*.min | sort -g | head -1); bmax=$(cat "$tmp"/box.*.max | sort -g | tail -1)
cmin=$(cat "$tmp"/cy.*.min | sort -g | head -1); cmax=$(cat "$tmp"/cy.*.max | sort -g | tail -1)
bs=$(stats "$tmp"/hbox.*); cs=$(stats "$tmp"/hcy.*)
echo "pooled over $rounds rounds (us):"
line "box" "$bmin" "$bmax" "$bs"
line "cyclictest" "$cmin" "$cmax" "$cs"
if [[ $empty == 1 ]]; then
  line "exec empty" "$(cat "$tmp"/empty.*.min | sort -g | head -1)" "$(cat "$tmp"/empty.*.max | sort -g | tail -1)" \
    "$(stats "$tmp"/hempty.*)"
fi

echo "histogram (1 us bins; count box | cyclictest):"
awk 'FNR == 1 { f++ } { b = $1 + 0; if (f == 1) nb[b] += $2; else nc[b] += $2; if (b > top) top = b }
  END {
    for (b = 0; b <= top && b < 30; ++b) if (nb[b] + nc[b] > 0) printf "  %4d us  %10d | %10d\n", b, nb[b], nc[b]
    for (b = 30; b <= top; ++b) { hb += nb[b]; hc += nc[b] }
    if (hb + hc > 0) printf "  >=30 us  %10d | %10d\n", hb, hc
  }' <(cat "$tmp"/hbox.*) <(cat "$tmp"/hcy.*)

read -r _ bavg _ bp99 bp99i _ bp999i <<<"$bs"
read -r _ cavg _ cp99 cp99i _ cp999i <<<"$cs"
awk -v ba="$bavg" -v ca="$cavg" -v b99="$bp99i" -v c99="$cp99i" -v b999="$bp999i" -v c999="$cp999i" \
    -v bm="$bmax" -v cm="$cmax" -v lim="$max_ratio" '
  function r(a, b) { return b > 0 ? a / b : 0 }
  BEGIN {
    printf "ratios box / cyclictest: avg %.2f  p99~ %.2f  p99.9~ %.2f  max %.2f\n", r(ba, ca), r(b99, c99), r(b999, c999), r(bm, cm)
    ok = (c99 > 0 && r(b99, c99) <= lim)
    printf "target p99~(box) <= %.2f x p99~(cyclictest): %s\n", lim, ok ? "met" : "MISSED"
    exit ok ? 0 : 1
  }'
