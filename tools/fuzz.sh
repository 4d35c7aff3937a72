#!/usr/bin/env bash
# Runs every cargo-fuzz target of fuzz/ (or the ones named) for SECONDS each, one after the other
# (one libFuzzer job: the machine is shared), and prints executions and the outcome per target.
#
#   tools/fuzz.sh [SECONDS] [TARGET...]        default: 600 s per target, every target
#
# Installs cargo-fuzz (from crates.io, for the nightly toolchain) if it is missing. New inputs go to
# fuzz/work/TARGET (not committed), the committed seeds are read from fuzz/corpus/TARGET, crashes
# land in fuzz/artifacts/TARGET and the libFuzzer logs in fuzz/logs/TARGET.log.
# Limits: an input running over 10 s is a hang (-timeout=10); a process over 2 GiB of RSS or a
# single allocation over 1 GiB is an unbounded allocation (-rss_limit_mb / -malloc_limit_mb).
# Exit code: 0 when every target ran without a finding, 1 otherwise, 3 when nightly is missing.
set -uo pipefail
cd "$(dirname "$0")/../fuzz"
secs="${1:-600}"
shift || true
if ! rustup toolchain list 2>/dev/null | grep -q '^nightly'; then
  echo "fuzz: the nightly toolchain is not installed (rustup toolchain install nightly)" >&2
  exit 3
fi
if ! cargo +nightly fuzz --version >/dev/null 2>&1; then
  echo "fuzz: installing cargo-fuzz"
  cargo +nightly install cargo-fuzz --locked || exit 3
fi
targets=("$@")
if [ ${#targets[@]} -eq 0 ]; then
  mapfile -t targets < <(cargo +nightly fuzz list)
fi
mkdir -p logs
# `cargo fuzz build` without a target builds them all (once; each run below reuses the build).
cargo +nightly fuzz build >logs/build.log 2>&1 || { cat logs/build.log >&2; exit 1; }
failed=0
for t in "${targets[@]}"; do
  mkdir -p "work/$t" "artifacts/$t"
  log="logs/$t.log"
  cargo +nightly fuzz run "$t" "work/$t" "corpus/$t" -- \
    -max_total_time="$secs" -timeout=10 -rss_limit_mb=2048 -malloc_limit_mb=1024 \
    -print_final_stats=1 >"$log" 2>&1
  rc=$?
  execs=$(grep -o 'stat::number_of_executed_units: *[0-9]*' "$log" | grep -o '[0-9]*$' | tail -1)
  if [ "$rc" -eq 0 ]; then
    echo "fuzz: $t: ${execs:-?} executions in ${secs} s, no crash, hang or unbounded allocation"
  else
    failed=1
    echo "fuzz: $t: FINDING (exit $rc) after ${execs:-?} executions; see fuzz/$log and fuzz/artifacts/$t" >&2
    grep -m3 -E 'panicked|ERROR: libFuzzer|SUMMARY' "$log" >&2
  fi
done
exit "$failed"
