#!/usr/bin/env bash
# The live check of a trained policy: matches of the live stack (`soccer run`, every process,
# real time) against one opponent, alternately with the built-in default (normal / middle)
# and with the policy deployed frozen and greedy ([strategy] policy = DIR), match i of
# both on world seed i, so the comparison is paired. Reports each match's score and goal
# difference per 5 min of match clock (a headless round), the paired mean difference with
# its 95 % interval, and writes DIR/live-check.json and DIR/live-check.md.
#
#   latency-tests/live-check.sh --policy DIR/PREFIX [--opponent rule-based] [--matches 5]
#                               [--seconds 120] [--out out/live-check]
#
# Needs the release binaries (cargo build --release --workspace --bins). Not a CI test:
# 2 × matches × seconds of wall-clock time on a machine doing nothing else.
set -euo pipefail
cd "$(dirname "$0")/.."
policy="" opponent=rule-based matches=5 seconds=120 out=out/live-check
while [ $# -gt 0 ]; do
  case "$1" in
    --policy) policy=$2; shift 2 ;;
    --opponent) opponent=$2; shift 2 ;;
    --matches) matches=$2; shift 2 ;;
    --seconds) seconds=$2; shift 2 ;;
    --out) out=$2; shift 2 ;;
    -h|--help) sed -n '2,13p' "$0"; exit 0 ;;
    *) echo "live-check.sh: unknown argument $1 (see --help)" >&2; exit 2 ;;
  esac
done
[ -n "$policy" ] || { echo "live-check.sh: --policy is required (see --help)" >&2; exit 2; }
soccer=target/release/soccer
[ -x "$soccer" ] || { echo "live-check.sh: build first: cargo build --release --workspace --bins" >&2; exit 2; }
policy=$(realpath -m "$policy")
mkdir -p "$out"
prefix="lc$$"
for i in $(seq 1 "$matches"); do
  for kind in default policy; do
    dir="$out/$kind-$i"
    config="$out/$kind-$i.toml"
    rm -rf "$dir"
    want=""
    [ "$kind" = policy ] && want=$policy
    sed -e "s/^prefix = \"soccer\"/prefix = \"$prefix\"/" \
        -e "s/^seed = 1$/seed = $i/" \
        -e "s#^policy = \"\"#policy = \"$want\"#" config/stack.toml > "$config"
    grep -q "^seed = $i$" "$config" || { echo "live-check.sh: could not set the seed in $config" >&2; exit 1; }
    echo "match $i $kind ($seconds s, seed $i)" >&2
    "$soccer" run --config "$config" --duration "$seconds" --opponent "$opponent" --out "$dir" > "$dir.log" 2>&1 ||
      { echo "live-check.sh: $kind match $i failed, see $dir.log" >&2; exit 1; }
  done
done
python3 - "$out" "$matches" "$opponent" "$policy" <<'PY'
import json, math, statistics, sys
out, n, opponent, policy = sys.argv[1], int(sys.argv[2]), sys.argv[3], sys.argv[4]
T975 = [12.706, 4.303, 3.182, 2.776, 2.571, 2.447, 2.365, 2.306, 2.262, 2.228]
def match(kind, i):
    s = json.load(open(f"{out}/{kind}-{i}/summary.json"))
    minutes = s["match"]["match_clock_ms"] / 60000
    us, them = s["score"]["us"], s["score"]["them"]
    return {"seed": i, "us": us, "them": them, "match_clock_min": minutes,
            "goal_diff_per_5_min": (us - them) * 5 / minutes if minutes > 0 else float("nan"),
            "decisions": s["strategy"]["decisions"], "formations": s["strategy"]["formations"],
            "defender_positions": s["strategy"]["defender_positions"], "policy": s["strategy"]["policy"]}
runs = {k: [match(k, i) for i in range(1, n + 1)] for k in ("default", "policy")}
d = [p["goal_diff_per_5_min"] - q["goal_diff_per_5_min"] for p, q in zip(runs["policy"], runs["default"])]
def mean_ci(v):
    m = statistics.fmean(v)
    h = T975[len(v) - 2] * statistics.stdev(v) / math.sqrt(len(v)) if 2 <= len(v) <= 11 else float("nan")
    return m, h
res = {"opponent": opponent, "policy": policy, "matches": runs,
       "policy_minus_default_per_5_min": dict(zip(("mean", "ci95_half"), mean_ci(d)))}
for k in runs:
    res[f"{k}_per_5_min"] = dict(zip(("mean", "ci95_half"), mean_ci([r["goal_diff_per_5_min"] for r in runs[k]])))
json.dump(res, open(f"{out}/live-check.json", "w"), indent=2)
lines = [f"Live matches against `{opponent}`, policy `{policy}` (frozen, greedy) and the default, seeds 1-{n}:", "",
         "| seed | default | policy | default, per 5 min | policy, per 5 min | policy's formations (attack / normal / defense) |",
         "|---:|---:|---:|---:|---:|---|"]
for p, q in zip(runs["policy"], runs["default"]):
    f = p["formations"]
    lines.append(f"| {p['seed']} | {q['us']} : {q['them']} | {p['us']} : {p['them']} | {q['goal_diff_per_5_min']:+.2f} | "
                 f"{p['goal_diff_per_5_min']:+.2f} | {f['attack']} / {f['normal']} / {f['defense']} |")
m, h = res["policy_minus_default_per_5_min"]["mean"], res["policy_minus_default_per_5_min"]["ci95_half"]
dm, dh = res["default_per_5_min"]["mean"], res["default_per_5_min"]["ci95_half"]
pm, ph = res["policy_per_5_min"]["mean"], res["policy_per_5_min"]["ci95_half"]
lines += ["", f"Goal difference per 5 min of match clock: default {dm:+.2f} ± {dh:.2f}, policy {pm:+.2f} ± {ph:.2f}; "
          f"policy − default {m:+.2f} ± {h:.2f} (paired by seed, 95 % interval)."]
open(f"{out}/live-check.md", "w").write("\n".join(lines) + "\n")
print("\n".join(lines))
PY
