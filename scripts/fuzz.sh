#!/usr/bin/env bash
# Runs the libFuzzer targets (built by `make fuzz` into build/fuzz/) for a bounded time each.
#
#   scripts/fuzz.sh BUILD_FUZZ_DIR fuzz_a [fuzz_b ...]   run each FUZZ_SECONDS (default 60) s
#   scripts/fuzz.sh seeds BUILD_FUZZ_DIR                 regenerate the binary seed corpora
#
# Target build/fuzz/fuzz_X reads the committed seeds tests/fuzz/corpus/X/ (never written) and
# grows its working corpus in build/fuzz/corpus/X/; dictionary tests/fuzz/X.dict if present.
# A crash, sanitizer report, leak, timeout or invariant violation leaves its input in
# build/fuzz/artifacts/X/ and makes the script exit 1. Replay one with
#   build/fuzz/fuzz_X build/fuzz/artifacts/X/crash-...
# then add it to tests/unit/test_fuzz_regressions.cpp.
set -u
here=$(cd "$(dirname "$0")/.." && pwd)
seeds_root=$here/tests/fuzz/corpus

if [[ ${1:-} == seeds ]]; then
  dir=${2:?usage: fuzz.sh seeds BUILD_FUZZ_DIR}
  exec "$dir/seedgen" "$seeds_root"
fi

dir=${1:?usage: fuzz.sh BUILD_FUZZ_DIR fuzz_target...}; shift
secs=${FUZZ_SECONDS:-60}
jobs_extra=${FUZZ_ARGS:-}
export ASAN_OPTIONS=${ASAN_OPTIONS:-detect_leaks=1:abort_on_error=1:symbolize=1}
export UBSAN_OPTIONS=${UBSAN_OPTIONS:-print_stacktrace=1:halt_on_error=1}
mkdir -p "$dir/logs"
status=0
summary=()
for bin in "$@"; do
  name=$(basename "$bin"); target=${name#fuzz_}
  work=$dir/corpus/$target; art=$dir/artifacts/$target; log=$dir/logs/$target.log
  mkdir -p "$work" "$art"
  seeds=()
  [[ -d $seeds_root/$target ]] && seeds=("$seeds_root/$target")
  dict=()
  [[ -f $here/tests/fuzz/$target.dict ]] && dict=("-dict=$here/tests/fuzz/$target.dict")
  before=$(ls "$art" | wc -l)
  echo "fuzz: $target for ${secs} s (log $log)"
  # shellcheck disable=SC2086
  "$bin" -max_total_time="$secs" -timeout=10 -rss_limit_mb=2048 -print_final_stats=1 \
    -artifact_prefix="$art/" "${dict[@]}" $jobs_extra "$work" "${seeds[@]}" >"$log" 2>&1
  rc=$?
  after=$(ls "$art" | wc -l)
  execs=$(grep -Eo 'stat::number_of_executed_units: *[0-9]+' "$log" | grep -Eo '[0-9]+$' | tail -1)
  rate=$(grep -Eo 'stat::average_exec_per_sec: *[0-9]+' "$log" | grep -Eo '[0-9]+$' | tail -1)
  cov=$(grep -Eo 'cov: [0-9]+' "$log" | tail -1 | grep -Eo '[0-9]+')
  crashes=$((after - before))
  result=ok
  if [[ $rc -ne 0 || $crashes -gt 0 ]]; then
    result="CRASH (exit $rc)"
    status=1
    grep -E 'ERROR: |runtime error|invariant violated|SUMMARY|Test unit written' "$log" | head -8
  fi
  summary+=("$(printf '%-16s %12s execs %8s exec/s %6s cov %3d crashes  %s' "$target" "${execs:-?}" \
    "${rate:-?}" "${cov:-?}" "$crashes" "$result")")
done
echo "---- fuzz summary (${secs} s per target)"
printf '%s\n' "${summary[@]}"
exit $status
