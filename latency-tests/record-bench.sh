#!/usr/bin/env bash
# What recording costs the stack: alternates unrecorded and recorded `soccer run`s of the
# same length (A B A B …, so drift on a shared machine falls on both alike) and reports
# end_to_end p50/p99 of each run, the median of each kind, and their ratio; also each
# recorded run's message count, drops and file size. Writes DIR/record-bench.json and
# DIR/record-bench.md and prints the table.
#
#   latency-tests/record-bench.sh [--reps 3] [--seconds 60] [--out out/record-bench]
#
# Needs the release binaries (cargo build --release --workspace --bins).
set -euo pipefail
cd "$(dirname "$0")/.."
reps=3 seconds=60 out=out/record-bench
while [ $# -gt 0 ]; do
  case "$1" in
    --reps) reps=$2; shift 2 ;;
    --seconds) seconds=$2; shift 2 ;;
    --out) out=$2; shift 2 ;;
    -h|--help) sed -n '2,11p' "$0"; exit 0 ;;
    *) echo "record-bench.sh: unknown argument $1 (see --help)" >&2; exit 2 ;;
  esac
done
soccer=target/release/soccer
[ -x "$soccer" ] || { echo "record-bench.sh: build first: cargo build --release --workspace --bins" >&2; exit 2; }
mkdir -p "$out"
prefix="rb$$"
config="$out/stack.toml"
sed -e "s/^prefix = \"soccer\"/prefix = \"$prefix\"/" config/stack.toml > "$config"
for i in $(seq 1 "$reps"); do
  for kind in plain recorded; do
    dir="$out/$kind-$i"
    rm -rf "$dir"
    args=(run --config "$config" --duration "$seconds" --opponent basic --out "$dir")
    [ "$kind" = recorded ] && args+=(--record "$dir.mcap")
    echo "run $i $kind ($seconds s)" >&2
    "$soccer" "${args[@]}" > "$dir.log" 2>&1 || { echo "record-bench.sh: $kind run $i failed, see $dir.log" >&2; exit 1; }
  done
done
python3 - "$out" "$reps" "$seconds" <<'PY'
import json, os, statistics, sys
out, reps, seconds = sys.argv[1], int(sys.argv[2]), float(sys.argv[3])
runs = []
for i in range(1, reps + 1):
    for kind in ("plain", "recorded"):
        d = os.path.join(out, f"{kind}-{i}")
        s = json.load(open(os.path.join(d, "summary.json")))
        e2e = s["latency_us"]["end_to_end"]
        run = {"kind": kind, "rep": i, "p50_us": e2e["p50"], "p99_us": e2e["p99"], "count": e2e["count"]}
        # Every service but the recorder: steady-state allocations.
        allocs = {}
        for f in sorted(os.listdir(os.path.join(d, "proc"))):
            if f.endswith(".json"):
                r = json.load(open(os.path.join(d, "proc", f)))
                allocs[f[:-5]] = r.get("steady_allocs")
        run["steady_allocs"] = allocs
        if kind == "recorded":
            rec = s.get("recording") or {}
            run["messages"] = rec.get("messages")
            run["dropped"] = rec.get("dropped")
            run["file_bytes"] = os.path.getsize(d + ".mcap")
        runs.append(run)
def med(kind, key):
    return statistics.median(r[key] for r in runs if r["kind"] == kind)
result = {
    "seconds": seconds, "reps": reps, "order": "plain, recorded, alternating",
    "runs": runs,
    "median": {k: {"p50_us": med(k, "p50_us"), "p99_us": med(k, "p99_us")} for k in ("plain", "recorded")},
}
result["p99_ratio"] = result["median"]["recorded"]["p99_us"] / result["median"]["plain"]["p99_us"]
result["p50_ratio"] = result["median"]["recorded"]["p50_us"] / result["median"]["plain"]["p50_us"]
json.dump(result, open(os.path.join(out, "record-bench.json"), "w"), indent=2)
# Steady-state allocations of the services (the recorder's own apart); None: never steady.
def others(r):
    v = [n for k, n in r["steady_allocs"].items() if k != "recorder"]
    return "never steady" if None in v else str(sum(v))
result["services_steady_allocs"] = {f"{r['kind']}-{r['rep']}": others(r) for r in runs}
lines = ["| run | end_to_end p50 µs | end_to_end p99 µs | services' steady allocs | messages | dropped | file MB |", "|---|---:|---:|---:|---:|---:|---:|"]
for r in runs:
    extra = (f"{r['messages']} | {r['dropped']} | {r['file_bytes'] / 1e6:.1f}" if r["kind"] == "recorded" else "– | – | –")
    lines.append(f"| {r['kind']} {r['rep']} | {r['p50_us']:.0f} | {r['p99_us']:.0f} | {others(r)} | {extra} |")
for k in ("plain", "recorded"):
    m = result["median"][k]
    lines.append(f"| median {k} | {m['p50_us']:.0f} | {m['p99_us']:.0f} | | | | |")
lines.append("")
within = abs(result["p99_ratio"] - 1) < 0.10
lines.append(f"recorded / plain: p50 {result['p50_ratio']:.3f}, p99 {result['p99_ratio']:.3f} ({reps} + {reps} runs of {seconds:.0f} s, alternating): p99 {'within' if within else 'NOT within'} 10 %")
open(os.path.join(out, "record-bench.md"), "w").write("\n".join(lines) + "\n")
print("\n".join(lines))
PY
