"""What a recording's ground truth says about how the live stack played.

    python3 truth_check.py MATCH.mcap [--json]

reads a recording of `soccer run --record MATCH.mcap` (needs the `mcap` package, see
requirements.txt) and prints, for our robots:

* how far the velocity vision reports (its Kalman tracker's) is from each robot's motion,
  and how far the velocity its wheel speeds give (what the headless trainer's vision model
  used before it ran vision's tracker) is: p50 / p90 / p99 in mm/s. The motion is the
  central difference of the truth's positions over the neighbouring frames;
* the share of frames with the ball in a corner: beyond --corner-x of the centre line and
  --corner-y of the halfway axis (defaults for the 5-a-side field, 2200 x 1800 mm: within
  150 mm of an end line and 250 mm of a side line), where our attacker and theirs can push
  the ball against the walls for long stretches.
"""

import argparse
import ctypes
import json
import math
import struct
import sys

from mcap.exceptions import McapError
from mcap.records import Channel, Message
from mcap.stream_reader import StreamReader

from soccer_payloads import Detections, GroundTruth

TRUTH = "soccer/sim/ground_truth"
DETECTIONS = "soccer/vision/detections"
CDR_HEADER = 4


def payload(cls, data):
    """The payload after the CDR header (plain CDR lays the fields out as the struct)."""
    raw = data[CDR_HEADER:CDR_HEADER + ctypes.sizeof(cls)]
    if len(raw) != ctypes.sizeof(cls):
        raise ValueError(f"{cls.__name__}: {len(raw)} bytes, expected {ctypes.sizeof(cls)}")
    return cls.from_buffer_copy(raw)


def percentiles(values):
    v = sorted(values)
    if not v:
        return None
    return {f"p{p}": v[min(len(v) - 1, int(p / 100 * len(v)))] for p in (50, 90, 99)}


def read(path):
    """Ground truth and calibrated detections by frame, record by record, so that a file
    cut off by a killed recorder gives every whole message before the cut."""
    topics, truth, seen, cut = {}, {}, {}, None
    with open(path, "rb") as f:
        try:
            for record in StreamReader(f).records:
                if isinstance(record, Channel):
                    topics[record.id] = record.topic
                elif isinstance(record, Message):
                    topic = topics.get(record.channel_id)
                    if topic == TRUTH:
                        t = payload(GroundTruth, record.data)
                        truth[t.frame_no] = t
                    elif topic == DETECTIONS:
                        d = payload(Detections, record.data)
                        if d.calibrated:
                            seen[d.stamp.frame_no] = d
        except (McapError, EOFError, struct.error) as e:
            cut = f"cut off or corrupt after {len(truth)} truth messages ({type(e).__name__})"
    return truth, seen, cut


def check(path, corner_x, corner_y):
    truth, seen, cut = read(path)
    tracker, wheels = [], []
    for k, d in seen.items():
        before, now, after = truth.get(k - 1), truth.get(k), truth.get(k + 1)
        if not (before and now and after) or after.sim_time_ns <= before.sim_time_ns:
            continue
        dt = (after.sim_time_ns - before.sim_time_ns) * 1e-9
        for i in range(now.team_size):
            vx = (after.ours[i].x_mm - before.ours[i].x_mm) / dt
            vy = (after.ours[i].y_mm - before.ours[i].y_mm) / dt
            r, t = d.ours[i], now.ours[i]
            if r.valid:
                tracker.append(math.hypot(r.vx_mm_s - vx, r.vy_mm_s - vy))
            speed = (t.left_mm_s + t.right_mm_s) / 2
            wheels.append(math.hypot(speed * math.cos(t.heading_rad) - vx,
                                     speed * math.sin(t.heading_rad) - vy))
    frames = [truth[k] for k in sorted(truth) if k in seen]
    corner = sum(abs(t.ball.x_mm) > corner_x and abs(t.ball.y_mm) > corner_y for t in frames)
    return {
        "recording": path,
        "cut_off": cut,
        "frames": len(frames),
        "robot_velocity_error_mm_s": {"tracker": percentiles(tracker), "wheels": percentiles(wheels)},
        "ball_in_corner_share": corner / len(frames) if frames else None,
    }


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("recording")
    ap.add_argument("--corner-x", type=float, default=950.0)
    ap.add_argument("--corner-y", type=float, default=650.0)
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args()
    try:
        r = check(a.recording, a.corner_x, a.corner_y)
    except (OSError, ValueError) as e:
        print(f"truth_check.py: {a.recording}: {e}", file=sys.stderr)
        sys.exit(1)
    if not r["frames"]:
        print(f"truth_check.py: {a.recording}: no ground truth with calibrated detections", file=sys.stderr)
        sys.exit(1)
    if a.json:
        print(json.dumps(r, indent=2))
        return
    if r["cut_off"]:
        print(f"warning: {r['cut_off']}", file=sys.stderr)
    print(f"{r['frames']} frames")
    for name, p in r["robot_velocity_error_mm_s"].items():
        print(f"our robots' velocity error against their motion, {name:7}: "
              f"p50 {p['p50']:.0f}  p90 {p['p90']:.0f}  p99 {p['p99']:.0f} mm/s")
    print(f"ball in a corner: {100 * r['ball_in_corner_share']:.0f} % of the frames")


if __name__ == "__main__":
    main()
