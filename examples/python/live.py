#!/usr/bin/env python3
"""Prints a running stack's game state and vision's ball and robot detections, live.

    python3 examples/python/live.py [--prefix P] [--service-root soccer/observe|soccer]
                                    [--seconds S] [--until-gone S] [--rate HZ] [--json]

It reads `<root>/referee/game_state` (GameState) and `<root>/vision/detections`
(Detections), decoded by the README's byte tables (soccer_payloads.py). The default root is
the launcher's relay, `soccer/observe`; `--service-root soccer` reads the services of
field-sim and vision themselves, which costs each of them allocations when this joins.
`--json` prints one JSON object per line instead of a table row.
"""

import argparse
import json
import sys
import time

import iceoryx2 as iox2

import soccer_ipc
from soccer_payloads import GAME_PHASES, Detections, GameState, enum_name


def game_dict(g):
    return {
        "t_ns": g.t_ns,
        "match_clock_ms": g.match_clock_ms,
        "score_us": g.score_us,
        "score_them": g.score_them,
        "free_balls": g.free_balls,
        "phase": enum_name(GAME_PHASES, g.phase),
        "kickoff_team": g.kickoff_team,
    }


def robot_dict(r):
    return {
        "id": r.id,
        "x_mm": round(r.x_mm, 1),
        "y_mm": round(r.y_mm, 1),
        "heading_rad": round(r.heading_rad, 3),
        "frames_unseen": r.frames_unseen,
    }


def detections_dict(d):
    b = d.ball
    return {
        "frame_no": d.stamp.frame_no,
        "capture_ns": d.stamp.capture_ns,
        "calibrated": bool(d.calibrated),
        "ball": {
            "valid": bool(b.valid),
            "x_mm": round(b.x_mm, 1),
            "y_mm": round(b.y_mm, 1),
            "vx_mm_s": round(b.vx_mm_s, 1),
            "vy_mm_s": round(b.vy_mm_s, 1),
        },
        "ours": [robot_dict(r) for r in d.ours if r.valid],
        "theirs": [robot_dict(r) for r in d.theirs if r.valid],
    }


def row(elapsed, game, det):
    parts = [f"{elapsed:6.1f} s"]
    if game is not None:
        parts.append(
            f"{game['phase']:<8} clock {game['match_clock_ms'] / 1000:6.1f} s  "
            f"us {game['score_us']} - {game['score_them']} them"
        )
    if det is not None:
        b = det["ball"]
        ball = f"ball ({b['x_mm']:6.0f}, {b['y_mm']:5.0f})" if b["valid"] else "ball  (not seen)"
        ours = " ".join(f"{r['id']}:({r['x_mm']:.0f},{r['y_mm']:.0f})" for r in det["ours"])
        parts.append(f"frame {det['frame_no']:6d}  {ball}  ours {ours}  theirs {len(det['theirs'])} seen")
    return " | ".join(parts)


def newest(subscriber, decode):
    """Drains the subscriber; the newest sample, decoded, or None."""
    latest = None
    while True:
        sample = subscriber.receive()
        if sample is None:
            return latest
        latest = decode(sample.payload().contents)


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    soccer_ipc.add_stack_arguments(p)
    p.add_argument("--service-root", default=soccer_ipc.RELAY_ROOT,
                   help="soccer/observe (the relay, default) or soccer (the services themselves)")
    p.add_argument("--seconds", type=float, help="stop after this long (default: until Ctrl-C)")
    p.add_argument("--until-gone", type=float, metavar="S",
                   help="stop once the game state's publisher is gone (the stack stopped), or nothing "
                   "arrived for S seconds after something did")
    p.add_argument("--rate", type=float, default=2.0, help="rows per second (default 2)")
    p.add_argument("--json", action="store_true", help="one JSON object per line")
    args = p.parse_args()

    node = soccer_ipc.node(args, "py-live")
    root = args.service_root.rstrip("/")
    game_service = soccer_ipc.open_pubsub(node, f"{root}/referee/game_state", GameState)
    game_sub = game_service.subscriber_builder().create()
    det_sub = soccer_ipc.open_pubsub(node, f"{root}/vision/detections", Detections).subscriber_builder().create()

    start = time.monotonic()
    last_arrival = None
    next_row = start
    game = det = None
    fresh = False

    def emit():
        elapsed = time.monotonic() - start
        if args.json:
            print(json.dumps({"t_s": round(elapsed, 3), "game": game, "detections": det}), flush=True)
        else:
            print(row(elapsed, game, det), flush=True)

    try:
        while args.seconds is None or time.monotonic() - start < args.seconds:
            node.wait(iox2.Duration.from_millis(10))
            g = newest(game_sub, game_dict)
            d = newest(det_sub, detections_dict)
            now = time.monotonic()
            if g is not None or d is not None:
                last_arrival = now
                fresh = True
                game = g if g is not None else game
                det = d if d is not None else det
            # The first row waits a moment for the game state (published every 100 ms).
            if fresh and now >= next_row and (game is not None or now - start > 1.0):
                emit()
                fresh = False
                next_row = now + 1.0 / args.rate
            if args.until_gone is not None and last_arrival is not None:
                # Gone before the launcher removes the stack's files, which this node would
                # then find missing when it closes (iceoryx2 warns about it).
                publishers = game_service.dynamic_config.number_of_publishers
                if publishers == 0 or now - last_arrival > args.until_gone:
                    g = newest(game_sub, game_dict)
                    d = newest(det_sub, detections_dict)
                    if g is not None or d is not None:
                        game = g if g is not None else game
                        det = d if d is not None else det
                        fresh = True
                    break
    except (iox2.NodeWaitFailure, KeyboardInterrupt):
        pass
    # The newest state, even when it came after the last row.
    if fresh:
        emit()
    if game is None or det is None:
        missing = " and ".join(n for n, v in (("game state", game), ("detections", det)) if v is None)
        print(f"error: no {missing} received from prefix {args.prefix!r} under {root}/", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
