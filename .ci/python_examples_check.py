"""Checks what the Python examples printed against the stack's own record of the run.

    python3 .ci/python_examples_check.py --summary DIR/summary.json --control DIR/proc/control.json \
        --live live.jsonl --estop estop.json [--truth truth.json]

* the game state: the last score `live.py` saw is the summary's score, its phase the
  summary's final phase, its match clock at most the summary's and close to it;
* the detections: vision calibrated, frame numbers rising, the ball and every robot inside
  the field (with its goals), the ball no faster than 6 m/s, headings within ±π, our
  robots' ids those of the team, each seen, and no more robots than the team per side;
* the emergency stop: `estop.py` saw control confirm, control counted the requests, the
  summary says the prefix was latched at the end, and our robots stood still from a second
  after the confirmation on, until the referee's next free ball (which moves robots near
  its spot) or goal (whose kickoff places every robot);
* the recording (`truth_check.py --json`): whole, its frames with ground truth and
  calibrated detections nearly all that vision processed, the tracker's velocities of our
  robots close to their motion (p99 under 400 mm/s; 160–170 in live matches), the corner
  share a fraction.

Exit code 0 if all hold; otherwise every failure, one line each, and 1.
"""

import argparse
import json
import math
import sys

GAME_PHASES = ["pre-game", "kickoff", "play", "stop", "halt"]
# shared_types::geometry::FieldGeometry: length, width, goal depth (mm).
FIELDS = {5: (2200.0, 1800.0, 150.0), 3: (1500.0, 1300.0, 150.0)}
# How far the clock the observer last saw may lag the final one: the observer's poll and
# print period and the stop of the stack.
CLOCK_LAG_MS = 1500
# Our robots after the emergency stop: standing (vision's noise is well under this).
STILL_MM = 30.0
# Faster than anything on the field (the ball after a kick is below 3 m/s).
MAX_BALL_MM_S = 6000.0
# The recording's frames with truth and calibrated detections, against vision's processed
# frames: calibration takes the first half second.
MIN_TRUTH_SHARE = 0.9
# vision's tracker against the robots' motion, p99 (live matches: 160-170 mm/s).
MAX_TRACKER_P99_MM_S = 400.0


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--summary", required=True)
    p.add_argument("--control", required=True)
    p.add_argument("--live", required=True)
    p.add_argument("--estop", required=True)
    p.add_argument("--truth")
    p.add_argument("--min-rows", type=int, default=10)
    a = p.parse_args()

    summary = json.load(open(a.summary))
    control = json.load(open(a.control))
    estop = json.load(open(a.estop))
    rows = [json.loads(line) for line in open(a.live) if line.strip()]
    failures = []

    def check(ok, what):
        if not ok:
            failures.append(what)

    team = summary["team_size"]
    length, width, goal_depth = FIELDS[team]
    max_x, max_y = length / 2 + goal_depth + 50, width / 2 + 50

    check(len(rows) >= a.min_rows, f"live.py printed {len(rows)} rows, fewer than {a.min_rows}")
    games = [r["game"] for r in rows if r["game"]]
    dets = [r["detections"] for r in rows if r["detections"]]
    check(games and dets, "live.py saw no game state or no detections")
    if not (games and dets):
        return report(failures)

    # The game state against field-sim's final report (summary.json).
    last = games[-1]
    score = summary["score"]
    check((last["score_us"], last["score_them"]) == (score["us"], score["them"]),
          f"last score seen us {last['score_us']} - {last['score_them']} them, "
          f"summary us {score['us']} - {score['them']} them")
    final = summary["match"]
    check(last["phase"] == GAME_PHASES[final["phase"]],
          f"last phase seen {last['phase']}, summary {GAME_PHASES[final['phase']]}")
    lag = final["match_clock_ms"] - last["match_clock_ms"]
    check(0 <= lag <= CLOCK_LAG_MS,
          f"last match clock seen {last['match_clock_ms']} ms, summary {final['match_clock_ms']} ms")
    check(all(g["free_balls"] <= final["free_balls"] for g in games), "more free balls seen than the summary's")

    # The detections: plausible.
    check(dets[-1]["calibrated"], "vision never said it was calibrated")
    frames = [d["frame_no"] for d in dets]
    check(frames == sorted(frames) and len(set(frames)) > len(frames) // 2, f"frame numbers not rising: {frames[:10]}")
    # Frame numbers count the camera's frames; vision may miss a few at its start and stop.
    check(frames[-1] <= summary["frames"]["rendered"],
          f"frame {frames[-1]} seen, field-sim rendered {summary['frames']['rendered']}")
    balls = [d["ball"] for d in dets if d["ball"]["valid"]]
    check(len(balls) >= len(dets) // 2, f"the ball seen in {len(balls)} of {len(dets)} rows")
    for b in balls:
        if abs(b["x_mm"]) > max_x or abs(b["y_mm"]) > max_y:
            check(False, f"ball outside the field: ({b['x_mm']}, {b['y_mm']})")
            break
        if math.hypot(b["vx_mm_s"], b["vy_mm_s"]) > MAX_BALL_MM_S:
            check(False, f"ball too fast: {b}")
            break
    seen_ids = set()
    implausible = []
    for d in dets:
        check(len(d["ours"]) <= team and len(d["theirs"]) <= team,
              f"more robots than {team} a side: {len(d['ours'])}, {len(d['theirs'])}")
        implausible += [r for r in d["ours"] + d["theirs"]
                        if abs(r["x_mm"]) > max_x or abs(r["y_mm"]) > max_y or not 0 <= r["id"] < team
                        or abs(r["heading_rad"]) > math.pi + 1e-3]
        seen_ids.update(r["id"] for r in d["ours"])
    check(not implausible, f"{len(implausible)} implausible robot detections, the first {implausible[:1]}")
    check(seen_ids == set(range(team)), f"our robots seen: {sorted(seen_ids)}, team {list(range(team))}")

    # Reading the relay costs the services nothing. The stop is an action, not a reading: its
    # publisher joining control's estop service costs control, and only control.
    for proc in summary["processes"]:
        if proc["name"] != "control":
            check(proc["steady_allocs"] == 0,
                  f"{proc['name']}: {proc['steady_allocs']} steady-state allocations with live.py attached")

    # The emergency stop.
    check(estop.get("confirmed") is True, f"estop.py: {estop}")
    check(control.get("estop_requests", 0) >= 1, f"control counted {control.get('estop_requests')} estop requests")
    check(summary["estop"]["latched_at_end"] is True, "the summary says the stop was not latched at the end")
    if estop.get("confirmed"):
        settled = estop["confirmed_ns"] + 1_000_000_000
        after = [r for r in rows if r["detections"] and r["game"] and r["detections"]["capture_ns"] > settled]
        # Until the referee moves anyone (field-sim's referee does what a human one would):
        # with our team stopped the ball comes to rest and a free ball follows, which moves
        # robots within free_ball_clear_mm of its spot out to that distance; or the ball,
        # still rolling at the stop, goes in, and the kickoff a second after the goal puts
        # every robot at its kickoff spot.
        def placements(game):
            return game["free_balls"], game["score_us"], game["score_them"]
        placed = next((k for k, r in enumerate(after) if placements(r["game"]) != placements(after[0]["game"])),
                      len(after))
        after = [r["detections"] for r in after[:placed]]
        check(len(after) >= 2, f"{len(after)} detections rows after the stop settled and before a free ball or goal")
        if len(after) >= 2:
            first = {r["id"]: r for r in after[0]["ours"]}
            for r in after[-1]["ours"]:
                f = first.get(r["id"])
                if f and max(abs(r["x_mm"] - f["x_mm"]), abs(r["y_mm"] - f["y_mm"])) > STILL_MM:
                    check(False, f"robot {r['id']} moved after the stop: {f} -> {r}")
    if a.truth:
        truth = json.load(open(a.truth))
        processed = summary["frames"]["processed"]
        check(truth["cut_off"] is None, f"truth_check.py: {truth['cut_off']}")
        check(truth["frames"] >= MIN_TRUTH_SHARE * processed,
              f"truth_check.py: {truth['frames']} frames with truth, vision processed {processed}")
        p99 = (truth["robot_velocity_error_mm_s"]["tracker"] or {}).get("p99", math.inf)
        check(p99 < MAX_TRACKER_P99_MM_S, f"truth_check.py: tracker velocity error p99 {p99} mm/s")
        share = truth["ball_in_corner_share"]
        check(share is not None and 0 <= share <= 1, f"truth_check.py: corner share {share}")
    return report(failures, rows, last, summary)


def report(failures, rows=None, last=None, summary=None):
    for f in failures:
        print(f"error: {f}", file=sys.stderr)
    if failures:
        return 1
    print(f"python examples: {len(rows)} rows; last seen us {last['score_us']} - {last['score_them']} them, "
          f"{last['phase']}, clock {last['match_clock_ms']} ms (summary {summary['match']['match_clock_ms']} ms); "
          f"estop confirmed and latched; steady-state allocations "
          + ", ".join(f"{p['name']} {p['steady_allocs']}" for p in summary["processes"]))
    return 0


if __name__ == "__main__":
    sys.exit(main())
