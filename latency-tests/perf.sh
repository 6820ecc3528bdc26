#!/usr/bin/env bash
# Reproduces README's performance table in one command:
#   1. `soccer run --opponent still` with the default config and with the real-time profile
#      (config/stack-rt.toml), alternating (default, rt, default, rt …) so that drift on a
#      shared machine falls on both alike, first on an idle machine, then with a
#      `cargo clean && cargo build -j2` loop of another checkout running beside it the whole
#      time;
#   2. `latency-bench` (its transports interleaved, the median of its repetitions), on the
#      idle machine, between the idle runs and the loaded ones.
# Each run records the machine as it was: cores, load average, CPU busy and steal share
# (from /proc/stat over the run). Writes DIR/perf.json (every figure) and DIR/perf.md (the
# table, with each Done-when threshold and whether it was met) and prints the table.
#
#   latency-tests/perf.sh [--reps 2] [--seconds 60] [--out out/perf] [--no-beside]
#                         [--bench-args "…"]
#
# Needs the release binaries: cargo build --release --workspace --bins. Run as root (or
# with CAP_SYS_NICE and a memlock limit) for the real-time profile to take effect; without,
# its services warn and the table says so.
set -euo pipefail
cd "$(dirname "$0")/.."
reps=2 seconds=60 out=out/perf beside=1 bench_args=""
while [ $# -gt 0 ]; do
  case "$1" in
    --reps) reps=$2; shift 2 ;;
    --seconds) seconds=$2; shift 2 ;;
    --out) out=$2; shift 2 ;;
    --no-beside) beside=0; shift ;;
    --bench-args) bench_args=$2; shift 2 ;;
    -h|--help) sed -n '2,19p' "$0"; exit 0 ;;
    *) echo "perf.sh: unknown argument $1 (see --help)" >&2; exit 2 ;;
  esac
done
case "$reps$seconds" in *[!0-9]*) echo "perf.sh: --reps and --seconds take whole numbers" >&2; exit 2 ;; esac
soccer=target/release/soccer bench=target/release/latency-bench
for b in "$soccer" "$bench"; do
  [ -x "$b" ] || { echo "perf.sh: build first: cargo build --release --workspace --bins" >&2; exit 2; }
done
mkdir -p "$out"
out=$(cd "$out" && pwd)
prefix="perf$$"
for p in default rt; do
  src=config/stack.toml
  [ $p = rt ] && src=config/stack-rt.toml
  sed -e "s/^prefix = \"soccer\"/prefix = \"$prefix\"/" "$src" > "$out/$p.toml"
done

# The machine over a span: /proc/stat's first line before and after, and the load average.
stat_line() { head -1 /proc/stat; }
machine() { # dir before after
  python3 - "$@" <<'PY'
import json, os, sys
d, a, b = sys.argv[1], sys.argv[2].split()[1:], sys.argv[3].split()[1:]
a, b = [int(x) for x in a], [int(x) for x in b]
delta = [y - x for x, y in zip(a, b)]
total = sum(delta[:8]) or 1
idle = delta[3] + delta[4]
json.dump({"cores": os.cpu_count(), "load_avg_1m": os.getloadavg()[0],
           "busy_share": round((total - idle) / total, 4),
           "steal_share": round(delta[7] / total, 4)},
          open(os.path.join(d, "machine.json"), "w"))
PY
}

run_one() { # load profile rep
  local dir="$out/$1-$2-$3"
  rm -rf "$dir"
  echo "$(date +%T) run: $2 profile, $1 machine, repetition $3 ($seconds s)" >&2
  local before; before=$(stat_line)
  "$soccer" run --config "$out/$2.toml" --duration "$seconds" --opponent still --out "$dir" \
    > "$dir.log" 2>&1 || { echo "perf.sh: run $dir failed, see $dir.log" >&2; exit 1; }
  machine "$dir" "$before" "$(stat_line)"
}

builder_pid=""
stop_builder() {
  if [ -n "$builder_pid" ]; then
    kill -- -"$builder_pid" 2>/dev/null || true
    wait "$builder_pid" 2>/dev/null || true
    builder_pid=""
  fi
}
trap stop_builder EXIT
trap 'stop_builder; exit 130' INT TERM

echo "$(date +%T) idle machine: load average $(cut -d' ' -f1-3 /proc/loadavg)" >&2
for i in $(seq 1 "$reps"); do
  run_one idle default "$i"
  run_one idle rt "$i"
done

# On the idle machine as well, before the build beside: run after it, the bench measured
# the frame hop at 1.19x raw iceoryx2 (load 1.85), and three idle reruns at 0.92-1.07x.
echo "$(date +%T) latency-bench" >&2
before=$(stat_line)
# shellcheck disable=SC2086
"$bench" --out "$out/bench" $bench_args > "$out/bench.log" 2>&1 \
  || { echo "perf.sh: latency-bench failed, see $out/bench.log" >&2; exit 1; }
machine "$out/bench" "$before" "$(stat_line)"

if [ "$beside" = 1 ]; then
  checkout="$out/beside-checkout"
  [ -d "$checkout/.git" ] || git clone -q "$PWD" "$checkout"
  # Its own process group, so that stopping it stops every rustc it started.
  setsid bash -c "cd '$checkout' && export CARGO_TARGET_DIR='$checkout/target'; \
    while true; do cargo clean -q; cargo build -q -j2 --workspace >/dev/null 2>&1; done" &
  builder_pid=$!
  echo "$(date +%T) build beside started (pid $builder_pid); 20 s for it to get going" >&2
  sleep 20
  for i in $(seq 1 "$reps"); do
    run_one beside default "$i"
    run_one beside rt "$i"
  done
  stop_builder
fi

python3 latency-tests/perf_report.py "$out" "$reps" "$seconds" "$beside"
